"""Samples are immutable and shaped like Player's."""

import dataclasses
import math

import numpy as np
import pytest

from pshal.hal.geometry import Pose2d, Velocity2d, normalize_angle
from pshal.hal.interfaces import FiducialItem, LaserData, Position2dData


def scan(ranges: list[float]) -> LaserData:
    return LaserData(1.0, -math.pi / 2, math.pi / 2, math.pi / 2, 8.0, ranges, [0] * len(ranges))


def test_laser_arrays_are_read_only_copies() -> None:
    src = np.array([1.0, 2.0, 3.0])
    data = scan(list(src))
    with pytest.raises(ValueError):
        data.ranges[0] = 5.0
    assert data.ranges.dtype == np.float32


def test_laser_bearings_follow_player() -> None:
    data = scan([1.0, 2.5, 8.0])
    np.testing.assert_allclose(data.bearings, [-math.pi / 2, 0.0, math.pi / 2])


def test_laser_rejects_mismatched_intensity() -> None:
    with pytest.raises(ValueError, match="intensities"):
        LaserData(0.0, 0.0, 1.0, 0.5, 8.0, [1.0, 2.0, 3.0], [1, 2])


def test_laser_equality_compares_arrays() -> None:
    assert scan([1.0, 2.0]) == scan([1.0, 2.0])
    assert scan([1.0, 2.0]) != scan([1.0, 2.5])


def test_position2d_is_frozen() -> None:
    d = Position2dData(0.1, Pose2d(1, 2, 0.5), Velocity2d(0.2, 0, 0.1), False)
    with pytest.raises(dataclasses.FrozenInstanceError):
        d.stall = True  # type: ignore[misc]


def test_fiducial_polar_round_trip() -> None:
    item = FiducialItem.from_polar(3, 2.0, 0.5)
    assert item.range == pytest.approx(2.0)
    assert item.bearing == pytest.approx(0.5)


def test_normalize_angle_wraps() -> None:
    assert normalize_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert normalize_angle(-math.pi) == pytest.approx(-math.pi)


def test_pose_compose_and_bearing() -> None:
    p = Pose2d(1.0, 1.0, math.pi / 2)
    q = p.compose(Pose2d(1.0, 0.0, 0.0))
    assert (q.x, q.y) == pytest.approx((1.0, 2.0))
    assert p.bearing_to(1.0, 2.0) == pytest.approx(0.0)


def test_laser_takes_read_only_arrays_without_copying_and_copies_writable_ones() -> None:
    frozen = np.array([1.0, 2.0], dtype=np.float32)
    frozen.setflags(write=False)
    writable = np.array([1.0, 2.0], dtype=np.float32)
    a = LaserData(0.0, 0.0, 1.0, 1.0, 8.0, frozen, [])
    b = LaserData(0.0, 0.0, 1.0, 1.0, 8.0, writable, [])
    assert a.ranges is frozen
    assert b.ranges is not writable
    writable[0] = 7.0
    assert b.ranges[0] == 1.0
