"""foxglove-sdk's Rust MCAP writer against pshal's own (``hal/mcapwrite.py``) on the same
messages: CPU time per message, file size, and whether the file keeps what a replay needs.

    pip install foxglove-sdk                       # not a pshal dependency
    python benchmarks/bench_foxglove_sdk.py        # a 60 s seeded recording, best of 3
    python benchmarks/bench_foxglove_sdk.py --log run.mcap

The messages are those of a real recording (``pshal run --duration 60 --seed 3 --record``
by default): every channel, schema, payload, log and publish time, read back with the
``mcap`` library first, so both writers get exactly the same calls' worth of input and
neither reads or encodes anything. Each writer is timed (process CPU, all threads: the
Rust writer compresses on threads of its own) writing them all into a fresh file with zstd
chunks of 1 MiB, then the file is read back with the ``mcap`` library and compared message
by message: topic, log time, publish time, data.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path
from tempfile import TemporaryDirectory
from typing import Any

from mcap.reader import make_reader

Message = tuple[str, str, str, bytes, str, dict[str, str], int, int, bytes]


def messages_of(path: Path) -> list[Message]:
    """(topic, schema name, schema encoding, schema data, message encoding, channel metadata,
    log ns, publish ns, data) of every message, in log-time order."""
    out = []
    with open(path, "rb") as f:
        for schema, channel, m in make_reader(f).iter_messages():
            assert schema is not None
            out.append((channel.topic, schema.name, schema.encoding, schema.data,
                        channel.message_encoding, dict(channel.metadata), m.log_time,
                        m.publish_time, m.data))
    return out


def write_pshal(path: Path, messages: list[Message], level: int) -> None:
    from pshal.hal.mcapwrite import FastWriter

    with open(path, "wb") as f:
        w = FastWriter(f, profile="pshal", library="bench", chunk_size=1 << 20,
                       zstd_level=level, background=False)
        schemas: dict[str, int] = {}
        channels: dict[str, int] = {}
        for topic, name, enc, data, menc, meta, log_ns, pub_ns, payload in messages:
            channel = channels.get(topic)
            if channel is None:
                if name not in schemas:
                    schemas[name] = w.register_schema(name, enc, data)
                channel = channels[topic] = w.register_channel(topic, menc, schemas[name], meta)
            w.add_message(channel, log_ns, payload, pub_ns)
        w.finish()


def write_foxglove(path: Path, messages: list[Message], level: int) -> None:
    import foxglove
    from foxglove.mcap import MCAPCompression, MCAPWriteOptions

    context = foxglove.Context()
    # its levels are unsigned: zstd's fast (negative) levels are out of reach
    options = MCAPWriteOptions(compression=MCAPCompression.Zstd, profile="pshal",
                               chunk_size=1 << 20, compression_level=max(level, 1))
    writer = foxglove.open_mcap(str(path), allow_overwrite=True, context=context,
                                writer_options=options)
    channels: dict[str, Any] = {}
    for topic, name, enc, data, menc, meta, log_ns, _pub_ns, payload in messages:
        channel = channels.get(topic)
        if channel is None:
            channel = channels[topic] = foxglove.Channel(
                topic, schema=foxglove.Schema(name=name, encoding=enc, data=data),
                message_encoding=menc, context=context, metadata=meta)
        channel.log(payload, log_time=log_ns)       # no publish time in its API
    writer.close()


def timed(write: Any, path: Path, messages: list[Message], level: int, repeats: int
          ) -> float:
    best = float("inf")
    for _ in range(repeats):
        path.unlink(missing_ok=True)
        start = time.process_time()
        write(path, messages, level)
        best = min(best, time.process_time() - start)
    return best


def kept(path: Path, messages: list[Message]) -> tuple[bool, bool]:
    """(topics, log times and data all kept; publish times kept too)."""
    back = messages_of(path)
    same = len(back) == len(messages) and all(
        (a[0], a[6], a[8]) == (b[0], b[6], b[8]) for a, b in zip(back, messages, strict=True))
    return same, same and all(a[7] == b[7] for a, b in zip(back, messages, strict=True))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--log", type=Path, default=None,
                        help="a pshal log to take the messages from (default: record one)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--level", type=int, default=-5,
                        help="pshal's zstd level (default -5, its own); the SDK takes no "
                             "negative level: it gets 1, and pshal is timed at 1 as well")
    args = parser.parse_args()
    try:
        import foxglove  # noqa: F401
    except ImportError:
        raise SystemExit("this benchmark needs foxglove-sdk: pip install foxglove-sdk") from None
    with TemporaryDirectory() as tmp:
        log = args.log
        if log is None:
            log = Path(tmp) / "run.mcap"
            subprocess.run([sys.executable, "-m", "pshal", "run", "--duration", "60", "--seed",
                            "3", "--record", str(log), "--no-progress"], check=True,
                           capture_output=True)
        messages = messages_of(log)
        total = sum(len(m[8]) for m in messages)
        print(f"== {len(messages)} messages ({total / 1e6:.1f} MB of payload) of {log.name}, "
              f"zstd level {args.level}, 1 MiB chunks, best of {args.repeats} ==")
        results = {}
        for name, write, level in (("pshal FastWriter", write_pshal, args.level),
                                   ("pshal FastWriter, zstd 1", write_pshal, 1),
                                   ("foxglove-sdk MCAPWriter", write_foxglove, 1)):
            out = Path(tmp) / f"{name.split()[0]}.mcap"
            cpu = timed(write, out, messages, level, args.repeats)
            same, publish = kept(out, messages)
            results[name] = cpu
            print(f"{name:26s} {cpu / len(messages) * 1e6:6.2f} µs CPU per message, "
                  f"{out.stat().st_size / 1e6:6.2f} MB; messages kept: {same}; "
                  f"publish times kept: {publish}")
        for other in ("pshal FastWriter", "pshal FastWriter, zstd 1"):
            ratio = results["foxglove-sdk MCAPWriter"] / results[other]
            print(f"foxglove-sdk / {other}: {ratio:.2f} × the CPU")


if __name__ == "__main__":
    main()
