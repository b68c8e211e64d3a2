"""What the log writer process spends per tick on the simulator's recording frames.

    python benchmarks/bench_writer.py                 # 2000 ticks, best of 5

The paper's world with five robots and 361-beam lasers runs once; its packed recording frames
are kept. Then the writer's frame sink (``hal.logwriter.FrameSink``, what the writer process
runs for each tick) writes them into an in-process log, alone: decoding, the exact sample
messages, the Foxglove views at 1 Hz, chunking and zstd. Reported: CPU µs per tick (best of
``--repeats`` passes over the frames), the part of it spent closing chunks (zstd most of it),
the raw bytes per tick, and a digest of the log's messages (to check that a change to the
writer writes the same log). To compare two versions, run this in each tree (one process per
tree: the writer's modules import each other lazily, so two trees do not mix in one).

In a standalone recorded run the simulation and the writer each have one of the machine's
two cores: a writer slower per tick than the simulation sets the run's pace
(``bench_mcap.py`` part 1, standalone runs).
"""

from __future__ import annotations

import argparse
import hashlib
import logging
import time
from pathlib import Path
from tempfile import TemporaryDirectory
from typing import Any

import numpy as np
import structlog
from mcap.reader import make_reader

BEAMS = 361


def frames(ticks: int) -> tuple[dict[str, Any], list[bytes], list[str]]:
    """The layout, ``ticks`` packed frames and the robots' names of a seeded run."""
    from pshal.hal.config import parse_yaml
    from pshal.sim_backend.world import SimBackend
    from pshal.sim_backend.worldfile import default_world_path

    text = Path(default_world_path()).read_text().replace("samples: 180", f"samples: {BEAMS}")
    sim = SimBackend.from_config(parse_yaml(text, "default.yaml (361 beams)"), seed=1)
    sim.configure()
    sim.activate()
    layout = sim.recording_layout()
    rng = np.random.default_rng(1)
    out = []
    for _ in range(ticks):
        for robot in sim.robots:
            robot.position2d().set_cmd_vel(rng.uniform(-0.1, 0.4), rng.uniform(-0.8, 0.8))
        sim.step()
        frame = sim.recording_frame()
        assert frame is not None
        out.append(bytes(frame))
    names = [r.name for r in sim.robots]
    sim.close()
    return layout, out, names


def write_log(path: Path, layout: dict[str, Any], packed: list[bytes], names: list[str],
              views_hz: float = 1.0, zstd_level: int = -5) -> tuple[float, float, int]:
    """Write every frame through the frame sink into ``path``: CPU s per tick in all and in
    closing chunks, and the chunks' raw bytes."""
    from pshal.hal import logschema as ls
    from pshal.hal import logwriter as lw
    from pshal.hal.frames import FRAME_INTERFACES
    from pshal.hal.views import Views
    from pshal.sim_backend.frame import PACKED_HEAD

    rec = lw.DirectWriter(path, {"seed": 1}, foxglove=views_hz > 0,
                          foxglove_hz=views_hz if views_hz > 0 else None,
                          zstd_level=zstd_level, overwrite=True)   # each repeat: the same file
    devices: dict[int, tuple[str, str, dict[str, str], Any, str, str]] = {}
    keys: list[dict[str, int]] = []
    key = 0
    for name in names:
        views = Views(rec, name, {"laser:0": ls.Pose2d(0.16, 0.0, 0.0)})
        robot_keys = {}
        for interface in FRAME_INTERFACES:
            key += 1
            address = f"{interface}:0"
            devices[key] = (ls.sample_topic(name, address), ls.SAMPLE_SCHEMAS[interface],
                            {"robot": name, "address": address}, views, interface, address)
            robot_keys[interface] = key
        keys.append(robot_keys)
    sink = lw.FrameSink(rec, layout, keys, devices)
    writer = rec.sink.writer
    finish = writer._finish_chunk
    chunk_s = [0.0]
    raw = [0]

    def timed_finish() -> None:
        raw[0] += writer._size
        c0 = time.process_time()
        finish()
        chunk_s[0] += time.process_time() - c0

    writer._finish_chunk = timed_finish  # type: ignore[method-assign]
    start = time.process_time()
    for data in packed:
        t = PACKED_HEAD.unpack_from(data)[1]
        sink.write(data, ls.to_ns(t))
    writer.flush()
    total = time.process_time() - start
    rec.close()
    return total / len(packed), chunk_s[0] / len(packed), raw[0]


def digest(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(log_time_order=False):
            h.update(channel.topic.encode())
            h.update(message.log_time.to_bytes(8, "little"))
            h.update(message.data)
    return h.hexdigest()


def main() -> None:
    structlog.configure(wrapper_class=structlog.make_filtering_bound_logger(logging.INFO))
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--ticks", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--views-hz", type=float, default=1.0,
                        help="0: no views (default: the recorder's, 1 Hz)")
    parser.add_argument("--zstd-level", type=int, default=-5,
                        help="default: the recorder's, -5")
    args = parser.parse_args()
    layout, packed, names = frames(args.ticks)
    best = (1e9, 0.0, 0)
    with TemporaryDirectory() as tmp:
        path = Path(tmp) / "sink.mcap"
        for _ in range(args.repeats):
            result = write_log(path, layout, packed, names, args.views_hz, args.zstd_level)
            best = min(best, result)
        sha = digest(path)
        size = path.stat().st_size
    per_tick, chunks, raw = best
    print(f"== the writer's frame sink, 5 robots, {BEAMS} beams, views {args.views_hz:g} Hz, "
          f"zstd {args.zstd_level}, {args.ticks} ticks, best of {args.repeats} ==")
    print(f"{per_tick * 1e6:.1f} µs/tick CPU, of which closing chunks {chunks * 1e6:.1f}; "
          f"{raw / args.ticks / 1024:.1f} KB/tick before compression, "
          f"{size / (5 * args.ticks * 0.1 / 3600) / 1e6:.1f} MB/robot-hour; "
          f"messages {sha[:16]}")


if __name__ == "__main__":
    main()
