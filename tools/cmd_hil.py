"""Hardware in the loop: the real drivers drive simulated Pioneers through fake P2OS robots,
SICK LMS200 lasers and ACTS servers, then the same run directly on the simulator for
comparison.

    pshal hil                                   # wander, one robot of the paper's arena, 30 s
    pshal hil --robots 2 --duration 60
    pshal hil world.yaml --robots r0,r3 --write-robot-file hil.yaml
    pshal hil --serve --duration 0 --write-robot-file hil.yaml   # then: pshal run --robot hil.yaml
"""

from __future__ import annotations

import argparse
import math
import signal
from typing import TYPE_CHECKING, Any

from pshal.hal.errors import PshalError
from pshal.tools.argtypes import Number, nonnegative_float, positive_float, seed
from pshal.tools.files import check_output

if TYPE_CHECKING:
    from rich.console import Console
    from rich.table import Table

    from pshal.tools.hil import HilResult, HilRig, RunPaths

#: Scans per second of a fake LMS200 under HIL: at least one per second (the driver takes a
#: link without a scan for 2 s as down), at most 75 (the LMS200's mirror turns at 75 Hz).
sick_rate = Number(float, low=1.0, high=75.0, what="scans per second")


def robots_arg(text: str) -> int | list[str]:
    """``--robots``: how many (the world's first N, N ≥ 1) or their names, comma-separated.
    Whether the world has them is checked once it is loaded."""
    text = text.strip()
    if text.isdigit():
        if int(text) < 1:
            raise argparse.ArgumentTypeError(
                f"must be a number of robots ≥ 1 or robot names separated by commas, "
                f"got {text!r}")
        return int(text)
    names = [n.strip() for n in text.split(",")]
    if not text or not all(names):
        raise argparse.ArgumentTypeError(
            f"must be a number of robots ≥ 1 or robot names separated by commas, got {text!r}")
    return names


def register(sub: Any) -> None:
    p = sub.add_parser(
        "hil", help="hardware in the loop: real drivers on simulated robots via fake devices",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("world", nargs="?", default=None,
                   help="world file (YAML); default: the built-in paper arena")
    p.add_argument("--controller", default="wander",
                   help="controller name, or package.module:factory (default: wander)")
    p.add_argument("--duration", type=nonnegative_float, default=30.0, metavar="S",
                   help="seconds of wall time to run (default 30; 0 only with --serve)")
    p.add_argument("--robots", type=robots_arg, default=1, metavar="N|NAMES",
                   help="how many robots (the world's first N) or their names, comma-separated "
                        "(default 1); the others stay parked")
    p.add_argument("--seed", type=seed, default=0, help="run seed (default 0)")
    p.add_argument("--options", metavar="FILE", default=None, help="controller options (YAML)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override one controller option (repeatable)")
    p.add_argument("--rate", type=positive_float, default=10.0, metavar="HZ",
                   help="controller steps per second (default 10)")
    p.add_argument("--sick-rate", type=sick_rate, default=5.0, metavar="HZ",
                   help="scans per second from each fake LMS200, 1 to 75 (default 5, as at "
                        "38400 baud)")
    p.add_argument("--write-robot-file", metavar="FILE", default=None,
                   help="also save the generated fleet file (its ports exist only during the "
                        "run); an existing file only with --force")
    p.add_argument("--record", metavar="FILE.mcap", default=None,
                   help="record the robots' every sample, command and decision (what the "
                        "drivers hand the controllers) to an MCAP log: pshal replay FILE "
                        "checks it")
    p.add_argument("--force", action="store_true",
                   help="let --write-robot-file or --record replace an existing file")
    p.add_argument("--no-direct", action="store_true",
                   help="skip the comparison run directly on the simulator")
    p.add_argument("--bus", action="store_true",
                   help="drive each robot from a process of its own (pshal fleet run), the "
                        "robots talking over the fleet bus on this computer")
    p.add_argument("--serve", action="store_true",
                   help="only run the world behind the fakes (for --duration, or until Ctrl-C "
                        "with --duration 0): drive them from another process with "
                        "pshal run --robot on the --write-robot-file")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.duration == 0 and not args.serve:
        raise PshalError(f"--duration {args.duration:g}: must be > 0 seconds (0, until "
                         "Ctrl-C, only with --serve)")
    if not args.serve and 1.0 / args.rate > args.duration:
        raise PshalError(f"--rate {args.rate:g}: one controller step every "
                         f"{1.0 / args.rate:g} s does not fit in --duration {args.duration:g}")
    if args.write_robot_file:
        check_output(args.write_robot_file, force=args.force,
                     inputs=[f for f in (args.world, args.options) if f],
                     option="--write-robot-file")
    if args.bus and (args.serve or args.record):
        raise PshalError(f"--bus runs the robot processes here: not with "
                         f"{'--serve' if args.serve else '--record'} (recording each robot "
                         "process is still to come)")
    if args.record:
        if args.serve:
            raise PshalError("--record records the controllers' run: not with --serve (record "
                             "the pshal run --robot that drives the fakes)")
        check_output(args.record, force=args.force,
                     inputs=[f for f in (args.world, args.options, args.write_robot_file)
                             if f], option="--record")
    from rich.markup import escape

    from pshal.tools import session
    from pshal.tools.hil import HilRig, run_direct
    from pshal.tools.output import stdout_console

    robots = args.robots
    options = session.load_options(args.options, args.overrides)
    if not args.serve:
        session.controller_factory(args.controller)  # an unknown name fails before the rig
    console = stdout_console()
    # SIGTERM and SIGHUP take Ctrl-C's path: every driver deactivated (zero velocity, motors
    # off) and closed (STOP, CLOSE) before the fakes and the world stop.
    from pshal.tools.fleet_hil import BUS

    with session.stop_on_signals() as stop, \
            HilRig(args.world, args.seed, robots, sick_rate_hz=args.sick_rate,
                   bus=BUS if args.bus else None) as rig:
        for e in rig.endpoints:
            console.print(f"[bold]{escape(e.robot)}[/]: fake P2OS robot on {e.p2os}, fake SICK "
                          f"LMS200 on {e.sicklms200}, fake ACTS server on {e.acts}",
                          highlight=False)
        if args.write_robot_file:
            try:
                with open(args.write_robot_file, "w", encoding="utf-8") as file:
                    file.write(rig.robot_file)
            except OSError as exc:
                raise PshalError(f"--write-robot-file {args.write_robot_file}: cannot write "
                                 f"it: {exc.strerror or exc}") from None
            console.print(f"fleet file written to {args.write_robot_file}", markup=False,
                          highlight=False)
        if args.serve:
            return _serve(rig, args, console)
        if args.bus:
            return _run_bus(rig, args, console)
        recorder = (rig.record(args.record, args.controller, options, overwrite=args.force)
                    if args.record else None)
        controllers = rig.build_controllers(args.controller, options)
        if recorder is not None:
            session.record_decisions(controllers, recorder)
        console.print(f"running {args.controller!r} on {len(controllers)} robot(s) through the "
                      f"drivers for {args.duration:g} s; Ctrl-C stops the robots",
                      markup=False, highlight=False)
        result = rig.run(controllers, args.duration, args.rate, observers=[stop])
        if recorder is not None:
            console.print(f"recorded to {args.record}", markup=False, highlight=False)
    direct = None
    if not args.no_direct:
        # As long as the controllers ran under HIL (the world ran a little longer: while the
        # drivers configured and stopped, with the robots standing still).
        direct = run_direct(args.world, args.seed, args.controller,
                            duration_s=result.controller_ticks / args.rate, robots=robots,
                            options=options)
    console.print(comparison_table(result, direct))
    console.print(f"{result.controller_ticks} controller steps in {result.wall_s:.1f} s, "
                  f"{result.overruns} overrun(s); world: {len(result.times_s) - 1} ticks, "
                  f"{result.late_ticks} dropped; robots stopped", highlight=False)
    return 0


def _run_bus(rig: HilRig, args: argparse.Namespace, console: Console) -> int:
    """Every robot in its own process over the fleet bus (tools.fleet_hil); no comparison
    run (the processes' seed streams are the same, their timing is not)."""
    from pshal.tools import fleet_hil
    from pshal.tools.output import stderr_console

    err = stderr_console()
    robots, interrupt = fleet_hil.run_fleet_on_rig(
        rig, args.controller, args.overrides, args.options, seed=args.seed,
        duration_s=args.duration,
        rate_hz=args.rate, console=err, live=err.is_terminal)
    console.print(fleet_hil.table(robots))
    if interrupt is not None:
        raise interrupt
    return 0 if all(not rp.crashed and rp.proc.returncode == 0 for rp in robots) else 1


def _serve(rig: HilRig, args: argparse.Namespace, console: Console) -> int:
    how_long = f"for {args.duration:g} s" if args.duration else "until Ctrl-C"
    file = args.write_robot_file or "FILE (see --write-robot-file)"
    console.print(f"serving the world behind the fakes {how_long}; drive it with: "
                  f"pshal run --robot {file}", markup=False, highlight=False)
    try:
        paths = rig.serve(duration_s=args.duration or None)
    except KeyboardInterrupt as exc:
        # Ctrl-C is how --duration 0 ends; SIGTERM or SIGHUP end it as the shell expects.
        console.print("stopped")
        signum = getattr(exc, "signum", None)
        return 0 if signum is None or signum == signal.SIGINT else 128 + signum
    distance = paths.distance_m()
    for i, robot in enumerate(paths.robots):
        console.print(f"{robot}: {distance[i]:.2f} m driven, ended at "
                      f"{_pose(paths.final_poses[i])}", markup=False, highlight=False)
    return 0


def comparison_table(result: HilResult, direct: RunPaths | None) -> Table:
    """Per robot: how far it went and where it ended, through the devices (HIL) and directly on
    the simulator (sim), and what crossed its links."""
    from rich.table import Table

    table = Table(title="through the fake devices (HIL) vs directly on the simulator (sim)")
    columns = ["robot", "HIL m", "HIL end x, y, yaw°"]
    if direct is not None:
        columns += ["sim m", "sim end x, y, yaw°", "apart m"]
    columns += ["SIPs/scans/blobs", "watchdog", "errors"]
    for col in columns:
        table.add_column(col, justify="right", no_wrap=True, min_width=len(col))
    hil_distance = result.distance_m()
    direct_distance = direct.distance_m() if direct is not None else None
    for i, robot in enumerate(result.robots):
        row = [robot, f"{hil_distance[i]:.2f}", _pose(result.final_poses[i])]
        if direct is not None and direct_distance is not None:
            a, b = result.final_poses[i], direct.final_poses[i]
            row += [f"{direct_distance[i]:.2f}", _pose(b),
                    f"{math.hypot(a[0] - b[0], a[1] - b[1]):.2f}"]
        t = result.traffic[i]
        row += [f"{t.sips}/{t.scans}/{t.blob_frames}", str(t.watchdog_stops),
                str(t.link_errors)]
        table.add_row(*row)
    return table


def _pose(p: Any) -> str:
    return f"{p[0]:+.2f},{p[1]:+.2f},{math.degrees(p[2]):+.0f}"
