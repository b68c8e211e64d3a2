"""Ray–segment intersection: distances, exclusion, degenerate cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pshal.sim_backend.sensors.raycast import cast_fan, cast_rays
from pshal.sim_backend.sensors.scene import Scene, build_scene, polyline_segments, static_geometry

pytestmark = pytest.mark.usefixtures("kernel")


def scene_of(segments: list[tuple[tuple[float, float], tuple[float, float]]],
             owner: list[int] | None = None) -> Scene:
    n = len(segments)
    a = np.array([s[0] for s in segments], dtype=float).reshape(n, 2)
    b = np.array([s[1] for s in segments], dtype=float).reshape(n, 2)
    return Scene(a, b, owner if owner is not None else [-1] * n, [0] * n, [0] * n, [-1] * n)


def cast(scene: Scene, angle: float, origin: tuple[float, float] = (0.0, 0.0),
         max_range: float = 10.0, exclude: int = -1) -> tuple[float, int]:
    d, s = cast_rays(scene, [origin], [[angle]], max_range, [exclude])
    return float(d[0, 0]), int(s[0, 0])


def test_ray_hits_a_perpendicular_wall_at_its_distance() -> None:
    assert cast(scene_of([((3.0, -1.0), (3.0, 1.0))]), 0.0) == (pytest.approx(3.0), 0)


def test_oblique_ray_hits_at_distance_over_cosine() -> None:
    theta = math.radians(30.0)
    d, _s = cast(scene_of([((2.0, -5.0), (2.0, 5.0))]), theta)
    assert d == pytest.approx(2.0 / math.cos(theta), abs=1e-12)


def test_nearest_of_several_segments_wins() -> None:
    scene = scene_of([((5.0, -1.0), (5.0, 1.0)), ((2.0, -1.0), (2.0, 1.0)),
                      ((7.0, -1.0), (7.0, 1.0))])
    assert cast(scene, 0.0) == (pytest.approx(2.0), 1)


def test_miss_gives_inf_and_minus_one() -> None:
    d, s = cast(scene_of([((3.0, 1.0), (3.0, 2.0))]), 0.0)
    assert math.isinf(d) and s == -1


def test_segment_behind_the_ray_is_not_hit() -> None:
    d, s = cast(scene_of([((-3.0, -1.0), (-3.0, 1.0))]), 0.0)
    assert math.isinf(d) and s == -1


def test_hit_beyond_max_range_is_a_miss() -> None:
    d, s = cast(scene_of([((3.0, -1.0), (3.0, 1.0))]), 0.0, max_range=2.5)
    assert math.isinf(d) and s == -1


def test_parallel_and_collinear_segments_give_no_hit_and_no_nan() -> None:
    scene = scene_of([((1.0, 1.0), (5.0, 1.0)), ((1.0, 0.0), (5.0, 0.0)), ((2.0, 0.0), (2.0, 0.0))])
    d, s = cast_rays(scene, [[0.0, 0.0]], [[0.0, 0.0]], 10.0, [-1])
    assert np.all(np.isinf(d)) and np.all(s == -1)


def test_ray_starting_on_a_segment_sees_past_it() -> None:
    scene = scene_of([((0.0, -1.0), (0.0, 1.0)), ((4.0, -1.0), (4.0, 1.0))])
    d_fwd, s_fwd = cast(scene, 0.0)
    d_back, s_back = cast(scene, math.pi)
    assert (d_fwd, s_fwd) == (pytest.approx(4.0), 1)
    assert math.isinf(d_back) and s_back == -1


def test_ray_through_a_shared_corner_does_not_slip_through() -> None:
    # A closed square seen along its diagonal: the ray meets exactly the corner (3, 3).
    a, b = polyline_segments([[3.0, 3.0], [5.0, 3.0], [5.0, 5.0], [3.0, 5.0]], closed=True)
    scene = build_scene(static_geometry((a, b)), np.zeros((0, 3)), 1.0, 1.0)
    d, _s = cast(scene, math.pi / 4)
    assert d == pytest.approx(3.0 * math.sqrt(2.0), abs=1e-9)


def test_excluded_owner_is_invisible_to_that_row_only() -> None:
    # Robot 0's side at x = 2 runs clockwise as seen from the origin: its outside faces us.
    scene = scene_of([((2.0, 1.0), (2.0, -1.0)), ((4.0, -1.0), (4.0, 1.0))], owner=[0, -1])
    d, s = cast_rays(scene, [[0.0, 0.0], [0.0, 0.0]], [[0.0], [0.0]], 10.0, [0, 1])
    assert d[0, 0] == pytest.approx(4.0) and s[0, 0] == 1
    assert d[1, 0] == pytest.approx(2.0) and s[1, 0] == 0


def test_rows_cast_from_their_own_origins() -> None:
    scene = scene_of([((5.0, -10.0), (5.0, 10.0))])
    d, _s = cast_rays(scene, [[0.0, 0.0], [1.0, 3.0], [4.0, -2.0]], np.zeros((3, 2)), 10.0,
                      [-1, -1, -1])
    np.testing.assert_allclose(d, [[5.0, 5.0], [4.0, 4.0], [1.0, 1.0]])


def test_many_rows_agree_with_single_row_casts() -> None:
    rng = np.random.default_rng(3)
    seg = [((float(x), float(y)), (float(x + dx), float(y + dy)))
           for x, y, dx, dy in rng.uniform(-5, 5, size=(30, 4))]
    scene = scene_of(seg)
    origins = rng.uniform(-5, 5, size=(40, 2))
    angles = rng.uniform(-math.pi, math.pi, size=(40, 7))
    d, s = cast_rays(scene, origins, angles, 6.0, np.full(40, -1))
    for r in (0, 17, 39):
        for j in range(7):
            assert cast(scene, angles[r, j], tuple(origins[r]), 6.0) == (
                pytest.approx(d[r, j]), s[r, j])


def test_bad_shapes_are_rejected_with_the_argument_named() -> None:
    scene = scene_of([((3.0, -1.0), (3.0, 1.0))])
    with pytest.raises(ValueError, match="origins"):
        cast_rays(scene, [[0.0, 0.0, 0.0]], [[0.0]], 10.0, [-1])
    with pytest.raises(ValueError, match="exclude_owner"):
        cast_rays(scene, [[0.0, 0.0]], [[0.0]], 10.0, [-1, -1])
    with pytest.raises(ValueError, match="max_range"):
        cast_rays(scene, [[0.0, 0.0]], [[0.0]], math.inf, [-1])


def test_fan_rays_are_evenly_spaced_from_the_start_angle() -> None:
    # Walls at x = 3 and y = 3 seen at 0° and 90° from the origin.
    scene = scene_of([((3.0, -1.0), (3.0, 1.0)), ((-1.0, 3.0), (1.0, 3.0))])
    d, s = cast_fan(scene, [[0.0, 0.0]], [0.0], math.pi / 4, 3, 10.0, [-1])
    assert d[0, 0] == pytest.approx(3.0) and s[0, 0] == 0
    assert math.isinf(d[0, 1]) and s[0, 1] == -1
    assert d[0, 2] == pytest.approx(3.0) and s[0, 2] == 1


def test_fan_wrapping_past_a_full_turn_sees_the_wall_every_turn() -> None:
    scene = scene_of([((3.0, -1.0), (3.0, 1.0))])
    d, _s = cast_fan(scene, [[0.0, 0.0]], [-0.1], math.pi / 2, 9, 10.0, [-1])
    hits = np.nonzero(np.isfinite(d[0]))[0]
    assert list(hits) == [0, 4, 8]


def test_non_finite_origins_are_rejected() -> None:
    scene = scene_of([((3.0, -1.0), (3.0, 1.0))])
    with pytest.raises(ValueError, match="finite"):
        cast_fan(scene, [[math.nan, 0.0]], [0.0], 0.1, 3, 10.0, [-1])
    with pytest.raises(ValueError, match="finite"):
        cast_rays(scene, [[0.0, 0.0]], [[math.inf]], 10.0, [-1])


def test_robot_sides_are_seen_only_from_outside_the_box() -> None:
    # The same robot-owned segment, once with its outside towards the origin, once away.
    facing = scene_of([((2.0, 1.0), (2.0, -1.0))], owner=[3])
    away = scene_of([((2.0, -1.0), (2.0, 1.0))], owner=[3])
    wall = scene_of([((2.0, -1.0), (2.0, 1.0))], owner=[-1])
    assert cast(facing, 0.0) == (pytest.approx(2.0), 0)
    assert cast(away, 0.0)[1] == -1
    assert cast(wall, 0.0) == (pytest.approx(2.0), 0)  # walls are seen from both sides
