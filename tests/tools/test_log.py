"""``pshal log info|recover`` and ``pshal replay`` as a user runs them."""

from __future__ import annotations

import argparse
import io
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rich.console import Console

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "hal"))
from recorder_fakes import FakeWanderer, FakeWorld, make_fake_wanderer

from pshal.controllers.registry import CONTROLLERS
from pshal.hal import LockstepRunner, robot_rngs, running
from pshal.hal.errors import ConfigError, LogError
from pshal.hal.recorder import record_backend
from pshal.hal.robot import Robot
from pshal.tools import cmd_log, cmd_replay


class _Contrary(FakeWanderer):
    """Like the fake wanderer, but turns the other way from t = 1 s on."""

    def step(self, now: float) -> None:
        super().step(now)
        if now >= 1.0:
            self.robot.position2d().set_cmd_vel(0.1, -0.5)


def make_contrary(robot: Robot, rng: np.random.Generator, options: Mapping[str, Any]
                  ) -> _Contrary:
    return _Contrary(robot, rng, options)


@pytest.fixture(autouse=True)
def fake_controllers(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(CONTROLLERS, "fake", "recorder_fakes:make_fake_wanderer")
    monkeypatch.setitem(CONTROLLERS, "contrary", f"{__name__}:make_contrary")


def pshal(*argv: str) -> tuple[int, str]:
    parser = argparse.ArgumentParser(prog="pshal")
    sub = parser.add_subparsers(dest="command", required=True)
    cmd_log.register(sub)
    cmd_replay.register(sub)
    args = parser.parse_args(argv)
    out = io.StringIO()
    status = args.func(args, Console(file=out, width=200))
    return status, " ".join(out.getvalue().split())


@pytest.fixture
def log(tmp_path: Path) -> Path:
    path = tmp_path / "run.mcap"
    backend, _ = record_backend(FakeWorld(2, seed=5), path, {"seed": 5, "world": "fake"})
    controllers = [make_fake_wanderer(r, g, {})
                   for r, g in zip(backend.robots, robot_rngs(5, 2), strict=True)]
    with running(backend):
        LockstepRunner(backend, controllers).run(max_ticks=20)
    return path


def test_info_lists_channels_counts_span_and_metadata(log: Path) -> None:
    status, out = pshal("log", "info", str(log))
    assert status == 0
    assert "/r0/laser:0 " in out and "pshal.LaserData" in out
    assert "/pshal/tick" in out and " 20 " in out
    assert "0.000 – 2.000 s" in out
    assert "pshal.run" in out and "seed" in out
    assert "unfinished" not in out


def test_info_on_a_killed_recording_counts_complete_chunks_and_says_so(
        log: Path, tmp_path: Path) -> None:
    data = log.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    status, out = pshal("log", "info", str(cut))
    assert status == 0
    assert "unfinished" in out and "pshal log recover" in out


def test_recover_says_how_many_messages_it_saved(log: Path, tmp_path: Path) -> None:
    data = log.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:-50])
    status, out = pshal("log", "recover", str(cut), str(tmp_path / "ok.mcap"))
    assert status == 0 and "saved " in out and " messages" in out
    status, out = pshal("log", "info", str(tmp_path / "ok.mcap"))
    assert status == 0 and "unfinished" not in out


def test_replay_without_a_controller_plays_the_log_back(log: Path) -> None:
    status, out = pshal("replay", str(log))
    assert status == 0
    assert "played back 20 ticks" in out and "r0, r1" in out


def test_replay_with_the_recorded_controller_matches_bit_for_bit(log: Path) -> None:
    status, out = pshal("replay", str(log), "--controller", "fake")
    assert status == 0
    assert "match the log bit for bit" in out


def test_replay_reports_the_first_divergence(log: Path) -> None:
    status, out = pshal("replay", str(log), "--controller", "contrary", "--robot", "r1")
    assert status == 1
    assert "first divergence at t=1.0 s, robot 'r1'" in out
    assert "expected position2d:0.cmd_vel" in out and "got position2d:0.cmd_vel(0.1, -0.5" in out


def test_replay_with_an_unknown_controller_names_the_known_ones(log: Path) -> None:
    with pytest.raises(ConfigError, match="--controller.*one of .*wander"):
        pshal("replay", str(log), "--controller", "nonesuch")


def test_replay_of_a_file_that_is_not_a_log_is_a_log_error(tmp_path: Path) -> None:
    (tmp_path / "x.mcap").write_text("hello")
    with pytest.raises(LogError, match="not an MCAP file"):
        pshal("replay", str(tmp_path / "x.mcap"))


def test_views_command_adds_foxglove_views(log: Path, tmp_path: Path) -> None:
    status, out = pshal("log", "views", str(log), str(tmp_path / "viewed.mcap"))
    assert status == 0 and "Foxglove view messages" in out
    status, out = pshal("replay", str(tmp_path / "viewed.mcap"), "--controller", "fake")
    assert status == 0 and "match the log bit for bit" in out
