"""``pshal log info|recover|views`` and ``pshal replay`` as a user runs them."""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "hal"))
from recorder_fakes import FakeWanderer, FakeWorld, make_fake_wanderer

from pshal.controllers.registry import CONTROLLERS
from pshal.hal import LockstepRunner, robot_rngs, running
from pshal.hal.recorder import record_backend
from pshal.hal.robot import Robot
from pshal.tools.cli import build_parser, main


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


Result = tuple[int, str, str]


@pytest.fixture
def pshal(capsys: pytest.CaptureFixture[str]) -> Any:
    """``pshal(*argv)`` → (exit status, stdout with whitespace runs made one space, stderr)."""
    def run(*argv: str) -> Result:
        try:
            status = main(list(argv))
        except SystemExit as exc:   # argparse's errors
            status = int(exc.code or 0)
        out, err = capsys.readouterr()
        return status, " ".join(out.split()), err
    return run


def one_line_error(result: Result, command: str) -> str:
    """The error line of a command that failed as it should: exit 2, one line, no traceback."""
    status, out, err = result
    assert status == 2, (out, err)
    assert err.count("\n") == 1 and err.startswith(f"pshal {command}: error: "), err
    assert "Traceback" not in err
    return err


@pytest.fixture
def log(tmp_path: Path) -> Path:
    path = tmp_path / "run.mcap"
    backend, _ = record_backend(FakeWorld(2, seed=5), path, {"seed": 5, "world": "fake"})
    controllers = [make_fake_wanderer(r, g, {})
                   for r, g in zip(backend.robots, robot_rngs(5, 2), strict=True)]
    with running(backend):
        LockstepRunner(backend, controllers).run(max_ticks=20)
    return path


# -- log info ---------------------------------------------------------------------------------

def test_info_lists_channels_counts_span_and_metadata(log: Path, pshal: Any) -> None:
    status, out, _ = pshal("log", "info", str(log))
    assert status == 0
    assert "/r0/laser:0 " in out and "pshal.LaserData" in out
    assert "/pshal/tick" in out and " 20 " in out
    assert "0.000 – 2.000 s" in out
    assert "pshal.run" in out and "seed" in out
    assert "unfinished" not in out


def test_info_on_a_killed_recording_counts_complete_chunks_and_says_so(
        log: Path, tmp_path: Path, pshal: Any) -> None:
    data = log.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    status, out, _ = pshal("log", "info", str(cut))
    assert status == 0
    assert "unfinished" in out and "pshal log recover" in out


def test_info_json_is_one_object_with_the_channels_and_metadata(
        log: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["log", "info", str(log), "--json"]) == 0
    out = capsys.readouterr().out
    info = json.loads(out)
    assert out.count("\n") == 1
    assert info["finished"] is True and info["pshal_log"] is True
    assert info["start_s"] == 0.0 and info["end_s"] == 2.0
    ticks = [c for c in info["channels"] if c["topic"] == "/pshal/tick"]
    assert ticks == [{"topic": "/pshal/tick", "schema": "pshal.Tick", "encoding": "json",
                      "messages": 20, "first_s": 0.1, "last_s": 2.0}]
    assert info["messages"] == sum(c["messages"] for c in info["channels"])
    assert json.loads(info["metadata"]["pshal.run"]["seed"]) == 5


def _bad_file(tmp_path: Path, kind: str, log: Path) -> Path:
    path = tmp_path / f"{kind}.mcap"
    if kind == "eight bytes":            # the magic bytes of a recording killed at once
        path.write_bytes(log.read_bytes()[:8])
    elif kind == "empty":
        path.write_bytes(b"")
    elif kind == "a directory":
        path.mkdir()
    elif kind == "text":
        path.write_text("hello\n")
    return path                          # "missing": never made


@pytest.mark.parametrize("kind", ["eight bytes", "empty", "a directory", "missing", "text"])
def test_info_on_a_file_that_holds_no_log_is_a_one_line_error(
        kind: str, log: Path, tmp_path: Path, pshal: Any) -> None:
    path = _bad_file(tmp_path, kind, log)
    err = one_line_error(pshal("log", "info", str(path)), "log info")
    assert repr(str(path)) in err


# -- recover ----------------------------------------------------------------------------------

def test_recover_says_how_many_messages_it_saved(log: Path, tmp_path: Path,
                                                 pshal: Any) -> None:
    data = log.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:-50])
    status, out, _ = pshal("log", "recover", str(cut), str(tmp_path / "ok.mcap"))
    assert status == 0 and "saved " in out and " messages" in out
    status, out, _ = pshal("log", "info", str(tmp_path / "ok.mcap"))
    assert status == 0 and "unfinished" not in out


@pytest.mark.parametrize("kind", ["eight bytes", "empty", "text"])
def test_recover_of_a_file_that_holds_no_log_is_a_one_line_error_and_writes_nothing(
        kind: str, log: Path, tmp_path: Path, pshal: Any) -> None:
    path = _bad_file(tmp_path, kind, log)
    out = tmp_path / "out.mcap"
    one_line_error(pshal("log", "recover", str(path), str(out)), "log recover")
    assert not out.exists()


# -- neither recover nor views ever writes its input --------------------------------------------

def _same_file_names(log: Path, how: str) -> str:
    """Another name for ``log``: itself, ./itself, or a symlink to it."""
    if how == "itself":
        return str(log)
    if how == "dot-slash":
        return os.path.join(os.path.relpath(log.parent), ".", log.name)
    link = log.with_name("link.mcap")
    link.symlink_to(log.name)
    return str(link)


@pytest.mark.parametrize("action", ["views", "recover"])
@pytest.mark.parametrize("how", ["itself", "dot-slash", "symlink"])
@pytest.mark.parametrize("force", [False, True])
def test_writing_onto_the_input_is_refused_and_the_input_survives_byte_for_byte(
        action: str, how: str, force: bool, log: Path, pshal: Any) -> None:
    before = log.read_bytes()
    out = _same_file_names(log, how)
    err = one_line_error(pshal("log", action, str(log), out, *(["--force"] if force else [])),
                         f"log {action}")
    assert "OUT" in err and "input" in err
    assert log.read_bytes() == before


@pytest.mark.parametrize("action", ["views", "recover"])
def test_an_existing_output_survives_without_force(action: str, log: Path, tmp_path: Path,
                                                  pshal: Any) -> None:
    out = tmp_path / "out.mcap"
    out.write_bytes(b"keep me")
    err = one_line_error(pshal("log", action, str(log), str(out)), f"log {action}")
    assert "--force" in err
    assert out.read_bytes() == b"keep me"


@pytest.mark.parametrize("action", ["views", "recover"])
def test_force_replaces_an_existing_output(action: str, log: Path, tmp_path: Path,
                                          pshal: Any) -> None:
    out = tmp_path / "out.mcap"
    out.write_bytes(b"old")
    status, _, _ = pshal("log", action, str(log), str(out), "--force")
    assert status == 0
    status, text, _ = pshal("log", "info", str(out))
    assert status == 0 and "pshal.run" in text and "unfinished" not in text


def test_views_of_a_truncated_log_is_a_one_line_error_and_leaves_no_output(
        log: Path, tmp_path: Path, pshal: Any) -> None:
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(log.read_bytes()[:-50])
    out = tmp_path / "viewed.mcap"
    err = one_line_error(pshal("log", "views", str(cut), str(out)), "log views")
    assert "pshal log recover" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cut.mcap", "run.mcap"]


# -- views ------------------------------------------------------------------------------------

def test_views_command_adds_foxglove_views(log: Path, tmp_path: Path, pshal: Any) -> None:
    status, out, _ = pshal("log", "views", str(log), str(tmp_path / "viewed.mcap"))
    assert status == 0 and "Foxglove view messages" in out
    status, out, _ = pshal("replay", str(tmp_path / "viewed.mcap"), "--controller", "fake")
    assert status == 0 and "match the log bit for bit" in out


@pytest.mark.parametrize("value", ["0", "-1", "nan"])
def test_views_at_a_rate_that_is_not_positive_is_a_one_line_error(
        value: str, log: Path, tmp_path: Path, pshal: Any) -> None:
    err = one_line_error(pshal("log", "views", str(log), str(tmp_path / "v.mcap"),
                               f"--hz={value}"), "log views")
    assert "--hz" in err and repr(value) in err
    assert not (tmp_path / "v.mcap").exists()


@pytest.mark.parametrize("action", ["views", "recover"])
def test_the_help_says_which_file_is_read_and_which_written(action: str) -> None:
    parser = build_parser()
    sub = next(a for a in parser._actions if hasattr(a, "choices") and a.choices
               and "log" in a.choices).choices["log"]
    log_actions = next(a for a in sub._actions if hasattr(a, "choices") and a.choices
                       and action in a.choices)
    text = " ".join(log_actions.choices[action].format_help().split())
    assert f"pshal log {action}" in text and "IN OUT" in text
    assert "IN the " in text and "to read (never changed)" in text
    assert "OUT the " in text and "not IN, and a new file unless --force" in text


# -- replay -----------------------------------------------------------------------------------

def test_replay_without_a_controller_plays_the_log_back(log: Path, pshal: Any) -> None:
    status, out, _ = pshal("replay", str(log))
    assert status == 0
    assert "played back 20 ticks" in out and "r0, r1" in out


def test_replay_with_the_recorded_controller_matches_bit_for_bit(log: Path,
                                                                 pshal: Any) -> None:
    status, out, _ = pshal("replay", str(log), "--controller", "fake")
    assert status == 0
    assert "match the log bit for bit" in out


def test_replay_reports_the_first_divergence(log: Path, pshal: Any) -> None:
    status, out, _ = pshal("replay", str(log), "--controller", "contrary", "--robots", "r1")
    assert status == 1
    assert "first divergence at t=1.0 s, robot 'r1'" in out
    assert "expected position2d:0.cmd_vel" in out and "got position2d:0.cmd_vel(0.1, -0.5" in out


def test_replay_of_several_robots_by_name(log: Path, pshal: Any) -> None:
    status, out, _ = pshal("replay", str(log), "--robots", "r1,r0")
    assert status == 0 and "for r0, r1:" in out
    status, out, _ = pshal("replay", str(log), "--robots", "r1")
    assert status == 0 and "for r1:" in out


def test_replay_robot_is_the_old_spelling_of_robots_and_is_not_in_the_help(
        log: Path, pshal: Any, capsys: pytest.CaptureFixture[str]) -> None:
    status, out, _ = pshal("replay", str(log), "--robot", "r1")
    assert status == 0 and "for r1:" in out
    with pytest.raises(SystemExit):
        main(["replay", "--help"])
    help_text = capsys.readouterr().out
    assert "--robots NAME[,NAME…]" in help_text and "--robot " not in help_text


def test_replay_of_a_robot_the_log_lacks_names_the_ones_it_has(log: Path, pshal: Any) -> None:
    err = one_line_error(pshal("replay", str(log), "--robots", "r0,r7"), "replay")
    assert "no robot 'r7'; it has: r0, r1" in err


def test_replay_with_an_unknown_controller_names_the_known_ones(log: Path, pshal: Any) -> None:
    err = one_line_error(pshal("replay", str(log), "--controller", "nonesuch"), "replay")
    assert "'nonesuch'" in err and "wander" in err


def test_replay_of_a_file_that_is_not_a_log_is_a_one_line_error(tmp_path: Path,
                                                                pshal: Any) -> None:
    (tmp_path / "x.mcap").write_text("hello")
    err = one_line_error(pshal("replay", str(tmp_path / "x.mcap")), "replay")
    assert "not an MCAP file" in err


@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf"])
def test_replay_at_a_speed_that_is_not_a_positive_number_is_a_one_line_error(
        value: str, log: Path, pshal: Any) -> None:
    err = one_line_error(pshal("replay", str(log), f"--speed={value}"), "replay")
    assert "--speed" in err and repr(value) in err


def test_the_command_modules_import_nothing_heavy_at_their_top() -> None:
    import subprocess

    heavy = ("numpy", "rich", "structlog", "mcap", "pshal.drivers.replay",
             "pshal.hal.logschema", "pshal.hal.recorder", "pshal.hal.logfile")
    code = ("import sys\nimport pshal.tools.cmd_log, pshal.tools.cmd_replay\n"
            f"print(' '.join(m for m in {heavy!r} if m in sys.modules))")
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            check=True).stdout.split()
    assert loaded == []
