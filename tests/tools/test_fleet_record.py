"""``pshal fleet run --record``: each robot process records its own log, as ``pshal run
--robot --record`` does; one robot's log replays bit for bit; the fleet key is in no log."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from fleet_fakes import serve_fakes
from mcap.reader import make_reader

from pshal.drivers.p2os.fake import FakeP2osRobot
from pshal.tools.cli import main

KEY_ENV = "PSHAL_TEST_FLEETREC_KEY"
KEY = "three pioneers and a secret 7f3a9c"
N = 3

#: A controller whose commands come from its random stream, so a replay that matches them
#: has rebuilt the robot's stream too.
JITTER = '''
class Jitter:
    def __init__(self, robot, rng, options):
        self.robot, self.rng, self.steps = robot, rng, 0

    def step(self, now):
        self.steps += 1
        self.robot.position2d().set_cmd_vel(0.05 + 0.1 * float(self.rng.random()), 0.0)

    def summary(self):
        return {"steps": self.steps}


def make_jitter(robot, rng, options):
    return Jitter(robot, rng, options)
'''


@pytest.fixture
def fakes() -> Iterator[list[FakeP2osRobot]]:
    with serve_fakes(N) as robots:
        yield robots


def fleet_file(tmp_path: Path, fakes: list[FakeP2osRobot], extra: str = "") -> Path:
    lines = ["rate_hz: 20", f"bus: {{key_env: {KEY_ENV}}}", *([extra] if extra else []),
             "robots:"]
    for i, fake in enumerate(fakes):
        lines.append(f"  - name: robot{i}")
        lines.append("    devices:")
        lines.append(f'      position2d:0: {{driver: p2os, port: "socket://127.0.0.1:'
                     f'{fake.tcp_port}"}}')  # type: ignore[attr-defined]
    path = tmp_path / "fleet.yaml"
    path.write_text("\n".join(lines) + "\n")
    (tmp_path / "jitter.py").write_text(JITTER)
    return path


def everything_logged(log: Path) -> bytes:
    """Every attachment, metadata record and message payload of ``log``, read back by the
    mcap library (so compression cannot hide a key)."""
    with open(log, "rb") as f:
        reader = make_reader(f)
        parts = [a.name.encode() + a.data for a in reader.iter_attachments()]
        parts += [json.dumps(m.metadata).encode() for m in reader.iter_metadata()]
        parts += [m.data for _, _, m in reader.iter_messages()]
    return b"\n".join(parts)


def test_each_robot_records_its_own_log_that_replays_and_holds_no_key(
        tmp_path: Path, fakes: list[FakeP2osRobot]) -> None:
    fleet = fleet_file(tmp_path, fakes)
    env = {**os.environ, KEY_ENV: KEY}
    (tmp_path / "logs").mkdir()
    before = time.time_ns()
    run = subprocess.run(
        [sys.executable, "-m", "pshal", "fleet", "run", str(fleet), "--controller",
         "jitter:make_jitter", "--duration", "1.5", "--seed", "5", "--no-progress", "--json",
         "--record", "logs/{robot}.mcap"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60)
    after = time.time_ns()
    assert run.returncode == 0, run.stderr
    logs = sorted((tmp_path / "logs").glob("*.mcap"))
    assert [p.name for p in logs] == [f"robot{i}.mcap" for i in range(N)]
    for i, log in enumerate(logs):
        with open(log, "rb") as f:
            reader = make_reader(f)
            times = [m.log_time for _, _, m in reader.iter_messages(topics=["/pshal/tick"])]
            commands = [m for _, c, m in reader.iter_messages()
                        if c.topic.endswith("/cmd_vel")]
            names = {a.name for a in reader.iter_attachments()}
        assert len(times) >= 10 and commands
        assert before <= times[0] <= times[-1] <= after    # Unix-epoch time
        assert names == {"fleet.yaml", "controller_options.json"}
        logged = everything_logged(log)
        assert KEY.encode() not in logged and b"7f3a9c" not in logged
        assert f"robot{i}".encode() in logged                # the search can find things
    replay = subprocess.run([sys.executable, "-m", "pshal", "replay", str(logs[1])],
                            cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert replay.returncode == 0, replay.stdout + replay.stderr
    assert "match the log bit for bit" in replay.stdout, replay.stdout
    print(replay.stdout)


def test_a_fleet_stopped_by_sigterm_leaves_finished_logs_that_replay(
        tmp_path: Path, fakes: list[FakeP2osRobot]) -> None:
    fleet = fleet_file(tmp_path, fakes)
    supervisor = subprocess.Popen(
        [sys.executable, "-m", "pshal", "fleet", "run", str(fleet), "--controller",
         "jitter:make_jitter", "--duration", "60", "--seed", "9", "--no-progress", "--json",
         "--record", "{robot}.mcap"],
        cwd=tmp_path, env={**os.environ, KEY_ENV: KEY}, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 30
        while not all(f.wheel_speeds_mm_s[0] > 0 for f in fakes):   # every robot driving
            assert supervisor.poll() is None and time.monotonic() < deadline
            time.sleep(0.05)
        time.sleep(0.5)
    finally:
        supervisor.send_signal(signal.SIGTERM)
        _, err = supervisor.communicate(timeout=30)
    assert supervisor.returncode == 128 + signal.SIGTERM, err
    for i in range(N):
        with open(tmp_path / f"robot{i}.mcap", "rb") as f:
            summary = make_reader(f).get_summary()       # a finished file: summary and index
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count > 10
    replay = subprocess.run([sys.executable, "-m", "pshal", "replay",
                             str(tmp_path / "robot2.mcap")],
                            cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert replay.returncode == 0, replay.stdout + replay.stderr
    assert "match the log bit for bit" in replay.stdout, replay.stdout


def test_the_fleet_files_record_path_is_honoured_and_never_overwritten(
        tmp_path: Path, fakes: list[FakeP2osRobot], monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    fleet = fleet_file(tmp_path, fakes, "record: {path: 'rec-{robot}.mcap'}")
    (tmp_path / "lab").mkdir()
    fleet = fleet.rename(tmp_path / "lab" / "fleet.yaml")   # the path is relative to it
    monkeypatch.setenv(KEY_ENV, KEY)
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    args = ["fleet", "run", str(fleet), "--only", "robot2", "--controller",
            "jitter:make_jitter", "--duration", "0.5"]
    assert main(args) == 0
    log = tmp_path / "lab" / "rec-robot2.mcap"
    assert log.exists() and not list(tmp_path.glob("*.mcap"))
    assert not (tmp_path / "lab" / "rec-robot0.mcap").exists()
    stamp = log.stat().st_mtime_ns
    capsys.readouterr()
    assert main(args) == 2                               # an existing log: refused
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "exists; pass --force" in err[0] and "rec-robot2.mcap" in err[0]
    assert log.stat().st_mtime_ns == stamp
    assert main([*args, "--force"]) == 0
    assert log.stat().st_mtime_ns != stamp


def test_a_key_from_a_key_file_is_in_no_log(tmp_path: Path, fakes: list[FakeP2osRobot],
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    fleet = fleet_file(tmp_path, fakes)
    fleet.write_text(fleet.read_text().replace(f"key_env: {KEY_ENV}", "key_file: fleet.key"))
    (tmp_path / "fleet.key").write_text(KEY + "\n")
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    assert main(["fleet", "run", str(fleet), "--only", "robot1", "--controller",
                 "jitter:make_jitter", "--duration", "0.5", "--record", "one.mcap"]) == 0
    logged = everything_logged(tmp_path / "one.mcap")
    assert b"fleet.key" in logged                          # where the key is: fine
    assert KEY.encode() not in logged and b"7f3a9c" not in logged


@pytest.mark.parametrize("record, said", [
    ("all.mcap", "put {robot}"), ("r-{robot}.txt", "MCAP file"),
    ("r-{robot}-{name}.mcap", "only {…} a path may have is {robot}")])
def test_bad_record_paths_are_one_line_before_any_robot_starts(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], record: str, said: str) -> None:
    fleet = tmp_path / "f.yaml"
    fleet.write_text("robots:\n  - {name: a, devices: {}}\n  - {name: b, devices: {}}\n")
    assert main(["fleet", "run", str(fleet), "--record", str(tmp_path / record)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and said in err[0], err
    assert not list(tmp_path.glob("*.mcap"))


def test_a_running_robot_is_not_given_a_second_log(tmp_path: Path,
                                                    fakes: list[FakeP2osRobot]) -> None:
    """Two fleets recording to the same logs: the second is refused, the first unharmed."""
    fleet = fleet_file(tmp_path, fakes)
    (tmp_path / "robot0.mcap").write_bytes(b"not yours")
    run = subprocess.run(
        [sys.executable, "-m", "pshal", "fleet", "run", str(fleet), "--controller",
         "jitter:make_jitter", "--duration", "0.5", "--record", "{robot}.mcap"],
        cwd=tmp_path, env={**os.environ, KEY_ENV: KEY}, capture_output=True, text=True,
        timeout=60)
    assert run.returncode == 2, run.stderr
    assert "robot0.mcap' exists; pass --force" in run.stderr
    assert (tmp_path / "robot0.mcap").read_bytes() == b"not yours"
    assert not (tmp_path / "robot1.mcap").exists()
