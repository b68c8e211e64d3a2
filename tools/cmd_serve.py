"""``pshal serve``: a Player 3.x server over a simulated world or real robots, for
unmodified Player clients (libplayerc, playerc++, their Python bindings).

    pshal serve                                  # the paper's arena, r0 on 6665 … r4 on 6669
    pshal serve world.yaml --rtf 5               # five times real time
    pshal serve --ports shared                   # every robot on 6665, robot i at index i
    pshal serve --cfg simple.cfg                 # the addresses a Stage .cfg gives
    pshal serve --controller r1,r2=transport     # r1, r2 driven by pshal, the rest by clients
    pshal serve --lockstep                       # ticks when every PULL client asked
    pshal serve --fleet drivers/robots/lab-fleet.yaml     # real robots, ports from its serve:
"""

from __future__ import annotations

import argparse
from typing import Any

from pshal.hal.errors import PshalError
from pshal.tools.argtypes import positive_float, seed, tcp_port

DESCRIPTION = """\
Serve a simulated world (default: the paper's arena) or the robots of a robot
or fleet file to Player clients over TCP, as Player with Stage's plugin does:
each robot on its own port (6665, 6666, …) or all on one (--ports shared), or
as a Player .cfg file says (--cfg). Every robot offers position2d, laser and
ranger (the same scan), blobfinder, fiducial, opaque (its comms) and, where it
has them, sonar, bumper and power; a simulated world also offers simulation:0.
A simulated world runs at --rtf times real time. Robots given a controller
(--controller) are driven by pshal in step with the world; the others by
their clients, and a robot whose client goes away is stopped. Ctrl-C, SIGTERM
and SIGHUP stop every robot."""


def controller_arg(text: str) -> tuple[tuple[str, ...], str]:
    """``--controller``: ``NAME`` (every robot) or ``ROBOT[,ROBOT…]=NAME``."""
    robots, sep, name = text.rpartition("=")
    name = name.strip()
    names = tuple(r.strip() for r in robots.split(",")) if sep else ()
    if not name or (sep and not all(names)):
        raise argparse.ArgumentTypeError(
            f"must be NAME or ROBOT[,ROBOT…]=NAME, got {text!r}")
    return names, name


def register(sub: Any) -> None:
    p = sub.add_parser("serve", help="serve a world or robots to Player clients (TCP 6665)",
                       description=DESCRIPTION,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("world", nargs="?", default=None,
                   help="world file to simulate; default: the paper's arena (or the .cfg's "
                        "worldfile)")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--robot", metavar="FILE", default=None,
                     help="a robot file: serve that real robot instead of a simulation")
    src.add_argument("--fleet", metavar="FILE", default=None,
                     help="a fleet file: serve its real robots (its serve: section gives the "
                          "ports)")
    p.add_argument("--port", type=tcp_port, default=None,
                   help="the first robot's port (default 6665, or the file's serve: port)")
    p.add_argument("--ports", choices=("per_robot", "shared"), default=None,
                   help="per_robot: robot i on port + i, every device index 0 (default); "
                        "shared: every robot on one port, robot i at index i")
    p.add_argument("--host", default=None,
                   help="the address to listen on (default 0.0.0.0: every interface)")
    p.add_argument("--cfg", metavar="FILE", default=None,
                   help="a Player .cfg: its stage driver blocks say which robot is served at "
                        "which address")
    p.add_argument("--rtf", type=positive_float, default=1.0,
                   help="real-time factor of a simulated world (default 1: real time)")
    p.add_argument("--lockstep", action="store_true",
                   help="step the world only when every client in PULL mode has asked for "
                        "its next frame (a pshal controller over Player in step with the "
                        "world, as in process); --rtf is then unused")
    p.add_argument("--controller", type=controller_arg, action="append", default=[],
                   metavar="[ROBOTS=]NAME",
                   help="drive robots with a pshal controller: NAME for every robot, or "
                        "r1,r2=NAME for some (repeatable)")
    p.add_argument("--seed", type=seed, default=0,
                   help="run seed of the world and the controllers (default 0)")
    p.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="KEY=VALUE", help="a controller option (repeatable)")
    p.add_argument("--duration", type=positive_float, default=None, metavar="S",
                   help="stop after S seconds (simulated in a world, wall time on robots); "
                        "default: until Ctrl-C")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pshal.tools import session

    with session.stop_on_signals():
        try:
            return _serve(args)
        except KeyboardInterrupt as exc:
            signum = getattr(exc, "signum", 2)
            from pshal.tools.output import stderr_console

            stderr_console().print(f"stopped ({exc or 'SIGINT'}): every robot stopped")
            return 128 + int(signum)


def _serve(args: argparse.Namespace) -> int:
    import asyncio

    from pshal.drivers.player import xdr
    from pshal.drivers.player.cfg import read_cfg
    from pshal.drivers.player.server import PlayerServer, per_robot_layout, shared_layout
    from pshal.hal.backend import running
    from pshal.tools import session
    from pshal.tools.output import stderr_console

    console = stderr_console()
    hardware_file = args.robot or args.fleet
    if hardware_file and args.world:
        raise PshalError("give a world file or --robot/--fleet, not both")
    options = session.load_options(None, args.overrides)
    serve_settings = None
    backend: Any
    if hardware_file:
        from pshal.hal.hardware import load_robot_file

        backend = load_robot_file(hardware_file)
        serve_settings = backend.fleet.serve if backend.fleet is not None else None
        context = {**backend.context(), "dt_s": 0.1}   # the server publishes every 0.1 s
        simulated = False
    else:
        world = args.world
        if world is None and args.cfg:
            world = read_cfg(args.cfg, None, xdr.DEFAULT_PORT).worldfile
        backend = session.load_sim(world, args.seed)
        context = session.sim_context(backend)
        simulated = True
    port = args.port if args.port is not None else (
        serve_settings.port if serve_settings else xdr.DEFAULT_PORT)
    ports = args.ports or (serve_settings.ports if serve_settings else "per_robot")
    host = args.host or (serve_settings.host if serve_settings else "0.0.0.0")
    robots = list(backend.robots)
    if args.cfg:
        layout = list(read_cfg(args.cfg, robots, port).served)
    elif ports == "shared":
        layout = shared_layout(robots, port, simulated=simulated)
    else:
        if port + len(robots) - 1 > 65535:
            raise PshalError(f"--port {port}: {len(robots)} robots need ports {port} to "
                             f"{port + len(robots) - 1}; at most 65535")
        layout = per_robot_layout(robots, port, simulated=simulated)

    by_name = {r.name: i for i, r in enumerate(robots)}
    assigned: dict[int, str] = {}
    for names, name in args.controller:
        for robot_name in names or tuple(by_name):
            if robot_name not in by_name:
                raise PshalError(f"--controller: no robot {robot_name!r}; the robots are "
                                 + ", ".join(by_name))
            assigned[by_name[robot_name]] = name
    controllers: dict[int, Any] = {}
    for name in sorted(set(assigned.values())):
        indices = [i for i, n in sorted(assigned.items()) if n == name]
        built = session.build_controllers([robots[i] for i in indices], name, args.seed,
                                          {**context, **options}, ids=indices)
        controllers.update(zip(indices, built, strict=True))

    if args.lockstep and not simulated:
        raise PshalError("--lockstep: real robots keep their own time; only a simulated world "
                         "can wait for its clients")
    server = PlayerServer(backend, layout, rtf=args.rtf, host=host, controllers=controllers,
                          lockstep=args.lockstep)

    def ready(srv: PlayerServer) -> None:
        by_port: dict[int, list[str]] = {}
        for served in layout:
            who = served.robot.name if served.robot is not None else "world"
            entry = f"{who} {served.interface}:{served.index}"
            by_port.setdefault(srv.bound_ports[served.port], []).append(entry)
        for number, entries in sorted(by_port.items()):
            console.print(f"port {number}: " + ", ".join(entries), markup=False,
                          highlight=False)
        pace = (" in lockstep with its PULL clients" if args.lockstep
                else f" at {args.rtf:g}× real time" if simulated else "")
        driven = ", ".join(f"{robots[i].name} by {n}" for i, n in sorted(assigned.items()))
        console.print(f"serving {len(robots)} robot(s){pace} on {host}"
                      + (f"; {driven}" if driven else "") + "; Ctrl-C stops", markup=False,
                      highlight=False)

    with running(backend):
        ticks = asyncio.run(server.serve(args.duration, ready=ready))
    console.print(f"served {ticks} ticks; {server.stats.late_ticks} late", markup=False,
                  highlight=False)
    return 0
