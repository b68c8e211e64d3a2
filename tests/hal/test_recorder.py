"""The recorder: what a recorded robot writes, when, and in what file."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from recorder_fakes import FakeWorld, make_fake_wanderer

from pshal.hal import LockstepRunner, logschema, robot_rngs, running
from pshal.hal.decisions import DecisionSink, attach_decision_sink
from pshal.hal.errors import CommandError, LogError
from pshal.hal.geometry import Pose2d
from pshal.hal.logfile import open_log, scan
from pshal.hal.recorder import Recorder, add_views, record_backend, record_robot


def messages(path: Path, topic: str | None = None) -> list[tuple[str, Any, Any]]:
    """(topic, message, body): JSON decoded, CDR decoded by the ROS 2 decoder (mcap_ros2) into
    a dict of its fields, anything else as bytes."""
    cdr = DecoderFactory()
    out: list[tuple[str, Any, Any]] = []
    with open(path, "rb") as f:
        for schema, c, m in make_reader(f).iter_messages(
                topics=None if topic is None else [topic], log_time_order=False):
            body: Any = m.data
            if c.message_encoding == "json":
                body = json.loads(m.data)
            elif c.message_encoding == "cdr":
                decode = cdr.decoder_for("cdr", schema)
                assert decode is not None
                decoded = decode(m.data)
                body = {name: getattr(decoded, name) for name in type(decoded).__slots__}
            out.append((c.topic, m, body))
    return out


def recorded_world(tmp_path: Path, ticks: int = 10, name: str = "run.mcap", **options: Any
                   ) -> tuple[Path, FakeWorld]:
    world = FakeWorld(2, seed=1)
    backend, _ = record_backend(world, tmp_path / name, {"seed": 1, "world": "fake"},
                                **options)
    controllers = [make_fake_wanderer(r, g, {})
                   for r, g in zip(backend.robots, robot_rngs(1, 2), strict=True)]
    with running(backend):
        LockstepRunner(backend, controllers).run(max_ticks=ticks)
    return tmp_path / name, world


def test_a_recorded_run_is_a_finished_mcap_file_the_mcap_library_reads(tmp_path: Path) -> None:
    path, _ = recorded_world(tmp_path)
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        counted = sum(1 for _ in reader.iter_messages())
        assert counted == summary.statistics.message_count > 0
        assert reader.get_header().profile == "pshal"
        in_order = [m.log_time for _, _, m in reader.iter_messages(log_time_order=True)]
        assert in_order == sorted(in_order)


def test_one_channel_per_robot_and_interface(tmp_path: Path) -> None:
    path, _ = recorded_world(tmp_path, complete=True)
    with open_log(path) as log:
        topics = set(log.topics)
    for robot in ("r0", "r1"):
        for address in ("position2d:0", "laser:0", "blobfinder:0", "fiducial:0",
                        "groundtruth:0"):
            assert f"/{robot}/{address}" in topics
        assert f"/{robot}/position2d:0/cmd_vel" in topics
        assert f"/{robot}/comms:0/send" in topics


def test_log_time_is_the_sample_timestamp_in_ns(tmp_path: Path) -> None:
    path, _ = recorded_world(tmp_path, ticks=5)
    for _, message, body in messages(path, "/r0/position2d:0"):
        assert message.log_time == round(body["t"] * 1e9)
    for _, message, body in messages(path, "/r0/laser:0"):
        assert message.log_time == round(logschema.decode_laser(body).timestamp * 1e9)


def test_a_sample_read_twice_is_written_once(tmp_path: Path) -> None:
    world = FakeWorld(1)
    world.configure()
    with Recorder(tmp_path / "log.mcap", {}) as recorder:
        robot = record_robot(world.robots[0], recorder)
        first = robot.laser().latest()
        again = robot.laser().latest()
        world.step()
        robot.laser().latest()
    assert first is again
    assert len(messages(tmp_path / "log.mcap", "/r0/laser:0")) == 2


def test_a_fresh_object_with_the_same_timestamp_and_id_is_not_written_again(
        tmp_path: Path) -> None:
    world = FakeWorld(1)
    world.configure()
    with Recorder(tmp_path / "log.mcap", {}) as recorder:
        robot = record_robot(world.robots[0], recorder)
        robot.position2d().latest()
        s = world.pos_samples[0]
        assert s is not None
        world.pos_samples[0] = type(s)(s.timestamp, s.pose, s.velocity, s.stall)
        robot.position2d().latest()
    assert len(messages(tmp_path / "log.mcap", "/r0/position2d:0")) == 1


def test_commands_are_logged_at_the_tick_with_their_arguments(tmp_path: Path) -> None:
    world = FakeWorld(1)
    world.configure()
    with Recorder(tmp_path / "log.mcap", {}) as recorder:
        robot = record_robot(world.robots[0], recorder)
        recorder.tick(0.5)
        robot.position2d().set_cmd_vel(0.25, -0.125)
        robot.position2d().set_motor_power(False)
        robot.position2d().set_odometry(Pose2d(1.0, 2.0, 0.5))
        robot.comms().send(b"hello")
    got = {topic.rsplit("/", 1)[1]: (m.log_time, body)
           for topic, m, body in messages(tmp_path / "log.mcap") if "/r0/" in topic}
    assert got["cmd_vel"] == (500_000_000, {"vx": 0.25, "va": -0.125, "vy": 0.0})
    assert got["motor_power"][1] == {"on": False}
    assert got["set_odometry"][1] == {"x": 1.0, "y": 2.0, "yaw": 0.5}
    assert got["send"][1] == {"payload": "aGVsbG8="}


def test_a_refused_command_is_not_logged(tmp_path: Path) -> None:
    world = FakeWorld(1)
    with Recorder(tmp_path / "log.mcap", {}) as recorder:
        robot = record_robot(world.robots[0], recorder)
        with pytest.raises(CommandError):
            robot.position2d().set_cmd_vel(float("nan"), 0.0)
    assert messages(tmp_path / "log.mcap", "/r0/position2d:0/cmd_vel") == []


def test_received_comms_messages_are_logged_as_the_controller_gets_them(tmp_path: Path) -> None:
    world = FakeWorld(2)
    world.configure()
    with Recorder(tmp_path / "log.mcap", {}) as recorder:
        r0, r1 = (record_robot(r, recorder) for r in world.robots)
        r0.comms().send(b"ping")
        world.step()
        recorder.tick(world.clock.now())
        got = r1.comms().receive()
    assert [m.payload for m in got] == [b"ping"]
    logged = messages(tmp_path / "log.mcap", "/r1/comms:0")
    assert [(body["sender"], body["payload"]) for _, _, body in logged] == [(0, "cGluZw==")]


def test_run_metadata_and_robot_descriptions_are_metadata_records(tmp_path: Path) -> None:
    path, _ = recorded_world(tmp_path)
    with open_log(path) as log:
        assert log.run["seed"] == "1" and log.run["world"] == "fake"
        assert "pshal_version" in log.run
        assert [(r.name, r.index, r.count) for r in log.robots] == [("r0", 0, 2), ("r1", 1, 2)]
        assert log.robots[0].extra["laser:0.pose"] == [0.16, 0.0, 0.0]


def test_decisions_go_to_their_robot_channel_with_numpy_fields(tmp_path: Path) -> None:
    with Recorder(tmp_path / "log.mcap", {}) as recorder:
        assert isinstance(recorder, DecisionSink)
        recorder.decision("r3", 1.5, state=4, behaviour="avoid", td_error=np.float64(-0.5),
                          reward=1.0, q={"s4/avoid": np.array([0.25, 0.5])})
    [(topic, message, body)] = messages(tmp_path / "log.mcap")
    assert topic == "/r3/decisions" and message.log_time == 1_500_000_000
    assert body == {"robot": "r3", "t": 1.5, "state": 4, "behaviour": "avoid",
                    "td_error": -0.5, "reward": 1.0, "q": {"s4/avoid": [0.25, 0.5]}}


def test_a_decision_sink_is_attached_only_to_controllers_that_declare_one(
        tmp_path: Path) -> None:
    with Recorder(tmp_path / "log.mcap", {}) as recorder:
        wanderer = make_fake_wanderer(FakeWorld(1).robots[0], np.random.default_rng(0), {})
        assert attach_decision_sink(wanderer, recorder) is True
        assert wanderer.decision_sink is recorder
        assert attach_decision_sink(object(), recorder) is False


def test_foxglove_views_are_written_at_the_view_rate(tmp_path: Path) -> None:
    path, _ = recorded_world(tmp_path, ticks=20, foxglove_hz=2.0)
    scans = messages(path, "/r0/laser:0/scan")
    exact = messages(path, "/r0/laser:0")
    assert len(exact) == 21                    # configure + 20 ticks, every one
    assert len(scans) == 5                     # t = 0, 0.5, 1.0, 1.5, 2.0


def test_without_foxglove_only_pshal_channels_are_written(tmp_path: Path) -> None:
    path, _ = recorded_world(tmp_path, foxglove=False)
    with open_log(path) as log:
        schemas = {s.name for s in log.schemas.values()}
    assert schemas and all(name.startswith(("pshal.", "pshal_msgs/")) for name in schemas)


def test_complete_recording_logs_samples_the_controller_never_read(tmp_path: Path) -> None:
    path, _ = recorded_world(tmp_path, ticks=5, complete=True)
    lean, _ = recorded_world(tmp_path, ticks=5, name="lean.mcap")
    assert len(messages(path, "/r0/groundtruth:0")) == 6
    assert len(messages(lean, "/r0/groundtruth:0")) < 6


def test_data_reaches_the_file_within_the_flush_interval_while_recording(
        tmp_path: Path) -> None:
    recorder = Recorder(tmp_path / "live.mcap", {}, flush_interval_s=0.2)
    try:
        recorder.tick(0.1)
        deadline = time.monotonic() + 2.0
        found = []
        while time.monotonic() < deadline:
            # empty until the writer process has started (it starts in the background)
            if (tmp_path / "live.mcap").stat().st_size:
                found = [r for r in scan(tmp_path / "live.mcap").records
                         if getattr(r, "channel_id", None) is not None]
                if found:
                    break
            time.sleep(0.05)
        assert len(found) == 1
    finally:
        recorder.close()


def test_writing_to_a_closed_log_is_a_log_error(tmp_path: Path) -> None:
    recorder = Recorder(tmp_path / "log.mcap", {})
    recorder.close()
    recorder.close()
    with pytest.raises(LogError, match="closed"):
        recorder.tick(1.0)


def test_an_unwritable_path_is_a_log_error(tmp_path: Path) -> None:
    with pytest.raises(LogError, match="cannot write log"):
        Recorder(tmp_path / "missing" / "log.mcap", {})


def test_a_recorded_robot_still_passes_other_attributes_through(tmp_path: Path) -> None:
    world = FakeWorld(1)
    with Recorder(tmp_path / "log.mcap", {}) as recorder:
        robot = record_robot(world.robots[0], recorder)
        assert robot.device("laser:0").world is world     # not part of the HAL protocol
        assert robot.laser().pose() == Pose2d(0.16, 0.0, 0.0)


def test_a_decision_field_named_robot_is_refused(tmp_path: Path) -> None:
    with Recorder(tmp_path / "log.mcap", {}) as recorder, pytest.raises(ValueError):
        recorder.decision("r0", 1.0, robot="r1")


def test_schema_names_tell_which_channels_are_exact(tmp_path: Path) -> None:
    path, _ = recorded_world(tmp_path)
    with open_log(path) as log:
        by_topic = {c.topic: log.schemas[c.schema_id].name for c in log.channels.values()}
    assert by_topic["/r0/laser:0"] == "pshal.LaserData"
    assert by_topic["/r0/laser:0/scan"] == "foxglove.LaserScan"
    assert by_topic[logschema.TICK_TOPIC] == "pshal.Tick"


def test_a_recording_backend_passes_the_backends_own_attributes_through(tmp_path: Path) -> None:
    world = FakeWorld(1)
    backend, _ = record_backend(world, tmp_path / "run.mcap", {})
    with running(backend):
        backend.step()
        assert backend.clock.ticks == 1          # the simulator's clock, not a stand-in
        assert backend.arena_size == world.arena_size
        assert backend.steps == 1


def test_views_added_afterwards_cover_every_sample_and_keep_the_rest(tmp_path: Path) -> None:
    path, _ = recorded_world(tmp_path, ticks=10, complete=True, foxglove=False)
    written = add_views(path, tmp_path / "viewed.mcap")
    assert len(messages(tmp_path / "viewed.mcap", "/r0/laser:0/scan")) == 11
    assert written == 2 * (11 + 11 * 3 + 11)    # scans; pose + 2 transforms; true pose
    with open_log(path) as before, open_log(tmp_path / "viewed.mcap") as after:
        assert after.run == before.run
        for topic in before.topics:
            assert after.count(topic) == before.count(topic)


def test_views_added_afterwards_can_be_rate_limited(tmp_path: Path) -> None:
    path, _ = recorded_world(tmp_path, ticks=10, complete=True, foxglove=False)
    add_views(path, tmp_path / "viewed.mcap", foxglove_hz=5.0)
    assert len(messages(tmp_path / "viewed.mcap", "/r0/laser:0/scan")) == 6


def test_the_writer_process_and_the_inline_writer_write_the_same_messages(
        tmp_path: Path) -> None:
    process, _ = recorded_world(tmp_path, ticks=12, name="process.mcap", writer="process")
    inline, _ = recorded_world(tmp_path, ticks=12, name="inline.mcap", writer="inline")
    def content(path: Path) -> list[tuple[str, int, int, bytes]]:
        return [(topic, m.log_time, m.publish_time, m.data if topic != "/log" else b"")
                for topic, m, _ in messages(path)]
    assert content(process) == content(inline) != []


def test_an_unknown_writer_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="writer"):
        Recorder(tmp_path / "log.mcap", {}, writer="thread")


def test_the_writer_process_needs_nothing_a_spawned_process_lacks(tmp_path: Path) -> None:
    path, _ = recorded_world(tmp_path, ticks=3, name="spawned.mcap", start_method="spawn")
    with open_log(path) as log:
        assert log.count(logschema.TICK_TOPIC) == 3
