"""Scene construction: robot boxes, side order, static geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pshal.sim_backend.sensors.scene import (
    DEFAULT_SIDE_COLORS,
    FRONT,
    LEFT,
    REAR,
    RIGHT,
    Scene,
    StaticGeometry,
    box_segments,
    build_scene,
    polyline_segments,
    robot_segments,
    static_geometry,
)


def midpoint(a: np.ndarray, b: np.ndarray, i: int) -> np.ndarray:
    return 0.5 * (a[i] + b[i])


def test_robot_sides_are_front_left_rear_right_in_the_robot_frame() -> None:
    a, b, owner, side = robot_segments([[0.0, 0.0, 0.0]], length=0.5, width=0.4)
    assert list(side) == [FRONT, LEFT, REAR, RIGHT]
    np.testing.assert_allclose(midpoint(a, b, FRONT), [0.25, 0.0], atol=1e-12)
    np.testing.assert_allclose(midpoint(a, b, LEFT), [0.0, 0.2], atol=1e-12)
    np.testing.assert_allclose(midpoint(a, b, REAR), [-0.25, 0.0], atol=1e-12)
    np.testing.assert_allclose(midpoint(a, b, RIGHT), [0.0, -0.2], atol=1e-12)
    assert list(owner) == [0, 0, 0, 0]


def test_robot_box_rotates_with_yaw_and_shifts_by_origin_x() -> None:
    a, b, _owner, _side = robot_segments([[1.0, 2.0, math.pi / 2]], 0.5, 0.4, origin_x=0.1)
    # Heading +y: the box centre is 0.1 m ahead of the pose, the front faces +y.
    np.testing.assert_allclose(midpoint(a, b, FRONT), [1.0, 2.0 + 0.1 + 0.25], atol=1e-12)
    np.testing.assert_allclose(midpoint(a, b, LEFT), [1.0 - 0.2, 2.1], atol=1e-12)


def test_robot_box_is_closed_and_counter_clockwise() -> None:
    a, b, _owner, _side = robot_segments([[0.3, -0.2, 0.7], [5.0, 5.0, -2.0]], 0.5, 0.4)
    for r in range(2):
        ra, rb = a[4 * r:4 * r + 4], b[4 * r:4 * r + 4]
        np.testing.assert_allclose(rb, np.roll(ra, -1, axis=0), atol=1e-12)
        shoelace = np.sum(ra[:, 0] * rb[:, 1] - rb[:, 0] * ra[:, 1]) / 2
        assert shoelace == pytest.approx(0.5 * 0.4)


def test_build_scene_appends_robots_after_static_with_side_colours() -> None:
    static = static_geometry(polyline_segments([[0, 0], [4, 0], [4, 4]], closed=False))
    scene = build_scene(static, [[1.0, 1.0, 0.0], [3.0, 3.0, 1.0]], 0.5, 0.4)
    assert scene.size == 2 + 8
    assert list(scene.owner) == [-1, -1, 0, 0, 0, 0, 1, 1, 1, 1]
    assert list(scene.color[2:6]) == list(DEFAULT_SIDE_COLORS)
    assert list(scene.color[6:10]) == list(DEFAULT_SIDE_COLORS)
    assert not scene.reflect[2:].any()
    assert (scene.beacon[2:] == -1).all()


def test_scene_arrays_are_read_only() -> None:
    scene = build_scene(StaticGeometry.empty(), [[0.0, 0.0, 0.0]], 0.5, 0.4)
    with pytest.raises(ValueError):
        scene.a[0, 0] = 1.0
    with pytest.raises(ValueError):
        scene.color[0] = 1


def test_scene_does_not_alias_a_callers_view() -> None:
    buf = np.zeros((2, 2))
    scene = Scene(buf[:1], buf[1:], [0], [0], [0], [-1])
    buf[0, 0] = 7.0
    assert scene.a[0, 0] == 0.0


def test_scene_rejects_mismatched_field_lengths() -> None:
    with pytest.raises(ValueError, match="owner"):
        Scene(np.zeros((2, 2)), np.ones((2, 2)), [0], [0, 0], [0, 0], [-1, -1])


def test_beacons_are_reflective_boxes_with_their_index() -> None:
    static = static_geometry(beacon_xy=[[1.0, 1.0], [3.0, 2.0]], beacon_size=0.2,
                             beacon_reflect=2)
    assert static.size == 8
    assert list(static.beacon) == [0] * 4 + [1] * 4
    assert (static.reflect == 2).all()
    assert (static.owner == -1).all()
    np.testing.assert_allclose(static.a[4:].mean(axis=0), [3.0, 2.0], atol=1e-12)


def test_box_segments_match_a_robot_box() -> None:
    a, b = box_segments(1.0, 2.0, 0.3, 0.6, 0.2)
    ra, rb, _o, _s = robot_segments([[1.0, 2.0, 0.3]], 0.6, 0.2)
    np.testing.assert_array_equal(a, ra)
    np.testing.assert_array_equal(b, rb)


def test_closed_polyline_joins_last_point_to_first() -> None:
    a, b = polyline_segments([[0, 0], [1, 0], [1, 1]], closed=True)
    np.testing.assert_array_equal(b[-1], [0, 0])
    assert len(a) == 3


def test_build_scene_without_numba_gives_the_same_scene(monkeypatch: pytest.MonkeyPatch) -> None:
    from pshal.sim_backend.sensors import _compiled

    static = static_geometry(polyline_segments([[0, 0], [4, 0], [4, 4]], closed=True),
                             beacon_xy=[[2.0, 2.0]])
    poses = [[1.0, 1.0, 0.3], [3.0, 2.5, -2.0]]
    compiled = build_scene(static, poses, 0.44, 0.38, origin_x=-0.04)
    monkeypatch.setattr(_compiled, "AVAILABLE", False)
    plain = build_scene(static, poses, 0.44, 0.38, origin_x=-0.04)
    for name in ("a", "b"):
        np.testing.assert_allclose(getattr(compiled, name), getattr(plain, name), atol=1e-12)
    for name in ("owner", "color", "reflect", "beacon"):
        np.testing.assert_array_equal(getattr(compiled, name), getattr(plain, name))


def test_build_scene_rejects_non_finite_poses() -> None:
    with pytest.raises(ValueError, match="finite"):
        build_scene(StaticGeometry.empty(), [[0.0, math.nan, 0.0]], 0.5, 0.4)


def test_record_builder_makes_the_same_objects_as_the_constructor() -> None:
    from pshal.hal.geometry import Pose3d
    from pshal.hal.interfaces.blobfinder import Blob
    from pshal.hal.interfaces.fiducial import FiducialItem
    from pshal.sim_backend.sensors._records import slot_builder

    assert slot_builder(Blob)(1, 0xFF0000, 12, 4, 29, 2, 6, 28, 31, 2.5) == Blob(
        1, 0xFF0000, 12, 4, 29, 2, 6, 28, 31, 2.5)
    pose = slot_builder(Pose3d)(1.0, 2.0, 0.0, 0.0, 0.0, 0.5)
    assert pose == Pose3d(1.0, 2.0, 0.0, 0.0, 0.0, 0.5)
    assert slot_builder(FiducialItem)(3, pose, Pose3d()) == FiducialItem(3, pose)
    with pytest.raises(AttributeError):
        pose.px = 0.0  # type: ignore[misc]
