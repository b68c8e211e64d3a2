"""What recording to MCAP costs, how fast a log replays, and how big logs get.

    python benchmarks/bench_mcap.py                  # everything, a few minutes
    python benchmarks/bench_mcap.py --ticks 600 --repeats 5
    python benchmarks/bench_mcap.py --quick          # part 1 only: default mode, wander, transport

1. **Recording overhead.** The paper's world with five robots, their lasers set to 361 beams at
   10 Hz (one scan per 100 ms tick). For each recording mode the same world runs twice side by
   side in one process, without and with recording, alternating blocks of 20 ticks so both see
   the same machine load; the median of ``--repeats`` pairs is reported. Controllers:
   ``wander`` (reads the laser only), ``reads-all`` (wander plus reading every device each
   tick, the worst case for record-on-read) and the paper's ``transport`` (the realistic load).
   Reported: CPU ms per tick of the simulating process without → with recording (all its
   threads, ``time.process_time``), the CPU and wall-time overhead (medians, and each pair's,
   to show the spread), the added CPU µs per robot and tick, and the CPU the writer process
   spent per tick on the other core (0 for the inline writer). Modes: the default
   (``writer="process"`` with the simulator's recording frames: every sample logged, devices
   not wrapped), the same without views and with a view of every sample, the writer process
   with wrapped devices (the path of any other backend: samples logged on read), and the
   in-process writer (the old default).
   The pairs share the writer process's work out between the two runs' blocks (it catches up
   while the unrecorded run steps), so they measure what recording costs the simulating
   process, not whether the writer keeps up. **Standalone runs** measure that: the same
   world run on its own, unrecorded and recorded in turn (``--standalone-ticks`` each,
   ``--repeats`` pairs): wall time of the ticks (once the writer is ``MAX_LAG_S`` behind,
   the simulation waits for it, so a writer that needs more CPU per tick than the
   simulation sets the pace) and, apart, the closing (the writer finishing that backlog).
2. **Encoders.** µs per laser scan for the candidate encodings of the exact channel and of
   the Foxglove LaserScan (stdlib json, orjson, binary struct).
3. **Replay speed.** Messages per second through ``ReplayBackend`` (decode and serve every
   pshal sample) and through the bare ``mcap`` reader, on two of the logs of part 1.
4. **File size** per robot-hour, extrapolated from the measured runs.

The machine is shared and noisy: quote the ratios of one run, not absolute times.
"""

from __future__ import annotations

import argparse
import base64
import json
import logging
import time
import timeit
from collections.abc import Callable
from pathlib import Path
from tempfile import TemporaryDirectory
from typing import Any

import numpy as np
import orjson
import structlog
from mcap.reader import make_reader

from pshal.controllers.transport import make_transport
from pshal.controllers.wander import make_wander
from pshal.drivers.replay import ReplayBackend
from pshal.hal import logschema as ls
from pshal.hal.config import parse_yaml
from pshal.hal.controller import robot_rngs
from pshal.hal.interfaces import LaserData
from pshal.hal.recorder import record_backend
from pshal.sim_backend.world import SimBackend
from pshal.sim_backend.worldfile import default_world_path

BEAMS = 361

DEFAULT = "default: process, frames, views 1 Hz"
MODES: dict[str, dict[str, Any] | None] = {
    "off": None,
    DEFAULT: {},
    "process, frames, no views": {"foxglove": False},
    "process, frames, views every tick": {"foxglove_hz": None},
    "process, wrapped (on read), views 1 Hz": {"frames": False},
    "inline, on read, views 1 Hz (old default)": {"writer": "inline"},
    "inline, on read, no views": {"writer": "inline", "foxglove": False},
    "inline, complete, views every tick": {"writer": "inline", "complete": True,
                                           "foxglove_hz": None},
}


def world(seed: int) -> SimBackend:
    text = Path(default_world_path()).read_text()
    text = text.replace("samples: 180", f"samples: {BEAMS}")
    return SimBackend.from_config(parse_yaml(text, "default.yaml (361 beams)"), seed=seed)


class ReadsAll:
    """wander, plus reading every device each tick as a richer controller would."""

    def __init__(self, robot: Any, rng: np.random.Generator) -> None:
        self.inner = make_wander(robot, rng, {})
        self.devices = [robot.device(a) for a in robot.addresses if not a.startswith("comms")]
        self.comms = robot.comms()

    def step(self, now: float) -> None:
        for device in self.devices:
            device.latest()
        self.comms.receive()
        self.inner.step(now)


def build(mode: dict[str, Any] | None, controller: str, path: Path) -> tuple[Any, list[Any]]:
    backend: Any = world(seed=1)
    if mode is not None:
        backend, _ = record_backend(backend, path, {"seed": 1, "controller": controller},
                                    **mode)
    rngs = robot_rngs(1, len(backend.robots))
    if controller == "wander":
        controllers: list[Any] = [make_wander(r, g, {})
                                  for r, g in zip(backend.robots, rngs, strict=True)]
    elif controller == "transport":
        options = {"beacons": [{"name": b.name, "id": b.id, "x": b.x, "y": b.y}
                               for b in backend.beacons]}
        controllers = [make_transport(r, g, options)
                       for r, g in zip(backend.robots, rngs, strict=True)]
    else:
        controllers = [ReadsAll(r, g) for r, g in zip(backend.robots, rngs, strict=True)]
    backend.configure()
    backend.activate()
    for _ in range(5):                       # warm-up
        step(backend, controllers)
    return backend, controllers


def step(backend: Any, controllers: list[Any]) -> None:
    backend.step()
    now = backend.clock.now()
    for c in controllers:
        c.step(now)


def paired(mode: dict[str, Any], controller: str, ticks: int, path: Path, block: int = 20
           ) -> tuple[float, float, float, float, int, float]:
    """Run the same world with and without recording side by side, alternating blocks of
    ``block`` ticks, so both see the same machine load. Returns CPU s/tick (plain, recorded;
    the simulating process's, all its threads, the recording's last hand-over included),
    wall s/tick (plain, recorded), the log's size and the writer process's CPU s/tick (0
    inline)."""
    runs = [build(None, controller, path), build(mode, controller, path)]
    recorder = runs[1][0].recorder
    cpu, wall = [0.0, 0.0], [0.0, 0.0]
    for _ in range(ticks // block):
        for i, (backend, controllers) in enumerate(runs):
            c0, w0 = time.process_time(), time.perf_counter()
            for _ in range(block):
                step(backend, controllers)
            cpu[i] += time.process_time() - c0
            wall[i] += time.perf_counter() - w0
    # What the recording still holds is handed over too (frames are encoded at the hand-over):
    # part of the recorded run's cost, though the run is over.
    c0, w0 = time.process_time(), time.perf_counter()
    recorder.drain()
    cpu[1] += time.process_time() - c0
    wall[1] += time.perf_counter() - w0
    for backend, _ in runs:
        backend.deactivate()
        backend.close()
    n = (ticks // block) * block
    writer = (recorder.writer_cpu_s or 0.0) / (n + 5)
    return cpu[0] / n, cpu[1] / n, wall[0] / n, wall[1] / n, path.stat().st_size, writer


def bench_recording(ticks: int, repeats: int, tmp: Path,
                    controllers: tuple[str, ...] = ("wander", "reads-all", "transport"),
                    only_default: bool = False) -> dict[str, Path]:
    logs: dict[str, Path] = {}
    for controller in controllers:
        print(f"\n== recording, 5 robots, {BEAMS}-beam scans at 10 Hz, controller {controller}, "
              f"{ticks} ticks, paired with an unrecorded run, median of {repeats} ==")
        print(f"{'mode':42s} {'CPU ms/tick':>16s} {'+CPU':>6s} {'+wall':>6s}"
              f" {'µs/robot-tick':>13s} {'writer ms/tick':>14s} {'MB/robot-hour':>13s}"
              f"  {'+CPU, +wall of each pair':s}")
        for name, mode in MODES.items():
            if mode is None or (only_default and name != DEFAULT):
                continue
            results = []
            for r in range(repeats):
                path = tmp / f"{controller}-{len(logs)}-{r}.mcap"
                results.append(paired(mode, controller, ticks, path))
                if r < repeats - 1:
                    path.unlink()
            logs[f"{controller}: {name}"] = path
            cpu_ratios = [rc / pc - 1 for pc, rc, *_ in results]
            wall_ratios = [rw / pw - 1 for _, _, pw, rw, *_ in results]
            over_cpu = sorted(cpu_ratios)[repeats // 2]
            over_wall = sorted(wall_ratios)[repeats // 2]
            pairs = " ".join(f"{c * 100:.0f}/{w * 100:.0f}%"
                             for c, w in zip(cpu_ratios, wall_ratios, strict=True))
            writer = sorted(r[5] for r in results)[repeats // 2]
            plain = sorted(pc for pc, *_ in results)[repeats // 2]
            rec = sorted(rc for _, rc, *_ in results)[repeats // 2]
            per_robot = sorted((rc - pc) / 5 for pc, rc, *_ in results)[repeats // 2]
            size = results[-1][4]
            robot_hours = 5 * ticks * 0.1 / 3600.0
            print(f"{name:42s} {plain * 1e3:7.3f} → {rec * 1e3:6.3f} {over_cpu * 100:5.0f}% "
                  f"{over_wall * 100:5.0f}% {per_robot * 1e6:13.1f} {writer * 1e3:14.3f} "
                  f"{size / 1e6 / robot_hours:13.1f}  {pairs}")
    return logs


def standalone(controller: str, ticks: int, path: Path, recorded: bool
               ) -> tuple[float, float, float, float]:
    """One run on its own: wall and CPU s/tick of the simulating process's ticks, the
    writer process's CPU s/tick (0 unrecorded, its whole life) and the closing's wall s."""
    backend, controllers = build({} if recorded else None, controller, path)
    w0, c0 = time.perf_counter(), time.process_time()
    for _ in range(ticks):
        step(backend, controllers)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    w1 = time.perf_counter()
    backend.deactivate()
    backend.close()
    closing = time.perf_counter() - w1
    writer = (backend.recorder.writer_cpu_s or 0.0) if recorded else 0.0
    return wall / ticks, cpu / ticks, writer / ticks, closing


def bench_standalone(ticks: int, repeats: int, tmp: Path,
                     controllers: tuple[str, ...] = ("wander", "transport")) -> None:
    print(f"\n== standalone runs, default mode: {ticks} ticks unrecorded, then recorded, "
          f"{repeats} pairs, medians ==")
    print(f"{'controller':12s} {'wall ms/tick':>16s} {'+wall':>6s} {'+CPU':>6s}"
          f" {'writer ms/tick':>14s} {'closing s':>9s}  {'+wall of each pair'}")
    for controller in controllers:
        pairs = []
        for r in range(repeats):
            path = tmp / f"standalone-{controller}-{r}.mcap"
            pairs.append((standalone(controller, ticks, path, False),
                          standalone(controller, ticks, path, True)))
            path.unlink()
        walls = sorted(rec[0] / plain[0] - 1 for plain, rec in pairs)
        cpus = sorted(rec[1] / plain[1] - 1 for plain, rec in pairs)
        plain_wall = sorted(plain[0] for plain, _ in pairs)[repeats // 2]
        rec_wall = sorted(rec[0] for _, rec in pairs)[repeats // 2]
        writer = sorted(rec[2] for _, rec in pairs)[repeats // 2]
        closing = sorted(rec[3] for _, rec in pairs)[repeats // 2]
        each = " ".join(f"{rec[0] / plain[0] - 1:+.0%}" for plain, rec in pairs)
        print(f"{controller:12s} {plain_wall * 1e3:7.3f} → {rec_wall * 1e3:6.3f} "
              f"{walls[repeats // 2] * 100:5.0f}% {cpus[repeats // 2] * 100:5.0f}% "
              f"{writer * 1e3:14.3f} {closing:9.2f}  {each}")


def bench_encoders() -> None:
    rng = np.random.default_rng(0)
    ranges = (rng.random(BEAMS) * 8).astype(np.float32)
    scan = LaserData(1.0, -1.5707963, 1.5707963, np.pi / (BEAMS - 1), 8.0, ranges,
                     np.zeros(BEAMS, np.uint8), 7)
    def as_dict() -> dict[str, Any]:   # the JSON alternative: arrays as base64
        return {"t": scan.timestamp, "min_angle": scan.min_angle, "max_angle": scan.max_angle,
                "resolution": scan.resolution, "max_range": scan.max_range, "id": scan.id,
                "ranges": base64.b64encode(scan.ranges.tobytes()).decode(),
                "intensity": base64.b64encode(scan.intensity.tobytes()).decode()}

    def exact_json() -> bytes:
        return json.dumps(as_dict()).encode()

    def exact_orjson() -> bytes:
        return orjson.dumps(as_dict())

    def exact_binary() -> bytes:
        return ls.encode_laser(scan)

    def fox_json() -> bytes:
        msg = ls.fox_laser_scan(scan, 10**9, "r0/base_link", ls.Pose2d())
        msg["ranges"], msg["intensities"] = ranges.tolist(), scan.intensity.tolist()
        return json.dumps(msg).encode()

    def fox_orjson() -> bytes:
        return ls.dumps(ls.fox_laser_scan(scan, 10**9, "r0/base_link", ls.Pose2d()))

    print(f"\n== encoding one {BEAMS}-beam scan ==")
    cases: list[tuple[str, Callable[[], bytes]]] = [
        ("exact, json + base64 arrays", exact_json),
        ("exact, orjson + base64 arrays", exact_orjson),
        ("exact, binary struct (used)", exact_binary),
        ("foxglove.LaserScan, json", fox_json),
        ("foxglove.LaserScan, orjson (used)", fox_orjson),
    ]
    for name, fn in cases:
        n = 3000
        us = min(timeit.repeat(fn, number=n, repeat=3)) / n * 1e6
        print(f"{name:40s} {us:7.2f} µs  {len(fn()):6d} bytes")


def bench_replay(path: Path, repeats: int = 3) -> None:
    """Best of ``repeats`` (CPU time): the bare mcap reader, and a ReplayBackend stepping
    through the whole log (decoding every pshal sample and command it serves)."""
    raw_s = replay_s = 1e9
    total = ticks = 0
    for _ in range(repeats):
        with open(path, "rb") as f:
            reader = make_reader(f)
            start = time.process_time()
            total = sum(1 for _ in reader.iter_messages(log_time_order=False))
            raw_s = min(raw_s, time.process_time() - start)
        backend = ReplayBackend(path)
        start = time.process_time()
        backend.configure()
        while not backend.finished:
            backend.step()
        replay_s = min(replay_s, time.process_time() - start)
        ticks = backend.ticks
        backend.close()
    print(f"\n== replay of {path.name}: {total} messages, {ticks} ticks, best of {repeats} ==")
    print(f"mcap.reader, undecoded       {total / raw_s:10.0f} messages/s")
    print(f"ReplayBackend, decoded       {total / replay_s:10.0f} messages/s "
          f"({ticks / replay_s:.0f} ticks/s)")


def main() -> None:
    structlog.configure(wrapper_class=structlog.make_filtering_bound_logger(logging.INFO))
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--ticks", type=int, default=400)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--standalone-ticks", type=int, default=6000)
    parser.add_argument("--quick", action="store_true",
                        help="only the default mode, wander and transport (paired and "
                             "standalone), no other parts")
    args = parser.parse_args()
    if args.quick:
        with TemporaryDirectory() as tmp:
            bench_recording(args.ticks, args.repeats, Path(tmp), ("wander", "transport"),
                            only_default=True)
            bench_standalone(args.standalone_ticks, args.repeats, Path(tmp))
        return
    bench_encoders()
    with TemporaryDirectory() as tmp:
        logs = bench_recording(args.ticks, args.repeats, Path(tmp))
        bench_standalone(args.standalone_ticks, args.repeats, Path(tmp))
        bench_replay(logs["reads-all: process, frames, views every tick"])
        bench_replay(logs[f"transport: {DEFAULT}"])


if __name__ == "__main__":
    main()
