"""Logs recorded before the interfaces were declared as specs still replay, and a recording
made now writes the very same messages (the blobfinder's the same samples: since 2026-12-18 a
blob is a JSON object, which Foxglove's schema loader takes, not a row of ten values).

``tests/data/logs/before-specs.mcap`` was recorded by commit a127030 (before the specs) from
the recorder's fake world — ``FakeWorld(2, seed=5, beams=31)``, the fake wanderer with
``robot_rngs(5, 2)``, 12 lockstep ticks, ``record_backend(..., {"seed": 5}, foxglove=False)``.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from recorder_fakes import FakeWorld, make_fake_wanderer

from pshal.drivers.replay import ReplayBackend, compare_commands
from pshal.hal import LockstepRunner, logschema, robot_rngs, running
from pshal.hal.interfaces import BlobfinderData
from pshal.hal.logfile import open_log
from pshal.hal.recorder import record_backend

OLD = Path(__file__).resolve().parents[1] / "data" / "logs" / "before-specs.mcap"


def _messages(path: Path) -> dict[str, list[tuple[int, int, object]]]:
    """topic → [(log time, publish time, data)] of every pshal channel (a blobfinder's data
    decoded: its encoding changed, its samples did not)."""
    out: dict[str, list[tuple[int, int, object]]] = {}
    log = open_log(path)
    try:
        for channel, message in log.messages():
            data: object = bytes(message.data)
            if channel.topic.endswith("/blobfinder:0"):
                data = logschema.DECODERS["blobfinder"](message.data)
            out.setdefault(channel.topic, []).append(
                (message.log_time, message.publish_time, data))
    finally:
        log.close()
    return out


def test_a_log_from_before_the_specs_replays_with_every_command_matching() -> None:
    backend = ReplayBackend(OLD)
    assert backend.seed == 5
    rngs = robot_rngs(5, 2)
    controllers = [make_fake_wanderer(r, rngs[i.index], {})
                   for r, i in zip(backend.robots, backend.infos, strict=True)]
    with running(backend):
        LockstepRunner(backend, controllers, on_tick=lambda now: backend.finished).run()
    assert len(backend.commands) > 24
    assert compare_commands(backend.logged_commands, backend.commands) is None


def test_every_old_sample_decodes_with_today_s_codecs() -> None:
    decoded = 0
    for topic, messages in _messages(OLD).items():
        robot, address, command = logschema.split_topic(topic)
        interface = address.partition(":")[0]
        if robot == "pshal" or command or interface not in logschema.DECODERS:
            continue
        for _, _, data in messages:
            if interface == "blobfinder":    # decoded from its rows already (see _messages)
                assert isinstance(data, BlobfinderData)
                assert logschema.DECODERS[interface](logschema.ENCODERS[interface](data)) == data
                continue
            assert isinstance(data, bytes)
            sample = logschema.DECODERS[interface](data)
            assert logschema.ENCODERS[interface](sample) == data
            decoded += 1
    assert decoded >= 3 * 2 * 12


def test_recording_the_same_run_today_writes_the_same_messages(tmp_path: Path) -> None:
    path = tmp_path / "now.mcap"
    backend, _ = record_backend(FakeWorld(2, seed=5, beams=31), path, {"seed": 5},
                                foxglove=False)
    controllers = [make_fake_wanderer(r, g, {})
                   for r, g in zip(backend.robots, robot_rngs(5, 2), strict=True)]
    with running(backend):
        LockstepRunner(backend, controllers).run(max_ticks=12)
    assert _messages(path) == _messages(OLD)
