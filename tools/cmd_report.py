"""``pshal report DIR…``: the paper's Tables 1–3 beside ours, and the tests behind each claim.

    pshal report results/                     # tables, claims, stop-rates, policies
    pshal report results/ --json > r.json     # everything as JSON
    pshal report results/ --markdown          # the same tables in Markdown
    pshal report results/ --plots figs/       # Figure 3 and heat maps as PNG

``DIR`` may be an experiment directory (``pshal experiment --out``), a condition directory or
a single run; runs are grouped by their condition. The tables and claims are made in
:mod:`tools.experiment_report`, the figures in :mod:`tools.experiment_figures` (definitions of
rows, blocks, samples and stop-rates: :mod:`tools.experiment_stats`); they load numpy, scipy
and matplotlib, so this module imports them only when a report is made.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from pshal.tools import argtypes
from pshal.tools.files import check_output, check_output_folder, make_output_folder


def register(sub: Any) -> None:
    p = sub.add_parser("report", help="tables, statistics and plots of experiment results",
                       description="Print the paper's Tables 1–3 beside the measured ones, "
                                   "with the statistical test behind every claim of the paper, "
                                   "and draw Figure 3 and where the robots drove.")
    p.add_argument("dirs", nargs="+", metavar="DIR",
                   help="results of pshal experiment (its --out folder, one condition's "
                        "folder or one run's)")
    p.add_argument("--block", type=argtypes.positive_int, default=10, metavar="N",
                   help="traversals averaged per row (target times: 5 × N; default 10)")
    p.add_argument("--json", action="store_true", help="print JSON instead of tables")
    p.add_argument("--markdown", action="store_true",
                   help="print Markdown tables instead (docs/reproduction.md is made so)")
    p.add_argument("--plots", metavar="DIR", default=None,
                   help="write the figures as PNG files to this folder (made if missing)")
    p.add_argument("--force", action="store_true",
                   help="let --plots overwrite figures already in its folder")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pshal.tools import experiment_report as report
    from pshal.tools.output import stdout_console

    plots_dir = check_output_folder(args.plots, option="--plots") if args.plots else None
    data = report.load(args.dirs)
    if plots_dir is not None:
        make_output_folder(plots_dir, option="--plots")
        from pshal.tools.experiment_figures import FILES

        for name in FILES:
            check_output(plots_dir / name, force=args.force, option="--plots")
    result = report.analyse(data, args.block)
    if plots_dir is not None:
        from pshal.tools.experiment_figures import plots

        result["plots"] = [str(p) for p in plots(data, args.block, plots_dir)]
    if args.json:
        print(json.dumps(result, indent=2, default=_json_default, allow_nan=True))
    elif args.markdown:
        print(report.render_markdown(result), end="")
    else:
        console = stdout_console()
        report.render(result, console)
        if plots_dir is not None:
            console.print("plots: " + ", ".join(result["plots"]), highlight=False)
    return 0


def _json_default(value: Any) -> Any:
    import numpy as np

    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")
