"""Simulated laser: hand-computed ranges, intensities, self-exclusion, noise."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pshal.sim_backend.sensors.laser import LaserSpec, laser_scans
from pshal.sim_backend.sensors.scene import (
    StaticGeometry,
    build_scene,
    polyline_segments,
    static_geometry,
)

pytestmark = pytest.mark.usefixtures("kernel")

ROBOT_L, ROBOT_W = 0.5, 0.4
MM = 1e-3


def room(x0: float, y0: float, x1: float, y1: float) -> StaticGeometry:
    return static_geometry(polyline_segments([[x0, y0], [x1, y0], [x1, y1], [x0, y1]],
                                             closed=True))


def scan(static: StaticGeometry, poses: list[list[float]], spec: LaserSpec,
         exclude: list[int] | None = None, rng: np.random.Generator | None = None
         ) -> tuple[np.ndarray, np.ndarray]:
    p = np.array(poses, dtype=float)
    scene = build_scene(static, p, ROBOT_L, ROBOT_W)
    ex = np.arange(len(p), dtype=np.int32) if exclude is None else np.array(exclude)
    return laser_scans(scene, p, spec, ex, rng)


def test_default_spec_is_a_sick_lms200() -> None:
    spec = LaserSpec()
    assert spec.samples == 361
    assert spec.resolution == pytest.approx(math.radians(0.5))
    assert (spec.min_angle, spec.max_angle, spec.max_range) == (-math.pi / 2, math.pi / 2, 8.0)


def test_straight_ahead_beam_measures_the_wall_distance() -> None:
    # Robot at x = 2 facing +x, wall at x = 6: the middle beam (index 180) reads 4 m.
    ranges, _ = scan(room(0, 0, 6, 10), [[2.0, 5.0, 0.0]], LaserSpec())
    assert ranges[0, 180] == pytest.approx(4.0, abs=MM)


def test_oblique_beam_measures_distance_over_cosine() -> None:
    # Beam 240 points at -90° + 240 × 0.5° = +30°; the wall 4 m ahead is 4 / cos 30° away.
    ranges, _ = scan(room(0, 0, 6, 10), [[2.0, 5.0, 0.0]], LaserSpec())
    assert ranges[0, 240] == pytest.approx(4.0 / math.cos(math.radians(30.0)), abs=MM)


def test_sensor_offset_moves_the_beam_origin_along_the_heading() -> None:
    # Robot facing +y at y = 2, laser 0.2 m ahead of the centre: wall at y = 10 is 7.8 m away.
    spec = LaserSpec(pose_x=0.2)
    ranges, _ = scan(room(0, 0, 10, 10), [[5.0, 2.0, math.pi / 2]], spec)
    assert ranges[0, 180] == pytest.approx(7.8, abs=MM)


def test_beams_that_hit_nothing_report_max_range_and_no_intensity() -> None:
    ranges, intensity = scan(StaticGeometry.empty(), [[0.0, 0.0, 0.3]], LaserSpec(max_range=5.0))
    assert np.all(ranges == np.float32(5.0))
    assert not intensity.any()


def test_intensity_is_set_exactly_on_beams_hitting_a_reflective_beacon() -> None:
    # A 0.2 m beacon centred 4 m ahead: its front face x = 3.9, |y| ≤ 0.1 spans
    # ±atan(0.1 / 3.9) = ±1.469°, i.e. the beams at 0°, ±0.5°, ±1° (indices 178…182).
    static = static_geometry(beacon_xy=[[4.0, 0.0]], beacon_size=0.2, beacon_reflect=1)
    ranges, intensity = scan(static, [[0.0, 0.0, 0.0]], LaserSpec())
    assert list(np.nonzero(intensity[0])[0]) == [178, 179, 180, 181, 182]
    assert ranges[0, 180] == pytest.approx(3.9, abs=MM)
    assert ranges[0, 182] == pytest.approx(3.9 / math.cos(math.radians(1.0)), abs=MM)


def test_a_robot_does_not_see_its_own_body() -> None:
    # A full-circle laser mounted 5 cm in front of the box: its backward beam (index 0, at -π)
    # would meet the robot's own front side 5 cm away.
    spec = LaserSpec(min_angle=-math.pi, max_angle=math.pi, pose_x=ROBOT_L / 2 + 0.05)
    ranges, _ = scan(StaticGeometry.empty(), [[0.0, 0.0, 0.0]], spec)
    assert np.all(ranges == np.float32(8.0))


def test_without_exclusion_the_laser_would_see_its_own_body() -> None:
    # Counter-check of the test above: the body is there; only exclusion hides it.
    spec = LaserSpec(min_angle=-math.pi, max_angle=math.pi, pose_x=ROBOT_L / 2 + 0.05)
    ranges, _ = scan(StaticGeometry.empty(), [[0.0, 0.0, 0.0]], spec, exclude=[-1])
    assert ranges[0, 0] == pytest.approx(0.05, abs=MM)


def test_other_robots_are_seen() -> None:
    ranges, _ = scan(StaticGeometry.empty(), [[0.0, 0.0, 0.0], [3.0, 0.0, 0.0]], LaserSpec())
    assert ranges[0, 180] == pytest.approx(3.0 - ROBOT_L / 2, abs=MM)
    assert ranges[1, 0] == pytest.approx(8.0)


def test_noise_is_reproducible_with_a_seeded_generator() -> None:
    spec = LaserSpec(range_noise_sd=0.01)
    static = room(0, 0, 6, 6)
    pose = [[3.0, 3.0, 0.4]]
    first, _ = scan(static, pose, spec, rng=np.random.default_rng(42))
    again, _ = scan(static, pose, spec, rng=np.random.default_rng(42))
    other, _ = scan(static, pose, spec, rng=np.random.default_rng(43))
    clean, _ = scan(static, pose, spec)
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other)
    assert not np.array_equal(first, clean)
    assert np.abs(first - clean).max() < 0.1


def test_noise_is_not_added_to_misses() -> None:
    spec = LaserSpec(range_noise_sd=0.05, max_range=5.0)
    ranges, _ = scan(StaticGeometry.empty(), [[0.0, 0.0, 0.0]], spec,
                     rng=np.random.default_rng(1))
    assert np.all(ranges == np.float32(5.0))


def test_invalid_spec_is_rejected() -> None:
    with pytest.raises(ValueError, match="samples"):
        LaserSpec(samples=0)
    with pytest.raises(ValueError, match="max_range"):
        LaserSpec(max_range=-1.0)
