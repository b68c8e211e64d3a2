"""``pshal replay FILE.mcap [--robot NAME] [--controller NAME] [--speed X]``.

With ``--controller`` the named controller (``controllers.registry.CONTROLLERS``) is run again
on the logged sensor data, with the random stream of the recorded run (seed from the log's
metadata, ``hal.robot_rngs(seed, n)[robot index]``) and the recorded controller options
(metadata ``controller_options``, if any), and its commands are compared with the logged ones:
the first divergence is reported (time, robot, expected vs got) and the exit status is 1.
Without a controller the log is played back through the HAL and summarised.

``--speed`` paces the replay: 1 is real time, 10 ten times faster; by default it runs as fast
as the controller goes (lockstep).
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from typing import Any

from rich.console import Console

from pshal.drivers.replay import ReplayBackend, compare_commands
from pshal.hal import logschema as ls
from pshal.hal.backend import running
from pshal.hal.controller import Controller, robot_rngs
from pshal.hal.errors import ConfigError, LogError
from pshal.hal.registry import resolve
from pshal.hal.runner import LockstepRunner


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "replay", help="replay a log; re-run a controller on it and compare its commands",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("file", help="a pshal MCAP log")
    parser.add_argument("--robot", default=None, help="replay only this robot (default: all)")
    parser.add_argument("--controller", default=None,
                        help="controller to re-run (a name in controllers.registry)")
    parser.add_argument("--speed", type=float, default=None,
                        help="times real time (1 = real time); default: as fast as possible")
    parser.set_defaults(func=run)


class _Idle:
    """Plays a log back without deciding anything (reads every sample, commands nothing)."""

    def __init__(self, robot: Any) -> None:
        self.devices = [robot.device(a) for a in robot.addresses if not a.startswith("comms")]
        self.samples = 0

    def step(self, now: float) -> None:
        self.samples += sum(d.latest() is not None for d in self.devices)


def _options(backend: ReplayBackend) -> Mapping[str, Any]:
    raw = backend.log.run.get("controller_options")
    if raw is None:
        return {}
    options = ls.loads(raw)
    if not isinstance(options, dict):
        raise LogError(f"{backend.path}: metadata controller_options is not a mapping")
    return options


def _controllers(backend: ReplayBackend, name: str) -> list[Controller]:
    from pshal.controllers.registry import CONTROLLERS

    if name not in CONTROLLERS:
        raise ConfigError("--controller", "", name, "one of " + ", ".join(sorted(CONTROLLERS)))
    factory = resolve(CONTROLLERS[name])
    seed = backend.seed
    if seed is None:
        raise LogError(f"{backend.path}: the log's metadata has no seed, so the controllers' "
                       "random streams cannot be recreated")
    count = max((i.count or 0 for i in backend.log.robots), default=0) or len(backend.log.robots)
    rngs = robot_rngs(seed, count)
    options = _options(backend)
    return [factory(robot, rngs[info.index], options)
            for robot, info in zip(backend.robots, backend.infos, strict=True)]


def run(args: argparse.Namespace, console: Console | None = None) -> int:
    console = console or Console()
    backend = ReplayBackend(args.file, robot=args.robot, speed=args.speed)
    try:
        names = ", ".join(r.name for r in backend.robots)
        if args.controller is None:
            idle = [_Idle(r) for r in backend.robots]
            controllers: list[Controller] = list(idle)
        else:
            controllers = _controllers(backend, args.controller)
        with running(backend):
            LockstepRunner(backend, controllers, on_tick=lambda now: backend.finished).run()
            backend.drain()
        span = backend.clock.now()
        if args.controller is None:
            samples = sum(c.samples for c in idle)
            console.print(f"{backend.path}: played back {backend.ticks} ticks up to t={span:.3f} s "
                          f"for {names}: {samples} samples served, "
                          f"{len(backend.logged_commands)} logged commands, "
                          f"{len(backend.logged_decisions)} decisions")
            return 0
        divergence = compare_commands(backend.logged_commands, backend.commands)
        if divergence is None:
            console.print(f"{backend.path}: {args.controller} replayed {backend.ticks} ticks "
                          f"(to t={span:.3f} s) for {names}: all {len(backend.commands)} "
                          "commands match the log bit for bit")
            return 0
        console.print(f"[red]{backend.path}: {args.controller} diverges from the log: first "
                      f"divergence at t={divergence.t!r} s, robot {divergence.robot!r} "
                      f"(command #{divergence.index}): expected "
                      f"{divergence.expected or 'no command'}, got "
                      f"{divergence.got or 'no command'}[/red]")
        return 1
    finally:
        backend.close()
