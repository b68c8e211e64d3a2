"""How fast a log replays: messages per second through ``ReplayBackend`` (every sample decoded
and served, every command read), and through the bare ``mcap`` reader for scale.

    python benchmarks/bench_replay.py                 # a 60 s seeded recording, best of 3
    python benchmarks/bench_replay.py --log run.mcap

CPU time of the process (``time.process_time``), best of ``--repeats``.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path
from tempfile import TemporaryDirectory

from mcap.reader import make_reader

from pshal.drivers.replay import ReplayBackend


def replay_rate(path: Path, repeats: int) -> tuple[int, float, float]:
    """(messages, messages/s through the bare reader, messages/s through ReplayBackend)."""
    raw = replayed = float("inf")
    total = 0
    for _ in range(repeats):
        with open(path, "rb") as f:
            start = time.process_time()
            total = sum(1 for _ in make_reader(f).iter_messages(log_time_order=False))
            raw = min(raw, time.process_time() - start)
        backend = ReplayBackend(path)
        start = time.process_time()
        backend.configure()
        while not backend.finished:
            backend.step()
        backend.drain()
        replayed = min(replayed, time.process_time() - start)
        backend.close()
    return total, total / raw, total / replayed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--log", type=Path, default=None)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    with TemporaryDirectory() as tmp:
        log = args.log
        if log is None:
            log = Path(tmp) / "run.mcap"
            subprocess.run([sys.executable, "-m", "pshal", "run", "--duration", "60", "--seed",
                            "3", "--record", str(log), "--no-progress"], check=True,
                           capture_output=True)
        total, raw, replayed = replay_rate(log, args.repeats)
        print(f"== replay of {log.name}: {total} messages, best of {args.repeats} ==")
        print(f"mcap reader, undecoded   {raw:10.0f} messages/s")
        print(f"ReplayBackend, decoded   {replayed:10.0f} messages/s")


if __name__ == "__main__":
    main()
