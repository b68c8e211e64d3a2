"""Processes that do not belong on the fleet bus, for the tests. Written from the envelope's
documented layout (docs/fleet.md), not from pshal's codec:

- ``nokey``: well-formed envelopes, tagged with a key that is not the fleet's;
- ``replay``: captures every envelope on the comms key expression and publishes it again,
  at once and ``--delay`` seconds later;
- ``random``: random bytes of random lengths.

    python rogue_process.py replay --connect tcp/127.0.0.1:7447 --duration 3
"""

from __future__ import annotations

import argparse
import hashlib
import hmac
import json
import random
import struct
import sys
import threading
import time

import zenoh

# magic, version, kind, sender u32, seq u64, time f64, x f64, y f64, yaw f64, length u16
HEADER = "<3sBBIQddddH"


def session(args: argparse.Namespace) -> zenoh.Session:
    config = zenoh.Config()
    config.insert_json5("mode", '"peer"')
    config.insert_json5("scouting/multicast/enabled", json.dumps(args.multicast))
    if args.connect:
        config.insert_json5("connect/endpoints", json.dumps(args.connect))
    return zenoh.open(config)


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("role", choices=("nokey", "replay", "random"))
    parser.add_argument("--connect", action="append", default=[])
    parser.add_argument("--multicast", action="store_true")
    parser.add_argument("--prefix", default="pshal/fleet")
    parser.add_argument("--duration", type=float, default=3.0)
    parser.add_argument("--delay", type=float, default=1.0)
    args = parser.parse_args()
    rng = random.Random(17)
    s = session(args)
    key = f"{args.prefix}/comms"
    pub = s.declare_publisher(key)
    ctl = s.declare_publisher(f"{args.prefix}/control")
    sent = 0
    captured: list[tuple[float, bytes]] = []
    lock = threading.Lock()

    def capture(sample: zenoh.Sample) -> None:
        with lock:
            captured.append((time.monotonic(), sample.payload.to_bytes()))

    sub = s.declare_subscriber(key, capture) if args.role == "replay" else None
    end = time.monotonic() + args.duration
    seq = time.time_ns() // 1000 + 10**9   # far ahead of any honest sender
    while time.monotonic() < end:
        if args.role == "nokey":
            seq += 1
            payload = b"forged"
            head = struct.pack(HEADER, b"PSF", 1, 0, 1, seq, time.time(), 0.0, 0.0, 0.0,
                               len(payload))
            body = head + payload
            pub.put(body + hmac.new(b"not the fleet key!!", body, hashlib.sha256).digest())
            stop = struct.pack(HEADER, b"PSF", 1, 1, 0xFFFFFFFF, seq, time.time(), 0.0, 0.0,
                               0.0, 0)
            ctl.put(stop + hmac.new(b"not the fleet key!!", stop, hashlib.sha256).digest())
            sent += 2
        elif args.role == "random":
            pub.put(bytes(rng.getrandbits(8) for _ in range(rng.randrange(0, 200))))
            sent += 1
        else:
            now = time.monotonic()
            with lock:
                due = [m for t, m in captured if now - t >= args.delay]
                fresh = [m for t, m in captured if now - t < args.delay]
                captured[:] = [(t, m) for t, m in captured if now - t < args.delay]
            for m in fresh[-3:]:
                pub.put(m)        # at once: the same sequence number again
                sent += 1
            for m in due:
                pub.put(m)        # later: outside the time window or seen before
                sent += 1
        time.sleep(0.05)
    if sub is not None:
        sub.undeclare()
    s.close()
    print(json.dumps({"role": args.role, "sent": sent}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
