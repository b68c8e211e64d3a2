"""``pshal experiment --calibrate``: one robot alone, always direct approach — how many ticks
does a traversal take? The paper's reward assumes ≈ 250 ("the shortest possible traversal").

The world is the chosen one (default: the paper's arena) with only its first robot. The first
traversal starts wherever that robot stands, so it is left out; the mean over the next
``CALIBRATION_TRAVERSALS`` is reported for every speed tried (``--speeds``, else the
configured ``speed``), with the arrival radius and any other ``--set`` options applied.
``--speeds`` is checked where it is parsed (:func:`tools.cmd_experiment.speed_list`).
"""

from __future__ import annotations

import argparse
import statistics
from typing import Any

import yaml
from rich.table import Table

from pshal.hal.backend import running
from pshal.hal.config import ConfigNode
from pshal.hal.runner import LockstepRunner
from pshal.tools import session
from pshal.tools.output import stdout_console

CALIBRATION_TRAVERSALS = 12
TARGET_TICKS = 250.0


def single_robot_world(world: str | None) -> ConfigNode:
    from pshal.sim_backend.worldfile import default_world_path, load_world

    path = default_world_path() if world is None else world
    load_world(path)       # a mistake in the file is named here, as for pshal run
    with open(path, encoding="utf-8") as f:
        data = yaml.safe_load(f)
    data["robots"] = data["robots"][:1]
    return ConfigNode(data, f"{path} (first robot only)")


def measure(world: str | None, options: dict[str, Any], seed: int = 0,
            traversals: int = CALIBRATION_TRAVERSALS) -> list[int]:
    """Traversal times (ticks) of one robot using direct approach, first traversal excluded."""
    from pshal.sim_backend.world import SimBackend

    backend = SimBackend.from_config(single_robot_world(world), seed=seed)
    opts = {**session.sim_context(backend), **options, "policy": "direct"}
    controllers: list[Any] = session.build_controllers(backend.robots, "transport", seed, opts)
    c = controllers[0]

    def enough(now: float) -> bool:
        return c.traversals > traversals

    with running(backend):
        LockstepRunner(backend, controllers, on_tick=enough).run(
            max_ticks=(traversals + 1) * 5000)
    return [a.ticks for a in c.arrivals[1:]]


def calibrate(args: argparse.Namespace, world: str | None, options: dict[str, Any]) -> int:
    """Print the table for ``--speeds`` (a list of m/s, or None: the configured speed)."""
    from pshal.controllers.params import TransportParams

    base = TransportParams.from_options(options)
    speeds: list[float] = args.speeds or [base.speed]
    table = Table(title=f"one robot, direct approach, arrival radius {base.arrival_radius_m} m "
                        f"(target ≈ {TARGET_TICKS:.0f} ticks)")
    for col in ("speed m/s", "traversals", "mean ticks", "s.d.", "min", "max"):
        table.add_column(col, justify="right")
    best: tuple[float, float] | None = None
    for v in speeds:
        ticks = measure(world, {**options, "speed": v}, seed=args.seed)
        if not ticks:
            table.add_row(f"{v:.3f}", "0", "–", "–", "–", "–")
            continue
        mean = statistics.fmean(ticks)
        sd = statistics.stdev(ticks) if len(ticks) > 1 else 0.0
        table.add_row(f"{v:.3f}", str(len(ticks)), f"{mean:.1f}", f"{sd:.1f}", str(min(ticks)),
                      str(max(ticks)))
        if best is None or abs(mean - TARGET_TICKS) < abs(best[1] - TARGET_TICKS):
            best = (v, mean)
    console = stdout_console()
    console.print(table)
    if best is not None:
        console.print(f"closest to {TARGET_TICKS:.0f} ticks: speed {best[0]:.3f} m/s "
                      f"({best[1]:.1f} ticks)")
    return 0
