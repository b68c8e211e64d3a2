"""CPU cost of the SICK LMS200 and ACTS drivers at 10 Hz against their fakes.

    python benchmarks/bench_sick_acts.py              # 5 s each
    python benchmarks/bench_sick_acts.py --seconds 10 --rate 10

Method: each fake runs in its own process (``multiprocessing``), so nothing it does is counted.
In this process only the driver runs; the main thread sleeps. Two figures per driver, both as
a share of one core over the measuring window (after start-up):

* ``reader``: CPU time of the driver's reader thread, from ``time.thread_time()`` sampled inside
  that thread (the driver's ``counters.reader_cpu_s``);
* ``process``: ``time.process_time()`` of this whole process (reader thread + anything else the
  driver causes, e.g. the interpreter's own housekeeping) — an upper bound.

Target: < 2 % of one core each. The machine is shared, so compare ratios, not absolute times.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import time
from typing import Any

from pshal.drivers.acts.driver import ActsDriver
from pshal.drivers.acts.fake import FakeActsServer
from pshal.drivers.sicklms200.driver import SickLms200Driver
from pshal.drivers.sicklms200.fake import FakeSickLms200
from pshal.hal.clock import WallClock
from pshal.hal.config import ConfigNode
from pshal.tools import logsetup


def _serve_sick(rate_hz: float, out: Any, stop: Any) -> None:
    with FakeSickLms200(rate_hz=rate_hz) as fake:
        out.put(fake.url)
        stop.wait()


def _serve_acts(out: Any, stop: Any) -> None:
    with FakeActsServer(version="1.2") as fake:
        out.put(fake.port)
        stop.wait()


def _measure(driver: Any, seconds: float, count: Any) -> tuple[float, float, float]:
    driver.configure()
    driver.activate()
    try:
        time.sleep(0.5)  # past start-up
        n0, r0 = count(driver), driver.counters.reader_cpu_s
        w0, p0 = time.perf_counter(), time.process_time()
        time.sleep(seconds)
        wall = time.perf_counter() - w0
        proc = time.process_time() - p0
        n1, r1 = count(driver), driver.counters.reader_cpu_s
        driver.check()
    finally:
        driver.close()
    return (n1 - n0) / wall, 100 * (r1 - r0) / wall, 100 * proc / wall


def bench_sick(seconds: float, rate_hz: float) -> tuple[float, float, float]:
    ctx = mp.get_context("fork")
    out, stop = ctx.Queue(), ctx.Event()
    proc = ctx.Process(target=_serve_sick, args=(rate_hz, out, stop), daemon=True)
    proc.start()
    try:
        url = out.get(timeout=10)
        node = ConfigNode({"port": url, "settle_s": 0.0, "timeout_s": 0.5}, "bench")
        driver = SickLms200Driver("laser:0", node, {}, WallClock())
        return _measure(driver, seconds, lambda d: d.counters.scans)
    finally:
        stop.set()
        proc.join(5)


def bench_acts(seconds: float, rate_hz: float) -> tuple[float, float, float]:
    ctx = mp.get_context("fork")
    out, stop = ctx.Queue(), ctx.Event()
    proc = ctx.Process(target=_serve_acts, args=(out, stop), daemon=True)
    proc.start()
    try:
        port = out.get(timeout=10)
        node = ConfigNode({"host": "127.0.0.1", "port": port, "rate_hz": rate_hz}, "bench")
        driver = ActsDriver("blobfinder:0", node, {}, WallClock())
        return _measure(driver, seconds, lambda d: d.counters.frames)
    finally:
        stop.set()
        proc.join(5)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--rate", type=float, default=10.0, help="scans / frames per second")
    args = parser.parse_args()
    logsetup.configure("console", "warning")
    print(f"{'driver':<12} {'rate Hz':>8} {'reader %':>9} {'process %':>10}")
    for name, bench in (("sicklms200", bench_sick), ("acts", bench_acts)):
        rate, reader, process = bench(args.seconds, args.rate)
        print(f"{name:<12} {rate:8.1f} {reader:9.2f} {process:10.2f}")
    print("(% of one core; reader = the driver's reader thread, process = this whole process; "
          "target < 2 %)")


if __name__ == "__main__":
    main()
