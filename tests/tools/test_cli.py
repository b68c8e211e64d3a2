"""The pshal command: the main job runs, bad input gives one clear line, robots stop."""

import json
from pathlib import Path

import pytest

from pshal.controllers import registry as controller_registry
from pshal.tools.cli import main


def test_run_wander_prints_a_summary_per_robot(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--controller", "wander", "--duration", "3", "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "3 s simulated" in out
    for name in ("r0", "r1", "r2", "r3", "r4"):
        assert name in out


def test_run_with_the_default_controller(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--duration", "2", "--no-progress"]) == 0
    assert "r4" in capsys.readouterr().out


def test_malformed_world_file_is_one_clear_line(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    world = tmp_path / "bad.yaml"
    world.write_text("arena:\n  size: [8, -6]\n")
    assert main(["run", str(world), "--duration", "1", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "bad.yaml" in err and "arena.size" in err
    assert "Traceback" not in err


def test_unknown_controller_lists_the_known_ones(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--controller", "teleport", "--duration", "1", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "teleport" in err and "wander" in err


class Exploding:
    def __init__(self, robot, rng, options):  # type: ignore[no-untyped-def]
        self.robot = robot
        self.position = robot.position2d()

    def step(self, now: float) -> None:
        self.position.set_cmd_vel(0.4, 0.0)
        if now >= 0.5 and self.robot.id == 2:
            raise ZeroDivisionError("bad maths")


def make_exploding(robot, rng, options):  # type: ignore[no-untyped-def]
    return Exploding(robot, rng, options)


def test_controller_that_raises_stops_the_robots(monkeypatch: pytest.MonkeyPatch,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setitem(controller_registry.CONTROLLERS, "exploding",
                        f"{__name__}:make_exploding")
    stopped: list[object] = []
    from pshal.sim_backend.world import SimBackend

    original = SimBackend.deactivate

    def spy(self: SimBackend) -> None:
        original(self)
        stopped.append((list(self.commands.vx), list(self.commands.va)))

    monkeypatch.setattr(SimBackend, "deactivate", spy)
    assert main(["run", "--controller", "exploding", "--duration", "5", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "robot 'r2'" in err and "ZeroDivisionError" in err and "stopped" in err
    assert stopped, "the backend was never deactivated"
    vx, va = stopped[0]
    assert vx == [0.0] * 5 and va == [0.0] * 5


def test_option_overrides_must_be_key_value(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--set", "speed", "--duration", "1", "--no-progress"]) == 2
    assert "key=value" in capsys.readouterr().err


def test_bench_json_reports_speed_and_sections(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "--robots", "5", "--seconds", "0.3", "--json"]) == 0
    (result,) = json.loads(capsys.readouterr().out)
    assert result["robots"] == 5 and result["ticks"] > 0
    assert result["real_time_factor"] == pytest.approx(result["ticks"] * 0.1 / result["wall_s"])
    assert set(result["share"]) >= {"physics", "laser", "blobfinder", "fiducial", "comms",
                                    "controllers"}
    assert 0.5 < sum(result["share"].values()) < 1.5


def test_json_log_format_emits_json_lines(capsys: pytest.CaptureFixture[str]) -> None:
    import structlog

    assert main(["--log-format", "json", "--log-level", "info", "run", "--controller",
                 "wander", "--duration", "1", "--no-progress"]) == 0
    structlog.get_logger("test").info("hello", robot="r0")
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("{")]
    assert any(json.loads(ln).get("event") == "hello" for ln in lines)


def test_run_record_then_replay_matches_bit_for_bit(tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "run.mcap"
    assert main(["run", "--duration", "3", "--seed", "4", "--no-progress",
                 "--record", str(log)]) == 0
    capsys.readouterr()
    assert main(["replay", str(log), "--controller", "transport"]) == 0
    assert "match the log bit for bit" in capsys.readouterr().out
    # a different controller on the same log diverges, and says where
    assert main(["replay", str(log), "--controller", "wander"]) == 1
    assert "first divergence" in capsys.readouterr().out


def test_recorded_run_holds_the_learners_decisions(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    from mcap.reader import make_reader

    log = tmp_path / "run.mcap"
    assert main(["run", "--duration", "20", "--no-progress", "--record", str(log)]) == 0
    with log.open("rb") as f:
        decisions = [json.loads(m.data) for _, _, m in
                     make_reader(f).iter_messages(topics=["/r0/decisions"])]
    assert decisions, "no decision was recorded"
    first = decisions[0]
    assert first["event"] == "decision" and first["robot"] == "r0"
    assert first["behaviour"] in ("stop", "wall_follow", "direct")
    assert 0 <= first["state"] < 32 and len(first["q"]) == 3
    later = [d for d in decisions[1:] if d["event"] == "decision"]
    assert any(d["td_error"] is not None for d in later)
