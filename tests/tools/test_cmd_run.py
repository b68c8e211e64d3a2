"""pshal run: values and combinations refused before anything starts, the summary (header, a
row per robot, a mean row, a legend, --json), --record's file rule, the partial summary on
Ctrl-C and the notice before the sensor kernels compile."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from pshal.hal.hardware import RobotHealth as Health
from pshal.tools import cmd_run, session
from pshal.tools.cli import main

QUICK = ["--duration", "1", "--no-progress"]


def one_error_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("pshal run: error: ")
    return lines[0]


# -- values and combinations ----------------------------------------------------------------

@pytest.mark.parametrize(("option", "value"), [
    ("--seed", "-1"), ("--duration", "-5"), ("--duration", "0"), ("--duration", "nan"),
    ("--rate", "0"), ("--rate", "-2"),
])
def test_a_bad_number_is_one_line_naming_the_option_and_value(
        option: str, value: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["run", option, value, "--no-progress"])
    assert exit_.value.code == 2
    line = one_error_line(capsys)
    assert option in line and repr(value) in line


def test_rate_in_a_simulation_says_it_is_for_real_robots(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--rate", "5", *QUICK]) == 2
    line = one_error_line(capsys)
    assert "--rate" in line and "--robot" in line


def test_a_world_file_with_robot_is_refused(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", str(tmp_path / "w.yaml"), "--robot", str(tmp_path / "r.yaml"),
                 *QUICK]) == 2
    line = one_error_line(capsys)
    assert "w.yaml" in line and "--robot" in line


def test_record_on_a_missing_robot_file_is_one_line_and_no_log(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--robot", str(tmp_path / "r.yaml"), "--record",
                 str(tmp_path / "run.mcap"), *QUICK]) == 2
    assert "r.yaml" in one_error_line(capsys)
    assert not (tmp_path / "run.mcap").exists()


@pytest.mark.parametrize(("setting", "words"), [
    ("speed=fast", ["speed", "'fast'", "a finite number"]),
    ("sped=0.2", ["sped", "did you mean 'speed'"]),
    ("safe_m=-1", ["safe_m", "-1", "> 0"]),
])
def test_wander_options_are_checked(setting: str, words: list[str],
                                    capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--controller", "wander", "--set", setting, *QUICK]) == 2
    line = one_error_line(capsys)
    assert all(w in line for w in words), line


@pytest.mark.parametrize(("setting", "words"), [
    ("alpha=fast", ["alpha", "'fast'", "a finite number"]),
    ("alhpa=0.2", ["alhpa", "did you mean 'alpha'"]),
])
def test_transport_options_are_checked(setting: str, words: list[str],
                                       capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--controller", "transport", "--set", setting, *QUICK]) == 2
    line = one_error_line(capsys)
    assert all(w in line for w in words), line


# -- --record -------------------------------------------------------------------------------

def test_record_refuses_an_existing_file_without_force(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "run.mcap"
    log.write_bytes(b"precious")
    assert main(["run", "--record", str(log), *QUICK]) == 2
    line = one_error_line(capsys)
    assert "--record" in line and "--force" in line
    assert log.read_bytes() == b"precious"


def test_record_with_force_overwrites(tmp_path: Path,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "run.mcap"
    log.write_bytes(b"old")
    assert main(["run", "--controller", "wander", "--record", str(log), "--force",
                 *QUICK]) == 0
    assert log.read_bytes()[:8] != b"old" and log.stat().st_size > 1000


def test_record_refuses_to_write_over_its_options_file(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    options = tmp_path / "opts.yaml"
    options.write_text("speed: 0.2\n")
    assert main(["run", "--controller", "wander", "--options", str(options), "--record",
                 str(options), "--force", *QUICK]) == 2
    assert "input" in one_error_line(capsys)
    assert options.read_text() == "speed: 0.2\n"


def test_refused_options_leave_no_log_behind(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "run.mcap"
    assert main(["run", "--controller", "wander", "--set", "sped=1", "--record", str(log),
                 *QUICK]) == 2
    assert "sped" in one_error_line(capsys)
    assert not log.exists()


# -- the summary ----------------------------------------------------------------------------

def test_summary_starts_with_a_header_naming_world_controller_seed_and_robots(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--controller", "wander", "--seed", "7", "--duration", "2",
                 "--no-progress"]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert "world" in first and "wander" in first and "seed 7" in first
    assert "5 robots" in first and "2 s" in first


def test_summary_has_a_mean_row_and_explains_its_columns(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--duration", "2", "--no-progress"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert any(line.strip("│ ").startswith("mean") for line in lines)
    legend = lines[-1]
    assert legend.startswith("columns:")
    for column in ("stalled s", "traversals", "decisions"):
        assert f"{column}: " in legend


def test_json_summary_is_one_object_alone_on_stdout(capsys: pytest.CaptureFixture[str]
                                                    ) -> None:
    assert main(["run", "--controller", "wander", "--seed", "3", "--duration", "2",
                 "--no-progress", "--json"]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1
    summary = json.loads(out)
    assert summary["controller"] == "wander" and summary["seed"] == 3
    assert summary["complete"] is True and summary["simulated_s"] == pytest.approx(2.0)
    assert [r["robot"] for r in summary["robots"]] == ["r0", "r1", "r2", "r3", "r4"]
    distances = [r["distance_m"] for r in summary["robots"]]
    assert summary["mean"]["distance_m"] == pytest.approx(sum(distances) / 5)


def test_json_summary_carries_the_controllers_own_columns_and_their_means(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--duration", "2", "--no-progress", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    decisions = [r["controller"]["decisions"] for r in summary["robots"]]
    assert summary["mean"]["controller"]["decisions"] == pytest.approx(sum(decisions) / 5)
    assert "traversals" in summary["legend"]


def test_summary_times_count_the_set_up(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--controller", "wander", "--duration", "2", "--no-progress",
                 "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["setup_s"] > 0 and summary["wall_s"] > 0


def _interrupted_run(tmp_path: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    """A long run in a child process, sent SIGINT once it has simulated a little while."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "pshal", "run", "--controller", "wander", "--duration",
         "100000", "--log-level", "debug", *extra], cwd=tmp_path, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True,
        # Python turns SIGINT into KeyboardInterrupt only if it is not ignored at its start.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    assert proc.stderr is not None
    before = ""
    while "sim configured" not in before:   # the world is set up: the run starts now
        line = proc.stderr.readline()
        assert line, f"the run ended before it started: {before}"
        before += line
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, before + err)


def test_ctrl_c_prints_the_partial_summary_then_exits_130(tmp_path: Path) -> None:
    done = _interrupted_run(tmp_path, "--no-progress")
    assert done.returncode == 130, done.stderr
    assert "interrupted" in done.stdout.splitlines()[0]
    assert "r4" in done.stdout and "mean" in done.stdout
    assert "interrupted; robots stopped" in done.stderr
    assert "Traceback" not in done.stderr


def test_ctrl_c_with_json_says_the_run_is_incomplete(tmp_path: Path) -> None:
    done = _interrupted_run(tmp_path, "--no-progress", "--json")
    assert done.returncode == 130, done.stderr
    summary = json.loads(done.stdout)
    assert summary["complete"] is False
    assert 0 < summary["simulated_s"] < 100000


# -- the first run's compile ----------------------------------------------------------------

def test_compiling_the_kernels_is_announced_when_they_are_not_cached(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(session, "sensor_kernels_cached", lambda: False)
    assert main(["run", "--controller", "wander", *QUICK]) == 0
    assert "compiling the sensor kernels (first run only" in capsys.readouterr().err


def test_cached_kernels_are_not_announced(monkeypatch: pytest.MonkeyPatch,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(session, "sensor_kernels_cached", lambda: True)
    assert main(["run", "--controller", "wander", *QUICK]) == 0
    assert "compiling" not in capsys.readouterr().err


def test_an_empty_numba_cache_is_seen_as_not_cached(tmp_path: Path) -> None:
    pytest.importorskip("numba")
    code = "from pshal.tools import session; print(session.sensor_kernels_cached())"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}, timeout=60)
    assert done.stdout.strip() == "False", done.stderr


def test_kernels_are_seen_as_cached_once_a_run_compiled_them(
        capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("numba")
    assert main(["run", "--controller", "wander", *QUICK]) == 0
    assert session.sensor_kernels_cached() is True


@pytest.mark.slow
def test_the_first_run_announces_the_compile_and_counts_it(tmp_path: Path) -> None:
    pytest.importorskip("numba")
    done = subprocess.run(
        [sys.executable, "-m", "pshal", "run", "--controller", "wander", "--duration", "1",
         "--no-progress", "--json"], capture_output=True, text=True, cwd=tmp_path,
        env={**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}, timeout=600)
    assert done.returncode == 0, done.stderr
    assert "compiling the sensor kernels" in done.stderr
    assert json.loads(done.stdout)["setup_s"] > 5.0


def test_help_lists_the_controllers_and_their_devices(capsys: pytest.CaptureFixture[str]
                                                      ) -> None:
    assert cmd_run.controller_list().startswith("controllers")
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    out = capsys.readouterr().out
    assert "wander" in out and "needs: position2d, laser" in out
    assert "transport" in out and "blobfinder" in out
    assert "package.module:factory" in out


# -- real robots (fake devices on pseudo-terminals) -----------------------------------------

SEEN_OPTIONS: list[dict[str, object]] = []


class Creep:
    """Creeps forward; remembers the options it was given."""

    def __init__(self, robot, rng, options):  # type: ignore[no-untyped-def]
        SEEN_OPTIONS.append(dict(options))
        self.position = robot.position2d()
        self.steps = 0

    def step(self, now: float) -> None:
        self.steps += 1
        self.position.set_cmd_vel(0.1, 0.0)

    def summary(self) -> dict[str, int]:
        return {"steps": self.steps}


def make_creep(robot, rng, options):  # type: ignore[no-untyped-def]
    return Creep(robot, rng, options)


@pytest.fixture
def robot_file(tmp_path: Path):  # type: ignore[no-untyped-def]
    """A robot file for a fake P2OS base and a fake SICK laser, with an arena."""
    from pshal.drivers.p2os.fake import FakeP2osRobot
    from pshal.drivers.sicklms200.fake import FakeSickLms200

    base = FakeP2osRobot(sip_period_s=0.05)
    port = base.pty()
    with base, FakeSickLms200(rate_hz=20) as laser:
        path = tmp_path / "bot.yaml"
        path.write_text(
            "name: bot\n"
            "devices:\n"
            f"  position2d:0: {{driver: p2os, port: {port}, timeout_s: 0.05, "
            "reconnect_s: 0.05, pulse_s: 0.1, sip_timeout_s: 0.5}\n"
            f"  laser:0: {{driver: sicklms200, port: {laser.url}}}\n"
            "arena:\n"
            "  size: [8, 6]\n"
            "  beacons:\n"
            "    - {name: source, id: 1, x: -3.4, y: 0.0}\n")
        yield path


def test_real_robots_run_at_the_rate_given_and_are_told_the_arena(
        robot_file: Path, capsys: pytest.CaptureFixture[str]) -> None:
    SEEN_OPTIONS.clear()
    assert main(["run", "--robot", str(robot_file), "--controller",
                 f"{__name__}:make_creep", "--duration", "1", "--rate", "20", "--set",
                 "mine=1", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["rate_hz"] == 20 and summary["complete"] is True
    assert 15 <= summary["steps"] <= 21
    (row,) = summary["robots"]
    assert row["robot"] == "bot" and row["controller"]["steps"] == summary["steps"]
    assert row["odometry_pose"]["x"] > 0.0
    (options,) = SEEN_OPTIONS
    assert options["beacons"] == [{"name": "source", "id": 1, "x": -3.4, "y": 0.0}]
    assert options["mine"] == 1


def test_a_set_value_that_is_no_yaml_is_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--controller", "wander", "--set", "speed=[1", *QUICK]) == 2
    line = one_error_line(capsys)
    assert "--set" in line and "speed" in line and "'[1'" in line


# -- robot and fleet files: rate, per-robot options and seeds, sections not used yet -----------

SEEN_DRAWS: list[int] = []


def make_drawing_creep(robot, rng, options):  # type: ignore[no-untyped-def]
    """A creep that draws once from its random stream, so the test sees whose stream it got."""
    SEEN_DRAWS.append(int(rng.integers(1 << 62)))
    return Creep(robot, rng, options)


@pytest.fixture
def two_base_fleet(tmp_path: Path):  # type: ignore[no-untyped-def]
    """A fleet of two fake P2OS bases on pseudo-terminals: one by reference to a robot file
    (its own seed, options and rate), one inline."""
    from pshal.drivers.p2os.fake import FakeP2osRobot

    quick = "timeout_s: 0.05, reconnect_s: 0.05, pulse_s: 0.1, sip_timeout_s: 0.5"
    one, two = FakeP2osRobot(sip_period_s=0.05), FakeP2osRobot(sip_period_s=0.05)
    ports = one.pty(), two.pty()
    with one, two:
        (tmp_path / "robots").mkdir()
        (tmp_path / "robots" / "base.yaml").write_text(
            "name: base\nrate_hz: 20\nseed: 5\noptions: {mine: file, theirs: file}\n"
            f"devices:\n  position2d:0: {{driver: p2os, port: /dev/null, {quick}}}\n")
        path = tmp_path / "fleet.yaml"
        path.write_text(
            "options: {fleet: yes}\n"
            "robots:\n"
            f"  - {{file: robots/base.yaml, name: a, devices: {{position2d:0: {{port: "
            f"{ports[0]}}}}}}}\n"
            f"  - {{name: b, id: 1, rate_hz: 20, options: {{mine: b}}, devices: "
            f"{{position2d:0: {{driver: p2os, port: {ports[1]}, {quick}}}}}}}\n"
            "serve: {port: 7000}\n"
            "bus: {key_env: PSHAL_TEST_FLEET_KEY}\n")
        yield path


def test_a_fleet_runs_at_its_rate_with_each_robots_options_and_seed(
        two_base_fleet: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import numpy as np

    from pshal.hal.controller import robot_rngs

    SEEN_OPTIONS.clear()
    SEEN_DRAWS.clear()
    assert main(["run", "--robot", str(two_base_fleet), "--controller",
                 f"{__name__}:make_drawing_creep", "--duration", "1", "--seed", "9",
                 "--set", "theirs=cli", "--json"]) == 0
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    assert summary["rate_hz"] == 20 and 15 <= summary["steps"] <= 21
    a, b = SEEN_OPTIONS
    # Lowest first: the robot file, the fleet's defaults, the entry, the command line.
    assert (a["mine"], a["theirs"], a["fleet"]) == ("file", "cli", True)
    assert (b["mine"], b["theirs"], b["fleet"]) == ("b", "cli", True)
    assert a["dt_s"] == b["dt_s"] == pytest.approx(0.05)
    # a's own seed; b's derived from the run seed for its place, as before fleets had seeds.
    expected = [int(np.random.default_rng(5).integers(1 << 62)),
                int(robot_rngs(9, 2)[1].integers(1 << 62))]
    draws = list(SEEN_DRAWS)
    assert draws == expected
    assert (f"{two_base_fleet}: bus, serve read and checked, not used by pshal run"
            in captured.err)


def test_the_rate_option_wins_over_the_files_rate(
        two_base_fleet: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--robot", str(two_base_fleet), "--controller",
                 f"{__name__}:make_creep", "--duration", "1", "--rate", "5", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["rate_hz"] == 5 and 3 <= summary["steps"] <= 6


def test_run_help_says_rate_wins_over_the_files_rate_hz(
        capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    assert "wins over the file's rate_hz" in help_text


def test_a_backend_as_a_driver_is_one_line_naming_the_file_and_key(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "bot.yaml"
    path.write_text("devices:\n  position2d:0: {driver: sim}\n")
    assert main(["run", "--robot", str(path), *QUICK]) == 2
    line = one_error_line(capsys)
    assert f"{path}: devices.position2d:0.driver: got 'sim'" in line
    assert "'sim' is a backend" in line and "p2os" in line


# -- random streams by robot id --------------------------------------------------------------

@pytest.fixture
def fake_bases(tmp_path: Path):  # type: ignore[no-untyped-def]
    """Three fake P2OS bases on pseudo-terminals; their ports."""
    from pshal.drivers.p2os.fake import FakeP2osRobot

    fakes = [FakeP2osRobot(sip_period_s=0.05) for _ in range(3)]
    ports = [f.pty() for f in fakes]
    for fake in fakes:
        fake.start()
    yield ports
    for fake in fakes:
        fake.stop()


def _base(port: str) -> str:
    return (f"{{position2d:0: {{driver: p2os, port: {port}, timeout_s: 0.05, reconnect_s: 0.05, "
            "pulse_s: 0.1, sip_timeout_s: 0.5}}")


def _draws(path: Path, capsys: pytest.CaptureFixture[str]) -> list[int]:
    SEEN_DRAWS.clear()
    assert main(["run", "--robot", str(path), "--controller", f"{__name__}:make_drawing_creep",
                 "--duration", "0.2", "--seed", "9", "--json"]) == 0
    capsys.readouterr()
    return list(SEEN_DRAWS)


def _first_draw(seed_sequence: Any) -> int:
    import numpy as np

    return int(np.random.default_rng(seed_sequence).integers(1 << 62))


def test_single_robot_processes_with_different_ids_draw_different_streams(
        fake_bases: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import numpy as np

    draws = []
    for robot_id, port in ((1, fake_bases[0]), (2, fake_bases[1])):
        path = tmp_path / f"bot{robot_id}.yaml"
        path.write_text(f"name: bot{robot_id}\nid: {robot_id}\ndevices: {_base(port)}\n")
        draws += _draws(path, capsys)
    assert draws[0] != draws[1]
    # Each from the run seed and its id.
    assert draws == [_first_draw(np.random.SeedSequence(9, spawn_key=(i,))) for i in (1, 2)]


def test_a_fleet_whose_ids_are_its_places_draws_the_streams_it_drew_by_place(
        fake_bases: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from pshal.hal.controller import robot_rngs

    path = tmp_path / "fleet.yaml"
    path.write_text("robots:\n" + "".join(
        f"  - {{name: r{i}, id: {i}, devices: {_base(port)}}}\n"
        for i, port in enumerate(fake_bases)))
    assert _draws(path, capsys) == [int(rng.integers(1 << 62)) for rng in robot_rngs(9, 3)]


def test_a_robots_own_seed_wins_over_its_id(
        fake_bases: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "bot.yaml"
    path.write_text(f"name: bot\nid: 4\nseed: 11\ndevices: {_base(fake_bases[0])}\n")
    assert _draws(path, capsys) == [_first_draw(11)]


def test_controller_rngs_by_id_equal_the_spawned_streams_by_place() -> None:
    from pshal.hal.controller import robot_rngs

    by_id = session.controller_rngs(5, 4, ids=[0, 1, 2, 3])
    assert ([int(g.integers(1 << 62)) for g in by_id]
            == [int(g.integers(1 << 62)) for g in robot_rngs(5, 4)])
    (seventh,) = session.controller_rngs(5, 1, ids=[7])
    assert int(seventh.integers(1 << 62)) == int(robot_rngs(5, 8)[7].integers(1 << 62))


# -- a hardware run's results: each robot's health -------------------------------------------

def _with_health(monkeypatch: pytest.MonkeyPatch, *health: Health) -> None:
    from pshal.hal.hardware import HardwareBackend

    monkeypatch.setattr(HardwareBackend, "health", lambda self: tuple(health))


def _run_creep(robot_file: Path, *extra: str) -> int:
    return main(["run", "--robot", str(robot_file), "--controller", f"{__name__}:make_creep",
                 "--duration", "0.3", *extra])   # a later --duration wins


def test_the_json_summary_gives_each_robots_state_faults_reconnects_and_time_held(
        robot_file: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    _with_health(monkeypatch, Health("bot", "running", 2, 3, 1.25, "laser:0: no scan for 2 s"))
    assert _run_creep(robot_file, "--json") == 0
    summary = json.loads(capsys.readouterr().out)
    (row,) = summary["robots"]
    assert (row["state"], row["faults"], row["reconnects"], row["held_s"], row["last_error"]) \
        == ("running", 2, 3, 1.25, "laser:0: no scan for 2 s")
    assert summary["mean"]["faults"] == 2 and summary["mean"]["held_s"] == 1.25
    assert {"state", "faults", "reconnects", "held s"} <= set(summary["legend"])


def test_the_table_has_the_health_columns_and_the_last_error_under_it(
        robot_file: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    _with_health(monkeypatch, Health("bot", "held", 1, 0, 0.5, "position2d:0: link down"))
    assert _run_creep(robot_file) == 0
    out = capsys.readouterr().out
    header = next(line for line in out.splitlines() if "robot" in line and "state" in line)
    assert [w in header for w in ("faults", "reconnects", "held s")] == [True] * 3
    row = next(line for line in out.splitlines() if " bot " in line)
    assert "held" in row
    table_end = max(i for i, line in enumerate(out.splitlines()) if line.startswith("└"))
    assert "bot: last error: position2d:0: link down" in out.splitlines()[table_end + 1:]
    assert "state: how the robot ended" in out


def test_a_run_whose_every_robot_was_given_up_exits_1_with_its_summary(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import threading

    from pshal.drivers.p2os.fake import FakeP2osRobot

    base = FakeP2osRobot(sip_period_s=0.05)
    port = base.pty()
    path = tmp_path / "bot.yaml"
    path.write_text(f"name: bot\nfaults: {{max_reconnects: 2}}\ndevices: {_base(port)}\n")
    with base:
        # The robot's computer gone for good once it has run a little: the port disappears.
        threading.Timer(0.5, base.stop).start()
        started = time.monotonic()
        status = _run_creep(path, "--duration", "30", "--json")
    assert status == 1
    assert time.monotonic() - started < 20
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    (row,) = summary["robots"]
    assert row["state"] == "given_up" and row["faults"] >= 1 and row["last_error"]
    assert summary["complete"] is False
    assert captured.err.strip().splitlines()[-1].startswith("pshal run: every robot given up")
    assert "not used by pshal run" not in captured.err   # the faults section is used


def test_a_run_with_one_robot_still_running_exits_0(
        two_base_fleet: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    _with_health(monkeypatch, Health("a", "given_up", 4, 3, 0.3, "position2d:0: gave up"),
                 Health("b", "running", 0, 0, 0.0, None))
    assert main(["run", "--robot", str(two_base_fleet), "--controller",
                 f"{__name__}:make_creep", "--duration", "0.3", "--json"]) == 0
    a, b = json.loads(capsys.readouterr().out)["robots"]
    assert (a["state"], b["state"]) == ("given_up", "running")
    assert b["last_error"] is None
