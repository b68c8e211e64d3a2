"""``pshal sweep``: the experiment at many settings of the controller options, on Dask.

    pshal sweep --grid gamma=0.9,0.95,0.99 tau=0.1,0.3 --runs 2 --traversals 100 --out sw/
    pshal sweep --random 12 --space tau=0.05:0.5 --grid target_bit=current,either --out sw/
    pshal sweep --grid tau=0.1,0.3 --scheduler tcp://10.0.0.5:8786 --out /shared/sw/
    pshal sweep --grid tau=0.1,0.3 --out sw/            # again: finished runs are kept

Every point × condition × run is one run of ``pshal experiment`` (the same seeds, the same
files), sent to a Dask cluster (a ``LocalCluster`` of ``--workers`` processes unless
``--scheduler`` names one). A sweep is resumable: running the same command again keeps every
finished run and runs the rest; a worker that dies costs only the run it had (Dask runs it
again elsewhere, from its start). At the end: ``results.csv`` (one row per point ×
condition × run), ``claims.csv`` (the paper's claims judged at each point, Holm-corrected),
heat maps, and a summary of which claims hold where. See :mod:`tools.sweep`.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from pshal.hal.errors import PshalError
from pshal.tools import argtypes
from pshal.tools.cmd_experiment import (
    CONFIGURATION_NAMES,
    DEFAULT_CONFIGURATION,
    STALL_TICKS,
)
from pshal.tools.experiment_store import CONDITIONS
from pshal.tools.files import check_output_folder, make_output_folder


def scheduler_address(text: str) -> str:
    """``--scheduler``: ``inline``, or a Dask scheduler's address ``[tcp://]HOST:PORT``."""
    if text == "inline":
        return text
    _, _, rest = text.rpartition("://")
    host, colon, port = rest.rpartition(":")
    if not colon or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise argparse.ArgumentTypeError(
            f"must be a Dask scheduler's address (tcp://HOST:PORT) or inline, got {text!r}")
    return text


def register(sub: Any) -> None:
    p = sub.add_parser(
        "sweep", help="the experiment over a grid or random search of controller options",
        description="Run the paper's experiment at every point of a grid (or of a random "
                    "search) of controller options, every condition and run at each point, "
                    "on a Dask cluster; write one table of results and say which of the "
                    "paper's claims hold where.")
    p.add_argument("world", nargs="?", default=None, metavar="WORLD",
                   help="world file (YAML), as for pshal experiment")
    p.set_defaults(world_option=None)      # cmd_experiment.world_of reads both
    p.add_argument("--grid", nargs="+", default=[], metavar="KEY=V1,V2",
                   help="a swept option and its values (several: every combination)")
    p.add_argument("--random", type=argtypes.positive_int, default=0, metavar="N",
                   help="instead of every combination: N points drawn at random, each --grid "
                        "option a uniform choice of its values, each --space range uniform")
    p.add_argument("--space", nargs="+", default=[], metavar="KEY=LOW:HIGH",
                   help="with --random: an option drawn uniformly from LOW to HIGH")
    p.add_argument("--search-seed", type=argtypes.seed, default=0,
                   help="seed of --random's draws (default 0)")
    p.add_argument("--condition", default="all", choices=(*CONDITIONS, "all"),
                   help="communication condition(s) at every point (default all)")
    p.add_argument("--runs", type=argtypes.positive_int, default=2, metavar="N",
                   help="runs per condition at every point (default 2)")
    p.add_argument("--traversals", type=argtypes.positive_int, default=100, metavar="N",
                   help="traversals every robot makes in a run (default 100)")
    p.add_argument("--seed", type=argtypes.seed, default=0,
                   help="base seed: run K is seeded as in pshal experiment --seed (default 0)")
    p.add_argument("--config", dest="configuration", default=DEFAULT_CONFIGURATION,
                   choices=CONFIGURATION_NAMES, metavar="NAME",
                   help="the named configuration the points start from "
                        f"({' or '.join(CONFIGURATION_NAMES)}; default "
                        f"{DEFAULT_CONFIGURATION})")
    p.add_argument("--options", metavar="FILE", default=None,
                   help="controller options (YAML) under the swept ones")
    p.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="KEY=VALUE", help="a fixed controller option (repeatable)")
    p.add_argument("--max-ticks", type=argtypes.nonnegative_int, default=0, metavar="N",
                   help="end a run after N ticks (default 0: traversals × 5000)")
    p.add_argument("--stall-ticks", type=argtypes.nonnegative_int, default=STALL_TICKS,
                   metavar="N", help=f"end a run when a robot has not arrived for N ticks "
                                     f"(default {STALL_TICKS}, 0 = never)")
    p.add_argument("--scheduler", type=scheduler_address, default=None, metavar="ADDRESS",
                   help="a Dask scheduler (tcp://host:8786) whose workers share the --out "
                        "folder; 'inline' runs here, one run at a time; default: a "
                        "LocalCluster on this machine")
    p.add_argument("--workers", type=argtypes.positive_int, default=2, metavar="N",
                   help="processes of the LocalCluster (default 2)")
    p.add_argument("--block", type=argtypes.positive_int, default=10, metavar="N",
                   help="traversals per block in the table and the claims (default 10)")
    p.add_argument("--out", default="sweep-out", metavar="DIR",
                   help="folder of the sweep (default sweep-out); given again, the sweep "
                        "goes on where it stopped")
    p.add_argument("--no-progress", action="store_true", help="no line per finished run")
    p.set_defaults(func=run)


def points_of(args: argparse.Namespace) -> tuple[list[Any], list[str]]:
    """The points asked for and the swept keys, in the order given."""
    from pshal.tools import sweep

    axes = [sweep.parse_axis(a, "--grid") for a in args.grid]
    ranges = [sweep.parse_range(r, "--space") for r in args.space]
    keys = [k for k, _ in axes] + [k for k, _ in ranges]
    if len(set(keys)) != len(keys):
        raise PshalError(f"--grid/--space: an option is swept twice ({', '.join(keys)})")
    if ranges and not args.random:
        raise PshalError("--space: ranges are drawn by --random N; give --random as well")
    if not keys:
        raise PshalError("--grid: nothing to sweep; give --grid KEY=V1,V2 (or --random N "
                         "--space KEY=LOW:HIGH)")
    if args.random:
        return sweep.random_points(args.random, axes, ranges, args.search_seed), keys
    return sweep.grid_points(axes), keys


def run(args: argparse.Namespace) -> int:
    from pshal.controllers.params import TransportParams
    from pshal.tools import session, sweep, sweep_report
    from pshal.tools.cmd_experiment import world_of
    from pshal.tools.experiment_store import atomic_write_json
    from pshal.tools.output import stderr_console, stdout_console

    world = world_of(args)
    points, keys = points_of(args)
    base = {"configuration": args.configuration,
            **session.load_options(args.options, args.overrides)}
    for point in points:          # every point's options checked before anything runs
        TransportParams.from_options({**base, **point.values})
    out = Path(args.out)
    check_output_folder(out, option="--out")
    conditions = list(CONDITIONS) if args.condition == "all" else [args.condition]
    request = {"conditions": conditions, "runs": args.runs, "traversals": args.traversals,
               "seed": args.seed, "world": world, "base_options": base,
               "max_ticks": args.max_ticks, "stall_ticks": args.stall_ticks,
               "block": args.block}
    request_file = out / "sweep.json"
    known: list[dict[str, Any]] = []
    if request_file.exists():
        earlier = json.loads(request_file.read_text(encoding="utf-8"))
        different = [k for k in request if earlier.get(k) != request[k]]
        if different:
            raise PshalError(f"--out: {out} holds a sweep with other {', '.join(different)}; "
                             "give the same settings to go on with it, or another --out")
        known = earlier.get("points", [])
    new = [p.values for p in points if p.values not in known]
    make_output_folder(out, option="--out")
    atomic_write_json(request_file, {**request, "points": [*known, *new],
                                     "argv": sys.argv[1:]})
    for point in points:
        atomic_write_json(sweep.point_dir(out, point) / "point.json", dict(point.values))
    specs = sweep.plan(out, points, conditions, args.runs, args.traversals, args.seed, base,
                       world, args.max_ticks, args.stall_ticks)
    todo = [(p, s) for p, s in specs if not sweep.is_complete(s)]
    console = stderr_console()
    if len(todo) < len(specs):
        console.print(f"resume: {len(specs) - len(todo)} finished run(s) kept, {len(todo)} "
                      "to run", highlight=False)
    finished = [0]
    wall0 = time.perf_counter()

    def on_done(point: Any, spec: Any, summary: dict[str, Any]) -> None:
        finished[0] += 1
        if not args.no_progress:
            console.print(f"[{finished[0]}/{len(todo)}] {point.id} {spec.key}: "
                          f"{summary['ended']}, {summary['ticks']:,} ticks, "
                          f"{summary['wall_s']:.1f} s", highlight=False)

    logging = (getattr(args, "log_format", None), getattr(args, "log_level", "warning"))
    sweep.execute(todo, args.scheduler, args.workers, on_done, logging)
    wall = time.perf_counter() - wall0
    rows, claim_rows, summaries = [], [], []
    for point in points:
        for r in sweep.runs_of(out, point):
            rows.append(sweep.run_row(point, keys, r, args.block))
        result = sweep_report.point_result(out, point, args.block)
        if result is not None:
            claim_rows.extend(sweep_report.claim_rows(point, keys, result))
            summaries.append(sweep_report.point_summary(point, result))
    sweep.write_table(out / "results.csv", rows)
    sweep.write_table(out / "claims.csv", claim_rows)
    figures = sweep_report.heatmaps(summaries, points, keys, out)
    results = stdout_console()
    sweep_report.render(summaries, results)
    results.print(f"{len(todo)} run(s) in {wall:.1f} s wall; {len(points)} point(s); "
                  f"table {out / 'results.csv'}, claims {out / 'claims.csv'}"
                  + (f", heat maps {', '.join(str(f) for f in figures)}" if figures else ""),
                  highlight=False)
    return 0
