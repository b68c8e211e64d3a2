"""What recording adds to a simulation run, measured the way a user runs one: ``pshal run``.

    python benchmarks/bench_record_run.py                     # transport, 9 pairs
    python benchmarks/bench_record_run.py --controller wander --pairs 15 --duration 300

Each run is a fresh process doing what ``pshal run [--record FILE]`` does on the built-in
world (five robots, 361-beam scans at 10 Hz, the controllers' decisions recorded too): load
the world, start the recording, build the controllers, run ``--duration`` simulated seconds
in lockstep, close. Unrecorded and recorded runs alternate; a pair is one of each, back to
back, so both see the same machine. Reported, as the median over the pairs of each pair's
ratio (recorded / unrecorded − 1), with every pair's figure to show the spread:

- **ticks**: wall time of the ticks alone (the simulation loop; a recording that cannot keep
  up makes the simulation wait here);
- **run**: wall time of the whole process, start-up and closing the log included (what
  ``time pshal run`` shows);
- **ticks CPU**: CPU time of the thread that runs them (the simulation);
- **sim CPU**: CPU time of the simulating process, all threads, start-up included;
- **writer/tick**: the writer process's CPU time per tick over the unrecorded run's wall
  time per tick (above 1, the writer sets the pace: it has one core, the simulation the
  other).

Fresh processes matter: in one process, two worlds' memory layouts alone moved a paired
comparison by ±15 %. The machine is shared and noisy: quote the medians of one run.

``--neighbour`` also runs, per pair, the unrecorded run again beside a Python busy loop on
the last CPU (nothing shared with the simulation): what merely keeping the second CPU busy
costs the simulation at the time. On the shared 2-core machine that was 0 % at a quiet hour
and +44 % (median of 8, −9 … +97 %) at a busy one, which puts any recording figure measured
then in proportion: the writer process keeps that CPU about 80 % busy. ``beyond it`` is the
recorded run's ticks against that run's: what recording adds to a second CPU kept busy
anyway (the busy loop keeps it busier than the writer does, so this leans low when the
penalty is large; at a quiet hour it is the ``ticks`` figure again, give or take the noise).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from tempfile import TemporaryDirectory
from typing import Any


def set_up(controller: str, record: str | None, command: str,
           start_recording: Callable[..., tuple[Any, Any]] | None = None
           ) -> tuple[Any, list[Any], Any]:
    """What ``pshal run [--record FILE]`` sets up on the built-in world (seed 0): returns the
    backend, the controllers and the recorder (None unrecorded). ``start_recording``: instead
    of :func:`tools.session.start_recording`, with its arguments."""
    import logging

    import structlog

    structlog.configure(wrapper_class=structlog.make_filtering_bound_logger(logging.WARNING))
    from pshal.tools import session

    backend: Any = session.load_sim(None, 0)
    options = session.sim_context(backend)
    recorder = None
    if record:
        backend, recorder = (start_recording or session.start_recording)(
            backend, record, {"command": command, "seed": 0, "controller": controller})
    controllers = session.build_controllers(backend.robots, controller, 0, options)
    if recorder is not None:
        session.record_decisions(controllers, recorder)
    return backend, controllers, recorder


def child(controller: str, duration: float, record: str | None) -> None:
    """One run (see the module docstring); prints its figures as one JSON line."""
    import resource

    from pshal.hal.backend import running
    from pshal.hal.runner import LockstepRunner

    backend, controllers, recorder = set_up(controller, record, "bench_record_run")
    with running(backend):
        start, start_cpu = time.perf_counter(), time.thread_time()
        LockstepRunner(backend, controllers).run(duration_s=duration)
        ticks_s = time.perf_counter() - start
        ticks_cpu_s = time.thread_time() - start_cpu
        ticks = backend.clock.ticks
    usage = resource.getrusage(resource.RUSAGE_SELF)
    print(json.dumps({"ticks": ticks, "ticks_s": ticks_s, "ticks_cpu_s": ticks_cpu_s,
                      "cpu_s": usage.ru_utime + usage.ru_stime,
                      "writer_cpu_s": 0.0 if recorder is None else recorder.writer_cpu_s}))


def run_once(controller: str, duration: float, record: Path | None,
             neighbour: bool = False) -> dict[str, float]:
    command = [sys.executable, __file__, "--child", "--controller", controller,
               "--duration", str(duration)]
    if record is not None:
        command += ["--record", str(record)]
    busy = None
    if neighbour:   # a busy loop on the last CPU (the writer's), the run kept off it
        cpus = sorted(os.sched_getaffinity(0))
        busy = subprocess.Popen([sys.executable, "-c", "while True: pass"],
                                preexec_fn=lambda: os.sched_setaffinity(0, {cpus[-1]}))
        command = ["taskset", "-c", ",".join(map(str, cpus[:-1])), *command]
    start = time.perf_counter()
    try:
        done = subprocess.run(command, capture_output=True, text=True, check=False)
    finally:
        if busy is not None:
            busy.kill()
            busy.wait()
    wall = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"benchmark run failed ({done.returncode}):\n{done.stderr}")
    figures: dict[str, float] = json.loads(done.stdout.strip().splitlines()[-1])
    figures["run_s"] = wall
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--controller", default="transport")
    parser.add_argument("--duration", type=float, default=600.0,
                        help="simulated seconds per run (default 600: 6000 ticks)")
    parser.add_argument("--pairs", type=int, default=9)
    parser.add_argument("--neighbour", action="store_true",
                        help="also time the unrecorded run beside a busy loop on the last CPU")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--record", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.controller, args.duration, args.record)
        return
    pairs = []
    crowded: list[float] = []      # unrecorded beside the busy loop / unrecorded − 1
    beyond: list[float] = []       # recorded / unrecorded beside the busy loop − 1
    with TemporaryDirectory() as tmp:
        log = Path(tmp) / "run.mcap"
        for _ in range(args.pairs):
            plain = run_once(args.controller, args.duration, None)
            recorded = run_once(args.controller, args.duration, log)
            size = log.stat().st_size
            log.unlink()
            pairs.append((plain, recorded, size))
            if args.neighbour:
                beside = run_once(args.controller, args.duration, None, True)["ticks_s"]
                crowded.append(beside / plain["ticks_s"] - 1.0)
                beyond.append(recorded["ticks_s"] / beside - 1.0)

    def ratios(key: str) -> list[float]:
        return [r[key] / p[key] - 1.0 for p, r, _ in pairs]

    ticks = pairs[0][0]["ticks"]
    print(f"== pshal run, controller {args.controller}, {ticks:.0f} ticks "
          f"({args.duration:g} s simulated), 5 robots, 361-beam scans at 10 Hz, "
          f"{args.pairs} pairs of fresh processes ==")
    plain_tick = statistics.median(p["ticks_s"] / p["ticks"] for p, _, _ in pairs)
    print(f"unrecorded: {plain_tick * 1e6:.0f} µs per tick (median)")
    for key, name in (("ticks_s", "ticks"), ("ticks_cpu_s", "ticks CPU"), ("run_s", "run"),
                      ("cpu_s", "sim CPU")):
        values = ratios(key)
        spread = " ".join(f"{v * 100:+.0f}" for v in values)
        print(f"{name:10s} {statistics.median(values) * 100:+6.1f} %   pairs: {spread}")
    writer = [r["writer_cpu_s"] / r["ticks"] / (p["ticks_s"] / p["ticks"]) for p, r, _ in pairs]
    print(f"{'writer/tick':10s} {statistics.median(writer):6.2f}     pairs: "
          + " ".join(f"{w:.2f}" for w in writer))
    if crowded:
        print(f"{'neighbour':10s} {statistics.median(crowded) * 100:+6.1f} %   pairs: "
              + " ".join(f"{c * 100:+.0f}" for c in crowded)
              + "   (unrecorded ticks beside a busy loop on the last CPU)")
        print(f"{'beyond it':10s} {statistics.median(beyond) * 100:+6.1f} %   pairs: "
              + " ".join(f"{b * 100:+.0f}" for b in beyond)
              + "   (recorded ticks against those: what recording adds to a busy second CPU)")
    median_size = statistics.median(s for _, _, s in pairs)
    robot_hours = 5 * args.duration / 3600.0
    print(f"log: {median_size / 1e6 / robot_hours:.1f} MB per robot-hour")


if __name__ == "__main__":
    main()
