"""The numbers behind ``pshal report``: block means, Welch's t-tests, stop-rates, policies.

Conventions (``PAPER.md``, window convention [default]):

* **traversal time** of robot r's k-th traversal: its ``ticks`` (k = 1, 2, …). The row for
  index k is the block of ``block`` traversals ending at k, pooled over robots and runs; row 0
  is the first block (traversals 1…block).
* **target time** j: the interval between the j-th and (j+1)-th arrival of any robot at
  either target within a run (j = 1, 2, …; the time before the first arrival is not an
  interval between arrivals and is left out). Row k is the block of ``5·block`` intervals
  ending at k, row 0 the first such block.
* Welch's t-test (unequal variances, scipy) on the pooled samples of two rows, one-sided
  where the claim has a direction. The same test on per-run block means (n = runs) is given
  beside it as the conservative reading: traversals within one run are not independent.
* **stop-rate** of a set of states in one Q-table: the share of the set's *visited* states
  (at least one own decision there) whose highest Q-value is "stop". Sets: yellow = YELLOW
  bit; no-yellow = RED or GREEN but not YELLOW; red = RED not YELLOW; green = GREEN not YELLOW.
  One sample per robot and run.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import stats

from pshal.tools.experiment_store import RunFiles

F64 = npt.NDArray[np.float64]

TARGET, RANDOM, RED, GREEN, YELLOW = 1, 2, 4, 8, 16
ACTIONS = ("stop", "wall_follow", "direct")

STATE_SETS: dict[str, list[int]] = {
    "yellow": [s for s in range(32) if s & YELLOW],
    "robot, no yellow": [s for s in range(32) if s & (RED | GREEN) and not s & YELLOW],
    "red, no yellow": [s for s in range(32) if s & RED and not s & YELLOW],
    "green, no yellow": [s for s in range(32) if s & GREEN and not s & YELLOW],
    "robot visible": [s for s in range(32) if s & (RED | GREEN | YELLOW)],
}

#: The paper's tables: index → (mean, s.d.), traversal time then target time (ticks).
PAPER: dict[str, dict[str, dict[int, tuple[float, float]]]] = {
    "none": {
        "traversal": {0: (1112.5, 1023.7), 25: (843.9, 628.0), 50: (759.7, 559.8),
                      75: (639.6, 445.9), 100: (668.3, 504.5), 150: (537.7, 343.0),
                      200: (524.8, 296.8)},
        "target": {0: (245.2, 165.3), 125: (159.8, 102.7), 250: (161.4, 130.4),
                   375: (133.6, 84.4), 500: (139.5, 114.4), 750: (123.1, 86.7),
                   1000: (100.0, 72.8)},
    },
    "ebe": {
        "traversal": {0: (1027.9, 727.3), 25: (647.8, 405.9), 50: (589.7, 350.2),
                      75: (592.2, 295.9), 100: (621.6, 441.8)},
        "target": {0: (209.2, 142.5), 125: (155.3, 106.3), 250: (121.3, 87.9),
                   375: (104.2, 77.1), 500: (124.4, 86.5)},
    },
    "imitation": {
        "traversal": {0: (937.8, 614.9), 25: (609.9, 316.9), 50: (548.9, 321.6),
                      75: (567.0, 378.7), 100: (565.0, 376.3)},
        "target": {0: (237.3, 153.0), 125: (122.7, 94.0), 250: (129.1, 89.3),
                   375: (106.5, 86.8), 500: (116.5, 94.9)},
    },
}
TRAVERSAL_ROWS = (0, 25, 50, 75, 100, 150, 200)


@dataclass
class RunData:
    """One run's series: traversal times per robot (index order) and target times."""

    key: str
    traversals: list[F64]
    target_times: F64
    qtables: F64 | None = None
    tried: npt.NDArray[np.int64] | None = None
    occupancy: F64 | None = None
    summary: dict[str, Any] = field(default_factory=dict)
    arrival_ticks: list[F64] = field(default_factory=list)   # per robot, in index order
    config: dict[str, Any] = field(default_factory=dict)     # the run's config.json


def load_run(run: RunFiles) -> RunData:
    arrivals = run.arrivals()
    robots = 1 + max((a["robot"] for a in arrivals), default=-1)
    per_robot: list[list[tuple[int, int]]] = [[] for _ in range(robots)]
    for a in arrivals:
        per_robot[a["robot"]].append((a["index"], a["ticks"]))
    traversals = [np.array([t for _, t in sorted(r)], dtype=np.float64) for r in per_robot]
    at: list[list[tuple[int, int]]] = [[] for _ in range(robots)]
    for a in arrivals:
        at[a["robot"]].append((a["index"], a["tick"]))
    arrival_ticks = [np.array([t for _, t in sorted(r)], dtype=np.float64) for r in at]
    ticks = np.sort(np.array([a["tick"] for a in arrivals], dtype=np.float64))
    target = np.diff(ticks)
    q = run.qtables()
    occ = run.occupancy()
    return RunData(key=f"{run.condition}/{run.path.name}", traversals=traversals,
                   target_times=target, qtables=None if q is None else q[0],
                   tried=None if q is None else q[1],
                   occupancy=None if occ is None else occ.astype(np.float64),
                   summary=run.summary or {}, arrival_ticks=arrival_ticks,
                   config=run.config)


def block_bounds(index: int, block: int) -> tuple[int, int]:
    """1-based inclusive range of the block for row ``index`` (row 0 = the first block)."""
    end = max(index, block)
    return end - block + 1, end


def traversal_block(runs: Sequence[RunData], index: int, block: int) -> tuple[F64, F64]:
    """Pooled traversal times of the block for row ``index``, and the per-run means."""
    lo, hi = block_bounds(index, block)
    pooled, means = [], []
    for run in runs:
        values = [r[lo - 1:hi] for r in run.traversals if r.size >= hi]
        if values:
            v = np.concatenate(values)
            pooled.append(v)
            means.append(float(v.mean()))
    return (np.concatenate(pooled) if pooled else np.zeros(0)), np.array(means)


def traversals_reaching(runs: Sequence[RunData], index: int, block: int) -> tuple[int, int]:
    """How many robots (over all runs) made it to the end of row ``index``'s block, of how
    many there were."""
    _, hi = block_bounds(index, block)
    robots = [r for run in runs for r in run.traversals]
    return sum(r.size >= hi for r in robots), len(robots)


def targets_reaching(runs: Sequence[RunData], index: int, block: int) -> tuple[int, int]:
    """How many runs have the target times of row ``index``'s block, of how many runs."""
    _, hi = block_bounds(index, block)
    return sum(run.target_times.size >= hi for run in runs), len(runs)


@dataclass(frozen=True)
class TimeToTraversals:
    """Each robot's tick of its ``k``-th arrival; a robot whose run ended before (a stall, the
    tick limit) is right-censored at the run's last tick: it took at least that long."""

    k: int
    reached: F64
    censored: F64

    @property
    def data(self) -> Any:
        from scipy import stats

        return stats.CensoredData(uncensored=self.reached, right=self.censored)

    def median(self) -> float:
        """Kaplan–Meier median (NaN if more than half never got there)."""
        from scipy import stats

        if self.reached.size == 0:
            return math.nan
        sf = stats.ecdf(self.data).sf
        below = np.nonzero(sf.probabilities <= 0.5)[0]
        return float(sf.quantiles[below[0]]) if below.size else math.nan


def time_to_traversals(runs: Sequence[RunData], k: int) -> TimeToTraversals:
    reached: list[float] = []
    censored: list[float] = []
    for run in runs:
        robots = max(len(run.summary.get("traversals") or ()), len(run.arrival_ticks))
        end = float(run.summary.get("ticks", math.nan))
        for i in range(robots):
            ticks = run.arrival_ticks[i] if i < len(run.arrival_ticks) else np.zeros(0)
            if ticks.size >= k:
                reached.append(float(ticks[k - 1]))
            elif math.isfinite(end):
                censored.append(end)
    return TimeToTraversals(k, np.array(reached), np.array(censored))


def logrank_sooner(a: TimeToTraversals, b: TimeToTraversals) -> float:
    """One-sided log-rank p: robots of ``a`` make ``k`` traversals sooner than those of ``b``
    (a higher arrival rate), censored robots included. NaN when either has no arrival."""
    from scipy import stats

    if a.reached.size == 0 or b.reached.size == 0:
        return math.nan
    return float(stats.logrank(a.data, b.data, alternative="greater").pvalue)


def target_block(runs: Sequence[RunData], index: int, block: int) -> tuple[F64, F64]:
    lo, hi = block_bounds(index, block)
    pooled, means = [], []
    for run in runs:
        if run.target_times.size >= hi:
            v = run.target_times[lo - 1:hi]
            pooled.append(v)
            means.append(float(v.mean()))
    return (np.concatenate(pooled) if pooled else np.zeros(0)), np.array(means)


def mean_sd(values: F64) -> tuple[float, float, int]:
    if values.size == 0:
        return math.nan, math.nan, 0
    sd = float(values.std(ddof=1)) if values.size > 1 else math.nan
    return float(values.mean()), sd, int(values.size)


@dataclass(frozen=True)
class Welch:
    """Welch's t-test of ``a`` against ``b``; ``p`` for the alternative named."""

    t: float
    p: float
    n_a: int
    n_b: int
    alternative: str

    def as_dict(self) -> dict[str, Any]:
        return {"t": self.t, "p": self.p, "n_a": self.n_a, "n_b": self.n_b,
                "alternative": self.alternative}


def welch(a: F64, b: F64, alternative: str = "less") -> Welch:
    """H1: mean(a) < mean(b) (``less``), > (``greater``) or ≠ (``two-sided``)."""
    if a.size < 2 or b.size < 2:
        return Welch(math.nan, math.nan, int(a.size), int(b.size), alternative)
    if float(np.var(a)) == 0.0 and float(np.var(b)) == 0.0:
        # No spread at all (e.g. every stop-rate 0): the test is undefined; say so plainly.
        return Welch(math.nan, math.nan, int(a.size), int(b.size), alternative)
    res = stats.ttest_ind(a, b, equal_var=False, alternative=alternative)
    return Welch(float(res.statistic), float(res.pvalue), int(a.size), int(b.size),
                 alternative)


def best_actions(q: F64, tried: npt.NDArray[np.int64]) -> npt.NDArray[np.int64]:
    """Per state the action with the highest Q-value; −1 for never-visited states."""
    best = q.argmax(axis=-1)
    visited = tried.sum(axis=-1) > 0
    return np.where(visited, best, -1)


def stop_rates(runs: Sequence[RunData]) -> dict[str, F64]:
    """One stop-rate per Q-table (robot × run) for each state set (NaN: no visited state)."""
    out: dict[str, list[float]] = {name: [] for name in STATE_SETS}
    for run in runs:
        if run.qtables is None or run.tried is None:
            continue
        for q, tried in zip(run.qtables, run.tried, strict=True):
            best = best_actions(q, tried)
            for name, states in STATE_SETS.items():
                b = best[states]
                seen = b[b >= 0]
                out[name].append(float(np.mean(seen == 0)) if seen.size else math.nan)
    return {k: np.array(v) for k, v in out.items()}


def composition(runs: Sequence[RunData]) -> dict[str, float]:
    """Share of visited states (over all Q-tables) whose best action is each behaviour."""
    counts = np.zeros(len(ACTIONS))
    for run in runs:
        if run.qtables is None or run.tried is None:
            continue
        for q, tried in zip(run.qtables, run.tried, strict=True):
            best = best_actions(q, tried)
            for a in range(len(ACTIONS)):
                counts[a] += np.sum(best == a)
    total = counts.sum()
    return {name: (float(counts[a] / total) if total else math.nan)
            for a, name in enumerate(ACTIONS)}


def holm(pvalues: Sequence[float]) -> list[float]:
    """Holm's step-down adjusted p-values (NaN stays NaN and is not counted): the i-th
    smallest of m p-values becomes max over j ≤ i of min(1, (m − j + 1)·p_(j)).

    >>> holm([0.01, 0.04, 0.03, math.nan])
    [0.03, 0.06, 0.06, nan]
    """
    order = sorted((p, i) for i, p in enumerate(pvalues) if math.isfinite(p))
    m = len(order)
    out = [math.nan] * len(pvalues)
    running = 0.0
    for rank, (p, i) in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p))
        out[i] = running
    return out


def composition_per_table(runs: Sequence[RunData]) -> F64:
    """Per Q-table (robot × run), the share of its visited states whose best action is each
    behaviour: shape (tables, 3), columns in :data:`ACTIONS` order."""
    rows = []
    for run in runs:
        if run.qtables is None or run.tried is None:
            continue
        for q, tried in zip(run.qtables, run.tried, strict=True):
            best = best_actions(q, tried)
            seen = best[best >= 0]
            if seen.size:
                rows.append([float(np.mean(seen == a)) for a in range(len(ACTIONS))])
    return np.array(rows, dtype=np.float64).reshape(-1, len(ACTIONS))


def agreement(ours: F64, paper_mean: float, paper_sd: float, paper_n: int) -> Welch:
    """Two-sided Welch test of our pooled sample against the paper's row given as mean, s.d.
    and the number of values it pooled (``paper_n``)."""
    if ours.size < 2 or not math.isfinite(paper_mean):
        return Welch(math.nan, math.nan, int(ours.size), paper_n, "two-sided")
    res = stats.ttest_ind_from_stats(float(ours.mean()), float(ours.std(ddof=1)), ours.size,
                                     paper_mean, paper_sd, paper_n, equal_var=False)
    return Welch(float(res.statistic), float(res.pvalue), int(ours.size), paper_n,
                 "two-sided")


def above(values: F64, level: float) -> Welch:
    """One-sample t-test, one-sided: the mean of ``values`` is above ``level``."""
    if values.size < 2 or float(np.var(values)) == 0.0:
        return Welch(math.nan, math.nan, int(values.size), 0, "greater")
    res = stats.ttest_1samp(values, level, alternative="greater")
    return Welch(float(res.statistic), float(res.pvalue), int(values.size), 0, "greater")


def paired_greater(a: F64, b: F64) -> Welch:
    """Paired t-test, one-sided: a > b (the same Q-tables' shares)."""
    if a.size < 2 or float(np.var(a - b)) == 0.0:
        return Welch(math.nan, math.nan, int(a.size), int(b.size), "greater")
    res = stats.ttest_rel(a, b, alternative="greater")
    return Welch(float(res.statistic), float(res.pvalue), int(a.size), int(b.size), "greater")


#: Where a lane counts: within this many metres of the wall-following line (wall_distance_m
#: inside a wall) or of the straight line between the beacons.
LANE_HALF_WIDTH_M = 0.25


def lane_shares(run: RunData) -> dict[str, float] | None:
    """The spatial organisation, from where the robots drove (ground-truth occupancy): the
    share of the time spent away from the beacons' arrival zones (0.75 m + a lane's half
    width) that was in a **wall lane** (within :data:`LANE_HALF_WIDTH_M` of the line
    ``wall_distance_m`` inside the arena's walls), on the **centre line** (that close to the
    straight line between the beacons), or elsewhere. None without occupancy or beacons."""
    occ = run.occupancy
    options = run.config.get("controller_options") or {}
    beacons = options.get("beacons") or []
    if occ is None or len(beacons) < 2 or occ.sum() == 0:
        return None
    cell = float(run.summary.get("occupancy_cell_m", 0.1))
    w, h = (float(v) for v in (run.summary.get("arena_size") or options.get("arena_size")
                               or (8.0, 6.0)))
    rows, cols = occ.shape
    ys = (np.arange(rows) + 0.5) * cell - h / 2.0
    xs = (np.arange(cols) + 0.5) * cell - w / 2.0
    x, y = np.meshgrid(xs, ys)
    half = LANE_HALF_WIDTH_M
    near_beacon = np.zeros(occ.shape, dtype=bool)
    for b in beacons:
        near_beacon |= np.hypot(x - float(b["x"]), y - float(b["y"])) <= \
            float(options.get("arrival_radius_m", 0.75)) + half
    inset = float(options.get("wall_distance_m", 0.55))
    to_wall = np.minimum.reduce([x + w / 2, w / 2 - x, y + h / 2, h / 2 - y])
    wall_lane = np.abs(to_wall - inset) <= half
    (ax, ay), (bx, by) = ((float(b["x"]), float(b["y"])) for b in beacons[:2])
    length = math.hypot(bx - ax, by - ay) or 1.0
    along = ((x - ax) * (bx - ax) + (y - ay) * (by - ay)) / length
    across = np.abs((x - ax) * (by - ay) - (y - ay) * (bx - ax)) / length
    centre = (across <= half) & (along >= 0) & (along <= length) & ~wall_lane
    away = ~near_beacon
    total = float(occ[away].sum())
    if total == 0.0:
        return None
    wall = float(occ[away & wall_lane].sum()) / total
    mid = float(occ[away & centre].sum()) / total
    return {"wall lanes": wall, "centre line": mid, "elsewhere": 1.0 - wall - mid}


def finite(values: F64) -> F64:
    return values[np.isfinite(values)]


@dataclass(frozen=True)
class Curve:
    """Figure 3's line for one condition: at each block end ``x``, the mean over runs of each
    run's block mean, its 95 % half-width (Student t over those runs; NaN for one run), and
    how many of the ``total_runs`` runs it averages. A run counts at ``x`` only when every
    one of its robots made ``x`` traversals (target times: when the run has ``x`` of them), so
    the fastest robots of a run never carry it past where the slowest stopped."""

    x: F64
    mean: F64
    half: F64
    runs: npt.NDArray[np.int64]
    total_runs: int

    @property
    def every_run(self) -> npt.NDArray[np.bool_]:
        """Where every run counts (a prefix: a run that stops counting never starts again)."""
        return np.asarray(self.runs == self.total_runs)


#: A curve is cut where fewer runs than this (or than all, if there are fewer) still count.
MIN_RUNS = 2


def run_block_mean(run: RunData, kind: str, end: int, block: int) -> float | None:
    """One run's block mean for the block ending at ``end`` (``kind`` "traversal": the block
    of ``block`` traversals pooled over robots; "target": of ``5·block`` target times), or
    None if the run does not count there (a robot, or the run, stopped short of ``end``)."""
    lo, hi = block_bounds(end, block if kind == "traversal" else 5 * block)
    if kind == "traversal":
        robots = max(len(run.summary.get("traversals") or ()), len(run.traversals))
        if robots == 0 or len(run.traversals) < robots or \
                any(r.size < hi for r in run.traversals):
            return None
        return float(np.concatenate([r[lo - 1:hi] for r in run.traversals]).mean())
    if run.target_times.size < hi:
        return None
    return float(run.target_times[lo - 1:hi].mean())


def curve(runs: Sequence[RunData], kind: str, block: int, step: int, horizon: int = 0,
          min_runs: int = MIN_RUNS) -> Curve:
    """Figure 3's line (:class:`Curve`) every ``step`` block ends, up to ``horizon`` (0: as
    far as the runs go), cut where fewer than ``min_runs`` runs count."""
    xs: list[int] = []
    means: list[float] = []
    halves: list[float] = []
    counts: list[int] = []
    need = min(min_runs, len(runs))
    limit = _available(runs, kind)
    if horizon:
        limit = min(limit, horizon)
    size = block if kind == "traversal" else 5 * block
    for end in range(size, limit + 1, step):
        per_run = np.array([m for run in runs
                            if (m := run_block_mean(run, kind, end, block)) is not None])
        if per_run.size == 0 or per_run.size < need:
            break
        xs.append(end)
        means.append(float(per_run.mean()))
        if per_run.size > 1:
            halves.append(float(stats.t.ppf(0.975, per_run.size - 1) * per_run.std(ddof=1)
                                / math.sqrt(per_run.size)))
        else:
            halves.append(math.nan)
        counts.append(int(per_run.size))
    return Curve(np.array(xs, dtype=np.float64), np.array(means, dtype=np.float64),
                 np.array(halves, dtype=np.float64), np.array(counts, dtype=np.int64),
                 len(runs))


def requested_horizon(runs: Sequence[RunData], kind: str) -> int:
    """How far the runs were asked to go: the traversals per robot (target times: that times
    the robots, as the paper's Table 1 has 5 target times per traversal row); 0 if unknown."""
    asked = max((int(run.config.get("traversals") or 0) for run in runs), default=0)
    if kind == "traversal" or asked == 0:
        return asked
    robots = max((max(len(run.summary.get("traversals") or ()), len(run.traversals))
                  for run in runs), default=0)
    return asked * robots


def _available(runs: Sequence[RunData], kind: str) -> int:
    if not runs:
        return 0
    if kind == "traversal":
        return max(max((r.size for r in run.traversals), default=0) for run in runs)
    return max(run.target_times.size for run in runs)
