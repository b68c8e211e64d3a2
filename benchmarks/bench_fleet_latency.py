"""Comms latency over the fleet bus: N robot processes on this computer, each a Zenoh
session sending one authenticated envelope every 1/RATE s (the transport task's rate) and
timing every envelope it accepts from the others, from the sender's wall time in the
envelope to the moment the receiver has verified it (encode + HMAC, Zenoh, decode + HMAC +
replay check). All robots stand within the 2 m radius, so each message reaches N-1 robots.

    python benchmarks/bench_fleet_latency.py                 # 9 robots × 10 Hz, 20 s
    python benchmarks/bench_fleet_latency.py --robots 9 --rate 10 --seconds 20 --multicast

Prints the deliveries, p50, p90, p99 and max in ms (target: p99 ≤ 20 ms at 9 × 10 Hz).
"""

from __future__ import annotations

import argparse
import json
import os
import secrets
import socket
import subprocess
import sys
import time

import numpy as np

KEY_ENV = "PSHAL_BENCH_FLEET_KEY"


def robot(robot_id: int, seconds: float, rate_hz: float, connect: list[str],
          listen: list[str], multicast: bool, prefix: str) -> None:
    from pshal.drivers.zenohbus.bus import FleetBus, load_key
    from pshal.drivers.zenohbus.envelope import Envelope, Kind
    from pshal.hal.geometry import Pose2d
    from pshal.hal.robotfile import BusSettings

    settings = BusSettings(key_file=None, key_env=KEY_ENV, connect=tuple(connect),
                           listen=tuple(listen), multicast=multicast)
    latencies: list[float] = []

    def heard(env: Envelope, received_s: float) -> None:
        if env.kind is Kind.COMMS:
            latencies.append(received_s - env.time_s)

    bus = FleetBus(settings, load_key(settings, "bench"), robot_id, on_envelope=heard,
                   prefix=prefix)
    bus.open()
    pose = Pose2d(0.1 * robot_id, 0.0, 0.0)
    time.sleep(1.0)                       # every session up before the timed part
    latencies.clear()
    period = 1.0 / rate_hz
    start = time.monotonic() + (robot_id % 10) * period / 10   # senders spread over a period
    n = 0
    while time.monotonic() < start + seconds:
        bus.publish(Kind.COMMS, pose, bytes(64))
        n += 1
        time.sleep(max(0.0, start + n * period - time.monotonic()))
    time.sleep(0.5)
    bus.close()
    print(json.dumps({"id": robot_id, "sent": n, "latencies": latencies}))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--robots", type=int, default=9)
    parser.add_argument("--rate", type=float, default=10.0)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--multicast", action="store_true",
                        help="multicast scouting instead of explicit endpoints")
    parser.add_argument("--child", type=int, default=None, help=argparse.SUPPRESS)
    parser.add_argument("--connect", action="append", default=[], help=argparse.SUPPRESS)
    parser.add_argument("--listen", action="append", default=[], help=argparse.SUPPRESS)
    parser.add_argument("--prefix", default="pshal/bench", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child is not None:
        robot(args.child, args.seconds, args.rate, args.connect, args.listen, args.multicast,
              args.prefix)
        return 0
    env = {**os.environ, KEY_ENV: secrets.token_hex(32)}
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    prefix = f"pshal/bench/{secrets.token_hex(4)}"
    procs = []
    for i in range(args.robots):
        where = (["--multicast"] if args.multicast else
                 ["--listen", f"tcp/127.0.0.1:{port}"] if i == 0 else
                 ["--connect", f"tcp/127.0.0.1:{port}"])
        procs.append(subprocess.Popen(
            [sys.executable, __file__, "--child", str(i), "--seconds", str(args.seconds),
             "--rate", str(args.rate), "--prefix", prefix, *where],
            env=env, stdout=subprocess.PIPE, text=True))
    results = [json.loads(p.communicate()[0].strip().splitlines()[-1]) for p in procs]
    lat = np.array([x for r in results for x in r["latencies"]]) * 1000.0
    sent = sum(r["sent"] for r in results)
    expected = sent * (args.robots - 1)
    how = "multicast scouting" if args.multicast else "explicit endpoints"
    print(f"fleet bus latency: {args.robots} robot processes × {args.rate:g} Hz, "
          f"{args.seconds:g} s, {how}, 64-byte payloads")
    print(f"  sent {sent}, deliveries {lat.size} of {expected} expected "
          f"({100.0 * lat.size / max(expected, 1):.1f} %)")
    if lat.size:
        p50, p90, p99 = np.percentile(lat, [50, 90, 99])
        print(f"  latency ms: p50 {p50:.2f}  p90 {p90:.2f}  p99 {p99:.2f}  "
              f"max {lat.max():.2f}  (target p99 <= 20)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
