"""The sweep's points, its plan of runs, their execution on Dask, and its tidy table.

A **point** is one setting of the swept controller options (``{"gamma": 0.9, "tau": 0.3}``),
named by a hash of its values so that a resumed sweep finds its finished runs again. Each
point runs every condition × ``runs`` runs, exactly the runs ``pshal experiment`` makes for
the same options and base seed (:func:`tools.experiment_run.run_one`, run ``k`` seeded by
``run_seed(seed, k)``), so a point's results do not depend on where it ran.

Layout of ``pshal sweep --out DIR``::

    DIR/sweep.json                          what was asked for (axes, base options, seed)
    DIR/points/<id>/point.json              the point's swept values
    DIR/points/<id>/<condition>/run_<k>/    one run, as pshal experiment writes it
    DIR/results.csv                         one row per point × condition × run (tidy)
    DIR/claims.csv                          one row per point × claim (tools.sweep_report)

Runs go to a Dask cluster (``distributed``): a ``LocalCluster`` of ``workers`` processes by
default, or the scheduler at a ``tcp://`` address (its workers must see ``DIR`` at the same
path, a shared filesystem). Dask reschedules the run of a worker that dies; the run restarts
from its beginning (it is deterministic for its seed) and no other run is touched.
"""

from __future__ import annotations

import csv
import hashlib
import itertools
import json
import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pshal.hal.errors import ConfigError, PshalError
from pshal.tools.experiment_run import RunSpec, run_one, run_seed
from pshal.tools.experiment_store import find_runs, run_dir

#: Rows of the tidy table: per-run block means at these traversal indices (block of 10).
TABLE_ROWS = (0, 25, 50, 75, 100, 150, 200)


@dataclass(frozen=True)
class Point:
    """One setting of the swept options."""

    values: Mapping[str, Any]

    @property
    def id(self) -> str:
        text = json.dumps(dict(self.values), sort_keys=True, separators=(",", ":"))
        return "p" + hashlib.sha256(text.encode()).hexdigest()[:10]

    def label(self) -> str:
        return " ".join(f"{k}={v}" for k, v in self.values.items()) or "(base)"


def parse_axis(text: str, option: str) -> tuple[str, list[Any]]:
    """``gamma=0.9,0.95`` → ("gamma", [0.9, 0.95]); values are YAML scalars."""
    import yaml

    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key or not raw:
        raise ConfigError(option, "", text, "KEY=V1,V2,… (e.g. gamma=0.9,0.95)")
    try:
        values = [yaml.safe_load(v.strip()) for v in raw.split(",")]
    except yaml.YAMLError:
        raise ConfigError(option, key, raw, "values as YAML writes them (0.2, fast, "
                          "true)") from None
    if any(v is None for v in values):
        raise ConfigError(option, key, raw, "comma-separated values, none empty")
    return key, values


def parse_range(text: str, option: str) -> tuple[str, tuple[float, float]]:
    """``gamma=0.9:0.99`` → ("gamma", (0.9, 0.99)), a range sampled uniformly."""
    key, sep, raw = text.partition("=")
    lo, colon, hi = raw.partition(":")
    try:
        bounds = (float(lo), float(hi))
    except ValueError:
        bounds = (math.nan, math.nan)
    if not sep or not key.strip() or not colon or not all(map(math.isfinite, bounds)) \
            or bounds[0] > bounds[1]:
        raise ConfigError(option, key.strip(), raw, "KEY=LOW:HIGH with LOW <= HIGH "
                          "(e.g. tau=0.05:0.5)")
    return key.strip(), bounds


def grid_points(axes: Sequence[tuple[str, list[Any]]]) -> list[Point]:
    """Every combination of the axes' values, the last axis varying fastest."""
    keys = [k for k, _ in axes]
    return [Point(dict(zip(keys, combo, strict=True)))
            for combo in itertools.product(*(v for _, v in axes))]


def random_points(n: int, axes: Sequence[tuple[str, list[Any]]],
                  ranges: Sequence[tuple[str, tuple[float, float]]], seed: int) -> list[Point]:
    """``n`` distinct points: each axis a uniform choice of its values, each range a uniform
    draw (rounded to 4 significant digits, so the values read well), from one seeded stream.
    A point drawn twice is drawn again; fewer than ``n`` when the space has fewer."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 21]))
    points: list[Point] = []
    for _ in range(100 * n):
        if len(points) == n:
            break
        values: dict[str, Any] = {}
        for key, choices in axes:
            values[key] = choices[int(rng.integers(len(choices)))]
        for key, (lo, hi) in ranges:
            values[key] = float(f"{rng.uniform(lo, hi):.4g}")
        point = Point(values)
        if point not in points:
            points.append(point)
    return points


def point_dir(out: Path, point: Point) -> Path:
    return out / "points" / point.id


def plan(out: Path, points: Sequence[Point], conditions: Sequence[str], runs: int,
         traversals: int, seed: int, base_options: Mapping[str, Any], world: str | None,
         max_ticks: int, stall_ticks: int) -> list[tuple[Point, RunSpec]]:
    """Every point × condition × run, as the specs ``pshal experiment`` would make (the
    swept values override the base options)."""
    specs = []
    for point in points:
        options = {**base_options, **point.values}
        for k in range(runs):
            for c in conditions:
                specs.append((point, RunSpec(
                    out_dir=str(run_dir(point_dir(out, point), c, k)), condition=c, run=k,
                    seed=run_seed(seed, k), traversals=traversals, world=world,
                    options=options, max_ticks=max_ticks, stall_ticks=stall_ticks)))
    return specs


def is_complete(spec: RunSpec) -> bool:
    """A run with its ``summary.json`` is finished (written last, atomically)."""
    return (Path(spec.out_dir) / "summary.json").exists()


def task_key(point: Point, spec: RunSpec) -> str:
    return f"pshal-run-{point.id}-{spec.condition}-{spec.run}"


#: How long to try to reach a ``--scheduler`` before giving up (s).
CONNECT_TIMEOUT_S = 10.0

_LOGGING_SET: list[tuple[str | None, str]] = []


def run_in_worker(spec: RunSpec, logging: tuple[str | None, str]) -> dict[str, Any]:
    """One run on a Dask worker: its process logs as the command does (configured once per
    process), then :func:`run_one`."""
    if logging not in _LOGGING_SET:
        from pshal.tools import logsetup

        logsetup.configure(*logging)
        _LOGGING_SET[:] = [logging]
    return run_one(spec)


def execute(todo: Sequence[tuple[Point, RunSpec]], scheduler: str | None, workers: int,
            on_done: Callable[[Point, RunSpec, dict[str, Any]], None],
            logging: tuple[str | None, str] = (None, "warning")) -> None:
    """Run ``todo`` on Dask: the scheduler at ``scheduler`` (``tcp://host:8786``), a
    ``LocalCluster`` of ``workers`` single-threaded processes (None), or one after another
    in this process (``"inline"``). ``on_done`` gets each finished run's summary;
    ``logging`` is the command's (format, level) for the workers."""
    if not todo:
        return
    if scheduler == "inline":
        for point, spec in todo:
            on_done(point, spec, run_one(spec))
        return
    from distributed import Client, LocalCluster, as_completed

    cluster = None
    try:
        if scheduler is None:
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   dashboard_address=None)
            client = Client(cluster)
        else:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
    except OSError as exc:
        if cluster is not None:
            cluster.close()
        raise PshalError(f"--scheduler: cannot reach the Dask scheduler at {scheduler} "
                         f"({exc})") from None
    try:
        by_key = {task_key(p, s): (p, s) for p, s in todo}
        futures = [client.submit(run_in_worker, spec, logging, key=task_key(point, spec),
                                 pure=False)
                   for point, spec in todo]
        try:
            for future in as_completed(futures):
                point, spec = by_key[future.key]
                on_done(point, spec, future.result())
        except BaseException:
            client.cancel(futures)
            raise
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


# -- the tidy table ---------------------------------------------------------------------------

def run_row(point: Point, keys: Sequence[str], run: Any, block: int) -> dict[str, Any]:
    """One row of ``results.csv``: the point's values, the run, and its measures."""
    from pshal.tools import experiment_stats as st

    data = st.load_run(run)
    summary = data.summary
    row: dict[str, Any] = {"point": point.id}
    row.update({k: point.values.get(k, "") for k in keys})
    robots = summary.get("robots") or []
    traversals = sum(r.get("traversals", 0) for r in robots) or 1
    row.update({
        "condition": run.condition, "run": int(run.config.get("run", 0)),
        "seed": run.config.get("seed"), "ended": summary.get("ended"),
        "complete": bool(summary.get("complete")), "ticks": summary.get("ticks"),
        "min_traversals": min(summary.get("traversals") or [0]),
        "wall_s": round(float(summary.get("wall_s", 0.0)), 3),
        "replays_per_traversal": sum(r.get("replayed", 0) for r in robots) / traversals,
        "feedback_per_traversal": sum(r.get("feedback got", 0) for r in robots) / traversals,
    })
    for k in TABLE_ROWS:
        row[f"T_i_{k}"] = st.run_block_mean(data, "traversal", k, block)
        row[f"T_g_{5 * k}"] = st.run_block_mean(data, "target", 5 * k, block)
    rates = st.stop_rates([data])
    for name, values in rates.items():
        finite = st.finite(values)
        row["stop_rate_" + name.replace(", ", "_").replace(" ", "_")] = (
            float(finite.mean()) if finite.size else None)
    for name, share in st.composition([data]).items():
        row["best_" + name] = share
    for name, share in (st.lane_shares(data) or {}).items():
        row["lane_" + name.replace(" ", "_")] = share
    return row


def runs_of(out: Path, point: Point) -> Iterator[Any]:
    folder = point_dir(out, point)
    if folder.exists():
        yield from (r for r in find_runs(folder) if r.complete)


def write_table(path: Path, rows: Sequence[Mapping[str, Any]]) -> None:
    """The tidy table as CSV (empty cells for values a run did not reach)."""
    columns: list[str] = []
    for row in rows:
        columns.extend(k for k in row if k not in columns)
    with open(path, "w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: _cell(row.get(k)) for k in columns})


def _cell(value: Any) -> Any:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return ""
    if isinstance(value, float):
        return f"{value:.6g}"
    return value
