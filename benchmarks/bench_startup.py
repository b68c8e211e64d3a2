"""Start-up time of a fleet: 9 fake robots (P2OS base + SICK LMS200 each, on ptys) whose
lasers take 2 s each to start.

    python benchmarks/bench_startup.py                 # 9 robots, 2 s lasers
    python benchmarks/bench_startup.py --robots 4 --laser-start 5

Method: every fake is started (a thread each, in this process), then a fleet file naming them
is loaded and the backend's ``configure()`` + ``activate()`` timed with ``perf_counter``: the
time from "start" to every robot streaming. Each laser is a ``FakeSickLms200`` with
``startup_delay_s`` (it answers nothing until then, as a real LMS200 after power-on) and its
driver is given ``delay_s`` of the same length (Player's wait after opening the port), so a
laser's start takes at least that long whatever else happens. Started one robot after the other
the fleet would take robots × laser start (18 s for 9 × 2 s); started in parallel (a thread per
robot: hal.hardware) about one laser start plus the handshakes. Target: ≤ 4 s for 9 × 2 s.
Shutdown (``deactivate`` + ``close``) is timed too. Exit status 1 if the target is missed.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import tempfile
import time
from pathlib import Path

import structlog

from pshal.drivers.p2os.fake import FakeP2osRobot
from pshal.drivers.sicklms200.fake import FakeSickLms200
from pshal.hal.hardware import load_robot_file

BASE = "timeout_s: 0.2, reconnect_s: 0.2, pulse_s: 0.1, sip_timeout_s: 1.0"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=9)
    parser.add_argument("--laser-start", type=float, default=2.0,
                        help="seconds each laser takes to start (default 2)")
    parser.add_argument("--target", type=float, default=4.0,
                        help="the start-up must take at most this (s; default 4)")
    args = parser.parse_args()
    structlog.configure(wrapper_class=structlog.make_filtering_bound_logger(logging.WARNING))
    with contextlib.ExitStack() as stack, tempfile.TemporaryDirectory() as tmp:
        lines = ["robots:"]
        for i in range(args.robots):
            base = FakeP2osRobot(sip_period_s=0.1)
            port = base.pty()
            stack.enter_context(base)
            laser = stack.enter_context(FakeSickLms200(rate_hz=5,
                                                       startup_delay_s=args.laser_start))
            lines.append(
                f"  - {{name: r{i}, id: {i}, devices: {{"
                f"position2d:0: {{driver: p2os, port: {port}, {BASE}}}, "
                f"laser:0: {{driver: sicklms200, port: {laser.url}, "
                f"delay_s: {args.laser_start}}}}}}}")
        path = Path(tmp) / "fleet.yaml"
        path.write_text("\n".join(lines) + "\n")
        backend = load_robot_file(path)
        t0 = time.perf_counter()
        backend.configure()
        backend.activate()
        start_s = time.perf_counter() - t0
        states = [h.state for h in backend.health()]
        t0 = time.perf_counter()
        backend.deactivate()
        backend.close()
        stop_s = time.perf_counter() - t0
    sequential = args.robots * args.laser_start
    print(f"{args.robots} robots, lasers {args.laser_start:g} s each to start: "
          f"start-up {start_s:.2f} s (one after the other: ≥ {sequential:g} s; "
          f"target ≤ {args.target:g} s), shutdown {stop_s:.2f} s; "
          f"{states.count('running')} of {len(states)} running")
    ok = start_s <= args.target and states.count("running") == len(states)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
