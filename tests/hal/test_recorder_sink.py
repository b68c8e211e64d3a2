"""The recorder writes through one seam, hal.sink.LogSink: a sink of one's own (as a live view
would be) gets every channel, message, metadata record and attachment of a run, in order."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import pytest
from recorder_fakes import FakeWorld, make_fake_wanderer

from pshal.hal import logschema, robot_rngs, running
from pshal.hal.recorder import Recorder, record_robot
from pshal.hal.sink import LogSink, McapSink


class ListSink:
    """Keeps what it is given."""

    def __init__(self) -> None:
        self.channels: list[tuple[str, str]] = []
        self.messages: list[tuple[int, bytes, int, int]] = []
        self.records: list[str] = []
        self.closed = 0

    def channel(self, topic: str, schema: str, metadata: Mapping[str, str]) -> int:
        self.channels.append((topic, schema))
        return len(self.channels)

    def write(self, channel: int, payload: bytes, log_ns: int, publish_ns: int) -> None:
        self.messages.append((channel, payload, log_ns, publish_ns))

    def metadata(self, name: str, data: Mapping[str, str]) -> None:
        self.records.append(f"metadata {name}")

    def attachment(self, name: str, data: bytes, media_type: str, log_ns: int) -> None:
        self.records.append(f"attachment {name}")

    def flush(self) -> None:
        self.records.append("flush")

    def close(self) -> None:
        self.closed += 1


def test_a_sink_of_ones_own_gets_every_channel_and_message(tmp_path: Path) -> None:
    sink = ListSink()
    seam: LogSink = sink
    world = FakeWorld(2, seed=1, beams=11)
    recorder = Recorder(tmp_path / "unused.mcap", {"seed": 1}, writer="inline", sink=seam)
    recorder.add_attachment("world.yaml", b"size: [8, 6]\n")
    robots = [record_robot(r, recorder) for r in world.robots]
    controllers = [make_fake_wanderer(r, g, {})
                   for r, g in zip(robots, robot_rngs(1, 2), strict=True)]
    with running(world):
        for _ in range(5):
            world.step()
            recorder.tick(world.clock.now())
            for robot, controller in zip(robots, controllers, strict=True):
                robot.poll()
                controller.step(world.clock.now())
    recorder.close()
    recorder.close()
    topics = [topic for topic, _ in sink.channels]
    assert logschema.TICK_TOPIC in topics and "/r1/position2d:0/cmd_vel" in topics
    assert len(topics) == len(set(topics))               # each declared once
    ticks = [m for m in sink.messages if sink.channels[m[0] - 1][0] == logschema.TICK_TOPIC]
    assert [m[2] for m in ticks] == [100_000_000 * k for k in range(1, 6)]
    assert sink.records[:2] == ["metadata pshal.run", "flush"]
    assert "attachment world.yaml" in sink.records and sink.closed == 1
    assert not (tmp_path / "unused.mcap").exists()


def test_the_writer_process_takes_no_sink_of_ones_own(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="inline"):
        Recorder(tmp_path / "x.mcap", {}, sink=ListSink())


def test_the_mcap_sink_never_replaces_a_file(tmp_path: Path) -> None:
    from pshal.hal.errors import LogError

    (tmp_path / "x.mcap").write_bytes(b"mine")
    with pytest.raises(LogError, match="exists"):
        McapSink(tmp_path / "x.mcap")
    assert (tmp_path / "x.mcap").read_bytes() == b"mine"
