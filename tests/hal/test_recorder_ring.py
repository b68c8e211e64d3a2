"""The writer process's fast lane: recording frames through a shared-memory ring that never
overwrites what the writer has not consumed and never outlives the recording in /dev/shm, and
a frame sink that writes exactly what the frame's payloads and the Foxglove views would."""

from __future__ import annotations

import json
import math
import os
import struct
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader
from recorder_fakes import frame_payloads, pack_frame
from test_recorder_crash import ROOT, _finished, _kill, _start_recording

from pshal.hal import logschema as ls
from pshal.hal.errors import LogError
from pshal.hal.frames import FRAME_INTERFACES, Frame
from pshal.hal.geometry import Pose2d
from pshal.hal.logfile import open_log, scan
from pshal.hal.logwriter import (
    OP_TICK,
    RING_PREFIX,
    DirectWriter,
    FrameRing,
    FrameSink,
    WriterProcess,
)
from pshal.hal.recorder import Recorder, Views, record_backend

SHM = Path("/dev/shm")


def _segments(pid: int | None = None) -> list[str]:
    prefix = RING_PREFIX if pid is None else f"{RING_PREFIX}{pid}-"
    return sorted(p.name for p in SHM.glob(prefix + "*")) if SHM.is_dir() else []


def _consume(ring: FrameRing, upto: int) -> None:
    """What the writer does after a batch: store how far it has read."""
    assert ring._buf is not None
    struct.pack_into("<QQ", ring._buf, 0, upto, 0)


def test_the_ring_hands_out_positions_and_refuses_to_overwrite_unread_frames() -> None:
    ring = FrameRing(1000)
    try:
        assert ring.put(b"a" * 400) == 0
        assert ring.put(b"b" * 400) == 400
        assert ring.put(b"c" * 400) is None          # would overwrite the unread "a"s
        _consume(ring, 400)
        position = ring.put(b"c" * 400)               # not split: starts again at 0
        assert position == 1000
        assert ring._buf is not None
        start = FrameRing.HEADER + position % ring.capacity
        assert bytes(ring._buf[start:start + 400]) == b"c" * 400
        assert bytes(ring._buf[FrameRing.HEADER + 400:FrameRing.HEADER + 800]) == b"b" * 400
    finally:
        ring.close()


def test_a_frame_larger_than_the_ring_is_refused() -> None:
    ring = FrameRing(100)
    try:
        assert ring.put(bytes(101)) is None
    finally:
        ring.close()


@pytest.mark.skipif(not SHM.is_dir(), reason="no /dev/shm")
def test_the_ring_leaves_dev_shm_once_the_writer_has_it_and_is_closed(tmp_path: Path) -> None:
    recorder = Recorder(tmp_path / "log.mcap", {})
    try:
        assert recorder._proc is not None and recorder._proc.ring is not None
        assert recorder._proc.pid                      # waits until the writer is ready
        assert _segments(os.getpid()) == []            # unlinked, still mapped
        recorder.tick(0.1)
    finally:
        recorder.close()
    assert _segments(os.getpid()) == []


@pytest.mark.skipif(not SHM.is_dir(), reason="no /dev/shm")
@pytest.mark.parametrize("both", [False, True])
def test_a_killed_recording_leaves_no_shared_memory_behind(tmp_path: Path, both: bool) -> None:
    proc, writer_pid, log = _start_recording(tmp_path, "process")
    time.sleep(0.5)
    assert _segments(proc.pid) == []
    _kill(proc, *([writer_pid] if both else []))
    if not both:
        assert _finished(log)
    assert _segments(proc.pid) == []


STARTING = """
import sys, time
from pshal.hal.recorder import Recorder
if __name__ == "__main__":
    rec = Recorder(sys.argv[1], {"seed": 0})
    for k in range(50):                   # ticks while the writer is still starting
        rec.tick(0.1 * (k + 1))
    print("made", flush=True)
    time.sleep(60)
"""


@pytest.mark.skipif(not SHM.is_dir(), reason="no /dev/shm")
def test_a_recording_killed_while_its_writer_starts_leaves_nothing_broken(
        tmp_path: Path) -> None:
    script = tmp_path / "starting.py"
    script.write_text(STARTING)
    log = tmp_path / "starting.mcap"
    proc = subprocess.Popen([sys.executable, str(script), str(log)], cwd=ROOT,
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stdout.readline().split() == ["made"]
    _kill(proc)
    deadline = time.monotonic() + 10.0
    while _segments(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _segments(proc.pid) == []
    # The writer, if it had started, finishes the file (with what it was handed, if
    # anything); else the file stays empty.
    time.sleep(2.0)
    if not log.stat().st_size:
        with pytest.raises(LogError, match="empty file"):
            scan(log)
        return
    with open(log, "rb") as f:                 # finished: a summary, the run's metadata
        reader = make_reader(f)
        assert reader.get_summary() is not None
        assert ls.RUN_METADATA in {m.name for m in reader.iter_metadata()}
        ticks = [m.log_time for _, c, m in reader.iter_messages() if c.topic == ls.TICK_TOPIC]
    assert ticks == [ls.to_ns(0.1 * (k + 1)) for k in range(len(ticks))]   # none invented
    if not ticks:
        with pytest.raises(LogError, match="nothing recorded"):
            open_log(log)


# -- the frame sink -----------------------------------------------------------------------

LAYOUT = {"count": 2, "codec": "sim", "version": 3,
          "fiducial_upose": (0.0, 0.0, 0.0, 0.0, 0.0, 0.125),
          "laser": [(-1.5, 1.5, 1.0, 8.0), (-1.0, 1.0, 2.0, 5.0)],
          "blobfinder": [(80, 60), None]}
INTERFACES = FRAME_INTERFACES


def _frame(t: float, seq: int) -> Frame:
    """A frame of two robots as the simulator's codec gives it back (fiducial items at
    (x, y, 0, 0, 0, 0) with the layout's uncertainty)."""
    rng = np.random.default_rng(seq)
    truth = [(1.0 + t, -2.0, 0.25 * seq), (-3.5, 4.0 + t, math.pi - 0.1)]
    ranges = rng.random((2, 4)).astype("<f4")
    ranges[1, 2] = np.inf                            # drawn as 0 in the scan view
    pose = (0.5, 0.25, 0.0, 0.0, 0.0, 0.0)
    return Frame(seq, t, truth, [(0.1 * seq, 0.2, -0.3), (math.nan, 1.0, 2.0)],
                 [(0.1, 0.0, 0.2), (0.0, 0.0, 0.0)], [False, True],
                 ranges.tobytes(), bytes([0, 1, 0, 0, 2, 0, 0, 0]), 4, 7 + seq,
                 [[(0, 0xFF0000, 60, 10, 29, 6, 15, 27, 32, 3.5)], []],
                 [[(4, pose, LAYOUT["fiducial_upose"])], []])


def _devices(rec: Any) -> tuple[dict[int, tuple[Any, ...]], list[dict[str, int]]]:
    devices: dict[int, tuple[Any, ...]] = {}
    keys: list[dict[str, int]] = []
    for i in range(2):
        name = f"r{i}"
        views = Views(rec, name, {"laser:0": Pose2d(0.1, 0.0, 0.05 * i)})
        keys.append({})
        for interface in INTERFACES:
            if interface == "blobfinder" and i == 1:
                continue                             # a robot without that device
            key = len(devices) + 1
            address = f"{interface}:0"
            devices[key] = (ls.sample_topic(name, address), ls.SAMPLE_SCHEMAS[interface],
                            {"robot": name, "address": address}, views, interface, address)
            keys[i][interface] = key
    return devices, keys


def _reference(path: Path, frames: list[tuple[Frame, int | None]]) -> None:
    """Each payload of frame_payloads written as a sample, then its views (Views.write on
    the decoded sample), the way a recorder writes wrapped devices' samples."""
    rec = Recorder(path, {}, writer="inline", foxglove_hz=4.0)
    devices, keys = _devices(rec)
    last: dict[int, float] = {}
    due: dict[int, float] = {}
    assert rec.view_period_s is not None
    for frame, seen in frames:
        for i, interface, t, payload in frame_payloads(LAYOUT, frame):
            key = keys[i].get(interface)
            if key is None or last.get(key) == t:
                continue
            last[key] = t
            topic, schema, meta, views, _, address = devices[key]
            ns = ls.to_ns(t)
            at = ns if seen is None else seen
            rec.write(topic, schema, payload, ns, at, meta)
            if t >= due.get(key, -1.0):
                due[key] = t + rec.view_period_s * (1.0 - 1e-9)
                views.write(interface, address, topic, meta, ls.DECODERS[interface](payload),
                            ns, at)
    rec.close()


def _sunk(path: Path, frames: list[tuple[Frame, int | None]]) -> None:
    rec = DirectWriter(path, {}, foxglove_hz=4.0)     # what the writer process writes with
    devices, keys = _devices(rec)
    sink = FrameSink(rec, LAYOUT, keys, devices)
    for frame, seen in frames:
        sink.write(pack_frame(frame), seen)
    rec.close()


def _messages(path: Path) -> list[tuple[str, int, int, int, bytes]]:
    with open(path, "rb") as f:
        return [(c.topic, c.id, m.log_time, m.publish_time, m.data)
                for _, c, m in make_reader(f).iter_messages(log_time_order=False)]


def test_the_frame_sink_writes_the_payloads_and_views_in_the_same_order(
        tmp_path: Path) -> None:
    frames: list[tuple[Frame, int | None]] = [(_frame(0.0, 0), None)]
    for k in range(1, 8):
        frames.append((_frame(0.1 * k, k), round(0.1 * k * 1e9) + 5))
    frames.append((_frame(0.7, 7), 10**9))  # the same samples again: not rewritten
    _reference(tmp_path / "reference.mcap", frames)
    _sunk(tmp_path / "sunk.mcap", frames)
    reference = _messages(tmp_path / "reference.mcap")
    assert len({topic for topic, *_ in reference}) == 9 + 8    # samples; views and tf
    assert _messages(tmp_path / "sunk.mcap") == reference


# -- frames through the writer process --------------------------------------------------------

def _record_frames(path: Path, ticks: int) -> list[Frame]:
    """Record ``ticks`` frames as a simulator's recording backend does; returns them."""
    rec = Recorder(path, {}, foxglove=False)
    keys = [{interface: rec.device_key(ls.sample_topic(f"r{i}", f"{interface}:0"),
                                       ls.SAMPLE_SCHEMAS[interface],
                                       {"robot": f"r{i}", "address": f"{interface}:0"},
                                       f"r{i}", interface, f"{interface}:0", None)
             for interface in INTERFACES if not (interface == "blobfinder" and i == 1)}
            for i in range(2)]
    rec.frame_layout(LAYOUT, keys)
    frames = [_frame(0.1 * k, k) for k in range(ticks)]
    try:
        for frame in frames:
            rec.tick_packed(frame.t, memoryview(pack_frame(frame)), b"")
    finally:
        rec.close()
    return frames


def _laser_payloads(path: Path, robot: int) -> list[bytes]:
    with open(path, "rb") as f:
        return [m.data for _, _, m in make_reader(f).iter_messages(
            topics=[f"/r{robot}/laser:0"])]


@pytest.mark.parametrize("ring_frames", [0.0, 0.5, 2.5])
def test_every_frame_is_written_with_a_full_ring_a_small_one_or_none(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, ring_frames: float) -> None:
    """No ring, or one smaller than a frame: frames go over the pipe. A ring of two and a
    half frames fills at once, and the recording waits for the writer, never overwrites."""
    from pshal.hal import logwriter
    size = len(pack_frame(_frame(0.0, 0)))
    monkeypatch.setattr(logwriter, "RING_BYTES", int(ring_frames * size))
    waits: list[int] = []
    wait = logwriter.WriterProcess._wait

    def counted(self: logwriter.WriterProcess, ready: Any) -> None:
        waits.append(1)
        wait(self, ready)

    monkeypatch.setattr(logwriter.WriterProcess, "_wait", counted)
    frames = _record_frames(tmp_path / "log.mcap", ticks=40)
    expected = [payload for frame in frames
                for i, interface, _, payload in frame_payloads(LAYOUT, frame)
                if i == 1 and interface == "laser"]
    assert _laser_payloads(tmp_path / "log.mcap", 1) == expected
    assert (len(waits) > 0) == (ring_frames > 1)


def test_tick_times_given_as_numpy_scalars_are_logged_as_numbers(tmp_path: Path) -> None:
    """marshal would hand a numpy float over as its raw bytes, without complaint."""
    rec = Recorder(tmp_path / "log.mcap", {}, foxglove=False)
    rec.frame_layout(LAYOUT, [{}, {}])
    try:
        rec.tick(np.float64(0.25))
        rec.tick_packed(np.float64(0.5), memoryview(pack_frame(_frame(0.5, 5))), b"")
    finally:
        rec.close()
    with open(tmp_path / "log.mcap", "rb") as f:
        ticks = [m.data for _, _, m in make_reader(f).iter_messages(topics=[ls.TICK_TOPIC])]
    assert ticks == [b'{"t":0.25}', b'{"t":0.5}']


def test_the_recording_waits_for_a_writer_more_than_max_lag_behind(tmp_path: Path) -> None:
    """A writer that stops (here: SIGSTOP for 0.6 s) holds the recording back once what it
    has not read is MAX_LAG_S old, so a crash of both cannot lose more; nothing is lost."""
    import signal
    import threading

    from pshal.hal import logwriter
    rec = Recorder(tmp_path / "log.mcap", {}, foxglove=False)
    assert rec._proc is not None
    os.kill(rec._proc.pid, signal.SIGSTOP)
    resume = threading.Timer(0.6, os.kill, (rec._proc.pid, signal.SIGCONT))
    resume.start()
    ticks, longest, last = 0, 0.0, time.monotonic()
    try:
        while ticks < 150:
            rec.tick(0.01 * ticks)
            ticks += 1
            now = time.monotonic()
            longest, last = max(longest, now - last), now
            time.sleep(0.005)
    finally:
        resume.join()
        rec.close()
    assert max(0.1, 0.6 - logwriter.MAX_LAG_S - 0.15) < longest < 0.6
    with open(tmp_path / "log.mcap", "rb") as f:
        logged = sum(1 for _ in make_reader(f).iter_messages(topics=[ls.TICK_TOPIC]))
    assert logged == ticks


def test_a_command_after_the_log_is_closed_is_a_log_error(tmp_path: Path) -> None:
    from recorder_fakes import FakeWorld

    backend, rec = record_backend(FakeWorld(1), tmp_path / "log.mcap", {})
    backend.configure()
    backend.activate()
    position = backend.robots[0].position2d()
    backend.step()
    position.set_cmd_vel(0.1, 0.0)              # the hot path: straight into the batch
    rec.close()
    with pytest.raises(LogError, match="closed"):
        position.set_cmd_vel(0.2, 0.0)


def test_a_writer_that_cannot_start_says_why_at_the_first_hand_over(tmp_path: Path) -> None:
    # The writer starts in the background: constructing returns at once, frames may go into
    # the ring meanwhile, and what stopped the writer is raised by the next hand-over.
    proc = WriterProcess(tmp_path / "a.mcap", {}, {"flush_interval_s": -1.0})
    assert proc.ring is not None and proc.ring.put(bytes(100)) == 0
    with pytest.raises(LogError, match=r"a\.mcap.*flush interval must be positive"):
        proc.send([(OP_TICK, 0.1)])
    with pytest.raises(LogError, match="flush interval must be positive"):
        proc.close()                       # says so again, and leaves nothing behind
    assert _segments(os.getpid()) == []


def test_what_is_recorded_while_the_writer_starts_is_all_written(tmp_path: Path) -> None:
    rec = Recorder(tmp_path / "a.mcap", {})
    assert rec._proc is not None and rec._proc._starting is not None   # not waited for yet
    for k in range(5):
        rec.tick(0.1 * (k + 1))
        rec.decision("r0", 0.1 * (k + 1), k=k)
    rec.close()
    with open(tmp_path / "a.mcap", "rb") as f:
        got = [json.loads(m.data)["k"] for _, c, m in make_reader(f).iter_messages()
               if c.topic == ls.decision_topic("r0")]
    assert got == list(range(5))


@pytest.mark.skipif(not hasattr(os, "sched_getaffinity") or len(os.sched_getaffinity(0)) < 2,
                    reason="needs two CPUs and CPU affinity")
def test_the_writer_process_is_kept_on_the_last_cpu_and_not_with_one(tmp_path: Path) -> None:
    cpus = sorted(os.sched_getaffinity(0))
    rec = Recorder(tmp_path / "a.mcap", {})
    try:
        assert rec._proc is not None and rec._proc.cpu == cpus[-1]
        assert os.sched_getaffinity(rec._proc.pid) == {cpus[-1]}
        assert os.sched_getaffinity(0) == set(cpus[:-1])      # the recording thread: off it
    finally:
        rec.close()
    assert os.sched_getaffinity(0) == set(cpus)               # and back once closed
    os.sched_setaffinity(0, {cpus[0]})     # a recording process that may use one CPU only
    try:
        rec = Recorder(tmp_path / "b.mcap", {})
        assert rec._proc is not None and rec._proc.cpu is None      # left where it is
        rec.close()
    finally:
        os.sched_setaffinity(0, set(cpus))
