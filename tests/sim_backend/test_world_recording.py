"""The simulator's recording frames: every robot's newest samples in one go, encoded by the
recorder's writer exactly as the devices' own samples would be."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader

from pshal.hal import logschema
from pshal.hal.errors import CommandError
from pshal.hal.frames import FRAME_INTERFACES, Frame, frame_codec, journal_commands
from pshal.hal.recorder import record_backend
from pshal.sim_backend.frame import FRAME_VERSION, packed_offsets
from pshal.sim_backend.sensing import rows_of
from pshal.sim_backend.sensors import _compiled, raycast
from pshal.sim_backend.world import SimBackend

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "hal"))
from recorder_fakes import frame_payloads

FOXGLOVE = Path(__file__).resolve().parents[1] / "data" / "foxglove"


def test_frame_payloads_are_byte_for_byte_the_devices_samples_encoded() -> None:
    sim = SimBackend.from_file(None, seed=4)
    sim.configure()
    sim.activate()
    layout = sim.recording_layout()
    rng = np.random.default_rng(4)
    for _ in range(30):
        for robot in sim.robots:
            robot.position2d().set_cmd_vel(rng.uniform(-0.2, 0.5), rng.uniform(-1.0, 1.0))
        sim.step()
        frame = sim.recording_frame()
        assert frame is not None
        decoded = frame_codec(layout["codec"]).decode(layout, frame)
        got = {(i, interface): (t, payload)
               for i, interface, t, payload in frame_payloads(layout, decoded)}
        assert len(got) == len(sim.robots) * len(FRAME_INTERFACES)
        for i, robot in enumerate(sim.robots):
            for interface in FRAME_INTERFACES:
                sample = robot.device(f"{interface}:0").latest()
                assert got[(i, interface)] == (
                    sample.timestamp, logschema.ENCODERS[interface](sample)), interface


KERNELS = ["numpy", pytest.param("numba", marks=pytest.mark.skipif(
    not _compiled.AVAILABLE, reason="numba not installed"))]


def _driven(sim: SimBackend, ticks: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(ticks):
        for robot in sim.robots:
            robot.position2d().set_cmd_vel(rng.uniform(-0.2, 0.5), rng.uniform(-1.0, 1.0))
        sim.step()


@pytest.mark.parametrize("kernel", KERNELS)
def test_each_tick_packs_the_rows_of_its_blobs_and_items_once_recording_asks(
        kernel: str, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(raycast, "DEFAULT_KERNEL", kernel)
    sim = SimBackend.from_file(None, seed=5)
    sim.configure()
    _driven(sim, 3, 5)
    assert sim.sensing.record is None           # nobody asked: nothing packed
    assert sim.recording_layout()["version"] == FRAME_VERSION
    seen = 0
    for _ in range(40):
        _driven(sim, 1, seen)
        f, record = sim.frame, sim.sensing.record
        assert f.blobs is not None and f.fiducials is not None and record is not None
        assert record.seq == f.seq                  # packed by the tick itself
        rows = b"".join(rows_of(f.blobs, f.fiducials))
        at = packed_offsets(len(sim.robots), record.beams, record.blobs,
                                      record.items)
        assert record.length == at.end
        assert bytes(record.view[at.blob_rows:at.end]) == rows
        assert bytes(record.view[at.truth:at.ranges]) == f.truth.tobytes()
        assert f.laser_ranges is not None
        assert bytes(record.view[at.ranges:at.intensity]) == f.laser_ranges.tobytes()
        seen += sum(map(len, f.blobs)) + sum(map(len, f.fiducials))
    assert seen > 0                              # some rows were compared


@pytest.mark.parametrize("kernel", KERNELS)
def test_packed_frames_decode_to_the_worlds_readings_on_each_kernel(
        kernel: str, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(raycast, "DEFAULT_KERNEL", kernel)
    sim = SimBackend.from_file(None, seed=6)
    sim.configure()
    sim.activate()
    _driven(sim, 2, 6)
    layout = sim.recording_layout()             # after the first frames: rows built late
    for tick in range(40):
        f = sim.frame
        assert f.blobs is not None and f.fiducials is not None
        plain = Frame(f.seq, f.time_s, [tuple(p) for p in f.truth.tolist()],
                 [sim.odometry.pose_of(i) for i in range(len(sim.robots))], f.velocity,
                 f.stall, f.laser_ranges.tobytes() if f.laser_ranges is not None else None,
                 f.laser_intensity.tobytes() if f.laser_intensity is not None else None,
                 sim.spec.laser.samples, f.scan_id,
                 [[(b.id, b.color, b.area, b.x, b.y, b.left, b.right, b.top, b.bottom,
                    b.range) for b in bs] for bs in f.blobs],
                 [[(it.id, (it.pose.px, it.pose.py, it.pose.pz, it.pose.proll,
                            it.pose.ppitch, it.pose.pyaw),
                    (it.upose.px, it.upose.py, it.upose.pz, it.upose.proll,
                     it.upose.ppitch, it.upose.pyaw)) for it in items]
                  for items in f.fiducials])
        packed = sim.recording_frame()
        assert packed is not None
        assert frame_codec("sim").decode(layout, packed) == plain, tick
        _driven(sim, 1, tick)


def test_a_recording_logs_exactly_the_samples_an_unrecorded_twin_hands_out(
        tmp_path: Path) -> None:
    """Through the writer process (packed frames decoded by its frame sink), every sample
    message is byte for byte the device's own sample encoded, tick by tick."""
    twin = SimBackend.from_file(None, seed=7)
    backend, _ = record_backend(SimBackend.from_file(None, seed=7), tmp_path / "r.mcap",
                                {"seed": 7}, foxglove_hz=None)
    assert backend.framed
    expected: dict[str, list[bytes]] = {}

    def sample_twin() -> None:
        for i, robot in enumerate(twin.robots):
            for interface in FRAME_INTERFACES:
                expected.setdefault(f"/r{i}/{interface}:0", []).append(
                    logschema.ENCODERS[interface](robot.device(f"{interface}:0").latest()))

    twin.configure()
    twin.activate()
    backend.configure()
    backend.activate()
    sample_twin()
    rng = np.random.default_rng(7)
    for _ in range(25):
        for a, b in zip(twin.robots, backend.robots, strict=True):
            vx, va = rng.uniform(-0.2, 0.5), rng.uniform(-1.0, 1.0)
            a.position2d().set_cmd_vel(vx, va)
            b.position2d().set_cmd_vel(vx, va)
        twin.step()
        backend.step()
        sample_twin()
    backend.close()
    got: dict[str, list[bytes]] = {}
    with open(tmp_path / "r.mcap", "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(log_time_order=False):
            if channel.topic in expected:
                got.setdefault(channel.topic, []).append(message.data)
    assert got == expected


def test_no_frame_before_the_world_is_configured() -> None:
    assert SimBackend.from_file(None, seed=1).recording_frame() is None


def _recorded(path: Path, ticks: int, **options: Any) -> tuple[int, bool]:
    sim = SimBackend.from_file(None, seed=2)
    backend, _ = record_backend(sim, path, {"seed": 2}, foxglove_hz=None, **options)
    framed = backend.framed
    backend.configure()
    backend.activate()
    for _ in range(ticks):
        for robot in backend.robots:
            robot.position2d().set_cmd_vel(0.2, 0.3)
        backend.step()
    backend.deactivate()
    backend.close()
    return len(sim.robots), framed


def test_a_recording_with_frames_logs_every_sample_and_valid_foxglove_views(
        tmp_path: Path) -> None:
    n, framed = _recorded(tmp_path / "sim.mcap", ticks=8)
    assert framed
    validators = {}
    for name in logschema.FOXGLOVE_SCHEMAS:
        schema = json.loads((FOXGLOVE / f"{name.split('.')[1]}.json").read_text())
        validators[name] = jsonschema.validators.validator_for(schema)(schema)
    counts: dict[str, int] = {}
    with open(tmp_path / "sim.mcap", "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            assert schema is not None
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if schema.name.startswith("foxglove."):
                validators[schema.name].validate(json.loads(message.data))
    for r in range(n):
        for interface in FRAME_INTERFACES:
            assert counts[f"/r{r}/{interface}:0"] == 9        # configure + 8 ticks
        assert counts[f"/r{r}/laser:0/scan"] == 9
        assert counts[f"/r{r}/position2d:0/cmd_vel"] == 8


def test_the_inline_writer_records_through_the_device_wrappers(tmp_path: Path) -> None:
    _, framed = _recorded(tmp_path / "inline.mcap", ticks=2, writer="inline")
    assert not framed
    _, framed = _recorded(tmp_path / "wrapped.mcap", ticks=2, frames=False)
    assert not framed


@pytest.mark.skipif(not _compiled.AVAILABLE, reason="numba not installed")
def test_the_kernel_never_packs_past_the_end_of_its_record() -> None:
    """numba checks no bounds: a record without room for the frame is left as it was."""
    n, beams, k, kf = 2, 3, 1, 1
    at = packed_offsets(n, beams, k, kf)
    args = (np.arange(7.0 * n), np.ones((n, 3)), np.ones((n, beams), np.float32),
            np.ones((n, beams), np.uint8), np.ones((k, 10), np.int64), np.ones((k, 1)), k,
            np.ones((kf, 2), np.int64), np.ones((kf, 2)), kf)
    fits = np.zeros(at.end, np.uint8)
    assert _compiled.pack_record(fits, *args) == at.end
    assert fits[at.motion:].any()
    short = np.zeros(at.end - 1, np.uint8)
    assert _compiled.pack_record(short, *args) == -1
    assert not short.any()


def test_the_command_journal_keeps_each_velocity_command_as_given_once_asked() -> None:
    sim = SimBackend.from_file(None, seed=3)
    sim.configure()
    robot = sim.robots[1].position2d()
    robot.set_cmd_vel(0.1, 0.2)
    assert sim.take_commands() == []             # nobody asked
    sim.journal_commands()
    robot.set_cmd_vel(0.1, 0.2)
    robot.set_cmd_vel(9.0, -0.5, 0.0)            # logged as given, clamped when applied
    with pytest.raises(CommandError):
        robot.set_cmd_vel(float("nan"), 0.0)     # refused: not journaled
    assert sim.take_commands() == [(1, 0.1, 0.2, 0.0), (1, 9.0, -0.5, 0.0)]
    assert sim.take_commands() == []
    assert sim.commands.vx[1] == sim.spec.model.max_speed < 9.0


def test_a_recorded_simulator_logs_every_velocity_command_in_order_at_its_tick(
        tmp_path: Path) -> None:
    from pshal.hal.geometry import Pose2d
    backend, _ = record_backend(SimBackend.from_file(None, seed=3), tmp_path / "c.mcap",
                                {"seed": 3})
    backend.configure()
    backend.activate()
    given: list[tuple[float, float]] = []
    pos = backend.robots[0].position2d()
    for tick in range(6):
        for k in range(2):                       # two commands in one tick: both logged
            given.append((0.05 * tick, 0.1 * k - 0.05))
            pos.set_cmd_vel(*given[-1])
        backend.step()
    given.append((0.3, 0.0))
    pos.set_cmd_vel(*given[-1])                  # after the last tick
    pos.set_odometry(Pose2d(1.0, 2.0, 0.0))      # another command: logged after it
    backend.close()
    logged, order, ticks = [], [], []
    with open(tmp_path / "c.mcap", "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(log_time_order=False):
            if channel.topic == logschema.TICK_TOPIC:
                ticks.append(message.log_time)
            if channel.topic.startswith("/r0/position2d:0/"):
                order.append(channel.topic.rsplit("/", 1)[1])
                if channel.topic.endswith("/cmd_vel"):
                    body = json.loads(message.data)
                    logged.append(((body["vx"], body["va"]), message.log_time))
    assert [v for v, _ in logged] == given
    # each at the last tick before it was given (0 before the first)
    assert len(ticks) == 6
    assert [t for _, t in logged] == [0, 0] + [t for t in ticks[:5] for _ in range(2)] + [
        ticks[5]]
    assert order[-1] == "set_odometry" and order.count("cmd_vel") == len(given)


def test_record_ticks_hands_over_each_steps_time_frame_and_commands_until_stopped() -> None:
    sim = SimBackend.from_file(None, seed=3)
    sim.configure()
    sim.activate()
    sim.recording_layout()
    sim.journal_commands()
    seen: list[tuple[float, bytes, list[tuple[int, float, float, float]]]] = []
    sim.record_ticks(lambda t, frame, commands: seen.append(
        (t, bytes(frame), journal_commands(commands))))
    pos = sim.robots[2].position2d()
    for tick in range(3):
        pos.set_cmd_vel(0.1 * tick, 0.2)
        sim.step()
        assert seen[-1][0] == sim.clock.now()
        assert seen[-1][1] == bytes(sim.recording_frame())   # the frame of that very step
        assert seen[-1][2] == [(2, 0.1 * tick, 0.2, 0.0)]    # given before it
    sim.record_ticks(None)
    sim.step()
    assert len(seen) == 3


def test_a_recorded_simulator_is_stepped_directly_and_unhooked_at_close(
        tmp_path: Path) -> None:
    sim = SimBackend.from_file(None, seed=3)
    backend, recorder = record_backend(sim, tmp_path / "d.mcap", {"seed": 3})
    assert backend.step == sim.step and backend.clock is sim.clock   # no wrapper around them
    assert sim._on_tick == recorder.tick_packed
    backend.configure()
    backend.activate()
    for _ in range(3):
        backend.step()
    assert recorder.ticks == 3
    backend.close()
    assert sim._on_tick is None
