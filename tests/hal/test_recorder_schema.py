"""The log's encodings: exact round trips of every sample, and Foxglove messages that validate
against Foxglove's published JSON schemas (vendored in tests/data/foxglove)."""

from __future__ import annotations

import json
import math
import struct
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader
from recorder_fakes import FakeWorld, make_fake_wanderer

from pshal.hal import LockstepRunner, logschema, robot_rngs, running
from pshal.hal.geometry import Pose2d, Pose3d, Size2d, Velocity2d
from pshal.hal.interfaces import (
    Blob,
    BlobfinderData,
    CommsMessage,
    FiducialData,
    FiducialItem,
    GroundTruthData,
    LaserData,
    Position2dData,
)
from pshal.hal.recorder import record_backend

FOXGLOVE = Path(__file__).resolve().parents[1] / "data" / "foxglove"


def roundtrip(interface: str, sample: object) -> object:
    return logschema.DECODERS[interface](logschema.ENCODERS[interface](sample))


def test_laser_scan_survives_the_log_bit_for_bit_including_inf_and_nan() -> None:
    rng = np.random.default_rng(5)
    ranges = rng.random(361).astype(np.float32) * 8
    ranges[3], ranges[4], ranges[5] = np.inf, np.nan, np.float32(1e-38)
    scan = LaserData(1.1, -math.pi / 2, math.pi / 2, math.pi / 360, 8.0, ranges,
                     rng.integers(0, 8, 361).astype(np.uint8), 42)
    back = roundtrip("laser", scan)
    assert isinstance(back, LaserData)
    assert back.ranges.tobytes() == scan.ranges.tobytes()
    assert back.intensity.tobytes() == scan.intensity.tobytes()
    assert (back.timestamp, back.min_angle, back.resolution, back.id) == (
        scan.timestamp, scan.min_angle, scan.resolution, scan.id)


def test_position2d_floats_survive_exactly() -> None:
    s = Position2dData(0.1 + 0.2, Pose2d(1 / 3, -2 / 7, math.pi), Velocity2d(1e-300, -0.0, 5e-324),
                       True)
    back = roundtrip("position2d", s)
    assert back == s
    assert math.copysign(1.0, back.velocity.vy) == -1.0  # type: ignore[attr-defined]


def test_blobfinder_fiducial_groundtruth_round_trip() -> None:
    blobs = BlobfinderData(2.0, 80, 60, (Blob(1, 0xFF00FF, 12, 3, 4, 1, 5, 2, 6, 0.25),))
    fid = FiducialData(2.0, (FiducialItem(7, Pose3d(1.5, -0.25, 0, 0, 0, 0.3),
                                          Pose3d(0.01, 0.01)),))
    truth = GroundTruthData(2.0, Pose2d(0.1, 0.2, 0.3))
    assert roundtrip("blobfinder", blobs) == blobs
    assert roundtrip("fiducial", fid) == fid
    assert roundtrip("groundtruth", truth) == truth


def test_position2d_and_truth_are_ros2_cdr_that_the_ros2_decoder_reads_bit_for_bit() -> None:
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory

    nan_bits = struct.pack("<d", math.nan)
    s = Position2dData(0.1 + 0.2, Pose2d(math.inf, -0.0, math.nan),
                       Velocity2d(5e-324, -1e308, 1 / 3), True)
    truth = GroundTruthData(7.5, Pose2d(-0.0, 2 / 3, -math.pi))
    factory = DecoderFactory()
    for schema_id, (interface, sample, fields) in enumerate((
            ("position2d", s, ("t", "x", "y", "yaw", "vx", "vy", "va", "stall")),
            ("groundtruth", truth, ("t", "x", "y", "yaw"))), 1):
        name = logschema.SAMPLE_SCHEMAS[interface]
        schema_encoding, message_encoding, text = logschema.schema_record(name)
        assert (schema_encoding, message_encoding) == ("ros2msg", "cdr")
        data = logschema.ENCODERS[interface](sample)
        assert data[:4] == b"\x00\x01\x00\x00"                # CDR, little endian
        decode = factory.decoder_for("cdr", Schema(id=schema_id, name=name,
                                                   encoding=schema_encoding, data=text))
        assert decode is not None
        ros = decode(data)
        assert tuple(type(ros).__slots__) == fields
        ours = logschema.DECODERS[interface](data)
        values = [getattr(ros, f) for f in fields]
        if interface == "position2d":
            expect = [s.timestamp, math.inf, -0.0, math.nan, 5e-324, -1e308, 1 / 3, True]
            assert ours.stall is True and ours.pose.x == math.inf
            assert struct.pack("<d", ours.pose.yaw) == nan_bits
        else:
            expect = [7.5, -0.0, 2 / 3, -math.pi]
            assert ours == truth
        assert [struct.pack("<d", v) if isinstance(v, float) else v for v in values] == [
            struct.pack("<d", v) if isinstance(v, float) else v for v in expect]


def test_position2d_and_truth_of_older_json_logs_still_decode() -> None:
    s = Position2dData(1.0, Pose2d(0.5, -0.5, 0.25), Velocity2d(0.1, 0.0, -0.2), False)
    truth = GroundTruthData(1.0, Pose2d(3.0, 4.0, 0.5))
    assert logschema.DECODERS["position2d"](
        logschema.dumps(logschema.encode_position2d(s))) == s
    assert logschema.DECODERS["groundtruth"](
        logschema.dumps(logschema.encode_groundtruth(truth))) == truth


@pytest.mark.parametrize("interface", ["position2d", "groundtruth"])
def test_a_garbled_cdr_sample_is_refused_with_its_size(interface: str) -> None:
    sample = (Position2dData(1.0, Pose2d(), Velocity2d(), False) if interface == "position2d"
              else GroundTruthData(1.0, Pose2d()))
    data = logschema.ENCODERS[interface](sample)
    with pytest.raises(ValueError, match=f"{interface} message of {len(data) - 1} bytes"):
        logschema.DECODERS[interface](data[:-1])
    with pytest.raises(ValueError, match="not the"):
        logschema.DECODERS[interface](b"\x00\x00\x00\x00" + data[4:])   # big-endian CDR


def test_comms_message_and_commands_round_trip() -> None:
    msg = CommsMessage(3.0, 2, Pose2d(1.0, 2.0, 0.5), bytes(range(256)))
    assert logschema.decode_comms(logschema.loads(logschema.dumps(
        logschema.encode_comms(msg, 4)))) == (msg, 4)
    for command, args in (("cmd_vel", (0.1, -0.3, 0.0)), ("motor_power", (True,)),
                          ("set_odometry", (1.0, 2.0, 3.0)), ("send", (b"\x00hi",))):
        wire = logschema.dumps(logschema.encode_command(command, args))
        assert logschema.decode_command(command, logschema.loads(wire)) == args


def test_time_before_zero_cannot_be_logged() -> None:
    with pytest.raises(logschema.LogError, match="non-negative"):
        logschema.to_ns(-0.1)


def _validators() -> dict[str, jsonschema.protocols.Validator]:
    out = {}
    for path in FOXGLOVE.glob("*.json"):
        schema = json.loads(path.read_text())
        cls = jsonschema.validators.validator_for(schema)
        cls.check_schema(schema)
        out[schema["title"]] = cls(schema)
    return out


def test_every_message_on_a_foxglove_channel_validates_against_foxglove_schema(
        tmp_path: Path) -> None:
    world = FakeWorld(2, seed=3)
    backend, recorder = record_backend(world, tmp_path / "run.mcap", {"seed": 3},
                                       complete=True, foxglove_hz=None)
    controllers = [make_fake_wanderer(r, g, {}) for r, g in zip(backend.robots,
                                                                 robot_rngs(3, 2), strict=True)]
    with running(backend):
        recorder.log_text("started")
        LockstepRunner(backend, controllers).run(max_ticks=20)
    validators = _validators()
    seen: dict[str, int] = {}
    with open(tmp_path / "run.mcap", "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            assert schema is not None
            if schema.name.startswith("foxglove."):
                assert channel.message_encoding == "json"
                validators[schema.name].validate(json.loads(message.data))
                seen[schema.name] = seen.get(schema.name, 0) + 1
    assert set(seen) == set(logschema.FOXGLOVE_SCHEMAS)
    assert seen["foxglove.LaserScan"] == 2 * 21


def test_scene_draws_arena_beacons_and_robots() -> None:
    scene = logschema.SceneDescription.from_backend(FakeWorld(1))
    assert scene is not None
    update = logschema.fox_scene_update(scene, [("r0", Size2d(0.44, 0.38), None)], 0)
    ids = [e["id"] for e in update["entities"]]
    assert ids == ["arena", "beacon/7", "robot/r0"]
    _validators()["foxglove.SceneUpdate"].validate(update)
    robot = update["entities"][2]
    assert robot["frame_id"] == "r0/base_link" and robot["frame_locked"] is True


def test_a_backend_without_a_world_has_no_scene() -> None:
    assert logschema.SceneDescription.from_backend(object()) is None


def test_a_laser_record_of_the_wrong_length_is_refused() -> None:
    scan = LaserData(0.0, -1.0, 1.0, 0.5, 8.0, np.ones(5, np.float32), np.zeros(5, np.uint8))
    data = logschema.encode_laser(scan)
    assert logschema.decode_laser(data) == scan
    with pytest.raises(ValueError, match="5 ranges"):
        logschema.decode_laser(data[:-1])


def test_the_exact_laser_channel_declares_its_binary_layout() -> None:
    schema_encoding, message_encoding, text = logschema.schema_record("pshal.LaserData")
    assert schema_encoding == message_encoding == "pshal-struct"
    assert b"float32 ranges" in text
    assert logschema.LASER_HEAD.size == 56


def test_foxglove_channels_carry_foxglove_published_schemas() -> None:
    for name in logschema.FOXGLOVE_SCHEMAS:
        stored = json.loads(logschema.foxglove_schema(name))
        vendored = json.loads((FOXGLOVE / f"{name.split('.')[1]}.json").read_text())
        assert stored == vendored and stored["title"] == name
