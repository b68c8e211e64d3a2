"""What the fleet bus tests share: a free TCP port, the key, a comms driver in this process
and robot / rogue processes (``robot_process.py``, ``rogue_process.py``) as real processes."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path
from typing import Any

from pshal.drivers.zenohbus.driver import ZenohComms
from pshal.hal.clock import WallClock
from pshal.hal.config import ConfigNode
from pshal.hal.geometry import Pose2d

HERE = Path(__file__).parent
KEY_ENV = "PSHAL_TEST_FLEET_KEY"
KEY = "correct horse battery staple, fleet of nine"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class FixedPose:
    """A position2d whose odometry reads one pose (the robot's own estimate)."""

    address = "position2d:0"

    def __init__(self, x: float, y: float) -> None:
        self.pose = Pose2d(x, y, 0.0)

    def latest(self) -> FixedPose:
        return self


def comms_driver(robot_id: int, x: float, y: float, *, prefix: str, **bus: Any) -> ZenohComms:
    options = {"driver": "zenohbus", "id": robot_id, "key_env": KEY_ENV, "prefix": prefix,
               **bus}
    return ZenohComms("comms:0", ConfigNode(options, "fleet.yaml", ("comms:0",)),
                      {"position2d:0": FixedPose(x, y)}, WallClock())


class Processes:
    """Child processes started by a test, their JSON output collected, all killed at the end."""

    def __init__(self) -> None:
        self.procs: list[subprocess.Popen[str]] = []

    def start(self, script: str, *args: str) -> subprocess.Popen[str]:
        env = {**os.environ, KEY_ENV: KEY}
        proc = subprocess.Popen([sys.executable, str(HERE / script), *args], env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.procs.append(proc)
        return proc

    @staticmethod
    def result(proc: subprocess.Popen[str], timeout: float = 30.0) -> dict[str, Any]:
        out, err = proc.communicate(timeout=timeout)
        assert proc.returncode == 0, err
        return dict(json.loads(out.strip().splitlines()[-1]))

    def kill_all(self) -> None:
        for proc in self.procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
