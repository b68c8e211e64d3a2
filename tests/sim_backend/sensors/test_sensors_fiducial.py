"""Simulated fiducial finder: range, bearing, field of view, line of sight, id range."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pshal.hal.interfaces.fiducial import FiducialItem
from pshal.sim_backend.sensors.fiducial import FiducialSpec, fiducial_scans
from pshal.sim_backend.sensors.scene import (
    StaticGeometry,
    build_scene,
    concatenate_static,
    static_geometry,
)

pytestmark = pytest.mark.usefixtures("kernel")

ROBOT_L, ROBOT_W = 0.5, 0.4
BEACON_SIZE = 0.2


def detect(poses: list[list[float]], beacons: list[list[float]], spec: FiducialSpec | None = None,
           walls: StaticGeometry | None = None) -> tuple[FiducialItem, ...]:
    """What robot 0's fiducial sensor reports; beacon k has id 10 + k."""
    p = np.array(poses, dtype=float)
    static = static_geometry(beacon_xy=beacons, beacon_size=BEACON_SIZE, beacon_reflect=1)
    if walls is not None:
        static = concatenate_static([static, walls])
    scene = build_scene(static, p, ROBOT_L, ROBOT_W)
    ids = 10 + np.arange(len(beacons))
    return fiducial_scans(scene, p, spec or FiducialSpec(), np.arange(len(p)), beacons, ids)[0]


def test_beacon_in_range_fov_and_sight_is_detected_with_range_and_bearing() -> None:
    (item,) = detect([[0.0, 0.0, 0.0]], [[3.0, 2.0]])
    assert item.id == 10
    assert item.range == pytest.approx(math.sqrt(13.0))
    assert item.bearing == pytest.approx(math.atan2(2.0, 3.0))
    assert item.pose.pyaw == 0.0


def test_items_are_what_from_polar_builds() -> None:
    (item,) = detect([[0.0, 0.0, 0.0]], [[3.0, 2.0]])
    expected = FiducialItem.from_polar(10, math.sqrt(13.0), math.atan2(2.0, 3.0), 0.0)
    assert item.id == expected.id
    assert item.pose.px == pytest.approx(expected.pose.px)
    assert item.pose.py == pytest.approx(expected.pose.py)
    assert item.upose == expected.upose


def test_bearing_is_relative_to_the_robot_heading() -> None:
    (item,) = detect([[1.0, 1.0, math.pi / 2]], [[3.0, 2.0]])
    # Seen from (1, 1) the beacon is at (2, 1), world angle 26.57°; heading 90° → -63.43°.
    assert item.bearing == pytest.approx(math.atan2(1.0, 2.0) - math.pi / 2)
    assert item.range == pytest.approx(math.sqrt(5.0))


def test_sensor_offset_changes_the_range() -> None:
    (item,) = detect([[0.0, 0.0, 0.0]], [[3.0, 0.0]], FiducialSpec(pose_x=0.2))
    assert item.range == pytest.approx(2.8)


def test_beacon_outside_the_fov_is_not_detected() -> None:
    assert detect([[0.0, 0.0, 0.0]], [[-3.0, 0.5]]) == ()
    assert detect([[0.0, 0.0, 0.0]], [[3.0, 3.5]], FiducialSpec(fov=math.pi / 2)) == ()


def test_beacon_behind_a_wall_is_not_detected() -> None:
    wall = static_geometry((np.array([[1.5, -1.0]]), np.array([[1.5, 1.0]])))
    assert detect([[0.0, 0.0, 0.0]], [[3.0, 0.0]], walls=wall) == ()


def test_beacon_behind_another_robot_is_not_detected() -> None:
    assert detect([[0.0, 0.0, 0.0], [1.5, 0.0, 0.0]], [[3.0, 0.0]]) == ()


def test_beacon_beyond_range_max_id_is_seen_without_id() -> None:
    (item,) = detect([[0.0, 0.0, 0.0]], [[6.0, 0.0]])
    assert item.id == -1
    assert item.range == pytest.approx(6.0)


def test_beacon_beyond_range_max_is_not_detected() -> None:
    assert detect([[0.0, 0.0, 0.0]], [[8.5, 0.0]]) == ()


def test_beacon_nearer_than_range_min_is_not_detected() -> None:
    assert detect([[0.0, 0.0, 0.0]], [[1.0, 0.0]], FiducialSpec(range_min=1.5)) == ()


def test_several_beacons_come_in_beacon_order() -> None:
    items = detect([[0.0, 0.0, 0.0]], [[4.0, 1.0], [-4.0, 0.0], [2.0, -1.0]])
    assert [i.id for i in items] == [10, 12]


def test_mismatched_beacon_ids_are_rejected() -> None:
    scene = build_scene(StaticGeometry.empty(), [[0.0, 0.0, 0.0]], ROBOT_L, ROBOT_W)
    with pytest.raises(ValueError, match="beacon ids"):
        fiducial_scans(scene, [[0.0, 0.0, 0.0]], FiducialSpec(), [0], [[1.0, 1.0]], [1, 2])
