"""``pshal fleet``: run a fleet file's robots each in its own supervised process, and stop or
resume them over the fleet bus.

    pshal fleet run lab-fleet.yaml --controller transport --set condition=ebe
    pshal fleet run lab-fleet.yaml --only pioneer3 …   # one robot, e.g. on its own computer
    pshal fleet stop lab-fleet.yaml                     # every robot stops (authenticated)
    pshal fleet resume lab-fleet.yaml pioneer3          # a held robot goes on

The bus is the fleet file's ``bus`` section (docs/fleet.md): each robot without a ``comms:0``
of its own gets one on the bus, and ``stop`` / ``resume`` are messages on it, tagged with the
fleet's key like every robot's.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

from pshal.hal.errors import PshalError
from pshal.tools.argtypes import positive_float, seed

DESCRIPTION = """\
Run every robot of a fleet file in a process of its own (one robot's crash never stops
another), with a live table of each robot's links, battery, traversals and last error;
or one robot of it (--only NAME), e.g. on the robot's own computer, joining the same
bus. Stop every robot over the fleet bus (stop), or let a held robot go on (resume)."""

#: How many times a stop or resume is sent (each with its own sequence number), and how far
#: apart (s): a robot acts on the first that reaches it.
CONTROL_REPEATS, CONTROL_GAP_S = 3, 0.05


def register(sub: Any) -> None:
    p = sub.add_parser("fleet", help="run a fleet's robots in supervised processes; stop or "
                       "resume them over the fleet bus", description=DESCRIPTION,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    fleet = p.add_subparsers(dest="fleet_command", metavar="COMMAND", required=True)
    r = fleet.add_parser("run", help="run the fleet's robots, each in its own process",
                         description=DESCRIPTION)
    r.add_argument("fleet", metavar="FLEET.yaml", help="the fleet file")
    r.add_argument("--only", metavar="NAME", default=None,
                   help="run only this robot of the fleet, in this process")
    r.add_argument("--controller", default=None, metavar="NAME",
                   help="which controller to run (as pshal run's)")
    r.add_argument("--options", metavar="FILE", default=None,
                   help="the controller's options, a YAML file (over each robot's)")
    r.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="KEY=VALUE", help="set one of the controller's options (repeatable)")
    r.add_argument("--seed", type=seed, default=0,
                   help="run seed; each robot's stream is derived from it and its id")
    r.add_argument("--duration", type=positive_float, default=120.0, metavar="S",
                   help="seconds to run (default 120)")
    r.add_argument("--rate", type=positive_float, default=None, metavar="HZ",
                   help="controller rate (default: the file's rate_hz, else 10 Hz)")
    r.add_argument("--record", metavar="FILE.mcap", default=None,
                   help="record each robot (passed to each robot's process)")
    r.add_argument("--logs", metavar="DIR", default=None,
                   help="write each robot process's log to DIR/NAME.log")
    r.add_argument("--status-every", type=positive_float, default=None, metavar="S",
                   help=argparse.SUPPRESS)   # a robot process reporting to its supervisor
    r.add_argument("--json", action="store_true",
                   help="print the summary as one JSON object on stdout")
    r.add_argument("--no-progress", action="store_true", help="no live table")
    r.set_defaults(func=run)
    s = fleet.add_parser("stop", help="stop every robot of the fleet, over the bus",
                         description="Send the fleet-wide stop on the fleet bus (the fleet "
                         "file's bus section, tagged with the fleet's key): every robot "
                         "process stops its robot and holds it until resumed.")
    s.add_argument("fleet", metavar="FLEET.yaml", help="the fleet file (its bus section)")
    s.set_defaults(func=stop)
    u = fleet.add_parser("resume", help="let a robot held by a stop go on, over the bus",
                         description="Send a resume for one robot on the fleet bus: a robot "
                         "held by a fleet stop, or with motors off for the operator, goes "
                         "on.")
    u.add_argument("fleet", metavar="FLEET.yaml", help="the fleet file (its bus section)")
    u.add_argument("name", metavar="NAME", help="the robot to resume")
    u.set_defaults(func=resume)


def run(args: argparse.Namespace) -> int:
    from pshal.hal.robotfile import load_fleet
    from pshal.tools import session

    if args.record:
        raise PshalError("--record: recording real robots is not available yet (each robot's "
                         "process will record with pshal run's --record once it is)")
    fleet = load_fleet(args.fleet)
    name = args.controller or session.default_controller()
    session.controller_factory(name)
    options = session.load_options(args.options, args.overrides)
    if args.only is not None:
        from pshal.tools.fleet_robot import run_one

        return run_one(args.fleet, args.only, name, options, seed=args.seed,
                       duration_s=args.duration, rate_hz=args.rate,
                       status_every_s=args.status_every)
    return _supervise(args, fleet, name)


def _supervise(args: argparse.Namespace, fleet: Any, name: str) -> int:
    from pathlib import Path

    from pshal.tools import fleet_supervisor as sup
    from pshal.tools import session
    from pshal.tools.output import stderr_console, stdout_console

    logs = None
    if args.logs is not None:
        logs = Path(args.logs)
        if logs.exists() and not logs.is_dir():
            raise PshalError(f"--logs {logs}: not a folder")
        logs.mkdir(parents=True, exist_ok=True)
    child: list[str] = ["--controller", name, "--seed", str(args.seed),
                        "--duration", str(args.duration)]
    if args.options:
        child += ["--options", args.options]
    for item in args.overrides:
        child += ["--set", item]
    if args.rate is not None:
        child += ["--rate", str(args.rate)]
    console = stderr_console()
    names = [spec.name for spec in fleet.robots]
    title = f"fleet {args.fleet}: controller {name}, seed {args.seed}, {args.duration:g} s"
    with session.stop_on_signals():
        robots = sup.start(args.fleet, names, child, logs)
        console.print(f"running {len(robots)} robot processes; Ctrl-C stops every robot",
                      markup=False, highlight=False)
        interrupt = sup.supervise(robots, console, live=not args.no_progress and
                                  console.is_terminal, title=title)
    rows = [{**sup.row(rp), "controller": (rp.summary or {}).get("controller", {})}
            for rp in robots]
    if args.json:
        import json

        print(json.dumps({"fleet": args.fleet, "controller": name, "seed": args.seed,
                          "duration_s": args.duration, "robots": rows}))
    else:
        stdout_console().print(sup.table(robots, title))
    if interrupt is not None:
        raise interrupt
    return 0 if all(not rp.crashed and rp.proc.returncode == 0 for rp in robots) else 1


def send_control(fleet_path: str, kind_name: str, payload: bytes = b"",
                 wait_s: float = 2.0) -> float:
    """Send a stop or resume on the fleet's bus as the operator; the wall time of the first
    send. Waits up to ``wait_s`` for a robot to be listening."""
    from pshal.drivers.zenohbus.bus import FleetBus, load_key
    from pshal.drivers.zenohbus.envelope import OPERATOR_ID, Kind
    from pshal.hal.geometry import Pose2d
    from pshal.hal.robotfile import load_fleet

    fleet = load_fleet(fleet_path)
    if fleet.bus is None:
        raise PshalError(f"{fleet_path}: no bus section: the fleet bus carries stop and "
                         "resume (docs/fleet.md)")
    bus = FleetBus(fleet.bus, load_key(fleet.bus, fleet_path), OPERATOR_ID)
    bus.open()
    try:
        bus.wait_for_listeners(Kind.STOP, wait_s)
        first = time.time()
        for _ in range(CONTROL_REPEATS):
            bus.publish(Kind[kind_name], Pose2d(), payload)
            time.sleep(CONTROL_GAP_S)
    finally:
        bus.close()
    return first


def stop(args: argparse.Namespace) -> int:
    send_control(args.fleet, "STOP")
    print(f"fleet stop sent on the bus of {args.fleet}")
    return 0


def resume(args: argparse.Namespace) -> int:
    from pshal.hal.robotfile import load_fleet

    fleet = load_fleet(args.fleet)
    ids = {spec.name: spec.id for spec in fleet.robots}
    if args.name not in ids:
        raise PshalError(f"{args.fleet} has no robot {args.name!r}; its robots: "
                         + ", ".join(ids))
    send_control(args.fleet, "RESUME", str(ids[args.name]).encode())
    print(f"resume of {args.name} sent on the bus of {args.fleet}")
    return 0
