"""The compiled and the numpy kernels agree ray for ray on random scenes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pshal.sim_backend.sensors import _compiled
from pshal.sim_backend.sensors.blobfinder import BlobfinderSpec, blobfinder_scans
from pshal.sim_backend.sensors.fiducial import FiducialSpec, fiducial_scans
from pshal.sim_backend.sensors.laser import LaserSpec, laser_scans
from pshal.sim_backend.sensors.raycast import cast_fan, cast_rays
from pshal.sim_backend.sensors.scene import Scene, build_scene, polyline_segments, static_geometry

pytestmark = pytest.mark.skipif(not _compiled.AVAILABLE, reason="numba not installed")


def random_scene(seed: int, segments: int = 40, owners: int = 5) -> Scene:
    rng = np.random.default_rng(seed)
    a = rng.uniform(-6, 6, size=(segments, 2))
    b = a + rng.uniform(-3, 3, size=(segments, 2))
    owner = rng.integers(-1, owners, size=segments)
    return Scene(a, b, owner, np.zeros(segments), np.zeros(segments), np.full(segments, -1))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_cast_rays_kernels_agree(seed: int) -> None:
    scene = random_scene(seed)
    rng = np.random.default_rng(100 + seed)
    origins = rng.uniform(-6, 6, size=(12, 2))
    angles = rng.uniform(-10, 10, size=(12, 33))
    exclude = rng.integers(-1, 5, size=12)
    d_np, s_np = cast_rays(scene, origins, angles, 7.0, exclude, kernel="numpy")
    d_nb, s_nb = cast_rays(scene, origins, angles, 7.0, exclude, kernel="numba")
    np.testing.assert_allclose(d_nb, d_np, rtol=1e-12)
    np.testing.assert_array_equal(s_nb, s_np)
    assert (s_np >= 0).mean() > 0.3  # the comparison is about hits, not only misses


@pytest.mark.parametrize(("step_deg", "count"), [(0.5, 361), (7.0, 52), (3.0, 250), (1.0, 1)])
def test_cast_fan_kernels_agree_also_for_fans_beyond_a_full_turn(step_deg: float,
                                                                  count: int) -> None:
    scene = random_scene(7)
    rng = np.random.default_rng(8)
    origins = rng.uniform(-6, 6, size=(9, 2))
    start = rng.uniform(-7, 7, size=9)
    exclude = rng.integers(-1, 5, size=9)
    step = math.radians(step_deg)
    d_np, s_np = cast_fan(scene, origins, start, step, count, 9.0, exclude, kernel="numpy")
    d_nb, s_nb = cast_fan(scene, origins, start, step, count, 9.0, exclude, kernel="numba")
    np.testing.assert_allclose(d_nb, d_np, rtol=1e-9)
    np.testing.assert_array_equal(s_nb, s_np)


def fleet(seed: int) -> tuple[Scene, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    walls = polyline_segments([[-5, -4], [5, -4], [5, 4], [-5, 4]], closed=True)
    beacons = rng.uniform(-4, 4, size=(6, 2))
    static = static_geometry(walls, beacons, beacon_size=0.15, beacon_reflect=3)
    poses = np.column_stack((rng.uniform(-4.5, 4.5, 12), rng.uniform(-3.5, 3.5, 12),
                             rng.uniform(-math.pi, math.pi, 12)))
    return build_scene(static, poses, 0.44, 0.38, origin_x=-0.04), poses, beacons


def test_laser_kernels_agree_on_a_fleet() -> None:
    scene, poses, _ = fleet(3)
    exclude = np.arange(len(poses))
    r_np, i_np = laser_scans(scene, poses, LaserSpec(), exclude, kernel="numpy")
    r_nb, i_nb = laser_scans(scene, poses, LaserSpec(), exclude, kernel="numba")
    np.testing.assert_allclose(r_nb, r_np, atol=1e-6)
    np.testing.assert_array_equal(i_nb, i_np)
    assert i_np.any()


def test_blobfinder_kernels_agree_on_a_fleet() -> None:
    scene, poses, _ = fleet(4)
    exclude = np.arange(len(poses))
    b_np = blobfinder_scans(scene, poses, BlobfinderSpec(), exclude, kernel="numpy")
    b_nb = blobfinder_scans(scene, poses, BlobfinderSpec(), exclude, kernel="numba")
    assert [[(b.color, b.left, b.right, b.top) for b in v] for v in b_nb] == \
        [[(b.color, b.left, b.right, b.top) for b in v] for v in b_np]
    assert sum(len(v) for v in b_np) > 0


def test_fiducial_kernels_agree_on_a_fleet() -> None:
    scene, poses, beacons = fleet(5)
    exclude = np.arange(len(poses))
    ids = np.arange(len(beacons))
    f_np = fiducial_scans(scene, poses, FiducialSpec(), exclude, beacons, ids, kernel="numpy")
    f_nb = fiducial_scans(scene, poses, FiducialSpec(), exclude, beacons, ids, kernel="numba")
    assert [[i.id for i in v] for v in f_nb] == [[i.id for i in v] for v in f_np]
    assert sum(len(v) for v in f_np) > 0


def test_fast_atan2_error_is_within_the_angle_slack() -> None:
    rng = np.random.default_rng(11)
    angles = np.concatenate((rng.uniform(-math.pi, math.pi, 20_000),
                             np.arange(-8, 9) * math.pi / 8))
    radii = rng.uniform(1e-3, 20.0, angles.size)
    worst = 0.0
    for th, r in zip(angles.tolist(), radii.tolist(), strict=True):
        x, y = r * math.cos(th), r * math.sin(th)
        err = abs((_compiled.fast_atan2(y, x) - math.atan2(y, x) + math.pi) % (2 * math.pi)
                  - math.pi)
        worst = max(worst, err)
    assert worst <= 0.0016
    assert worst < _compiled.ANGLE_SLACK / 2


@pytest.mark.parametrize("cell_m", [0.5, 2.0])
def test_grid_culling_changes_no_reading(monkeypatch: pytest.MonkeyPatch, cell_m: float) -> None:
    # A 30 × 20 m arena with 60 robots and 12 beacons: long walls span many cells, robots a few.
    from pshal.sim_backend.sensors import raycast

    rng = np.random.default_rng(21)
    walls = polyline_segments([[-15, -10], [15, -10], [15, 10], [-15, 10]], closed=True)
    inner = (np.array([[-5.0, -3.0], [4.0, 2.0]]), np.array([[3.0, 5.0], [9.0, -6.0]]))
    beacons = rng.uniform([-14, -9], [14, 9], size=(12, 2))
    static = static_geometry((np.vstack((walls[0], inner[0])), np.vstack((walls[1], inner[1]))),
                             beacons, beacon_size=0.15, beacon_reflect=2)
    poses = np.column_stack((rng.uniform(-14, 14, 60), rng.uniform(-9, 9, 60),
                             rng.uniform(-math.pi, math.pi, 60)))
    exclude = np.arange(60)
    ids = np.arange(12)

    def readings() -> tuple[object, ...]:
        scene = build_scene(static, poses, 0.44, 0.38)
        r, i = laser_scans(scene, poses, LaserSpec(), exclude)
        blobs = blobfinder_scans(scene, poses, BlobfinderSpec(), exclude)
        fid = fiducial_scans(scene, poses, FiducialSpec(), exclude, beacons, ids)
        return (r, i, [[(b.color, b.left, b.right) for b in v] for v in blobs],
                [[(f.id, round(f.range, 9)) for f in v] for v in fid], scene)

    monkeypatch.setattr(raycast, "GRID_MIN_SEGMENTS", 10**9)
    plain = readings()
    monkeypatch.setattr(raycast, "GRID_MIN_SEGMENTS", 1)
    monkeypatch.setattr(raycast, "GRID_CELL_M", cell_m)
    gridded = readings()
    assert raycast.scene_grid(gridded[-1])[5] > 1  # the grid really was used
    np.testing.assert_array_equal(gridded[0], plain[0])
    np.testing.assert_array_equal(gridded[1], plain[1])
    assert gridded[2] == plain[2]
    assert gridded[3] == plain[3]
    assert sum(len(v) for v in plain[3]) > 0 and sum(len(v) for v in plain[2]) > 0


@pytest.mark.parametrize("impl", ["numpy", "numba"])
def test_cast_fan_equals_cast_rays_at_the_same_angles(impl: str) -> None:
    scene = random_scene(9)
    rng = np.random.default_rng(10)
    origins = rng.uniform(-6, 6, size=(7, 2))
    start = rng.uniform(-4, 4, size=7)
    exclude = rng.integers(-1, 5, size=7)
    step = math.radians(0.5)
    angles = start[:, None] + np.arange(361) * step
    d_fan, s_fan = cast_fan(scene, origins, start, step, 361, 8.0, exclude,
                            kernel=impl)  # type: ignore[arg-type]
    d_ray, s_ray = cast_rays(scene, origins, angles, 8.0, exclude, kernel="numpy")
    np.testing.assert_allclose(d_fan, d_ray, rtol=1e-9)
    np.testing.assert_array_equal(s_fan, s_ray)


WARM_UP_CHECK = """
import numpy as np
from pshal.sim_backend.sensors import _compiled, raycast, warm_up
from pshal.sim_backend.sensors import (BlobfinderSpec, FiducialSpec, LaserSpec, blobfinder_scans,
                                 build_scene, cast_rays, fiducial_scans, laser_scans,
                                 polyline_segments, static_geometry)
warm_up()
kernels = ("fan", "rays", "fiducial", "build_grid", "blob_runs", "boxes", "laser_readings",
           "robot_boxes", "laser_tick", "blob_tick", "fiducial_tick", "sense_tick")
before = {k: len(getattr(_compiled, k).signatures) for k in kernels}
walls = polyline_segments([[-5, -4], [5, -4], [5, 4], [-5, 4]], closed=True)
beacons = np.array([[1.0, 1.0], [-2.0, 0.5]])
static = static_geometry(walls, beacons, beacon_size=0.15, beacon_reflect=1)
poses = np.array([[0.0, 0.0, 0.3], [2.0, 1.0, -1.0], [-3.0, -2.0, 2.0]])
exclude = np.arange(3, dtype=np.int32)
for frozen in (poses, exclude, beacons):  # read-only inputs must not need another compile
    frozen.setflags(write=False)
for grid_from in (10**9, 1):
    raycast.GRID_MIN_SEGMENTS = grid_from
    scene = build_scene(static, poses, 0.44, 0.38, origin_x=-0.04)
    laser_scans(scene, poses, LaserSpec(), exclude)
    blobfinder_scans(scene, poses, BlobfinderSpec(), exclude)
    fiducial_scans(scene, poses, FiducialSpec(), exclude, beacons, np.array([1, 2]))
    cast_rays(scene, poses[:, :2], np.zeros((3, 2)), 5.0, exclude)
from pshal.sim_backend.bench import generated_world
from pshal.sim_backend.world import SimBackend
from pshal.sim_backend.worldfile import shipped_world_path
with_sonar = generated_world(70)
with_sonar.value["pioneer2dx"] = {"sonar": True}
for world in (SimBackend.from_file(None, seed=1), SimBackend.from_config(generated_world(70)),
              SimBackend.from_file(shipped_world_path("sonar_demo")),
              SimBackend.from_config(with_sonar)):
    world.step()  # the world's own per-tick path, also with a grid (70 robots), and sonar
    world.step()
after = {k: len(getattr(_compiled, k).signatures) for k in kernels}
assert after == before, (before, after)
"""


@pytest.mark.slow
def test_warm_up_compiles_every_signature_the_sensors_use() -> None:
    # In a fresh interpreter (so slow: ~2 s): afterwards, running every sensor compiles nothing.
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-c", WARM_UP_CHECK], capture_output=True,
                          text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr


@pytest.mark.parametrize("impl", ["numba", "numpy"])
@pytest.mark.parametrize("seed", range(12))
def test_fans_of_any_width_match_brute_force_in_a_crowd(seed: int, impl: str) -> None:
    # Overlapping robot boxes, walls and random fans (any start, width from one ray to past a
    # full turn): either fan kernel must match the brute-force numpy rays exactly.
    rng = np.random.default_rng(1000 + seed)
    walls = polyline_segments([[-4, -3], [4, -3], [4, 3], [-4, 3]], closed=True)
    static = static_geometry(walls, rng.uniform(-3, 3, size=(3, 2)), beacon_size=0.2)
    poses = np.column_stack((rng.uniform(-3.5, 3.5, 15), rng.uniform(-2.5, 2.5, 15),
                             rng.uniform(-math.pi, math.pi, 15)))
    scene = build_scene(static, poses, 0.44, 0.38, origin_x=-0.04)
    count = int(rng.integers(1, 200))
    step = float(rng.uniform(0.001, 0.08))
    start = rng.uniform(-10, 10, size=15)
    origins = poses[:, :2] + rng.uniform(-0.3, 0.3, size=(15, 2))
    exclude = rng.integers(-1, 15, size=15)
    reach = float(rng.uniform(0.5, 9.0))
    d_fan, s_fan = cast_fan(scene, origins, start, step, count, reach, exclude,
                            kernel=impl)  # type: ignore[arg-type]
    angles = start[:, None] + np.arange(count) * step
    d_ray, s_ray = cast_rays(scene, origins, angles, reach, exclude, kernel="numpy")
    np.testing.assert_allclose(d_fan, d_ray, rtol=1e-9)
    np.testing.assert_array_equal(s_fan, s_ray)
