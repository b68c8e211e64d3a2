"""Tiny hand-made devices for controller tests: each returns whatever sample the test sets."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from pshal.hal.geometry import Pose2d, Size2d, Velocity2d
from pshal.hal.interfaces.blobfinder import Blob, BlobfinderData
from pshal.hal.interfaces.comms import CommsMessage
from pshal.hal.interfaces.fiducial import FiducialData, FiducialItem
from pshal.hal.interfaces.laser import LaserData
from pshal.hal.interfaces.position2d import Position2dData, Position2dGeometry
from pshal.hal.robot import Robot


class FakePosition2d:
    address = "position2d:0"

    def __init__(self) -> None:
        self.pose = Pose2d()
        self.commands: list[tuple[float, float]] = []
        self.power = False

    def latest(self) -> Position2dData:
        return Position2dData(0.0, self.pose, Velocity2d(), False)

    def set_cmd_vel(self, vx: float, va: float, vy: float = 0.0) -> None:
        self.commands.append((vx, va))

    def set_motor_power(self, on: bool) -> None:
        self.power = on

    def set_odometry(self, pose: Pose2d) -> None:
        self.pose = pose

    def geometry(self) -> Position2dGeometry:
        return Position2dGeometry(Pose2d(), Size2d(0.44, 0.38))


def scan(ranges: Any, fov: float = math.pi) -> LaserData:
    r = np.asarray(ranges, dtype=np.float32)
    res = fov / (r.size - 1)
    return LaserData(0.0, -fov / 2, fov / 2, res, 8.0, r, np.zeros(r.size, np.uint8))


class FakeLaser:
    address = "laser:0"

    def __init__(self, ranges: Any = None) -> None:
        self.sample = scan(np.full(181, 8.0) if ranges is None else ranges)

    def latest(self) -> LaserData:
        return self.sample

    def pose(self) -> Pose2d:
        return Pose2d()


class FakeFiducial:
    address = "fiducial:0"

    def __init__(self) -> None:
        self.items: tuple[FiducialItem, ...] = ()

    def see(self, beacon_id: int, range_m: float, bearing_rad: float = 0.0) -> None:
        self.items = (FiducialItem.from_polar(beacon_id, range_m, bearing_rad),)

    def latest(self) -> FiducialData:
        return FiducialData(0.0, self.items)


class FakeBlobfinder:
    address = "blobfinder:0"

    def __init__(self) -> None:
        self.blobs: tuple[Blob, ...] = ()

    def latest(self) -> BlobfinderData:
        return BlobfinderData(0.0, 80, 60, self.blobs)


class FakeComms:
    address = "comms:0"

    def __init__(self, robot_id: int) -> None:
        self._id = robot_id
        self.inbox: list[CommsMessage] = []
        self.sent: list[bytes] = []

    @property
    def robot_id(self) -> int:
        return self._id

    @property
    def dropped(self) -> int:
        return 0

    def send(self, payload: bytes) -> None:
        self.sent.append(payload)

    def receive(self) -> tuple[CommsMessage, ...]:
        out, self.inbox = tuple(self.inbox), []
        return out

    def deliver(self, sender: int, payload: bytes) -> None:
        self.inbox.append(CommsMessage(0.0, sender, Pose2d(), payload))


def blob(color: int, left: int, right: int, height: int, range_m: float = 0.0) -> Blob:
    top = 30 - height // 2
    bottom = top + height - 1
    return Blob(0, color, (right - left + 1) * height, (left + right) // 2, 30, left, right,
                top, bottom, range_m)


def fake_robot(robot_id: int = 0) -> tuple[Robot, dict[str, Any]]:
    devices: dict[str, Any] = {
        "position2d:0": FakePosition2d(),
        "laser:0": FakeLaser(),
        "fiducial:0": FakeFiducial(),
        "blobfinder:0": FakeBlobfinder(),
        "comms:0": FakeComms(robot_id),
    }
    return Robot(f"r{robot_id}", robot_id, devices), devices


BEACONS = [{"name": "source", "id": 1, "x": -3.0, "y": 0.0},
           {"name": "sink", "id": 2, "x": 3.0, "y": 0.0}]
