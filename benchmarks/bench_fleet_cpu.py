"""CPU of one robot process at 10 Hz with every driver and comms: ``pshal hil --bus``'s robot
processes (p2os, sicklms200, acts, laserbeacon and zenohbus drivers on the fakes' ptys and
port, the transport controller with condition=ebe) while the rig serves the world, each
process's CPU time (user + system, from /proc) over the steady part of the run.

    python benchmarks/bench_fleet_cpu.py                  # 3 robots, 60 s, 20 s warm-up
    python benchmarks/bench_fleet_cpu.py --robots 9 --seconds 90

Prints each robot process's share of one core and the mean (target: <= 5 %).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from rich.console import Console

from pshal.tools import fleet_supervisor as sup
from pshal.tools.fleet_hil import BUS, child_args, ensure_key
from pshal.tools.hil import HilRig

NINE = Path(__file__).parents[1] / "docs" / "fleet" / "nine-pioneers.yaml"
TICK = os.sysconf("SC_CLK_TCK")


def cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK   # utime, stime


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--robots", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--warmup", type=float, default=20.0)
    args = parser.parse_args()
    import threading

    ensure_key()
    duration = args.warmup + args.seconds + 5.0
    with HilRig(NINE, seed=0, robots=args.robots, bus=BUS) as rig:
        stop = threading.Event()
        served = threading.Thread(target=rig.serve, kwargs={"stop": stop}, daemon=True)
        served.start()
        assert rig.robot_file_path is not None
        robots = sup.start(str(rig.robot_file_path), [e.robot for e in rig.endpoints],
                           child_args("transport", ["condition=ebe"], None, 0, duration,
                                      10.0), None)
        time.sleep(args.warmup)
        t0, c0 = time.monotonic(), [cpu_s(rp.proc.pid) for rp in robots]
        time.sleep(args.seconds)
        t1, c1 = time.monotonic(), [cpu_s(rp.proc.pid) for rp in robots]
        sup.supervise(robots, Console(stderr=True), live=False, title="")
        stop.set()
        served.join(10.0)
    shares = [100.0 * (b - a) / (t1 - t0) for a, b in zip(c0, c1, strict=True)]
    print(f"robot process CPU at 10 Hz (transport, condition=ebe; p2os, sicklms200, acts, "
          f"laserbeacon, zenohbus), {args.robots} robots, {args.seconds:g} s after "
          f"{args.warmup:g} s warm-up; load average {os.getloadavg()[0]:.1f}")
    for rp, share in zip(robots, shares, strict=True):
        ticks = (rp.summary or {}).get("ticks")
        print(f"  {rp.name}: {share:.1f} % of a core ({ticks} controller steps)")
    print(f"  mean {sum(shares) / len(shares):.1f} %  (target <= 5 %)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
