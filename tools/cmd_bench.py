"""``pshal bench``: how fast the simulator runs, and where the time goes.

For each world size it runs the wander controller with every sensor computed every tick and
prints ticks per second, the real-time factor (simulated s per wall s) and the share of wall time
spent in physics, each sensor, comms and the controllers. The paper's world (5 robots) is the
built-in default world; other counts use a generated world with robots on a grid
(:func:`sim_backend.bench.generated_world`). The simulator loads when the command runs, not
when the parser is built.
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

from pshal.tools import argtypes

SECTIONS = ("physics", "scene", "laser", "blobfinder", "fiducial", "comms")


def register(sub: Any) -> None:
    p = sub.add_parser("bench", help="measure simulator speed and where the time goes",
                       description="Run the simulator with every sensor on, for a few "
                                   "seconds per world size, and print how many ticks it "
                                   "makes per second, how much faster than real time that "
                                   "is, and the share of the time each part takes.")
    p.add_argument("--robots", type=argtypes.positive_int, nargs="+", default=[5, 50, 500],
                   metavar="N", help="robot counts (5 = the paper's world; default 5 50 500)")
    p.add_argument("--seconds", type=argtypes.positive_float, default=3.0, metavar="S",
                   help="wall seconds to spend measuring each size (default 3)")
    p.add_argument("--seed", type=argtypes.seed, default=0,
                   help="seed of the worlds and the robots' wandering (default 0)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=run)


def measure(n_robots: int, seconds: float, seed: int = 0) -> dict[str, Any]:
    """Run one world for about ``seconds`` of wall time (at least one tick after the
    warm-up, however small ``seconds`` is); return its figures."""
    from pshal.hal.backend import running
    from pshal.hal.runner import LockstepRunner
    from pshal.sim_backend.bench import generated_world
    from pshal.sim_backend.world import SimBackend
    from pshal.tools import session

    if n_robots == 5:
        backend: Any = SimBackend.from_file(None, seed=seed)
        world = "default (paper arena)"
    else:
        backend = SimBackend.from_config(generated_world(n_robots, seed), seed=seed)
        world = "generated {:.0f}×{:.0f} m".format(*backend.arena_size)
    controllers = session.build_controllers(backend.robots, "wander", seed, {})
    with running(backend):
        runner = LockstepRunner(backend, controllers)
        runner.run(max_ticks=5)  # warm-up: first-call allocations, imports
        before = dict(backend.timing)
        runner.timing.controllers_s = 0.0
        ticks = 0
        batch = 1
        t0, c0 = time.perf_counter(), time.process_time()
        while True:
            ticks += runner.run(max_ticks=batch)
            batch = min(batch * 2, 256)
            if time.perf_counter() - t0 >= seconds:
                break
        wall = time.perf_counter() - t0
        cpu = time.process_time() - c0
    sections = {k: backend.timing.get(k, 0.0) - before.get(k, 0.0) for k in SECTIONS}
    sections["controllers"] = runner.timing.controllers_s
    accounted = sum(sections.values())
    sections["other"] = max(wall - accounted, 0.0)
    return {
        "robots": n_robots,
        "world": world,
        "ticks": ticks,
        "wall_s": wall,
        "ticks_per_s": ticks / wall,
        "real_time_factor": ticks * backend.dt_s / wall,
        # CPU time is what this process used: on a shared machine it is the steadier figure.
        "cpu_s": cpu,
        # (None, not infinity, if too short to register: JSON has no infinity)
        "real_time_factor_cpu": ticks * backend.dt_s / cpu if cpu > 0 else None,
        "us_per_tick": 1e6 * wall / ticks,
        "share": {k: v / wall for k, v in sections.items()},
    }


def run(args: argparse.Namespace) -> int:
    from rich.table import Table

    from pshal.tools.output import stdout_console

    results = [measure(n, args.seconds, args.seed) for n in args.robots]
    if args.json:
        print(json.dumps(results, indent=2))
        return 0
    table = Table(title="pshal simulator speed (one core, every sensor every tick; "
                        "wall and CPU real-time factors)")
    for col in ("robots", "world", "ticks/s", "× real", "× real (CPU)", "µs/tick",
                *SECTIONS, "controllers", "other"):
        table.add_column(col, justify="right", overflow="fold")
    for r in results:
        table.add_row(
            str(r["robots"]), r["world"], f"{r['ticks_per_s']:,.0f}",
            f"{r['real_time_factor']:,.1f}",
            "–" if r["real_time_factor_cpu"] is None else f"{r['real_time_factor_cpu']:,.1f}",
            f"{r['us_per_tick']:,.0f}",
            *(f"{100 * r['share'][k]:.0f}%" for k in (*SECTIONS, "controllers", "other")),
        )
    stdout_console().print(table)
    if len(results) > 1:
        base = results[0]
        for r in results[1:]:
            ratio = r["us_per_tick"] / base["us_per_tick"]
            stdout_console().print(
                f"{r['robots']} robots cost {ratio:.1f}× the time per tick of "
                f"{base['robots']} ({r['robots'] / base['robots']:.0f}× the robots)"
            )
    return 0
