"""``pshal replay FILE.mcap [--robots NAME[,NAME…]] [--controller NAME | --play] [--speed X]``.

The logged controller (or ``--controller``'s) is run again on the logged sensor data, with the
random streams of the recorded run (the log's seed, each robot's stream by its recorded index,
or as the run's metadata ``controllers`` gives each robot's) and the recorded controller
options, and its commands are compared with the logged ones: the first divergence is reported
and the exit status is 1. ``--play`` (or a log that names no controller) plays the log back and
summarises it. ``--robot NAME`` is the old spelling of ``--robots NAME``.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from pshal.hal.errors import LogError
from pshal.tools.argtypes import positive_float

if TYPE_CHECKING:
    from pshal.drivers.replay import ReplayBackend
    from pshal.hal.controller import Controller

DESCRIPTION = """\
Run the recorded controller again on a log and compare its commands with the recorded ones,
or play the log back.

The controller the log names (or --controller's) sees the logged sensor data, with the random
numbers and the controller options of the recorded run, and every command it gives is
compared with the log: a replay that matches says so (exit status 0); otherwise the first
difference is shown (time, robot, expected and given command) and the exit status is 1.
--play, or a log that names no controller, plays the log back and summarises it.

--speed paces the replay: 1 is real time, 10 ten times faster; by default it runs as fast as
the controller goes."""


def robot_names(text: str) -> list[str]:
    """``"r0,r3"`` → ``["r0", "r3"]``; an empty name is refused."""
    names = [name.strip() for name in text.split(",")]
    if not all(names):
        raise argparse.ArgumentTypeError(f"must be robot names separated by commas, got {text!r}")
    return names


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "replay", help="replay a log; re-run a controller on it and compare its commands",
        description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("file", metavar="FILE", help="a log recorded by pshal (MCAP)")
    parser.add_argument("--robots", type=robot_names, default=None, metavar="NAME[,NAME…]",
                        help="replay only these robots, by their names in the log "
                             "(default: all)")
    # The old spelling, from when only one robot could be chosen: kept for scripts.
    parser.add_argument("--robot", dest="robots", type=robot_names, help=argparse.SUPPRESS)
    parser.add_argument("--controller", default=None, metavar="NAME",
                        help="the controller to run again on the log (a name that "
                             "'pshal run --controller' takes; default: the log's)")
    parser.add_argument("--play", action="store_true",
                        help="only play the log back and summarise it, run no controller")
    parser.add_argument("--speed", type=positive_float, default=None, metavar="X",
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
    from pshal.hal import logschema as ls

    raw = backend.log.run.get("controller_options")
    if raw is None:
        return {}
    options = ls.loads(raw)
    if not isinstance(options, dict):
        raise LogError(f"{backend.path}: metadata controller_options is not a mapping")
    return options


def _controllers(backend: ReplayBackend, name: str) -> list[Controller]:
    from pshal.hal.controller import robot_rngs
    from pshal.tools.session import controller_factory

    factory = controller_factory(name)
    raw = backend.log.run.get("controllers")
    if raw is not None:            # each robot's own options and stream (a real robots' run)
        return _own_controllers(backend, factory, ls_loads(raw))
    seed = backend.seed
    if seed is None:
        raise LogError(f"{backend.path}: the log's metadata has no seed, so the controllers' "
                       "random streams cannot be recreated")
    count = max((i.count or 0 for i in backend.log.robots), default=0) or len(backend.log.robots)
    rngs = robot_rngs(seed, count)
    options = _options(backend)
    return [factory(robot, rngs[info.index], options)
            for robot, info in zip(backend.robots, backend.infos, strict=True)]


def ls_loads(raw: str) -> Any:
    """A run metadata value (JSON, or a plain string as the recorder stores strings)."""
    from pshal.hal import logschema as ls

    try:
        return ls.loads(raw)
    except ValueError:
        return raw


def _own_controllers(backend: ReplayBackend, factory: Any, specs: Any) -> list[Controller]:
    """The controllers of a run whose metadata ``controllers`` gives each robot's options and
    random stream (``pshal run --robot``: see ``tools.session.controller_specs``)."""
    import numpy as np

    from pshal.hal.controller import robot_rng

    if not isinstance(specs, list) or not all(isinstance(x, dict) for x in specs):
        raise LogError(f"{backend.path}: metadata controllers is not a list of mappings")
    by_name = {str(x.get("robot")): x for x in specs}
    out = []
    for robot in backend.robots:
        spec = by_name.get(robot.name)
        if spec is None:
            raise LogError(f"{backend.path}: metadata controllers has no robot {robot.name!r}")
        own = spec.get("own_seed")
        rng = (np.random.default_rng(int(own)) if own is not None
               else robot_rng(int(spec["seed"]), int(spec["stream"])))
        out.append(factory(robot, rng, dict(spec.get("options") or {})))
    return out


def run(args: argparse.Namespace) -> int:
    from rich.markup import escape

    from pshal.drivers.replay import ReplayBackend, compare_commands
    from pshal.hal.backend import running
    from pshal.hal.runner import LockstepRunner
    from pshal.tools.output import stdout_console

    backend = ReplayBackend(args.file, robot=args.robots, speed=args.speed)
    try:
        names = ", ".join(r.name for r in backend.robots)
        if args.controller is None and not args.play:
            logged = backend.log.run.get("controller")
            args.controller = None if logged is None else str(ls_loads(logged))
        if args.controller is None or args.play:
            args.controller = None
            idle = [_Idle(r) for r in backend.robots]
            controllers: list[Any] = list(idle)
        else:
            controllers = _controllers(backend, args.controller)
        with running(backend):
            LockstepRunner(backend, controllers, on_tick=lambda now: backend.finished).run()
            backend.drain()
        span = backend.clock.now()
        path = escape(str(backend.path))
        console = stdout_console()
        if args.controller is None:
            samples = sum(c.samples for c in idle)
            console.print(f"{path}: played back {backend.ticks} ticks up to t={span:.3f} s "
                          f"for {escape(names)}: {samples} samples served, "
                          f"{len(backend.logged_commands)} logged commands, "
                          f"{len(backend.logged_decisions)} decisions")
            return 0
        controller = escape(args.controller)
        divergence = compare_commands(backend.logged_commands, backend.commands)
        if divergence is None:
            console.print(f"{path}: {controller} replayed {backend.ticks} ticks "
                          f"(to t={span:.3f} s) for {escape(names)}: all "
                          f"{len(backend.commands)} commands match the log bit for bit")
            return 0
        console.print(f"[red]{path}: {controller} diverges from the log: first "
                      f"divergence at t={divergence.t!r} s, robot {escape(repr(divergence.robot))} "
                      f"(command #{divergence.index}): expected "
                      f"{escape(str(divergence.expected or 'no command'))}, got "
                      f"{escape(str(divergence.got or 'no command'))}[/red]")
        return 1
    finally:
        backend.close()
