"""Simulated blobfinder: which markings a camera sees, where and how big."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pshal.hal.interfaces.blobfinder import Blob
from pshal.sim_backend.sensors.blobfinder import BlobfinderSpec, blobfinder_scans
from pshal.sim_backend.sensors.scene import StaticGeometry, build_scene, static_geometry

pytestmark = pytest.mark.usefixtures("kernel")

ROBOT_L, ROBOT_W = 0.5, 0.4
RED, GREEN, YELLOW = 0xFF0000, 0x00FF00, 0xFFFF00
CAMERA = [0.0, 0.0, 0.0]  # robot 0, looking along +x


def blobs_seen(poses: list[list[float]], spec: BlobfinderSpec | None = None,
               static: StaticGeometry | None = None) -> tuple[Blob, ...]:
    """The blobs robot 0 (the camera) sees."""
    p = np.array(poses, dtype=float)
    scene = build_scene(static or StaticGeometry.empty(), p, ROBOT_L, ROBOT_W)
    return blobfinder_scans(scene, p, spec or BlobfinderSpec(),
                            np.arange(len(p), dtype=np.int32))[0]


def test_robot_facing_away_shows_only_its_yellow_rear() -> None:
    blobs = blobs_seen([CAMERA, [3.0, 0.0, 0.0]])
    assert [b.color for b in blobs] == [YELLOW]
    assert blobs[0].id == 2  # index of yellow in the default channels
    # Mean of the columns' hit distances 2.75 / cos(θ), |θ| ≤ 4.2°: a little over 2.75 m.
    assert blobs[0].range == pytest.approx(3.0 - ROBOT_L / 2, abs=0.005)


def test_robot_seen_from_its_left_shows_red() -> None:
    # Heading +y: its left side (+y of its frame) faces -x, towards the camera.
    assert [b.color for b in blobs_seen([CAMERA, [3.0, 0.0, math.pi / 2]])] == [RED]


def test_robot_seen_from_its_right_shows_green() -> None:
    assert [b.color for b in blobs_seen([CAMERA, [3.0, 0.0, -math.pi / 2]])] == [GREEN]


def test_robot_facing_the_camera_shows_no_blob() -> None:
    assert blobs_seen([CAMERA, [3.0, 0.0, math.pi]]) == ()


def test_robot_seen_at_an_angle_shows_two_sides() -> None:
    # Heading 45°: its rear faces 225° and its left 135°, both 45° off the direction to the
    # camera (180°), so both show; front (45°) and right (-45°) face away.
    blobs = blobs_seen([CAMERA, [3.0, 0.0, math.radians(45.0)]])
    assert sorted(b.color for b in blobs) == sorted([RED, YELLOW])


def test_blob_geometry_matches_the_hand_computed_projection() -> None:
    # Rear face at x = 2.75, |y| ≤ 0.2: columns whose centre ray is within atan(0.2/2.75) = 4.16°
    # of the axis; 0.75° per column, column c centred at 30° - (c + 0.5) 0.75° → columns 34…45.
    # Height: half-angle atan(0.15 / 2.75) = 3.122°, vfov 45° → 3.122 / 22.5 × 30 = 4.16 px,
    # top = round(30 - 4.16) = 26, bottom = 59 - 26 = 33.
    (blob,) = blobs_seen([CAMERA, [3.0, 0.0, 0.0]])
    assert (blob.left, blob.right, blob.top, blob.bottom) == (34, 45, 26, 33)
    assert blob.area == 12 * 8
    assert (blob.x, blob.y) == (39, 29)


def test_column_zero_is_the_left_edge_of_the_image() -> None:
    # A robot to the camera's left (+y, counter-clockwise) lies in the left half of the image.
    on_left = blobs_seen([CAMERA, [3.0, 1.0, 0.0]])
    on_right = blobs_seen([CAMERA, [3.0, -1.0, 0.0]])
    assert on_left and on_right
    assert max(b.right for b in on_left) < 40 <= min(b.left for b in on_right)


def test_pan_turns_the_view() -> None:
    assert blobs_seen([CAMERA, [0.0, 3.0, math.pi / 2]]) == ()
    panned = blobs_seen([CAMERA, [0.0, 3.0, math.pi / 2]], BlobfinderSpec(pan=math.pi / 2))
    assert [b.color for b in panned] == [YELLOW]


def test_nearer_robot_occludes_the_one_behind_it() -> None:
    blobs = blobs_seen([CAMERA, [3.0, 0.0, 0.0], [6.0, 0.0, math.pi / 2]])
    assert [b.color for b in blobs] == [YELLOW]
    assert blobs[0].range == pytest.approx(2.75, abs=0.005)


def test_nearer_robot_gives_a_taller_blob() -> None:
    (near,) = blobs_seen([CAMERA, [2.0, 0.0, 0.0]])
    (far,) = blobs_seen([CAMERA, [6.0, 0.0, 0.0]])
    assert near.height > far.height
    assert near.right - near.left > far.right - far.left


def test_wall_between_hides_the_robot() -> None:
    wall = static_geometry((np.array([[1.5, -1.0]]), np.array([[1.5, 1.0]])))
    assert blobs_seen([CAMERA, [3.0, 0.0, 0.0]], static=wall) == ()


def test_robot_beyond_range_is_not_seen() -> None:
    assert blobs_seen([CAMERA, [3.0, 0.0, 0.0]], BlobfinderSpec(range=2.0)) == ()


def test_colours_outside_the_channels_are_dropped() -> None:
    spec = BlobfinderSpec(channels=(RED, GREEN))
    assert blobs_seen([CAMERA, [3.0, 0.0, 0.0]], spec) == ()
    (blob,) = blobs_seen([CAMERA, [3.0, 0.0, math.pi / 2]], spec)
    assert blob.id == 0


def test_every_robot_gets_its_own_view() -> None:
    p = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0]])
    scene = build_scene(StaticGeometry.empty(), p, ROBOT_L, ROBOT_W)
    views = blobfinder_scans(scene, p, BlobfinderSpec(), np.array([0, 1]))
    assert len(views) == 2
    assert [b.color for b in views[0]] == [YELLOW]
    assert views[1] == ()  # robot 1 looks away from robot 0


def test_invalid_spec_is_rejected() -> None:
    with pytest.raises(ValueError, match="width"):
        BlobfinderSpec(width=0)
