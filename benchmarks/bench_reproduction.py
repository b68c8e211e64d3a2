"""How long the whole reproduction takes: 3 conditions × RUNS runs × TRAVERSALS traversals.

    python benchmarks/bench_reproduction.py                  # 3 × 5 × 200, experiment --jobs 2
    python benchmarks/bench_reproduction.py --runs 30 --dask # 3 × 30, 2-worker LocalCluster
    python benchmarks/bench_reproduction.py --runs 1 --traversals 20   # a quick look

The issue's limits: 3 × 5 × 200 under ``paper`` ≤ 10 minutes on the 2-core machine
(``pshal experiment --jobs 2``); 3 × 30 × 200 ≤ 60 minutes on a 2-worker ``LocalCluster``
(``pshal sweep`` with one point: the base configuration). Prints the wall time, the simulated
time and ticks, and the ratio to the limit. Each run is the ordinary command in a subprocess,
so what is timed is what a user waits for (start-up included). Not a timed test: the machine
is shared; quote the figures with the load they were measured under (printed).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--traversals", type=int, default=200)
    ap.add_argument("--config", default="paper")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--dask", action="store_true",
                    help="run on a 2-worker LocalCluster through pshal sweep")
    ap.add_argument("--out", default=None, help="keep the results here (default: a temp dir)")
    args = ap.parse_args()
    limit_s = 600.0 if not args.dask else 3600.0
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(args.out or Path(tmp) / "out")
        if args.dask:
            # One point: the swept option set to the configuration's own value changes nothing.
            cmd = ["pshal", "sweep", "--config", args.config, "--grid",
                   f"configuration={args.config}", "--condition", "all", "--runs",
                   str(args.runs), "--traversals", str(args.traversals), "--seed",
                   str(args.seed), "--workers", "2", "--no-progress", "--out", str(out)]
        else:
            cmd = ["pshal", "experiment", "--config", args.config, "--condition", "all",
                   "--runs", str(args.runs), "--traversals", str(args.traversals), "--seed",
                   str(args.seed), "--jobs", "2", "--no-progress", "--out", str(out)]
        load0 = os.getloadavg()[0]
        t0 = time.perf_counter()
        done = subprocess.run(cmd, check=False, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if done.returncode not in (0, 1):       # 1: a run stalled (reported, still timed)
            sys.stderr.write(done.stderr)
            return done.returncode
        summaries = [json.loads(p.read_text()) for p in out.rglob("summary.json")]
    ticks = sum(s["ticks"] for s in summaries)
    sim = sum(s["sim_s"] for s in summaries)
    stalled = sum(s.get("ended") == "stalled" for s in summaries)
    what = "2-worker LocalCluster (pshal sweep)" if args.dask else "pshal experiment --jobs 2"
    print(f"3 conditions × {args.runs} runs × {args.traversals} traversals, --config "
          f"{args.config}, {what}")
    print(f"  wall {wall:.1f} s ({wall / 60:.1f} min; limit {limit_s / 60:.0f} min, "
          f"{wall / limit_s:.2f} of it); {len(summaries)} runs, {stalled} stalled; "
          f"{ticks:,} ticks, {sim:,.0f} s simulated ({sim / wall:.0f}× real time)")
    print(f"  load average at the start {load0:.2f}, at the end {os.getloadavg()[0]:.2f} "
          f"(2 cores)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
