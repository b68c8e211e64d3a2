"""``pshal run``: run a controller on a simulated world (headless) or on real robots."""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np
import structlog
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from pshal.hal.backend import running
from pshal.hal.runner import FixedRateRunner, LockstepRunner
from pshal.tools import session
from pshal.tools.output import stderr_console, stdout_console

log = structlog.get_logger(__name__)


def register(sub: Any) -> None:
    p = sub.add_parser("run", help="run a controller on a world (default: the paper's arena)",
                       description="Run a controller headless on a simulated world, or on real "
                                   "robots described by a robot file (--robot).")
    p.add_argument("world", nargs="?", default=None,
                   help="world file (YAML); default: the built-in paper arena with five Pioneers")
    p.add_argument("--robot", metavar="FILE", default=None,
                   help="robot or fleet file: run on real devices instead of the simulator")
    p.add_argument("--controller", default=None,
                   help=f"controller name (default: {session.default_controller()})")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="seconds of (simulated or wall) time to run (default: 3600 simulated "
                        "seconds in a simulation, 120 s on real robots)")
    p.add_argument("--seed", type=int, default=0, help="run seed (default 0)")
    p.add_argument("--options", metavar="FILE", default=None, help="controller options (YAML)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override one controller option (repeatable)")
    p.add_argument("--rate", type=float, default=10.0, help="controller rate on hardware, Hz")
    p.add_argument("--record", metavar="FILE.mcap", default=None,
                   help="record every sample, command and decision to an MCAP log")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.duration is None:
        args.duration = 120.0 if args.robot else 3600.0
    name = args.controller or session.default_controller()
    options = session.load_options(args.options, args.overrides)
    console = stderr_console()
    if args.robot:
        return _run_hardware(args, name, options, console)
    return _run_sim(args, name, options, console)


def _run_sim(args: argparse.Namespace, name: str, options: dict[str, Any],
             console: Console) -> int:
    backend: Any = session.load_sim(args.world, args.seed)
    options = {**session.sim_context(backend), **options}
    restore_signals = None
    recorder: Any = None
    if args.record:
        backend, recorder, restore_signals = session.start_recording(backend, args.record, {
            "command": "run", "world": args.world or "default", "seed": args.seed,
            "controller": name, "controller_options": options,
        })
    try:
        return _run_sim_loop(args, backend, name, options, console, recorder)
    finally:
        if restore_signals is not None:
            restore_signals()
            console.print(f"recorded to {args.record}")


def _run_sim_loop(args: argparse.Namespace, backend: Any, name: str, options: dict[str, Any],
                  console: Console, recorder: Any = None) -> int:
    controllers = session.build_controllers(backend.robots, name, args.seed, options)
    if recorder is not None:
        session.record_decisions(controllers, recorder)
    n = len(backend.robots)
    distance = np.zeros(n)
    stall_ticks = np.zeros(n, dtype=np.int64)
    positions = [r.position2d() for r in backend.robots]
    with running(backend):
        last = backend.truth_poses().copy()
        progress = Progress(
            TextColumn("[bold]sim"), BarColumn(),
            TextColumn("{task.completed:.0f}/{task.total:.0f} s simulated"),
            TextColumn("[cyan]{task.fields[rtf]}× real time"), TimeElapsedColumn(),
            console=console, disable=args.no_progress, transient=False,
        )
        wall0 = time.perf_counter()

        def on_tick(now: float) -> bool:
            nonlocal last
            poses = backend.truth_poses()
            distance[:] += session.path_length(last, poses)
            last = poses.copy()
            for i, pos in enumerate(positions):
                sample = pos.latest()
                if sample is not None and sample.stall:
                    stall_ticks[i] += 1
            if backend.clock.ticks % 10 == 0:
                wall = time.perf_counter() - wall0
                progress.update(task, completed=now,
                                rtf=f"{now / wall:,.0f}" if wall > 0 else "–")
            return False

        with progress:
            task = progress.add_task("run", total=args.duration, rtf="–")
            runner = LockstepRunner(backend, controllers, on_tick=on_tick)
            runner.run(duration_s=args.duration)
            wall = time.perf_counter() - wall0
            progress.update(task, completed=backend.clock.now(),
                            rtf=f"{backend.clock.now() / wall:,.0f}")
    _summary(console, backend, controllers, distance, stall_ticks, wall)
    return 0


def _summary(console: Console, backend: Any, controllers: list[Any], distance: np.ndarray,
             stall_ticks: np.ndarray, wall_s: float) -> None:
    sim_s = backend.clock.now()
    extra: list[dict[str, Any]] = [
        dict(c.summary()) if hasattr(c, "summary") else {} for c in controllers
    ]
    extra_keys: list[str] = []
    for row in extra:
        extra_keys.extend(k for k in row if k not in extra_keys)
    table = Table(title=f"{sim_s:.0f} s simulated in {wall_s:.1f} s wall "
                        f"({sim_s / max(wall_s, 1e-9):,.0f}× real time)")
    for col in ("robot", "distance m", "stalled s", "final pose (x, y, yaw°)", *extra_keys):
        table.add_column(col, justify="right")
    poses = backend.truth_poses()
    for i, robot in enumerate(backend.robots):
        x, y, yaw = poses[i]
        table.add_row(
            robot.name, f"{distance[i]:.1f}", f"{stall_ticks[i] * backend.dt_s:.1f}",
            f"{x:+.2f}, {y:+.2f}, {np.degrees(yaw):+.0f}",
            *(_fmt(extra[i].get(k, "")) for k in extra_keys),
        )
    stdout_console().print(table)


def _fmt(value: Any) -> str:
    return f"{value:.1f}" if isinstance(value, float) else str(value)


def _run_hardware(args: argparse.Namespace, name: str, options: dict[str, Any],
                  console: Console) -> int:
    from pshal.hal.hardware import load_robot_file

    backend = load_robot_file(args.robot)
    controllers = session.build_controllers(backend.robots, name, args.seed, options)
    with running(backend):
        runner = FixedRateRunner(backend, controllers, rate_hz=args.rate)
        console.print(f"running {name!r} on {len(backend.robots)} robot(s) "
                      f"for {args.duration:.0f} s; Ctrl-C stops the robots")
        ticks = runner.run(duration_s=args.duration)
    console.print(f"done: {ticks} controller steps, {runner.overruns} overruns; robots stopped")
    return 0
