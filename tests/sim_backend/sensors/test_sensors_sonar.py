"""Simulated sonar: hand-computed ranges, the cone's nearest echo, self-exclusion, robots as
obstacles, and the compiled kernel agreeing with its numpy twin."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pshal.sim_backend.sensors import _compiled
from pshal.sim_backend.sensors.scene import (
    StaticGeometry,
    build_scene,
    concatenate_static,
    polyline_segments,
    static_geometry,
)
from pshal.sim_backend.sensors.sonar import SonarSpec, sonar_rays, sonar_scans
from pshal.sim_backend.worldfile import p2dx_sonar_poses

pytestmark = pytest.mark.usefixtures("kernel")

ROBOT_L, ROBOT_W = 0.5, 0.4
MM = 1e-3


def room(x0: float, y0: float, x1: float, y1: float) -> StaticGeometry:
    return static_geometry(polyline_segments([[x0, y0], [x1, y0], [x1, y1], [x0, y1]],
                                             closed=True))


def scan(static: StaticGeometry, poses: list[list[float]], spec: SonarSpec) -> np.ndarray:
    p = np.array(poses, dtype=float)
    scene = build_scene(static, p, ROBOT_L, ROBOT_W)
    return sonar_scans(scene, p, spec, np.arange(len(p)))


def test_a_transducer_facing_a_wall_reads_its_distance_from_the_transducer() -> None:
    # Robot at x = 2 facing +x, transducer 0.2 m ahead of the axle, wall at x = 6: 3.8 m.
    spec = SonarSpec(poses=((0.2, 0.0, 0.0),), max_range=5.0, rays=3)
    ranges = scan(room(0, 0, 6, 10), [[2.0, 5.0, 0.0]], spec)
    assert ranges.shape == (1, 1)
    assert ranges.dtype == np.float32
    assert ranges[0, 0] == pytest.approx(3.8, abs=MM)


def test_transducer_pose_turns_with_the_robot() -> None:
    # Facing +y at (5, 2), a transducer on the robot's left (0, 0.1) looking left (+90°)
    # points along -x from (4.9, 2): the wall at x = 0 is 4.9 m away.
    spec = SonarSpec(poses=((0.0, 0.1, math.pi / 2),), max_range=8.0, rays=1)
    ranges = scan(room(0, 0, 10, 10), [[5.0, 2.0, math.pi / 2]], spec)
    assert ranges[0, 0] == pytest.approx(4.9, abs=MM)


def test_nothing_within_range_reads_max_range() -> None:
    spec = SonarSpec(poses=((0.0, 0.0, 0.0),), max_range=5.0)
    ranges = scan(room(0, 0, 20, 10), [[2.0, 5.0, 0.0]], spec)
    assert ranges[0, 0] == np.float32(5.0)


def test_the_cone_hears_an_obstacle_the_axis_misses() -> None:
    # A post 2 m ahead and 0.25 m to the side (7.1° off the axis): a single ray passes it, a
    # 3-ray cone over 15° (rays at ±7.5°) hears it by its edge ray.
    static = static_geometry(beacon_xy=[[4.0, 5.25]], beacon_size=0.1)
    walls = room(0, 0, 20, 10)
    both = concatenate_static([walls, static])
    axis_only = scan(both, [[2.0, 5.0, 0.0]], SonarSpec(poses=((0.0, 0.0, 0.0),), rays=1))
    cone = scan(both, [[2.0, 5.0, 0.0]], SonarSpec(poses=((0.0, 0.0, 0.0),), rays=3,
                                                   beam=math.radians(15.0)))
    assert axis_only[0, 0] == np.float32(5.0)
    expected = 1.95 / math.cos(math.radians(7.5))   # the post's near face, along the +7.5° ray
    assert cone[0, 0] == pytest.approx(expected, abs=MM)


def test_other_robots_block_sonar_and_its_own_body_does_not() -> None:
    # Robot 0 at x = 2 facing +x; robot 1 at x = 4 (its box 0.5 long: near face at 3.75).
    # The transducer sits inside robot 0's own box and still sees out of it.
    spec = SonarSpec(poses=((0.0, 0.0, 0.0),), max_range=5.0)
    ranges = scan(room(0, 0, 20, 10), [[2.0, 5.0, 0.0], [4.0, 5.0, 0.0]], spec)
    assert ranges[0, 0] == pytest.approx(1.75, abs=MM)


def test_the_p2dx_ring_reads_in_transducer_order() -> None:
    # In a 10 × 10 room centred on the robot (facing +x), transducer 0 (left, +90°) and 7
    # (right, -90°) read 5 m less their y offset; 3 and 4 (front, ±10°) about 5 − 0.166 m.
    spec = SonarSpec(poses=p2dx_sonar_poses(), max_range=8.0, rays=1)
    ranges = scan(room(-5, -5, 5, 5), [[0.0, 0.0, 0.0]], spec)[0]
    assert ranges.shape == (16,)
    assert ranges[0] == pytest.approx(5.0 - 0.136, abs=MM)
    assert ranges[7] == pytest.approx(5.0 - 0.136, abs=MM)
    assert ranges[3] == pytest.approx((5.0 - 0.166) / math.cos(math.radians(10)), abs=MM)
    assert ranges[11] == pytest.approx((5.0 - 0.255) / math.cos(math.radians(10)), abs=MM)


def test_rays_are_robot_major_one_row_per_transducer() -> None:
    spec = SonarSpec(poses=((0.1, 0.0, 0.0), (0.0, 0.1, math.pi / 2)), rays=3,
                     beam=math.radians(20.0))
    origins, angles, exclude = sonar_rays([[1.0, 2.0, 0.0], [5.0, 6.0, math.pi]], spec,
                                          [0, 1])
    np.testing.assert_allclose(origins, [[1.1, 2.0], [1.0, 2.1], [4.9, 6.0], [5.0, 5.9]],
                               atol=1e-12)
    np.testing.assert_allclose(angles[1], math.pi / 2 + np.radians([-10.0, 0.0, 10.0]))
    assert exclude.tolist() == [0, 0, 1, 1]


def test_spec_refuses_an_empty_ring_and_no_rays() -> None:
    with pytest.raises(ValueError, match="no transducer"):
        SonarSpec(poses=())
    with pytest.raises(ValueError, match="rays"):
        SonarSpec(poses=((0.0, 0.0, 0.0),), rays=0)


@pytest.mark.skipif(not _compiled.AVAILABLE, reason="numba not installed")
@pytest.mark.parametrize("seed", [0, 1])
def test_sonar_kernels_agree_on_a_fleet(seed: int) -> None:
    rng = np.random.default_rng(seed)
    walls = polyline_segments([[-5, -4], [5, -4], [5, 4], [-5, 4]], closed=True)
    static = static_geometry(walls, rng.uniform(-4, 4, size=(6, 2)), beacon_size=0.15)
    poses = np.column_stack((rng.uniform(-4.5, 4.5, 12), rng.uniform(-3.5, 3.5, 12),
                             rng.uniform(-math.pi, math.pi, 12)))
    scene = build_scene(static, poses, 0.44, 0.38, origin_x=-0.04)
    spec = SonarSpec(poses=p2dx_sonar_poses(), max_range=5.0)
    exclude = np.arange(len(poses))
    r_np = sonar_scans(scene, poses, spec, exclude, kernel="numpy")
    r_nb = sonar_scans(scene, poses, spec, exclude, kernel="numba")
    np.testing.assert_array_equal(r_nb, r_np)
    assert (r_np < 5.0).mean() > 0.5   # the comparison is about echoes, not only misses
