"""``pshal experiment``: the paper's experiment, independent runs in parallel processes.

    pshal experiment --condition all --runs 5 --traversals 200 --jobs 2 --out results/
    pshal experiment --quick --out /tmp/quick          # 2 runs × 25 traversals × 3 conditions
    pshal experiment --resume --out results/           # finish what a crash or Ctrl-C left
    pshal experiment --calibrate                        # one robot, direct approach: ≈ 250 ticks?
    pshal experiment arena.yaml --out results/         # another world (as pshal run WORLD)

Each run is a spawned worker (:func:`tools.experiment_run.run_one`); arrivals are written as
they happen, so nothing is lost on a crash or Ctrl-C. ``--resume`` skips complete runs (those
with ``summary.json``) and **restarts** incomplete ones from their start: a run is
deterministic for its seed, so the restarted run reproduces the lost part exactly, and the
simulator's state could not be checkpointed faithfully anyway (pymunk contact caches).
Run ``k`` has the same seed in every condition (common random numbers).

This module imports only what its parser needs at the top; the simulator, numpy and rich load
when a command runs (``pshal --help`` answers at once).
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pshal.hal.errors import ConfigError, PshalError
from pshal.tools import argtypes
from pshal.tools.experiment_store import CONDITIONS
from pshal.tools.files import check_output, check_output_folder, make_output_folder

if TYPE_CHECKING:
    from concurrent.futures import Future

    from rich.console import Console

    from pshal.tools.experiment_run import RunSpec

QUICK_RUNS, QUICK_TRAVERSALS = 2, 25
#: The named configurations (``controllers.params.CONFIGURATIONS``, kept in step by a test:
#: this module must not import the controllers at start-up).
CONFIGURATION_NAMES = ("paper", "state-change")
DEFAULT_CONFIGURATION = "paper"
# A robot that has not arrived for 20 000 ticks (33 simulated minutes, 80 calibrated traversals,
# twice the longest traversal of any run that completed) has frozen, and its run cannot reach
# its traversal count: the run ends there and says so (``ended: "stalled"``) instead of
# simulating until the tick limit.
STALL_TICKS = 20_000


def speed_list(text: str) -> list[float]:
    """``--speeds``: comma-separated speeds in m/s, each a number > 0."""
    try:
        return [argtypes.positive_float(v.strip()) for v in text.split(",")]
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(
            f"must be comma-separated speeds in m/s, each a number > 0, got {text!r}") from None


def register(sub: Any) -> None:
    p = sub.add_parser(
        "experiment", help="reproduce the paper: learning robots on the transport task",
        description="Run the transport experiment of Dahl, Matarić and Sukhatme (2002): "
                    "robots learn to carry between two beacons, with or without talking to "
                    "each other. Independent runs go to parallel worker processes; every "
                    "arrival, the learned tables and where the robots drove are written to "
                    "the output folder as they happen (pshal report reads them).")
    p.add_argument("world", nargs="?", default=None, metavar="WORLD",
                   help="world file (YAML), as for pshal run; default: the paper's arena "
                        "with five Pioneers")
    # The option this positional replaced, kept for old scripts (not listed in --help).
    p.add_argument("--world", dest="world_option", default=None, help=argparse.SUPPRESS)
    p.add_argument("--condition", default="none", choices=(*CONDITIONS, "all"),
                   help="communication between the robots: none; ebe (expressed behaviour "
                        "evaluation: a robot tells another when the choice it just made is "
                        "the one it would have made); imitation (robots pass on their fastest "
                        "traversal for the others to learn from); or all three (default none)")
    p.add_argument("--runs", type=argtypes.positive_int, default=5, metavar="N",
                   help="independent runs per condition (default 5)")
    p.add_argument("--traversals", type=argtypes.positive_int, default=200, metavar="N",
                   help="traversals every robot makes in a run (default 200)")
    p.add_argument("--jobs", type=argtypes.positive_int, default=2, metavar="N",
                   help="runs at a time, each in its own process (default 2)")
    p.add_argument("--seed", type=argtypes.seed, default=0,
                   help="base seed; run K has the same seed in every condition (default 0)")
    p.add_argument("--out", default="experiment-out", metavar="DIR",
                   help="folder for the results (default experiment-out)")
    p.add_argument("--max-ticks", type=argtypes.nonnegative_int, default=0, metavar="N",
                   help="end a run after N ticks even if robots still lack traversals "
                        "(default 0: traversals × 5000); such runs are reported incomplete")
    p.add_argument("--stall-ticks", type=argtypes.nonnegative_int, default=STALL_TICKS,
                   metavar="N",
                   help="end a run when one of its robots has not arrived for N ticks (it "
                        f"froze; default {STALL_TICKS}, 0 = never); reported as stalled")
    p.add_argument("--record", metavar="FILE.mcap", default=None,
                   help="record one run (--record-run) to an MCAP log: every sample, "
                        "command and decision (pshal replay and pshal log info read it)")
    p.add_argument("--record-run", metavar="CONDITION/K", default=None,
                   help="the run --record records (default: the first condition's run 0)")
    p.add_argument("--force", action="store_true",
                   help="let --record overwrite an existing file")
    p.add_argument("--config", dest="configuration", default=DEFAULT_CONFIGURATION,
                   choices=CONFIGURATION_NAMES, metavar="NAME",
                   help="the reading of what the paper leaves open that the controller "
                        f"options start from: {' or '.join(CONFIGURATION_NAMES)} "
                        "(docs/paper-reading.md; --options and --set override single "
                        f"values; default {DEFAULT_CONFIGURATION})")
    p.add_argument("--options", metavar="FILE", default=None,
                   help="controller options (YAML)")
    p.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="KEY=VALUE", help="override one controller option (repeatable)")
    p.add_argument("--resume", action="store_true",
                   help="keep the complete runs in --out, restart the incomplete ones")
    p.add_argument("--quick", action="store_true",
                   help=f"{QUICK_RUNS} runs × {QUICK_TRAVERSALS} traversals of every "
                        "condition given (about a minute)")
    p.add_argument("--calibrate", action="store_true",
                   help="measure how long one robot alone takes to go from beacon to beacon")
    p.add_argument("--speeds", type=speed_list, default=None, metavar="V1,V2,…",
                   help="with --calibrate: the speeds (m/s) to try")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def world_of(args: argparse.Namespace) -> str | None:
    """The world file given as WORLD or, in old scripts, as --world (not both)."""
    if args.world is not None and args.world_option is not None:
        raise PshalError(f"the world is given twice (WORLD {args.world!r} and --world "
                         f"{args.world_option!r}); give it once, as WORLD")
    world: str | None = args.world if args.world is not None else args.world_option
    if world is not None and not Path(world).is_file():
        raise PshalError(f"WORLD: {world!r} is not a file")
    return world


def run(args: argparse.Namespace) -> int:
    from pshal.tools import session
    from pshal.tools.experiment_run import RunSpec, run_seed
    from pshal.tools.experiment_store import atomic_write_json, run_dir
    from pshal.tools.output import stderr_console, stdout_console

    world = world_of(args)
    options = {"configuration": args.configuration,
               **session.load_options(args.options, args.overrides)}
    if args.calibrate:
        from pshal.tools.experiment_calibrate import calibrate

        return calibrate(args, world, options)
    conditions = list(CONDITIONS) if args.condition == "all" else [args.condition]
    runs, traversals = (QUICK_RUNS, QUICK_TRAVERSALS) if args.quick else (args.runs,
                                                                          args.traversals)
    out = Path(args.out)
    check_output_folder(out, option="--out")
    _check_options(options)
    recorded = _recorded_run(args, conditions, runs)
    record = str(Path(args.record).resolve()) if args.record else None
    plan = [RunSpec(out_dir=str(run_dir(out, c, k)), condition=c, run=k,
                    seed=run_seed(args.seed, k), traversals=traversals, world=world,
                    options=options, max_ticks=args.max_ticks, stall_ticks=args.stall_ticks,
                    record=record if (c, k) == recorded else None,
                    record_overwrite=args.force)
            for k in range(runs) for c in conditions]   # interleaved: partial results cover all
    done = _complete_runs(out) if args.resume else set()
    if not args.resume:
        clash = [s.key for s in plan if (Path(s.out_dir) / "config.json").exists()]
        if clash:
            raise PshalError(f"{out} already holds runs ({', '.join(clash[:3])}…); use "
                             "--resume to finish them or choose another --out")
    todo = [s for s in plan if s.key not in done]
    if args.record and any(s.record for s in todo):
        # The run to record is still to run (a complete one kept by --resume is not redone).
        check_output(args.record, force=args.force, option="--record",
                     inputs=[p for p in (world, args.options) if p])
    request = {"conditions": conditions, "runs": runs, "traversals": traversals,
               "seed": args.seed, "world": world, "options": options,
               "max_ticks": args.max_ticks, "stall_ticks": args.stall_ticks,
               "record": args.record, "record_run": "/".join(map(str, recorded or ())) or None,
               "argv": sys.argv[1:]}
    _robots(plan[0])         # a bad world file fails here, before the folder is made
    make_output_folder(out, option="--out")
    request_file = out / "experiment.json"
    if args.resume and request_file.exists():
        # keep the original request; note each resume beside it
        history = json.loads(request_file.read_text())
        history.setdefault("resumed", []).append(request)
        request = history
    atomic_write_json(request_file, request)
    console = stderr_console()
    if done:
        console.print(f"resume: {len(plan) - len(todo)} complete run(s) kept, "
                      f"{len(todo)} to run")
    wall0 = time.perf_counter()
    logging = (getattr(args, "log_format", None), getattr(args, "log_level", "warning"))
    summaries = _execute(todo, args.jobs, console, args.no_progress, logging)
    wall = time.perf_counter() - wall0
    sim_s = sum(s["sim_s"] for s in summaries)
    ctrl = sum(s["controllers_s"] for s in summaries)
    ticks = sum(s["ticks"] for s in summaries)
    robot_ticks = sum(s["ticks"] * len(s["traversals"]) for s in summaries)
    results = stdout_console()
    results.print(
        f"{len(summaries)} run(s) in {wall:.1f} s wall; {sim_s:,.0f} s simulated "
        f"({ticks:,} ticks); controllers {1e6 * ctrl / max(robot_ticks, 1):.0f} µs per robot "
        f"per tick; results in {out}", highlight=False)
    if recorded is not None and any(s["key"] == f"{recorded[0]}/run_{recorded[1]:02d}"
                                    for s in summaries):
        results.print(f"recorded {recorded[0]}/{recorded[1]} to {args.record}",
                      highlight=False)
    stalled = [f"{s['key']} (robot {s['stalled']['robot']}: no arrival after tick "
               f"{s['stalled']['since_tick']:,})" for s in summaries if s.get("stalled")]
    capped = [s["key"] for s in summaries if not s["complete"] and not s.get("stalled")]
    if stalled:
        results.print(f"[yellow]stalled before {traversals} traversals: {'; '.join(stalled)}")
    if capped:
        results.print(f"[yellow]hit the tick limit before {traversals} traversals: "
                      f"{', '.join(capped)}")
    return 1 if stalled or capped else 0


def _recorded_run(args: argparse.Namespace, conditions: list[str],
                  runs: int) -> tuple[str, int] | None:
    """The (condition, run) that ``--record`` records, checked against the plan."""
    if args.record_run is not None and not args.record:
        raise ConfigError("--record-run", "", args.record_run, "--record FILE.mcap as well")
    if not args.record:
        return None
    if not args.record.endswith(".mcap"):
        raise ConfigError("--record", "", args.record, "a FILE.mcap path")
    if args.record_run is None:
        return conditions[0], 0
    condition, _, k = args.record_run.partition("/")
    if condition not in conditions or not k.isdigit() or int(k) >= runs:
        raise ConfigError("--record-run", "", args.record_run,
                          f"CONDITION/K with CONDITION in {{{', '.join(conditions)}}} and "
                          f"K in 0…{runs - 1}")
    return condition, int(k)


def _check_options(options: dict[str, Any]) -> None:
    """Fail before spawning anything if the controller options are wrong."""
    from pshal.controllers.params import TransportParams

    TransportParams.from_options({k: v for k, v in options.items() if k != "condition"})


def _complete_runs(out: Path) -> set[str]:
    from pshal.tools.experiment_store import find_runs

    if not out.exists():
        return set()
    return {f"{r.condition}/{r.path.name}" for r in find_runs(out) if r.complete}


_WORKER_QUEUE: Any = None
ORPHAN_GRACE_S = 5.0


def _init_worker(log_format: str | None, log_level: str, progress: Any) -> None:
    """A spawned worker starts with nothing configured: log like the parent, keep the
    progress queue it inherited, and watch the parent. If the parent dies (``kill -9``), the
    run in progress notices within :data:`~tools.experiment_run.PARENT_CHECK_TICKS` ticks and
    stops cleanly (robots stopped, logs closed); the worker then exits instead of waiting
    forever for work that will not come."""
    import threading

    from pshal.tools import logsetup

    global _WORKER_QUEUE
    _WORKER_QUEUE = progress
    logsetup.configure(log_format, log_level)
    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        time.sleep(ORPHAN_GRACE_S)       # let the run stop and close its files
        os._exit(1)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


def _run_in_worker(spec: RunSpec) -> dict[str, Any]:
    from pshal.tools.experiment_run import run_one

    return run_one(spec, _WORKER_QUEUE)


def _execute(todo: list[RunSpec], jobs: int, console: Console, quiet: bool,
             logging: tuple[str | None, str] = (None, "warning")) -> list[dict[str, Any]]:
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    if not todo:
        return []
    total = sum(s.traversals * _robots(s) for s in todo)
    ctx = multiprocessing.get_context("spawn")
    summaries: list[dict[str, Any]] = []
    # A plain queue inherited by the workers (no manager process that could outlive us).
    q = ctx.Queue()
    try:
        progress = Progress(TextColumn("[bold]traversals"), BarColumn(), MofNCompleteColumn(),
                            TextColumn("runs {task.fields[runs]}"), TimeElapsedColumn(),
                            TextColumn("ETA"), TimeRemainingColumn(), console=console,
                            disable=quiet)
        per_run: dict[str, int] = {}
        with progress, ProcessPoolExecutor(max_workers=jobs, mp_context=ctx,
                                           initializer=_init_worker,
                                           initargs=(*logging, q)) as pool:
            task = progress.add_task("all", total=total, runs=f"0/{len(todo)}")
            futures: dict[Future[dict[str, Any]], RunSpec] = {
                pool.submit(_run_in_worker, spec): spec for spec in todo}
            pending = set(futures)
            try:
                while pending:
                    finished, pending = wait(pending, timeout=0.5,
                                             return_when=FIRST_COMPLETED)
                    _drain(q, per_run)
                    for f in finished:
                        summaries.append(f.result())
                        spec = futures[f]
                        per_run[spec.key] = spec.traversals * _robots(spec)
                    progress.update(task, completed=sum(per_run.values()),
                                    runs=f"{len(summaries)}/{len(todo)}")
            except KeyboardInterrupt:
                # Workers got the same Ctrl-C; their arrival logs are flushed line by line.
                # Runs not started are cancelled; --resume restarts what was cut short.
                pool.shutdown(wait=False, cancel_futures=True)
                raise
        _drain(q, per_run)
    finally:
        q.close()
        q.join_thread()
    return summaries


def _drain(q: Any, per_run: dict[str, int]) -> None:
    while True:
        try:
            key, done = q.get_nowait()
        except queue.Empty:
            return
        per_run[key] = max(per_run.get(key, 0), done)


_ROBOTS_CACHE: dict[str | None, int] = {}


def _robots(spec: RunSpec) -> int:
    if spec.world not in _ROBOTS_CACHE:
        from pshal.sim_backend.worldfile import load_world

        _ROBOTS_CACHE[spec.world] = len(load_world(spec.world).robots)
    return _ROBOTS_CACHE[spec.world]
