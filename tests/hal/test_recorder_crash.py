"""Crash safety: a killed recording loses at most a second, a truncated file is salvaged without
inventing anything, and files that are not pshal logs give a clear LogError."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.records import Message
from mcap.writer import Writer
from recorder_fakes import FakeWorld

from pshal.hal.errors import LogError
from pshal.hal.logfile import log_info, open_log, recover, scan
from pshal.hal.recorder import Recorder, record_robot

ROOT = Path(__file__).resolve().parents[2]

RECORDING = textwrap.dedent("""
    import sys, time
    import numpy as np
    from pshal.hal.recorder import Recorder
    if __name__ == "__main__":
        rec = Recorder(sys.argv[1], {"seed": 0}, writer=sys.argv[2])
        payload = np.random.default_rng(0).random(361).astype(np.float32).tobytes()
        print("ready", rec._proc.pid if rec._proc else 0, flush=True)
        while True:                       # a continuous recording at ~200 ticks/s
            now = time.time()
            rec.tick(now)
            rec.write("/r0/laser:0/raw", "pshal.Tick", payload, round(now * 1e9))
            time.sleep(0.005)
""")


def _start_recording(tmp_path: Path, writer: str) -> tuple[subprocess.Popen[str], int, Path]:
    """A script recording continuously; returns it, its writer process's pid, the log."""
    script = tmp_path / "record.py"
    script.write_text(RECORDING)
    log = tmp_path / "killed.mcap"
    proc = subprocess.Popen([sys.executable, str(script), str(log), writer], cwd=ROOT,
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    word, pid = proc.stdout.readline().split()
    assert word == "ready"
    return proc, int(pid), log


def _kill(proc: subprocess.Popen[str], *others: int) -> float:
    """kill -9 the ``others`` then ``proc``; returns when it happened (s since the epoch)."""
    try:
        killed_at = time.time()
        for pid in others:
            os.kill(pid, signal.SIGKILL)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    return killed_at


def test_kill_9_of_an_inline_recording_loses_at_most_one_second(tmp_path: Path) -> None:
    proc, _, log = _start_recording(tmp_path, "inline")
    time.sleep(1.5)
    killed_at = _kill(proc)
    with pytest.raises(LogError, match="recover"):
        open_log(log)
    report = recover(log, tmp_path / "saved.mcap")
    assert report.messages > 0 and report.end_ns is not None
    lost_s = killed_at - report.end_ns / 1e9
    assert lost_s <= 1.0, f"lost {lost_s:.2f} s of recording"
    with open_log(tmp_path / "saved.mcap") as saved:   # a valid, indexed pshal log again
        assert saved.count("/pshal/tick") > 0


def _finished(log: Path, timeout_s: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            open_log(log).close()
            return True
        except LogError:
            time.sleep(0.05)
    return False


def test_kill_9_of_the_recording_process_leaves_a_finished_log(tmp_path: Path) -> None:
    proc, _, log = _start_recording(tmp_path, "process")
    time.sleep(1.5)
    killed_at = _kill(proc)
    assert _finished(log), "the writer process did not finish the log"
    with open_log(log) as saved:        # indexed as it is: no recover needed
        ticks = saved.count("/pshal/tick")
        end_ns = max(m.log_time for _, m in saved.messages())
    assert ticks > 100
    lost_s = killed_at - end_ns / 1e9
    assert lost_s <= 1.0, f"lost {lost_s:.2f} s of recording"


def test_kill_9_of_both_processes_loses_at_most_one_second(tmp_path: Path) -> None:
    proc, writer_pid, log = _start_recording(tmp_path, "process")
    time.sleep(1.5)
    killed_at = _kill(proc, writer_pid)
    report = recover(log, tmp_path / "saved.mcap")
    assert report.messages > 0 and report.end_ns is not None
    lost_s = killed_at - report.end_ns / 1e9
    assert lost_s <= 1.0, f"lost {lost_s:.2f} s of recording"


def test_a_dead_writer_process_is_a_log_error_not_a_hang(tmp_path: Path) -> None:
    recorder = Recorder(tmp_path / "log.mcap", {}, writer="process")
    recorder.tick(0.1)
    assert recorder._proc is not None
    recorder._proc.kill()
    started = time.monotonic()
    with pytest.raises(LogError, match="writer process"):
        for i in range(100):
            recorder.tick(0.2 + i * 0.1)
        recorder.flush()
    assert time.monotonic() - started < 5.0
    with pytest.raises(LogError, match="writer process"):
        recorder.close()


def test_an_operation_the_writer_does_not_know_is_a_log_error_not_skipped(
        tmp_path: Path) -> None:
    """A writer of another pshal version must not drop what it cannot read in silence."""
    recorder = Recorder(tmp_path / "log.mcap", {}, writer="process")
    recorder.tick(0.1)
    assert recorder._batch is not None
    recorder._batch.append((99, "from the future"))
    with pytest.raises(LogError, match="unknown log writer operation 99"):
        recorder.close()


def _multi_chunk_log(path: Path, ticks: int = 60) -> list[tuple[int, int, int, bytes]]:
    world = FakeWorld(2, seed=2, beams=91)
    world.configure()
    with Recorder(path, {"seed": 2}, chunk_size=4096) as recorder:
        robots = [record_robot(r, recorder) for r in world.robots]
        for _ in range(ticks):
            world.step()
            recorder.tick(world.clock.now())
            for robot in robots:
                robot.poll()
                robot.position2d().set_cmd_vel(0.1, 0.2)
    return _messages(path)


def _messages(path: Path) -> list[tuple[int, int, int, bytes]]:
    return [(r.channel_id, r.log_time, r.publish_time, r.data)
            for r in scan(path).records if isinstance(r, Message)]


def test_truncating_at_random_offsets_never_crashes_recovery_nor_invents_messages(
        tmp_path: Path) -> None:
    original = tmp_path / "full.mcap"
    everything = _multi_chunk_log(original)
    data = original.read_bytes()
    assert log_info(original).chunks > 5
    rng = np.random.default_rng(1234)
    offsets = sorted({0, 1, 8, 9, len(data) - 1, *rng.integers(0, len(data), 60).tolist()})
    header_end = 8 + 9 + int.from_bytes(data[9:17], "little")   # magic, then the header
    saved_before = -1
    for offset in offsets:
        cut = tmp_path / "cut.mcap"
        cut.write_bytes(data[:offset])
        if offset < header_end:   # not MCAP, or no complete record: nothing to recover
            with pytest.raises(LogError):
                recover(cut, tmp_path / "out.mcap")
            continue
        report = recover(cut, tmp_path / "out.mcap")
        salvaged = _messages(tmp_path / "out.mcap")
        assert report.messages == len(salvaged)
        assert salvaged == everything[:len(salvaged)], f"offset {offset}: invented messages"
        assert len(salvaged) >= saved_before
        saved_before = len(salvaged)
    assert saved_before == len(everything)


def test_a_corrupted_chunk_is_dropped_not_misread(tmp_path: Path) -> None:
    original = tmp_path / "full.mcap"
    everything = _multi_chunk_log(original, ticks=30)
    data = bytearray(original.read_bytes())
    data[len(data) // 3] ^= 0xFF
    (tmp_path / "bad.mcap").write_bytes(bytes(data))
    report = recover(tmp_path / "bad.mcap", tmp_path / "out.mcap")
    salvaged = _messages(tmp_path / "out.mcap")
    assert report.bad_chunks + (len(salvaged) == len(everything)) >= 1
    assert all(m in everything for m in salvaged)


def test_a_file_that_is_not_mcap_is_a_log_error(tmp_path: Path) -> None:
    path = tmp_path / "notes.mcap"
    path.write_text("these are not the droids\n")
    for action in (open_log, log_info, lambda p: recover(p, tmp_path / "out.mcap")):
        with pytest.raises(LogError, match="not an MCAP file"):
            action(path)


def test_an_empty_or_missing_file_is_a_log_error(tmp_path: Path) -> None:
    (tmp_path / "empty.mcap").write_bytes(b"")
    with pytest.raises(LogError, match="empty"):
        open_log(tmp_path / "empty.mcap")
    with pytest.raises(LogError, match="does not exist"):
        open_log(tmp_path / "nowhere.mcap")


def test_an_mcap_file_without_pshal_channels_is_a_log_error(tmp_path: Path) -> None:
    path = tmp_path / "foreign.mcap"
    with open(path, "wb") as f:
        writer = Writer(f)
        writer.start(profile="ros2", library="someone-else/1.0")
        schema = writer.register_schema("sensor_msgs/msg/Imu", "ros2msg", b"float64 x")
        channel = writer.register_channel("/imu", "cdr", schema)
        writer.add_message(channel, 1, b"\x00" * 12, 1)
        writer.finish()
    with pytest.raises(LogError, match="not a pshal log.*someone-else"):
        open_log(path)
    info = log_info(path)
    assert not info.is_pshal and [c.topic for c in info.channels] == ["/imu"]


def test_recover_refuses_to_overwrite_its_input(tmp_path: Path) -> None:
    _multi_chunk_log(tmp_path / "a.mcap", ticks=3)
    with pytest.raises(LogError, match="overwrite"):
        recover(tmp_path / "a.mcap", tmp_path / "a.mcap")
