"""``pshal run``: run a controller on a simulated world (headless) or on real robots.

Every value is checked before anything starts: the numbers where they are parsed, the
combinations (a world file or ``--robot``; ``--rate`` and ``--record`` only where they mean
something) and the ``--record`` file (:func:`tools.files.check_output`) right after. A
simulation ends with a summary: a header, a row per robot, a mean row and a legend, or with
``--json`` one JSON object on stdout; Ctrl-C prints the summary of what ran so far.

A run on real robots ends the same way, its rows with each robot's health (state, faults,
reconnects, time held; the last error under the table) when the backend reports it; a run in
which no robot ran to the end (every one given up) exits 1 after its summary. Ctrl-C, SIGTERM
and SIGHUP (:func:`tools.session.stop_on_signals`) all stop every robot — zero velocity, STOP,
CLOSE — print the summary so far and exit 130, 143 or 129.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from pshal.hal.errors import PshalError
from pshal.tools.argtypes import positive_float, seed
from pshal.tools.files import check_output

if TYPE_CHECKING:
    from rich.console import Console

DESCRIPTION = """\
Run a controller on a simulated world, headless and faster than real time, or on
real robots described by a robot or fleet file (--robot). A simulation ends with
a table: one row per robot, a mean row and what each column means (--json: the
same as one JSON object); on real robots also each robot's state, faults and
reconnects. Ctrl-C, SIGTERM and SIGHUP stop the robots and print what ran so far."""

#: Shown where the list of controllers goes; replaced by the list when the help is printed, so
#: the installed packages' entry points are read for --help only, not at every start.
_CONTROLLER_LIST = "\0controllers\0"

#: The controller rate on real robots when neither --rate nor the file gives one (Hz).
DEFAULT_RATE_HZ = 10.0

#: The summary's own columns, in a few words.
LEGEND: dict[str, str] = {
    "distance m": "path driven (true poses)",
    "stalled s": "time spent pushing against something without moving (position2d stall)",
    "final pose": "true pose at the end: x, y in m, yaw in degrees",
}


class _RunHelp(argparse.RawDescriptionHelpFormatter):
    def add_text(self, text: str | None) -> None:
        super().add_text(controller_list() if text == _CONTROLLER_LIST else text)


def controller_list() -> str:
    """The controllers ``--controller`` takes, each with what it does and the devices it needs
    (read from the registry's data and the installed packages' metadata: nothing imported)."""
    import textwrap

    from pshal.controllers import registry

    def entry(name: str, text: str) -> list[str]:
        return textwrap.wrap(text, 78, initial_indent=f"  {name:<12}",
                             subsequent_indent=" " * 14, break_on_hyphens=False)

    lines = [f"controllers (--controller NAME; default {registry.DEFAULT}):"]
    for name in sorted(registry.CONTROLLERS):
        lines += entry(name, registry.ABOUT.get(name, ""))
        needs = registry.DEVICES.get(name)
        if needs:
            lines += entry("", "needs: " + ", ".join(needs))
    for name, target in sorted(registry.plugins().items()):
        lines += entry(name, f"from an installed package ({target})")
    lines += ["Your own controller: --controller package.module:factory, importable from",
              "the current folder; docs/writing-a-controller.md in pshal's repository says",
              "how to write one."]
    return "\n".join(lines)


def register(sub: Any) -> None:
    p = sub.add_parser("run", help="run a controller on a world (default: the paper's arena)",
                       description=DESCRIPTION, epilog=_CONTROLLER_LIST,
                       formatter_class=_RunHelp)
    p.add_argument("world", nargs="?", default=None,
                   help="world file to simulate, pshal YAML or a Stage .world; default: "
                        "the paper's arena with five Pioneers")
    p.add_argument("--robot", metavar="FILE", default=None,
                   help="robot or fleet file: run on real robots instead of a simulation")
    p.add_argument("--controller", default=None, metavar="NAME",
                   help="which controller to run (the list is below)")
    p.add_argument("--duration", type=positive_float, default=None, metavar="S",
                   help="seconds to run (default: the world's quit_time, else 3600 "
                        "simulated seconds in a simulation; 120 s on real robots)")
    p.add_argument("--seed", type=seed, default=0,
                   help="run seed: the same seed gives the same simulated run (default 0)")
    p.add_argument("--options", metavar="FILE", default=None,
                   help="the controller's options, a YAML file (with --robot: over each "
                        "robot's options from the file)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="set one of the controller's options (repeatable; over --options); "
                        "the controller checks each")
    p.add_argument("--rate", type=positive_float, default=None, metavar="HZ",
                   help="how often each controller steps on real robots: wins over the "
                        "file's rate_hz (default: the file's rate_hz, else 10 Hz); only "
                        "with --robot (a simulation steps them once per tick)")
    p.add_argument("--record", metavar="FILE.mcap", default=None,
                   help="record every sample, command and decision of the run (simulated or "
                        "real robots) to an "
                        "MCAP log")
    p.add_argument("--force", action="store_true",
                   help="let --record overwrite an existing file")
    p.add_argument("--json", action="store_true",
                   help="print the summary as one JSON object on stdout, nothing else")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def check_arguments(args: argparse.Namespace) -> None:
    """The combinations that mean nothing, refused before anything starts."""
    if args.robot and args.world:
        raise PshalError(f"a world file ({args.world}) and --robot ({args.robot}) exclude each "
                         "other: a world is simulated, --robot drives real robots; give one")
    if args.rate is not None and not args.robot:
        raise PshalError("--rate is the controller rate on real robots, only for --robot; a "
                         "simulation steps every controller once per tick")
    if args.record:
        inputs = [p for p in (args.world, args.options, args.robot) if p]
        check_output(args.record, force=args.force, inputs=inputs, option="--record")


def run(args: argparse.Namespace) -> int:
    started = time.perf_counter()
    check_arguments(args)
    from pshal.tools import session
    from pshal.tools.output import stderr_console

    # A world may name its controller and run length (a Stage world's ctrl and quit_time).
    asked, quit_time = (None, 0.0) if args.robot else session.world_run_hints(args.world)
    if args.duration is None:
        args.duration = 120.0 if args.robot else (quit_time or 3600.0)
    name = args.controller or asked or session.default_controller()
    session.controller_factory(name)     # an unknown or broken controller: say so now
    options = session.load_options(args.options, args.overrides)
    console = stderr_console()
    # SIGTERM and SIGHUP take Ctrl-C's path (robots stopped, the summary of what ran so far),
    # ending with the shell's 128 + the signal.
    with session.stop_on_signals() as stop:
        if args.robot:
            return _run_hardware(args, name, options, console, stop)
        return _run_sim(args, name, options, console, started, stop)


def _announce_compile(console: Console) -> None:
    """Say so when numba has not cached the simulator's sensor kernels: the first run after an
    install otherwise sits silent for half a minute while the world's first sensing compiles
    them (in its set-up, which the summary's times show apart from the simulation)."""
    from pshal.tools import session

    if session.sensor_kernels_cached() is False:
        console.print("compiling the sensor kernels (first run only, about 30 s)…")


def _run_sim(args: argparse.Namespace, name: str, options: dict[str, Any],
             console: Console, started: float, stop: Any) -> int:
    from pathlib import Path

    from pshal.tools import session

    backend: Any = session.load_sim(args.world, args.seed)
    options = {**session.sim_context(backend), **options}
    header = {
        "world": args.world or "default",
        "world_name": backend.spec.name,
        "controller": name,
        "seed": args.seed,
        "robot_count": len(backend.robots),
        "duration_s": args.duration,
    }
    recorder: Any = None
    if args.record:
        backend, recorder = session.start_recording(backend, args.record, {
            "command": "run", "world": args.world or "default", "seed": args.seed,
            "controller": name, "controller_options": options,
        }, overwrite=args.force, attachments=session.run_attachments(
            world=args.world, options=options))
    try:
        try:
            # The controllers check their options: a mistake is told before the kernels
            # compile, and leaves no empty log behind.
            controllers = session.build_controllers(backend.robots, name, args.seed, options)
        except BaseException:
            if recorder is not None:
                backend.close()
                Path(args.record).unlink(missing_ok=True)
                recorder = None
            raise
        if recorder is not None:
            session.record_decisions(controllers, recorder)
        _announce_compile(console)
        summary = _run_sim_loop(args, backend, controllers, console, started, stop)
    finally:
        if recorder is not None:
            console.print(f"recorded to {args.record}")
    summary.header = header
    summary.title = _sim_title(summary)
    _print_summary(summary, as_json=args.json)
    if summary.interrupt is not None:
        raise summary.interrupt
    return 0


@dataclass
class Summary:
    """What a run did: the header fields, a row per robot (the command's own columns, the
    robot's pose, the controller's ``summary()``), the legend of every column, the times."""

    header: dict[str, Any]
    rows: list[dict[str, Any]]
    legend: dict[str, str]
    times: dict[str, Any]
    #: The command's own number columns before the pose: (title, key in a row).
    columns: tuple[tuple[str, str], ...] = (("distance m", "distance_m"),
                                            ("stalled s", "stalled_s"))
    pose: tuple[str, str] = ("final pose", "final_pose")
    complete: bool = True
    title: str = ""
    #: What ended the run early (Ctrl-C, or SIGTERM/SIGHUP as :class:`session.Interrupted`),
    #: raised again once the summary is printed.
    interrupt: KeyboardInterrupt | None = None


def _run_sim_loop(args: argparse.Namespace, backend: Any, controllers: Sequence[Any],
                  console: Console, started: float, stop: Any) -> Summary:
    import numpy as np
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from pshal.hal.backend import running
    from pshal.hal.runner import LockstepRunner
    from pshal.tools import session

    n = len(backend.robots)
    distance = np.zeros(n)
    stall_ticks = np.zeros(n, dtype=np.int64)
    positions = [r.position2d() for r in backend.robots]
    complete = True
    interrupt: KeyboardInterrupt | None = None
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
            runner = LockstepRunner(backend, controllers, on_tick=on_tick, observers=[stop])
            try:
                runner.run(duration_s=args.duration)
            except KeyboardInterrupt as exc:
                # The runner has stopped the robots at a tick boundary; summarise so far.
                complete, interrupt = False, exc
            wall = time.perf_counter() - wall0
            progress.update(task, completed=backend.clock.now(),
                            rtf=f"{backend.clock.now() / max(wall, 1e-9):,.0f}")
        poses = backend.truth_poses()
        rows = [{"robot": robot.name, "distance_m": float(distance[i]),
                 "stalled_s": float(stall_ticks[i] * backend.dt_s),
                 "final_pose": _pose(*poses[i])} for i, robot in enumerate(backend.robots)]
        legend = _add_controller_columns(rows, controllers, LEGEND)
        simulated = backend.clock.now()
    return Summary(header={}, rows=rows, legend=legend, complete=complete, interrupt=interrupt,
                   times={"simulated_s": simulated, "wall_s": wall,
                          "setup_s": wall0 - started})


def _pose(x: float, y: float, yaw_rad: float) -> dict[str, float]:
    return {"x": float(x), "y": float(y), "yaw_deg": math.degrees(float(yaw_rad))}


def _add_controller_columns(rows: list[dict[str, Any]], controllers: Sequence[Any],
                            legend: Mapping[str, str]) -> dict[str, str]:
    """Each row's ``controller``: its controller's ``summary()`` ({} without one); returns
    ``legend`` with the words of every column a controller explains (``summary_legend``)."""
    out = dict(legend)
    for row, controller in zip(rows, controllers, strict=True):
        own = dict(controller.summary()) if hasattr(controller, "summary") else {}
        words = getattr(controller, "summary_legend", {})
        out.update((k, words[k]) for k in own if k not in out and k in words)
        row["controller"] = own
    return out


def _means(summary: Summary) -> dict[str, Any]:
    """The mean over robots of every number column (of the robots that have it)."""
    rows = summary.rows

    def mean(values: list[Any]) -> float | None:
        nums = [float(v) for v in values if _is_number(v)]
        return sum(nums) / len(nums) if nums else None

    keys: list[str] = []
    for row in rows:
        keys.extend(k for k in row["controller"] if k not in keys)
    means: dict[str, Any] = {key: mean([r[key] for r in rows]) for _, key in summary.columns}
    means["controller"] = {k: mean([r["controller"][k] for r in rows if k in r["controller"]])
                           for k in keys}
    return means


def _is_number(value: Any) -> bool:
    import numbers

    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _jsonable(value: Any) -> Any:
    """numpy scalars and arrays, tuples: as JSON has them."""
    if hasattr(value, "tolist"):
        return value.tolist()
    raise TypeError(f"{type(value).__name__} is not JSON serialisable")


def _sim_title(summary: Summary) -> str:
    h, t = summary.header, summary.times
    sim_s, wall_s, setup_s = t["simulated_s"], t["wall_s"], t["setup_s"]
    world = (f"{h['world_name']} (the built-in arena)" if h["world"] == "default"
             else f"{h['world']} ({h['world_name']})")
    done = "" if summary.complete else f" — interrupted after {sim_s:.1f} s"
    return (f"world {world}, controller {h['controller']}, seed {h['seed']}, "
            f"{_count(h['robot_count'], 'robot')}, {h['duration_s']:g} s{done}\n"
            f"{sim_s:.0f} s simulated in {_secs(wall_s)} wall "
            f"({sim_s / max(wall_s, 1e-9):,.0f}× real time) after {_secs(setup_s)} of "
            f"set-up; {_secs(setup_s + wall_s)} in all")


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"


def _secs(s: float) -> str:
    return f"{s:.2f} s" if s < 10 else f"{s:.1f} s"


def _print_summary(summary: Summary, *, as_json: bool) -> None:
    from pshal.tools.output import stdout_console

    means = _means(summary)
    if as_json:
        document = {**summary.header, "complete": summary.complete, **summary.times,
                    "robots": summary.rows, "mean": means, "legend": summary.legend}
        print(json.dumps(document, default=_jsonable))
        return
    from rich.table import Table

    own = list(means["controller"])
    pose_title, pose_key = summary.pose
    # Header and legend are lines of their own: a table's title or caption would be wrapped
    # to the table's width.
    out = stdout_console()
    out.print(summary.title, markup=False, highlight=False)
    table = Table()
    for col in ("robot", *(title for title, _ in summary.columns),
                f"{pose_title} (x, y, yaw°)", *own):
        table.add_column(col, justify="right")
    for row in summary.rows:
        pose = row[pose_key]
        table.add_row(row["robot"], *(_fmt(row[key]) for _, key in summary.columns),
                      "" if pose is None else
                      f"{pose['x']:+.2f}, {pose['y']:+.2f}, {pose['yaw_deg']:+.0f}",
                      *(_fmt(row["controller"].get(k)) for k in own))
    if summary.columns or own:
        table.add_section()
        table.add_row("mean", *(_fmt(means[key]) for _, key in summary.columns), "",
                      *(_fmt(means["controller"][k]) for k in own))
    out.print(table)
    keys = [*(title for title, _ in summary.columns), pose_title, *own]
    out.print("columns: " + "; ".join(f"{k}: {summary.legend[k]}" for k in keys
                                      if k in summary.legend),
              markup=False, highlight=False)


def _fmt(value: Any) -> str:
    if value is None:
        return ""
    return f"{value:.1f}" if isinstance(value, float) else str(value)


def _run_hardware(args: argparse.Namespace, name: str, options: dict[str, Any],
                  console: Console, stop: Any) -> int:
    from pathlib import Path

    from pshal.hal.backend import running
    from pshal.hal.hardware import load_robot_file
    from pshal.hal.runner import FixedRateRunner
    from pshal.tools import session

    backend = load_robot_file(args.robot)
    fleet = backend.fleet
    assert fleet is not None
    # --rate wins over the file's rate_hz (the command line is the closest to the run).
    rate = args.rate if args.rate is not None else fleet.rate_hz() or DEFAULT_RATE_HZ
    # The fault policy (hal.hardware) applies the faults sections; the others wait for the
    # commands that use them.
    unused = [name for name in fleet.sections() if name != "faults"]
    if unused:
        console.print(f"{args.robot}: {', '.join(unused)} read and checked, not used by "
                      "pshal run (the commands that use them are still to come)")
    # Per robot, lowest first: what the arena tells, the step's length (one period of the
    # rate, as a tick in a simulation), the file's options, the command line's.
    per_robot = [{**backend.context(), "dt_s": 1.0 / rate, **spec.options, **options}
                 for spec in fleet.robots]
    # Each robot's stream from the run seed and its id (a fleet's ids default to their
    # places: the streams by place), unless the file gives it a seed.
    seeds = [spec.seed for spec in fleet.robots]
    ids = [spec.id for spec in fleet.robots]
    recorder: Any = None
    if args.record:
        # Stamped with Unix-epoch time, so that the logs of several robots line up; each
        # robot's options and random stream kept for the replay.
        backend, recorder = session.start_recording(backend, args.record, {
            "command": "run", "robot_file": args.robot, "seed": args.seed, "controller": name,
            "rate_hz": rate, "controllers": session.controller_specs(
                backend.robots, args.seed, per_robot, seeds, ids),
        }, overwrite=args.force, wall_time=True, attachments=session.run_attachments(
            robot_file=args.robot, options=per_robot))
    try:
        controllers = session.build_controllers(backend.robots, name, args.seed, per_robot,
                                                seeds=seeds, ids=ids)
    except BaseException:
        if recorder is not None:
            backend.close()
            Path(args.record).unlink(missing_ok=True)
        raise
    if recorder is not None:
        session.record_decisions(controllers, recorder)
    complete = True
    interrupt: KeyboardInterrupt | None = None
    gave_up: str | None = None   # why the run ended with every robot given up
    operator = any(spec.faults is not None and spec.faults.resume == "operator"
                   for spec in fleet.robots)
    with running(backend), session.resume_on_signal(backend):
        runner = FixedRateRunner(backend, controllers, rate_hz=rate, observers=[stop])
        console.print(f"running {name!r} on {len(backend.robots)} robot(s) "
                      f"for {args.duration:g} s; Ctrl-C stops the robots"
                      + (f"; kill -USR1 {os.getpid()} resumes the robots held for an operator"
                         if operator else ""))
        wall0 = time.perf_counter()
        try:
            ticks = runner.run(duration_s=args.duration)
        except KeyboardInterrupt as exc:
            complete, ticks, interrupt = False, -1, exc   # the runner has stopped the robots
        except PshalError as exc:
            # The fault policy ends the run once every robot that started is given up: a
            # result, told by the summary (exit 1). Any other error is the usual one line.
            if not _no_robot_left(backend.health()):
                raise
            complete, ticks, gave_up = False, -1, str(exc)
        wall = time.perf_counter() - wall0
        rows = [{"robot": robot.name, "odometry_pose": _odometry(robot)}
                for robot in backend.robots]
        legend = _add_controller_columns(rows, controllers, {
            "odometry pose": "where each robot's odometry puts it at the end: x, y in m, "
                             "yaw in degrees"})
    if recorder is not None:
        console.print(f"recorded to {args.record}")
    # The fault policy's per-robot state (hal.hardware), read once every robot is closed.
    columns, errors = _add_health_columns(rows, backend.health(), legend)
    summary = Summary(
        header={"robot_file": args.robot, "controller": name, "seed": args.seed,
                "robot_count": len(backend.robots), "duration_s": args.duration,
                "rate_hz": rate},
        rows=rows, legend=legend, columns=columns, pose=("odometry pose", "odometry_pose"),
        times={"wall_s": wall, "steps": ticks if complete else None,
               "overruns": runner.overruns}, complete=complete, interrupt=interrupt)
    how = ("" if interrupt is None or signal_name(interrupt) == "SIGINT"
           else f" by {signal_name(interrupt)}")
    done = ("" if complete else f" — every robot given up after {wall:.1f} s" if gave_up
            else f" — interrupted{how} after {wall:.1f} s")
    steps = f"{ticks} controller steps" if complete else "controller steps"
    summary.title = (f"robots of {args.robot}, controller {name}, seed {args.seed}, "
                     f"{_count(len(backend.robots), 'robot')}, {args.duration:g} s at "
                     f"{rate:g} Hz{done}\n"
                     f"{steps} in {_secs(wall)}, {runner.overruns} overruns; robots stopped")
    _print_summary(summary, as_json=args.json)
    if errors and not args.json:
        from pshal.tools.output import stdout_console

        out = stdout_console()
        for line in errors:
            out.print(line, markup=False, highlight=False)
    if interrupt is not None:
        raise interrupt
    if gave_up is not None:
        console.print(f"pshal run: {gave_up}", markup=False, highlight=False)
        return 1
    return 0


def signal_name(interrupt: BaseException) -> str:
    """The signal that ended a run: SIGINT for a plain Ctrl-C, else the one
    :class:`session.Interrupted` carries."""
    import signal

    signum = getattr(interrupt, "signum", signal.SIGINT)
    return signal.Signals(signum).name


#: The health columns of a hardware run's summary: (title, key in a row, what it means).
HEALTH_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("state", "state", "how the robot ended: running, held (a device down, no command "
                       "sent), given_up (too many failed reconnects) or not_started"),
    ("faults", "faults", "times the robot was held: one of its devices dropped or stalled"),
    ("reconnects", "reconnects", "times its drivers reconnected to their devices"),
    ("held s", "held_s", "time the robot spent held, in s"),
)


def _no_robot_left(health: Sequence[Any]) -> bool:
    """Every robot that started was given up (``backend.health()``)."""
    started = [h for h in health if h.state != "not_started"]
    return bool(started) and all(h.state == "given_up" for h in started)


def _add_health_columns(rows: list[dict[str, Any]], health: Sequence[Any],
                        legend: dict[str, str]
                        ) -> tuple[tuple[tuple[str, str], ...], list[str]]:
    """Each row's health (``backend.health()``, one per robot): its ``state``, ``faults``,
    ``reconnects``, ``held_s`` and ``last_error``. Returns the summary's columns and the lines
    naming each robot's last error."""
    by_name = {h.name: h for h in health}
    errors = []
    for row in rows:
        h = by_name.get(row["robot"])
        for _, key, _words in HEALTH_COLUMNS:
            value = None if h is None else getattr(h, key)
            row[key] = float(value) if key == "held_s" and value is not None else value
        row["last_error"] = None if h is None else h.last_error
        if row["last_error"]:
            errors.append(f"{row['robot']}: last error: {row['last_error']}")
    legend.update((title, words) for title, _key, words in HEALTH_COLUMNS)
    return tuple((title, key) for title, key, _ in HEALTH_COLUMNS), errors


def _odometry(robot: Any) -> dict[str, float] | None:
    if not robot.has("position2d:0"):
        return None
    sample = robot.position2d().latest()
    return None if sample is None else _pose(sample.pose.x, sample.pose.y, sample.pose.yaw)
