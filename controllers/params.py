"""The transport controller's options, validated once into a frozen dataclass.

Every **[default]** of the method (``/work/shared/PAPER.md``) is a field here, never a constant
in code. Options arrive as a plain mapping (from a YAML file, ``--set key=value`` or the
experiment tool); a wrong type, a value out of range or an unknown key raises
:class:`hal.errors.ConfigError` naming the option::

    params = TransportParams.from_options({"alpha": 0.2, "condition": "ebe"})
    params.alpha          # 0.2

Units: metres, radians per second, seconds; tick counts are "ticks of 100 ms" (one controller
step each).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from pshal.hal.errors import ConfigError

SOURCE = "transport controller options"

CONDITIONS = ("none", "ebe", "imitation")
#: ``learn`` is the paper's controller; the others pin one behaviour (calibration, baselines).
POLICIES = ("learn", "random", "stop", "wall_follow", "direct")
WALL_SIDES = ("right", "left", "nearest")
FIRST_TARGETS = ("farther", "source", "sink")
#: τ held constant, or annealed geometrically from ``tau`` to ``tau_end`` over ``tau_anneal``
#: traversals (``traversal``) or seconds (``time``), then held at ``tau_end``.
TAU_SCHEDULES = ("constant", "traversal", "time")
#: The target bit: the current target only, or either beacon ("a target, the source, or the
#: sink").
TARGET_BITS = ("current", "either")


@dataclass(frozen=True, slots=True)
class BeaconInfo:
    """A beacon the robots know in advance (as a lab knows where it put them): world frame, m."""

    name: str
    id: int
    x: float
    y: float


@dataclass(frozen=True, slots=True)
class TransportParams:
    # -- the experiment -------------------------------------------------------------------
    #: The named reading of the paper's open points these options start from
    #: (:data:`CONFIGURATIONS`); options given explicitly override it.
    configuration: str = "state-change"
    condition: str = "none"
    policy: str = "learn"
    # -- learner (PAPER.md defaults) --------------------------------------------------------
    alpha: float = 0.1
    gamma: float = 0.95
    lam: float = 0.8
    tau: float = 0.1                        # τ (the start of the schedule when annealed)
    tau_schedule: str = "constant"
    tau_end: float = 0.01                   # τ at the end of an annealing schedule
    tau_anneal: float = 100.0               # traversals or seconds (tau_schedule) to tau_end
    phi: float = 0.1
    terminal_bootstrap: float = 0.0
    reward_ticks: float = 250.0
    decision_period_ticks: int = 0          # 0: decide only on state change / new traversal
    state_min_ticks: int = 1                # a new state must hold this long to count
    #: 0: γ per decision (PAPER.md). > 0: semi-Markov, γ^(Δt / discount_time_s) for a decision
    #: that lasted Δt seconds, so waiting costs discount (an experiment, not the paper's).
    discount_time_s: float = 0.0
    # -- input state --------------------------------------------------------------------
    random_on_min_s: float = 1.0
    random_on_max_s: float = 30.0
    random_off_min_s: float = 1.0
    random_off_max_s: float = 30.0
    #: 0: off-periods U(random_off_min_s, random_off_max_s). In (0, 1): off-periods are
    #: exponential ("at random intervals") with the mean that makes the bit on this share of
    #: the time on average.
    random_duty: float = 0.0
    #: The length of one of the paper's "seconds" in the random bit (1–30) and the imitation
    #: interval (5): 1.0, or 0.1 if they are the tables' unit (ticks of 100 ms).
    paper_second_s: float = 1.0
    target_bit: str = "current"
    blob_min_area: int = 4                   # pixels; smaller blobs are noise
    blob_same_robot_ratio: float = 0.7       # blobs this tall relative to the tallest count
    blob_same_robot_range_m: float = 0.5     # when the tracker gives ranges: this much farther
    # -- task ---------------------------------------------------------------------------
    source: str = "source"
    sink: str = "sink"
    first_target: str = "farther"
    arrival_radius_m: float = 0.75
    beacons: tuple[BeaconInfo, ...] = ()
    arena_size: tuple[float, float] = (8.0, 6.0)
    # -- motion -------------------------------------------------------------------------
    speed: float = 0.24                     # m/s cruise: direct approach alone ≈ 250 ticks
    turn: float = 1.0                       # rad/s max turn rate commanded
    heading_gain: float = 1.5               # rad/s per rad of heading error
    stop_m: float = 0.35                    # obstacle this close ahead: no forward motion
    slow_m: float = 0.9                     # obstacle this close ahead: slow down, steer around
    side_margin_m: float = 0.08             # corridor half-width beyond the robot's half-width
    robot_width_m: float = 0.38
    wall_side: str = "right"
    wall_distance_m: float = 0.55
    wall_gain: float = 2.0                  # rad/s per m of wall-distance error
    wall_capture_m: float = 1.5             # this close to the target: approach it directly
    # -- position estimation ------------------------------------------------------------
    beacon_gain: float = 0.3                # share of a beacon fix applied per tick (position)
    beacon_yaw_gain: float = 0.1            # share of a bearing fix applied per tick (heading)
    beacon_fix_min_m: float = 0.6           # closer fixes are too sensitive to pose errors
    initial_pose: tuple[float, float, float] | None = None   # None: odometry frame = world
    # -- communication ------------------------------------------------------------------
    ebe_period_ticks: int = 5
    #: 0: every feedback addressed to a robot is backed up. > 0: at most this many per own
    #: traversal (the one under way included); the paper gives no rate for feedback.
    ebe_feedback_per_traversal: float = 0.0
    imitation_mean_s: float = 5.0
    imitation_max_pairs: int = 500
    #: 0: every received sequence is replayed. > 0: a robot replays a received sequence only
    #: while its replays stay within this many per own traversal (counting the one under
    #: way): the paper's "roughly one imitation experience per robot per trial".
    imitation_replays_per_traversal: float = 0.0
    # -- bookkeeping --------------------------------------------------------------------
    initial_q: tuple[tuple[float, ...], ...] | None = field(default=None, repr=False)

    @classmethod
    def from_options(cls, options: Mapping[str, Any]) -> TransportParams:
        """Validate ``options``; unknown keys are an error (a typo must not pass silently).

        Keys the experiment context adds (``dt_s``) are accepted and ignored."""
        names = {f.name for f in dataclasses.fields(cls)}
        ignored = {"dt_s"}
        values: dict[str, Any] = {}
        name = options.get("configuration", "state-change")
        if name not in CONFIGURATIONS:
            raise ConfigError(SOURCE, "configuration", name,
                              "one of " + ", ".join(CONFIGURATIONS))
        for key, raw in {**CONFIGURATIONS[name], **options}.items():
            if key in ignored:
                continue
            if key not in names:
                import difflib

                close = difflib.get_close_matches(key, names, n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                raise ConfigError(SOURCE, key, raw, "a known option" + hint)
            values[key] = _convert(key, raw, _defaults[key])
        params = cls(**values)
        params._check()
        return params

    def beacon(self, name: str) -> BeaconInfo:
        for b in self.beacons:
            if b.name == name:
                return b
        raise ConfigError(SOURCE, "beacons", [b.name for b in self.beacons],
                          f"a beacon named {name!r} (the task's {name})")

    def _check(self) -> None:
        def need(ok: bool, key: str, expected: str) -> None:
            if not ok:
                raise ConfigError(SOURCE, key, getattr(self, key), expected)

        need(self.condition in CONDITIONS, "condition", "one of " + ", ".join(CONDITIONS))
        need(self.policy in POLICIES, "policy", "one of " + ", ".join(POLICIES))
        need(self.wall_side in WALL_SIDES, "wall_side", "one of " + ", ".join(WALL_SIDES))
        need(self.tau_schedule in TAU_SCHEDULES, "tau_schedule",
             "one of " + ", ".join(TAU_SCHEDULES))
        need(self.target_bit in TARGET_BITS, "target_bit", "one of " + ", ".join(TARGET_BITS))
        need(self.tau_schedule == "constant" or 0.0 < self.tau_end <= self.tau, "tau_end",
             f"a number in (0, tau = {self.tau}]")
        need(self.tau_anneal > 0.0, "tau_anneal", "a number > 0 (traversals or seconds)")
        need(0.0 <= self.random_duty < 1.0, "random_duty", "a number in [0, 1) (0: uniform "
             "off-periods)")
        need(self.paper_second_s > 0.0, "paper_second_s", "a number > 0 (1.0 or 0.1)")
        need(self.ebe_feedback_per_traversal >= 0.0, "ebe_feedback_per_traversal",
             "a number >= 0 (0: no limit)")
        need(self.imitation_replays_per_traversal >= 0.0, "imitation_replays_per_traversal",
             "a number >= 0 (0: no limit)")
        need(self.first_target in FIRST_TARGETS, "first_target",
             "one of " + ", ".join(FIRST_TARGETS))
        for key in ("alpha", "gamma", "lam"):
            need(0.0 <= getattr(self, key) <= 1.0, key, "a number in [0, 1]")
        for key in ("tau", "reward_ticks", "speed", "turn", "arrival_radius_m", "stop_m",
                    "slow_m", "robot_width_m", "wall_distance_m", "imitation_mean_s"):
            need(getattr(self, key) > 0.0, key, "a number > 0")
        need(self.phi >= 0.0, "phi", "a number >= 0")
        need(self.discount_time_s >= 0.0, "discount_time_s", "a number >= 0 (0: per decision)")
        need(self.slow_m > self.stop_m, "slow_m", f"a distance > stop_m ({self.stop_m})")
        need(self.random_on_max_s >= self.random_on_min_s > 0.0, "random_on_max_s",
             "random_on_max_s >= random_on_min_s > 0")
        need(self.random_off_max_s >= self.random_off_min_s > 0.0, "random_off_max_s",
             "random_off_max_s >= random_off_min_s > 0")
        need(self.decision_period_ticks >= 0, "decision_period_ticks", "an integer >= 0")
        need(self.state_min_ticks >= 1, "state_min_ticks", "an integer >= 1")
        need(self.ebe_period_ticks >= 1, "ebe_period_ticks", "an integer >= 1")
        need(1 <= self.imitation_max_pairs <= 65535, "imitation_max_pairs",
             "an integer in [1, 65535]")
        need(0.0 < self.beacon_gain <= 1.0, "beacon_gain", "a number in (0, 1]")
        need(0.0 <= self.beacon_yaw_gain <= 1.0, "beacon_yaw_gain", "a number in [0, 1]")
        if self.initial_q is not None:
            ok = len(self.initial_q) == 32 and all(len(r) == 3 for r in self.initial_q)
            need(ok, "initial_q", "32 rows of 3 Q-values")


    def tau_at(self, traversals: int, now_s: float) -> float:
        """The softmax temperature after ``traversals`` completed, at time ``now_s``.

        >>> p = TransportParams(tau=0.1, tau_schedule="traversal", tau_end=0.01, tau_anneal=100)
        >>> round(p.tau_at(50, 0.0), 4), p.tau_at(100, 0.0), p.tau_at(500, 0.0)
        (0.0316, 0.01, 0.01)
        """
        if self.tau_schedule == "constant":
            return self.tau
        x = traversals if self.tau_schedule == "traversal" else now_s
        share = min(1.0, x / self.tau_anneal)
        return float(self.tau * (self.tau_end / self.tau) ** share)

    def random_off_mean_s(self) -> float | None:
        """The mean off-period (s) for ``random_duty``; None: uniform off-periods."""
        if self.random_duty <= 0.0:
            return None
        on = 0.5 * (self.random_on_min_s + self.random_on_max_s) * self.paper_second_s
        return on * (1.0 - self.random_duty) / self.random_duty


#: The named readings of what the paper leaves open (``docs/paper-reading.md`` gives each
#: choice with the sentence it reads and the evidence). ``state-change``: PAPER.md's
#: [default] marks, the first sessions' reading (decide on state change, γ per decision,
#: constant τ). ``paper``: the reading chosen by the search of issue 21.
CONFIGURATIONS: dict[str, Mapping[str, Any]] = {
    "state-change": {},
    "paper": {
        "discount_time_s": 2.0,                 # semi-Markov: γ per 2 s of elapsed time
        "tau": 0.1,
        "tau_schedule": "constant",             # annealing lost claims in the search
        "imitation_replays_per_traversal": 1.0,  # "roughly one imitation experience per
                                                 # robot per trial"
        "random_duty": 0.2,                     # on a fifth of the time: "mostly off"
        "target_bit": "current",
    },
}

_defaults: dict[str, Any] = {f.name: getattr(TransportParams(), f.name)
                             for f in dataclasses.fields(TransportParams)}


def _convert(key: str, raw: Any, default: Any) -> Any:
    """Coerce ``raw`` to the type of the option's default, or raise a ConfigError."""
    if key == "beacons":
        return _beacons(raw)
    if key in ("arena_size", "initial_pose"):
        if raw is None and key == "initial_pose":
            return None
        n = 2 if key == "arena_size" else 3
        if not isinstance(raw, Sequence) or isinstance(raw, str) or len(raw) != n:
            raise ConfigError(SOURCE, key, raw, f"a list of {n} numbers")
        return tuple(_number(key, v) for v in raw)
    if key == "initial_q":
        if raw is None:
            return None
        try:
            rows = tuple(tuple(float(v) for v in row) for row in raw)
        except (TypeError, ValueError):
            raise ConfigError(SOURCE, key, "…", "32 rows of 3 numbers") from None
        if not all(math.isfinite(v) for row in rows for v in row):
            raise ConfigError(SOURCE, key, "…", "finite Q-values")
        return rows
    if isinstance(default, bool):
        if not isinstance(raw, bool):
            raise ConfigError(SOURCE, key, raw, "true or false")
        return raw
    if isinstance(default, int):
        if isinstance(raw, bool) or not isinstance(raw, int):
            raise ConfigError(SOURCE, key, raw, "an integer")
        return raw
    if isinstance(default, float):
        return _number(key, raw)
    if isinstance(default, str):
        if not isinstance(raw, str):
            raise ConfigError(SOURCE, key, raw, "a string")
        return raw
    raise ConfigError(SOURCE, key, raw, "a value of a supported type")  # pragma: no cover


def _number(key: str, raw: Any) -> float:
    if isinstance(raw, bool) or not isinstance(raw, int | float) or not math.isfinite(raw):
        raise ConfigError(SOURCE, key, raw, "a finite number")
    return float(raw)


def _beacons(raw: Any) -> tuple[BeaconInfo, ...]:
    if not isinstance(raw, Sequence) or isinstance(raw, str):
        raise ConfigError(SOURCE, "beacons", raw, "a list of {name, id, x, y}")
    out = []
    for i, item in enumerate(raw):
        where = f"beacons[{i}]"
        if isinstance(item, BeaconInfo):
            out.append(item)
            continue
        if not isinstance(item, Mapping) or not {"name", "id", "x", "y"} <= set(item):
            raise ConfigError(SOURCE, where, item, "a mapping with name, id, x, y")
        if not isinstance(item["name"], str):
            raise ConfigError(SOURCE, where + ".name", item["name"], "a string")
        if isinstance(item["id"], bool) or not isinstance(item["id"], int):
            raise ConfigError(SOURCE, where + ".id", item["id"], "an integer")
        out.append(BeaconInfo(item["name"], item["id"], _number(where + ".x", item["x"]),
                              _number(where + ".y", item["y"])))
    return tuple(out)
