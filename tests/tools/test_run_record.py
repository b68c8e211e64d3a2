"""``pshal run --record`` as a user runs it: in a real process, stopped by a signal sent to its
whole process group as a closed terminal does, leaving a finished log that replays."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader

from pshal.tools.cli import main

ROOT = Path(__file__).resolve().parents[2]


def _until_it_records(proc: subprocess.Popen[str], log: Path) -> None:
    deadline = time.monotonic() + 60
    while not (log.exists() and log.stat().st_size > 200_000):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "the recording never grew"
        time.sleep(0.1)


def test_sighup_to_the_process_group_leaves_a_finished_log_that_replays(tmp_path: Path) -> None:
    """The writer process is in the same group: it must outlive the hang-up, and the
    forkserver that started it (which does not) must not make it look dead."""
    log = tmp_path / "hup.mcap"
    proc = subprocess.Popen(
        [sys.executable, "-m", "pshal", "run", "--duration", "3600", "--seed", "2",
         "--record", str(log), "--no-progress"],
        cwd=ROOT, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True)
    try:
        _until_it_records(proc, log)
        os.killpg(proc.pid, signal.SIGHUP)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 128 + signal.SIGHUP, err
    assert "interrupted by SIGHUP" in err and "error" not in err
    with open(log, "rb") as f:
        summary = make_reader(f).get_summary()     # a finished file: summary and index
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count > 1000
    replay = subprocess.run([sys.executable, "-m", "pshal", "replay", str(log),
                             "--controller", "transport"], cwd=ROOT, capture_output=True,
                            text=True, timeout=120)
    assert replay.returncode == 0, replay.stdout + replay.stderr
    assert "match the log bit for bit" in replay.stdout


# -- real robots: fake devices on pseudo-terminals -------------------------------------------

@pytest.fixture
def robot_file(tmp_path: Path):  # type: ignore[no-untyped-def]
    """A robot file for a fake P2OS base and a fake SICK laser (what ``pshal fake`` serves)."""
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
            "  size: [8, 6]\n")
        yield path


def test_a_real_robots_run_is_recorded_and_replays_bit_for_bit(
        robot_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "bot.mcap"
    before = time.time_ns()
    assert main(["run", "--robot", str(robot_file), "--controller", "wander", "--duration",
                 "1.5", "--rate", "20", "--seed", "4", "--set", "speed=0.2", "--record",
                 str(log), "--no-progress"]) == 0
    after = time.time_ns()
    assert "recorded to" in capsys.readouterr().err
    with open(log, "rb") as f:
        reader = make_reader(f)
        times = [m.log_time for _, c, m in reader.iter_messages(topics=["/pshal/tick"])]
        commands = [c.topic for _, c, m in reader.iter_messages()
                    if c.topic.endswith("/cmd_vel")]
        attachments = {a.name: a.data for a in reader.iter_attachments()}
    assert len(times) >= 20 and commands
    assert before <= times[0] <= times[-1] <= after     # Unix-epoch time, not 1970
    assert set(attachments) == {"bot.yaml", "controller_options.json"}
    assert attachments["bot.yaml"] == robot_file.read_bytes()
    (options,) = json.loads(attachments["controller_options.json"])
    assert options["speed"] == 0.2 and options["arena_size"] == [8, 6]
    assert main(["replay", str(log)]) == 0            # the logged controller, checked
    out = capsys.readouterr().out
    assert "wander replayed" in out and "match the log bit for bit" in out


def test_secrets_never_reach_the_attachments(tmp_path: Path) -> None:
    from pshal.tools.session import run_attachments

    robot = tmp_path / "r.yaml"
    robot.write_text("name: r\nfleet: {key_file: k.txt}\ntoken: abc\n")
    got = run_attachments(robot_file=str(robot), options={"speed": 1, "password": "p"})
    assert b"abc" not in got["r.yaml"] and b"k.txt" in got["r.yaml"]
    assert json.loads(got["controller_options.json"]) == {"speed": 1,
                                                          "password": "<not recorded>"}


def test_a_signal_during_a_tick_stops_the_run_at_its_end() -> None:
    """Every controller of the tick the signal arrived in is stepped; none of the next."""
    from pshal.hal.clock import SimClock
    from pshal.hal.robot import Robot
    from pshal.hal.runner import LockstepRunner
    from pshal.tools.session import Interrupted, stop_on_signals

    class World:
        def __init__(self) -> None:
            self.robots = [Robot("a", 0, {}), Robot("b", 1, {})]
            self.clock = SimClock(0.1)
            self.dt_s = 0.1

        def step(self) -> None:
            self.clock.tick()

        def configure(self) -> None: ...
        def activate(self) -> None: ...
        def deactivate(self) -> None: ...
        def close(self) -> None: ...
        def check(self) -> None: ...

    stepped: list[str] = []

    class Step:
        def __init__(self, name: str) -> None:
            self.name = name

        def step(self, now: float) -> None:
            stepped.append(f"{self.name}@{now:.1f}")
            if self.name == "a" and now > 0.15:
                os.kill(os.getpid(), signal.SIGTERM)   # handled before this returns

    with stop_on_signals() as stop, pytest.raises(Interrupted) as stopped:
        LockstepRunner(World(), [Step("a"), Step("b")], observers=[stop]).run(max_ticks=5)
    assert stopped.value.signum == signal.SIGTERM
    assert stepped == ["a@0.1", "b@0.1", "a@0.2", "b@0.2"]


def test_a_hil_run_is_recorded_and_replays_bit_for_bit(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "hil.mcap"
    assert main(["hil", "--duration", "2", "--rate", "10", "--record", str(log),
                 "--no-direct"]) == 0
    assert "recorded to" in capsys.readouterr().out
    with open(log, "rb") as f:
        attachments = {a.name for a in make_reader(f).iter_attachments()}
    assert {"hil-fleet.yaml", "controller_options.json"} <= attachments
    assert main(["replay", str(log)]) == 0
    assert "match the log bit for bit" in capsys.readouterr().out
