"""One run of the experiment: a world, five learning robots, until each has ``traversals``.

:func:`run_one` is a top-level function of plain arguments so that it runs in a spawned worker
process. It writes the run's directory (:mod:`tools.experiment_store`) as it goes: the config
first, every arrival as it happens (one flushed JSON line), then Q-tables, the occupancy
histogram and finally ``summary.json``, which marks the run complete.

Ground truth is read here, by the tool, only to record where the robots drove (the heat map);
the controllers never see it.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pshal.hal.backend import running
from pshal.hal.errors import PshalError
from pshal.hal.runner import LockstepRunner
from pshal.tools import session
from pshal.tools.cmd_experiment import STALL_TICKS  # the command's default (why: see there)
from pshal.tools.experiment_store import (
    ArrivalLog,
    atomic_write_json,
    save_array,
    save_qtables,
)

CONTROLLER = "transport"
# How often a run checks that the process that started it is still there: a worker whose
# ``pshal experiment`` was killed stops (its robots stopped, its arrivals kept) instead of
# simulating on unseen (see :func:`tools.cmd_experiment._init_worker`).
PARENT_CHECK_TICKS = 500


@dataclass(frozen=True)
class RunSpec:
    """Everything that determines a run (with the code version, it *is* the run)."""

    out_dir: str
    condition: str
    run: int
    seed: int
    traversals: int
    world: str | None = None
    options: dict[str, Any] = field(default_factory=dict)
    max_ticks: int = 0               # 0: traversals × 5000 ticks (a stuck run ends anyway)
    stall_ticks: int = STALL_TICKS   # end when a robot goes this long without arriving; 0: never
    record: str | None = None        # MCAP file to record this run to (hal.recorder)
    record_overwrite: bool = False   # replace an existing file there (--force)
    occupancy_cell_m: float = 0.1
    occupancy_every_ticks: int = 5

    @property
    def key(self) -> str:
        return f"{self.condition}/run_{self.run:02d}"

    @property
    def tick_limit(self) -> int:
        return self.max_ticks or self.traversals * 5000


def run_seed(base_seed: int, run: int) -> int:
    """The seed of run ``run``: the same for every condition (common random numbers), distinct
    across runs and base seeds."""
    return int(np.random.SeedSequence([base_seed, run]).generate_state(1)[0])


def run_one(spec: RunSpec, progress: Any = None) -> dict[str, Any]:
    """Run ``spec`` to completion; ``progress`` (a queue or None) receives
    ``(key, traversals counted)`` whenever a robot arrives. Returns the summary."""
    out = Path(spec.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for stale in ("summary.json", "qtables.npz", "occupancy.npy"):
        (out / stale).unlink(missing_ok=True)
    backend: Any = session.load_sim(spec.world, spec.seed)
    options = {**session.sim_context(backend), **spec.options, "condition": spec.condition}
    atomic_write_json(out / "config.json", {**asdict(spec), "controller": CONTROLLER,
                                            "controller_options": _jsonable(options)})
    recorder: Any = None
    if spec.record:
        backend, recorder = session.start_recording(backend, spec.record, {
            "command": "experiment", "world": spec.world or "default", "seed": spec.seed,
            "controller": CONTROLLER, "controller_options": _jsonable(options),
            "condition": spec.condition, "run": spec.run}, overwrite=spec.record_overwrite)
    controllers: list[Any] = session.build_controllers(backend.robots, CONTROLLER, spec.seed,
                                                       options)
    if recorder is not None:
        session.record_decisions(controllers, recorder)
    n = len(controllers)
    hx, hy = (s / 2.0 for s in backend.arena_size)
    cell = spec.occupancy_cell_m
    shape = (math.ceil(2 * hy / cell), math.ceil(2 * hx / cell))
    occupancy = np.zeros(shape, dtype=np.int64)
    counts = [0] * n
    last_arrival = [0] * n          # tick of each robot's latest arrival (0: the start)
    stalled: dict[str, int] = {}
    stall = spec.stall_ticks
    log = ArrivalLog(out / "arrivals.jsonl")
    every = spec.occupancy_every_ticks
    wall0 = time.perf_counter()
    reported = -1

    last_row, last_col = shape[0] - 1, shape[1] - 1
    clock = backend.clock
    parent = os.getppid()

    def on_tick(now: float) -> bool:
        nonlocal reported
        tick = clock.ticks
        if tick % PARENT_CHECK_TICKS == 0 and os.getppid() != parent:
            raise PshalError(f"{spec.key}: the process that started this run (pid {parent}) "
                             f"is gone; stopped at tick {tick} (--resume restarts the run)")
        if tick % every == 0:
            # Five robots: Python floats beat numpy here. int() truncates toward zero like
            # astype(int64); the arithmetic is the same float64 operations in the same order.
            for x, y, _ in backend.truth_poses().tolist():
                col = int((x + hx) / cell)
                row = int((y + hy) / cell)
                occupancy[min(max(row, 0), last_row), min(max(col, 0), last_col)] += 1
        changed = False
        for i, c in enumerate(controllers):
            if c.arrivals:
                for a in c.drain_arrivals():
                    log.write({"robot": i, "index": a.index, "target": a.target,
                               "ticks": a.ticks, "tick": tick, "reward": round(a.reward, 6)})
                    counts[i] += 1
                    last_arrival[i] = tick
                    changed = True
        if changed and progress is not None:
            done = sum(min(k, spec.traversals) for k in counts)
            if done != reported:
                progress.put((spec.key, done))
                reported = done
        if min(counts) >= spec.traversals:
            return True
        if stall and tick - min(last_arrival) >= stall:
            i = last_arrival.index(min(last_arrival))
            stalled.update(robot=i, since_tick=last_arrival[i], at_tick=tick)
            return True
        return False

    try:
        with running(backend):
            runner = LockstepRunner(backend, controllers, on_tick=on_tick)
            ticks = runner.run(max_ticks=spec.tick_limit)
    finally:
        log.close()
    wall = time.perf_counter() - wall0
    save_qtables(out / "qtables.npz", np.stack([c.learner.q for c in controllers]),
                 np.stack([c.learner.tried for c in controllers]))
    save_array(out / "occupancy.npy", occupancy)
    complete = min(counts) >= spec.traversals
    summary = {
        "key": spec.key,
        "complete": complete,
        "ended": "traversals" if complete else "stalled" if stalled else "tick limit",
        "stalled": stalled or None,
        "traversals": counts,
        "ticks": ticks,
        "sim_s": ticks * backend.dt_s,
        "wall_s": wall,
        "controllers_s": runner.timing.controllers_s,
        "backend_s": runner.timing.backend_s,
        "robots": [_jsonable(c.summary()) for c in controllers],
        "dropped_messages": [dict(c.counters) for c in controllers],
        "occupancy_cell_m": cell,
        "arena_size": list(backend.arena_size),
    }
    atomic_write_json(out / "summary.json", summary)
    return summary


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if hasattr(value, "__dataclass_fields__"):
        return _jsonable(asdict(value))
    return value
