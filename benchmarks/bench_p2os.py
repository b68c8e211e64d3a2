"""What the P2OS driver costs: its CPU share of one core while a controller runs at 10 Hz.

    python benchmarks/bench_p2os.py                   # 10 s against a fake on a pty
    python benchmarks/bench_p2os.py --seconds 30 --tcp --use-vel2 false

The fake robot runs in this process (its own thread) and streams a SIP every 100 ms, as P2OS
does. A 10 Hz loop stands in for the controller: each tick it reads ``latest()`` and sends a
new ``set_cmd_vel``.

Method (per-thread CPU clocks, so the fake's work is *not* counted against the driver):

* the driver's reader thread: ``time.clock_gettime(time.pthread_getcpuclockid(ident))`` at
  start and end of the measured window (it parses SIPs, sends commands and pulses);
* the driver's work in the controller's thread: ``time.thread_time()`` around the
  ``latest()`` and ``set_cmd_vel()`` calls only;
* the fake's thread is measured the same way and printed separately, for reference, as is
  the whole process (``time.process_time``).

Driver share = (reader thread CPU + controller-side call CPU) / wall time of the window.
Target: < 2 % of one core. The machine is shared: quote one run's figures as a ratio.
"""

from __future__ import annotations

import argparse
import math
import threading
import time

from pshal.drivers.p2os.driver import P2osDriver
from pshal.drivers.p2os.fake import FakeP2osRobot
from pshal.hal.clock import WallClock
from pshal.hal.config import ConfigNode
from pshal.tools import logsetup


def thread_cpu_s(thread: threading.Thread) -> float:
    assert thread.ident is not None
    return time.clock_gettime(time.pthread_getcpuclockid(thread.ident))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="measured window (s)")
    ap.add_argument("--rate", type=float, default=10.0, help="controller rate (Hz)")
    ap.add_argument("--tcp", action="store_true", help="fake over socket:// instead of a pty")
    ap.add_argument("--use-vel2", choices=("true", "false"), default="true")
    args = ap.parse_args()
    logsetup.configure("console", "warning")

    fake = FakeP2osRobot(baud=38400)
    port = f"socket://127.0.0.1:{fake.serve_tcp(0)}" if args.tcp else fake.pty()
    fake.start()
    options = ConfigNode({"port": port, "use_vel2": args.use_vel2 == "true",
                          "watchdog_s": 1.0}, "bench")
    driver = P2osDriver("position2d:0", options, {}, WallClock())
    try:
        driver.configure()
        driver.activate()
        pos = driver.device
        pos.set_motor_power(True)
        reader, fake_thread = driver.thread, fake.thread
        assert reader is not None and fake_thread is not None
        time.sleep(0.5)  # settle

        period = 1.0 / args.rate
        call_cpu = 0.0
        ticks = 0
        sips0 = driver.counters.sips
        wall0, proc0 = time.monotonic(), time.process_time()
        reader0, fake0 = thread_cpu_s(reader), thread_cpu_s(fake_thread)
        while time.monotonic() - wall0 < args.seconds:
            c0 = time.thread_time()
            sample = pos.latest()
            pos.set_cmd_vel(0.2, 0.3 * math.sin(0.5 * ticks * period))
            call_cpu += time.thread_time() - c0
            driver.check()
            ticks += 1
            delay = wall0 + ticks * period - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        wall = time.monotonic() - wall0
        reader_cpu = thread_cpu_s(reader) - reader0
        fake_cpu = thread_cpu_s(fake_thread) - fake0
        proc_cpu = time.process_time() - proc0
        counters = driver.counters
    finally:
        driver.deactivate()
        driver.close()
        fake.stop()

    share = (reader_cpu + call_cpu) / wall
    last = sample.pose if sample else None
    print(f"port {port} ({driver.baud} baud), {ticks} controller ticks at {args.rate:g} Hz, "
          f"{counters.sips - sips0} SIPs in {wall:.1f} s; last pose {last}")
    print(f"driver reader thread CPU  {reader_cpu * 1e3:8.1f} ms  "
          f"({reader_cpu / wall:.2%} of a core)")
    print(f"driver calls (controller) {call_cpu * 1e3:8.1f} ms  ({call_cpu / wall:.2%})")
    print(f"driver total              {(reader_cpu + call_cpu) * 1e3:8.1f} ms  ({share:.2%}; "
          f"target < 2%)")
    print(f"fake robot thread (not counted) {fake_cpu * 1e3:8.1f} ms  ({fake_cpu / wall:.2%})")
    print(f"whole process (reference)       {proc_cpu * 1e3:8.1f} ms  ({proc_cpu / wall:.2%})")
    print(f"errors: bad checksums {counters.bad_checksums}, garbage bytes {counters.garbage_bytes},"
          f" truncated {counters.truncated}, timeouts {counters.timeouts}")
    return 0 if share < 0.02 else 1


if __name__ == "__main__":
    raise SystemExit(main())
