"""``pshal fleet run`` of nine fake Pioneers, each robot in its own process: one process
SIGKILLed mid-run stops only its robot (the fake's watchdog), the other eight go on, and
``pshal fleet stop`` stops every robot over the bus within 0.5 s."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from fleet_fakes import serve_fakes

from pshal.drivers.p2os.fake import FakeP2osRobot
from pshal.tools.cmd_fleet import send_control

KEY_ENV = "PSHAL_TEST_FLEET_KEY"
KEY = "nine pioneers, one key, never in the file"
N = 9

#: A controller that only drives forward slowly (the fleet's plumbing is under test, not a
#: behaviour), importable from the run's folder as creep:make_creep.
CREEP = '''
class Creep:
    def __init__(self, robot, rng, options):
        self.robot = robot
        self.steps = 0

    def step(self, now):
        self.steps += 1
        self.robot.position2d().set_cmd_vel(0.1, 0.0)

    def summary(self):
        return {"steps": self.steps}


def make_creep(robot, rng, options):
    return Creep(robot, rng, options)
'''


def wait_for(condition: Callable[[], bool], timeout_s: float) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if condition():
            return True
        time.sleep(0.01)
    return condition()


def moving(fake: FakeP2osRobot) -> bool:
    return any(abs(w) > 0 for w in fake.wheel_speeds_mm_s)


def children(pid: int) -> dict[str, int]:
    """The supervisor's robot processes: robot name → pid (from /proc)."""
    out = {}
    kids = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    for kid in kids:
        cmd = Path(f"/proc/{kid}/cmdline").read_bytes().split(b"\0")
        if b"--only" in cmd:
            out[cmd[cmd.index(b"--only") + 1].decode()] = int(kid)
    return out


@pytest.fixture
def fakes() -> Iterator[list[FakeP2osRobot]]:
    with serve_fakes(N) as robots:
        yield robots


def fleet_file(tmp_path: Path, fakes: list[FakeP2osRobot]) -> Path:
    lines = ["rate_hz: 10", f"bus: {{key_env: {KEY_ENV}}}", "robots:"]
    for i, fake in enumerate(fakes):
        lines.append(f"  - name: robot{i}")
        lines.append("    devices:")
        lines.append(f'      position2d:0: {{driver: p2os, port: "socket://127.0.0.1:'
                     f'{fake.tcp_port}"}}')  # type: ignore[attr-defined]
    path = tmp_path / "fleet.yaml"
    path.write_text("\n".join(lines) + "\n")
    (tmp_path / "creep.py").write_text(CREEP)
    return path


def test_a_killed_robot_process_stops_only_its_robot_and_fleet_stop_stops_all(
        tmp_path: Path, fakes: list[FakeP2osRobot], monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(KEY_ENV, KEY)
    fleet = fleet_file(tmp_path, fakes)
    supervisor = subprocess.Popen(
        [sys.executable, "-m", "pshal", "fleet", "run", str(fleet), "--controller",
         "creep:make_creep", "--duration", "60", "--no-progress", "--json",
         "--logs", str(tmp_path / "logs")],
        cwd=tmp_path, env={**os.environ, KEY_ENV: KEY}, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True)
    try:
        assert wait_for(lambda: all(moving(f) for f in fakes), 60.0), \
            [moving(f) for f in fakes]
        victim = children(supervisor.pid)["robot4"]
        os.kill(victim, signal.SIGKILL)
        # Nothing commands robot4 now: its own watchdog (1 s) stops it; the others go on.
        assert wait_for(lambda: fakes[4].watchdog_trips >= 1 and not moving(fakes[4]), 3.0)
        others = [f for i, f in enumerate(fakes) if i != 4]
        assert all(moving(f) for f in others)
        time.sleep(0.5)
        assert all(moving(f) for f in others)

        sent = send_control(str(fleet), "STOP")
        assert wait_for(lambda: not any(moving(f) for f in fakes), 2.0)
        stopped = time.time()
        print(f"fleet stop: every robot stopped {stopped - sent:.3f} s after the first send")
        assert stopped - sent <= 0.5, f"fleet stop took {stopped - sent:.3f} s"
        time.sleep(0.5)   # held: no robot starts again
        assert not any(moving(f) for f in fakes)
    finally:
        supervisor.send_signal(signal.SIGTERM)
        out, err = supervisor.communicate(timeout=30)
    assert supervisor.returncode == 128 + signal.SIGTERM, err
    rows = {r["robot"]: r for r in json.loads(out)["robots"]}
    assert rows["robot4"]["state"] == "crashed"
    assert rows["robot4"]["process"] == "killed by SIGKILL"
    assert "robot robot4: process killed by SIGKILL" in err
    for name, r in rows.items():
        if name != "robot4":
            assert r["process"] == "exit 143", r
            assert r["controller"]["steps"] > 10
    assert (tmp_path / "logs" / "robot0.log").exists()
