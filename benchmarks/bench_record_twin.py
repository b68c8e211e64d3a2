"""What recording adds to a simulation run, to within a percent on a noisy machine: twins.

    python benchmarks/bench_record_twin.py                    # transport, 400 blocks of 20
    python benchmarks/bench_record_twin.py --controller wander --control

Two fresh processes set up what ``pshal run`` does on the built-in world (five robots,
361-beam scans at 10 Hz, the controllers' decisions recorded), one of them recording as
``pshal run --record`` does. Then they take turns: a block of ``--block`` ticks in one, a
block in the other, in a shuffled (seeded) order, until each has run ``--blocks`` blocks.
Both see the same moments of a shared machine, and everything that differs between a
recording process and a plain one is in the figure: its memory, its threads, the writer
process working beside it. The plain twin is kept off the last CPU, as a recording keeps its
simulation off the writer's: else it would now and then share that CPU with the other's
writer. (``bench_record_run.py`` times whole
runs one after the other instead: what ``time pshal run`` shows, but a pair of runs there
varies by ±20 % on the shared 2-core machine, where the twins' blocks agree to about ±1 %.)

Reported, over the blocks after the first tenth (warm-up): each twin's wall µs per tick, the
recording's added wall time (total, and the median over the blocks of each block pair's
ratio), and the writer process's CPU per recorded tick. ``--control`` runs two plain twins
instead: the method's own error (between −1.1 % and +0.9 % in five runs). ``--idle-writer``
leaves the writer process idle (it takes every frame out of the ring and writes none): the
difference from a normal run is what the writer's work beside the simulation costs it.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import statistics
import subprocess
import sys
import time
from pathlib import Path
from tempfile import TemporaryDirectory
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_record_run  # a sibling script


def twin(controller: str, record: str | None, idle_writer: bool = False) -> None:
    """One twin: set up, then run the blocks it is asked for on stdin (a tick count per
    line, 0 to stop), answering each with its wall and CPU seconds; then close and print
    the writer's CPU seconds and the log's size as one JSON line. ``idle_writer``: the
    writer process takes every frame out of the ring and writes none of them."""
    from pshal.hal.backend import running
    from pshal.hal.runner import LockstepRunner

    cpus = sorted(os.sched_getaffinity(0))
    if not record and len(cpus) > 1:   # where a recording keeps its simulation: off the
        os.sched_setaffinity(0, set(cpus[:-1]))   # writer's CPU (not beside the other's)

    def start_idle(backend: Any, path: str, metadata: dict[str, Any]) -> tuple[Any, Any]:
        from pshal.hal import logwriter
        from pshal.hal.recorder import record_backend

        logwriter.FrameSink.write = lambda self, packed, seen: None  # type: ignore
        # forked, so that the writer process has the change too
        backend, recorder = record_backend(backend, path, metadata, start_method="fork")
        return backend, recorder

    backend, controllers, recorder = bench_record_run.set_up(
        controller, record, "bench_record_twin", start_idle if idle_writer else None)
    runner = LockstepRunner(backend, controllers)
    out = sys.stdout
    with running(backend):
        for line in sys.stdin:
            ticks = int(line)
            if ticks <= 0:
                break
            start, start_cpu = time.perf_counter(), time.thread_time()
            runner.run(max_ticks=ticks)
            out.write(f"{time.perf_counter() - start} {time.thread_time() - start_cpu}\n")
            out.flush()
    size = os.path.getsize(record) if record else 0
    out.write(json.dumps({"writer_cpu_s": 0.0 if recorder is None else recorder.writer_cpu_s,
                          "bytes": size}) + "\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--controller", default="transport")
    parser.add_argument("--blocks", type=int, default=400, help="blocks per twin (default 400)")
    parser.add_argument("--block", type=int, default=20, help="ticks per block (default 20)")
    parser.add_argument("--control", action="store_true",
                        help="two plain twins: the method's own error")
    parser.add_argument("--idle-writer", action="store_true",
                        help="the writer process takes the frames but writes none: what its "
                             "work costs the simulation beside it")
    parser.add_argument("--twin", default=None, help=argparse.SUPPRESS)
    parser.add_argument("--record", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.twin is not None:
        twin(args.controller, args.record, args.idle_writer)
        return
    with TemporaryDirectory() as tmp:
        log = str(Path(tmp) / "run.mcap")
        names = ("plain", "plain again" if args.control else "recorded")
        procs = {}
        for name in names:
            command = [sys.executable, __file__, "--twin", name, "--controller", args.controller]
            if name == "recorded":
                command += ["--record", log] + (["--idle-writer"] if args.idle_writer else [])
            procs[name] = subprocess.Popen(command, stdin=subprocess.PIPE,
                                           stdout=subprocess.PIPE, text=True)
        wall: dict[str, list[float]] = {name: [] for name in names}
        order = list(names)
        shuffle = random.Random(0).shuffle
        try:
            for _ in range(args.blocks):
                shuffle(order)
                for name in order:
                    proc = procs[name]
                    assert proc.stdin is not None and proc.stdout is not None
                    proc.stdin.write(f"{args.block}\n")
                    proc.stdin.flush()
                    answer = proc.stdout.readline()
                    if not answer:
                        raise SystemExit(f"the {name} twin stopped (exit code {proc.wait()})")
                    wall[name].append(float(answer.split()[0]))
            ends = {}
            for name, proc in procs.items():
                assert proc.stdin is not None and proc.stdout is not None
                proc.stdin.write("0\n")
                proc.stdin.flush()
                ends[name] = json.loads(proc.stdout.readline())
                proc.wait()
        finally:
            for proc in procs.values():
                if proc.poll() is None:
                    proc.kill()
    plain, other = names
    skip = args.blocks // 10
    ticks = (args.blocks - skip) * args.block
    totals = {name: sum(wall[name][skip:]) for name in names}
    ratios = [b / a - 1.0 for a, b in zip(wall[plain][skip:], wall[other][skip:], strict=True)]
    print(f"== pshal run as twins, controller {args.controller}, {args.blocks} blocks of "
          f"{args.block} ticks each (the first {skip} not counted), 5 robots, 361-beam scans "
          f"at 10 Hz ==")
    for name in names:
        print(f"{name:12s} {totals[name] / ticks * 1e6:7.1f} µs per tick")
    print(f"{'added':12s} {(totals[other] / totals[plain] - 1) * 100:+7.1f} % in all, "
          f"{statistics.median(ratios) * 100:+.1f} % median of the block pairs")
    if not args.control:
        recorded_ticks = args.blocks * args.block
        writer = ends[other]["writer_cpu_s"] / recorded_ticks
        print(f"{'writer/tick':12s} {writer / (totals[plain] / ticks):7.2f}  (writer CPU per "
              "tick / the plain twin's wall time per tick)")
        hours = 5 * recorded_ticks * 0.1 / 3600.0
        print(f"{'log':12s} {ends[other]['bytes'] / 1e6 / hours:7.1f} MB per robot-hour")


if __name__ == "__main__":
    main()
