"""The simulator's recording frames: every robot's newest samples in one go, encoded by the
recorder's writer exactly as the devices' own samples would be."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import numpy as np
from mcap.reader import make_reader

from hal import logschema
from hal.recorder import record_backend
from sim_backend.world import SimBackend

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
        got = {(i, interface): (t, payload)
               for i, interface, t, payload in logschema.frame_payloads(layout, frame)}
        assert len(got) == len(sim.robots) * len(logschema.FRAME_INTERFACES)
        for i, robot in enumerate(sim.robots):
            for interface in logschema.FRAME_INTERFACES:
                sample = robot.device(f"{interface}:0").latest()
                assert got[(i, interface)] == (
                    sample.timestamp, logschema.ENCODERS[interface](sample)), interface


def test_no_frame_before_the_world_is_configured() -> None:
    assert SimBackend.from_file(None, seed=1).recording_frame() is None


def _recorded(path: Path, ticks: int, **options: object) -> tuple[int, bool]:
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
        for interface in logschema.FRAME_INTERFACES:
            assert counts[f"/r{r}/{interface}:0"] == 9        # configure + 8 ticks
        assert counts[f"/r{r}/laser:0/scan"] == 9
        assert counts[f"/r{r}/position2d:0/cmd_vel"] == 8


def test_the_inline_writer_records_through_the_device_wrappers(tmp_path: Path) -> None:
    _, framed = _recorded(tmp_path / "inline.mcap", ticks=2, writer="inline")
    assert not framed
    _, framed = _recorded(tmp_path / "wrapped.mcap", ticks=2, frames=False)
    assert not framed
