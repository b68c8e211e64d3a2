"""A robot process on the fleet bus, for the tests: a ``zenohbus`` comms device over a fixed
pose estimate (what its odometry says), sending a numbered message every ``--every`` seconds
for ``--duration`` seconds, then printing one JSON line: what it received and its counts.

    python robot_process.py --id 1 --x 0 --y 0 --key-env FLEET_KEY --connect tcp/127.0.0.1:7447
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass

from pshal.drivers.zenohbus.driver import ZenohComms
from pshal.hal.clock import WallClock
from pshal.hal.config import ConfigNode
from pshal.hal.geometry import Pose2d


@dataclass(frozen=True)
class Odometry:
    pose: Pose2d
    timestamp: float


class FixedPose:
    """A position2d whose odometry reads one pose."""

    address = "position2d:0"

    def __init__(self, pose: Pose2d) -> None:
        self._sample = Odometry(pose, 0.0)

    def latest(self) -> Odometry:
        return self._sample


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--id", type=int, required=True)
    parser.add_argument("--x", type=float, default=0.0)
    parser.add_argument("--y", type=float, default=0.0)
    parser.add_argument("--key-env", required=True)
    parser.add_argument("--connect", action="append", default=[])
    parser.add_argument("--listen", action="append", default=[])
    parser.add_argument("--multicast", action="store_true")
    parser.add_argument("--prefix", default="pshal/fleet")
    parser.add_argument("--duration", type=float, default=3.0)
    parser.add_argument("--every", type=float, default=0.1)
    args = parser.parse_args()
    options = {"driver": "zenohbus", "id": args.id, "key_env": args.key_env,
               "connect": args.connect, "listen": args.listen, "multicast": args.multicast,
               "prefix": args.prefix}
    driver = ZenohComms("comms:0", ConfigNode(options, "<robot_process>", ("comms:0",)),
                        {"position2d:0": FixedPose(Pose2d(args.x, args.y, 0.0))}, WallClock())
    driver.configure()
    received: list[list[object]] = []
    try:
        end = time.monotonic() + args.duration
        n = 0
        while time.monotonic() < end:
            driver.device.send(f"{args.id}:{n}".encode())
            n += 1
            time.sleep(args.every)
            received.extend([m.sender, m.payload.decode(errors="replace")]
                            for m in driver.device.receive())
    finally:
        driver.close()
    print(json.dumps({"id": args.id, "sent": n, "received": received,
                      "counts": driver.counts()}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
