"""One validation path: the simulator, P2OS (the fake P2OS on a real pty) and replay refuse
the same bad position2d commands with a CommandError naming the robot's device, and accept the
same good ones (``hal/interfaces/position2d.py``'s check functions)."""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "drivers" / "p2os"))
from p2os_support import connected, fake_robot
from recorder_fakes import FakeWorld

from pshal.drivers.replay import ReplayBackend
from pshal.hal import running
from pshal.hal.errors import CommandError
from pshal.hal.geometry import Pose2d
from pshal.hal.interfaces.position2d import check_cmd_vel, check_motor_power, check_pose
from pshal.hal.recorder import record_backend
from pshal.sim_backend.world import SimBackend

NAN, INF = float("nan"), float("inf")


class _Pose:
    """Anything with x, y, yaw is taken as a pose."""

    def __init__(self, x: Any, y: Any, yaw: Any) -> None:
        self.x, self.y, self.yaw = x, y, yaw


#: (method, arguments) every backend must refuse
BAD: list[tuple[str, tuple[Any, ...]]] = [
    ("set_cmd_vel", (True, 0.0)),
    ("set_cmd_vel", (0.0, False)),
    ("set_cmd_vel", (0.0, 0.0, True)),
    ("set_cmd_vel", (np.bool_(True), 0.0)),
    ("set_cmd_vel", (NAN, 0.0)),
    ("set_cmd_vel", (0.0, INF)),
    ("set_cmd_vel", (0.0, 0.0, -INF)),
    ("set_cmd_vel", ("0.5", 0.0)),
    ("set_cmd_vel", (None, 0.0)),
    ("set_cmd_vel", (0.1, [0.2])),
    ("set_motor_power", (1,)),
    ("set_motor_power", (0,)),
    ("set_motor_power", ("off",)),
    ("set_motor_power", (None,)),
    ("set_odometry", (Pose2d(NAN, 0.0, 0.0),)),
    ("set_odometry", (Pose2d(0.0, INF, 0.0),)),
    ("set_odometry", (_Pose(0.0, 0.0, True),)),
    ("set_odometry", (_Pose("1", 0.0, 0.0),)),
    ("set_odometry", ((1.0, 2.0, 0.0),)),
]

#: (method, arguments) every backend must accept
GOOD: list[tuple[str, tuple[Any, ...]]] = [
    ("set_cmd_vel", (0.1, 0.0)),
    ("set_cmd_vel", (0, 0)),
    ("set_cmd_vel", (np.float32(0.05), np.float64(-0.1), 0.0)),
    ("set_cmd_vel", (-0.1, 0.2, 0.0)),
    ("set_motor_power", (True,)),
    ("set_motor_power", (np.bool_(False),)),
    ("set_motor_power", (True,)),
    ("set_odometry", (Pose2d(1.0, -2.0, 0.5),)),
    ("set_odometry", (_Pose(0, 1, np.float64(0.25)),)),
    ("reset_odometry", ()),
    ("set_cmd_vel", (0.0, 0.0)),
]


@contextmanager
def sim_position2d(tmp_path: Path) -> Iterator[tuple[Any, str]]:
    backend = SimBackend.from_file(None, seed=1)
    with running(backend):
        backend.step()
        yield backend.robots[0].position2d(), f"robot {backend.robots[0].name!r} position2d:0"


@contextmanager
def p2os_position2d(tmp_path: Path) -> Iterator[tuple[Any, str]]:
    fake = fake_robot()
    with connected(fake, fake.pty()) as driver:
        yield driver.device, "position2d:0"


@contextmanager
def replay_position2d(tmp_path: Path) -> Iterator[tuple[Any, str]]:
    path = tmp_path / "run.mcap"
    backend, _ = record_backend(FakeWorld(1, seed=1), path, {"seed": 1})
    with running(backend):
        backend.step()
        backend.step()
    replay = ReplayBackend(path)
    with running(replay):
        replay.step()
        yield replay.robots[0].position2d(), "robot 'r0' position2d:0"


BACKENDS: dict[str, Callable[[Path], Any]] = {
    "sim": sim_position2d,
    "p2os": p2os_position2d,
    "replay": replay_position2d,
}


@pytest.fixture(params=list(BACKENDS))
def position2d(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[tuple[Any, str]]:
    with BACKENDS[request.param](tmp_path) as device:
        yield device


def test_every_backend_refuses_the_same_bad_commands_naming_its_device(
        position2d: tuple[Any, str]) -> None:
    device, where = position2d
    for method, args in BAD:
        with pytest.raises(CommandError) as refused:
            getattr(device, method)(*args)
        assert where in str(refused.value), (method, args, str(refused.value))


def test_every_backend_accepts_the_same_good_commands(position2d: tuple[Any, str]) -> None:
    device, _ = position2d
    for method, args in GOOD:
        getattr(device, method)(*args)


def test_a_refused_message_says_the_command_argument_and_value() -> None:
    with pytest.raises(CommandError, match=r"^robot 'r0' position2d:0 set_cmd_vel va: got nan;"):
        check_cmd_vel(0.0, NAN, where="robot 'r0' position2d:0")
    with pytest.raises(CommandError, match=r"set_motor_power on: got 1; expected True or False"):
        check_motor_power(1, where="p")
    with pytest.raises(CommandError, match=r"set_odometry yaw: got inf"):
        check_pose(Pose2d(0.0, 0.0, INF), where="p")


def test_accepted_values_come_back_as_plain_floats_and_bools() -> None:
    vel = check_cmd_vel(np.float32(0.5), 1, where="p")
    assert vel == (0.5, 1.0, 0.0)
    assert [type(v) for v in vel] == [float, float, float]
    assert check_motor_power(np.bool_(True), where="p") is True
    pose = check_pose(_Pose(1, np.float64(2.0), 0), where="p")
    assert pose == Pose2d(1.0, 2.0, 0.0) and type(pose.x) is float and type(pose.yaw) is float
