"""The world's per-tick sensing: its compiled path reads exactly what the public sensor functions
read (bit for bit), and without numba it is those public functions."""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np
import pytest

from pshal.hal.config import ConfigNode, load_yaml
from pshal.sim_backend.bench import generated_world
from pshal.sim_backend.devices import Frame
from pshal.sim_backend.sensing import Sensing
from pshal.sim_backend.sensors import _compiled, raycast
from pshal.sim_backend.sensors.blobfinder import blobfinder_scans
from pshal.sim_backend.sensors.fiducial import fiducial_scans
from pshal.sim_backend.sensors.laser import laser_scans
from pshal.sim_backend.sensors.scene import build_scene
from pshal.sim_backend.worldfile import WorldSpec, default_world_path, parse_world

compiled_only = pytest.mark.skipif(not _compiled.AVAILABLE, reason="numba not installed")


def default_spec(**changes: Any) -> WorldSpec:
    value = copy.deepcopy(load_yaml(default_world_path()).value)
    for section, fields in changes.items():
        if isinstance(fields, dict):
            value.setdefault(section, {}).update(fields)
        else:
            value[section] = fields
    return parse_world(ConfigNode(value, "test.yaml"))


def sensing_of(spec: WorldSpec, seed: int = 0) -> Sensing:
    rngs = [np.random.default_rng([seed, i]) for i in range(len(spec.robots))]
    return Sensing(spec, rngs)


def random_poses(spec: WorldSpec, rng: np.random.Generator, crowd: bool = False) -> np.ndarray:
    """Poses inside the arena; ``crowd``: all within 1 m of the centre (overlapping boxes)."""
    n = len(spec.robots)
    hx, hy = (0.5 if crowd else s / 2.0 - 0.3 for s in spec.arena_size)
    return np.column_stack((rng.uniform(-hx, hx, n), rng.uniform(-hy, hy, n),
                            rng.uniform(-math.pi, math.pi, n)))


def sensed(sensing: Sensing, poses: np.ndarray, path: str) -> Frame:
    frame = Frame(truth=poses)
    getattr(sensing, path)(np.array(poses), frame, dict.fromkeys(
        ("scene", "laser", "blobfinder", "fiducial"), 0.0))
    return frame


def assert_same_readings(a: Frame, b: Frame) -> None:
    assert a.laser_ranges is not None and b.laser_ranges is not None
    assert a.laser_intensity is not None and b.laser_intensity is not None
    assert a.laser_ranges.dtype == b.laser_ranges.dtype == np.float32
    assert a.laser_ranges.tobytes() == b.laser_ranges.tobytes()
    assert a.laser_intensity.tobytes() == b.laser_intensity.tobytes()
    assert not a.laser_ranges.flags.writeable and not a.laser_intensity.flags.writeable
    assert a.scan_id == b.scan_id
    # Exact float equality, and repr tells 0.0 from -0.0.
    assert repr(a.blobs) == repr(b.blobs) and a.blobs == b.blobs
    assert repr(a.fiducials) == repr(b.fiducials) and a.fiducials == b.fiducials


def compare_paths(spec: WorldSpec, ticks: int, seed: int, crowd: bool = False) -> int:
    """Sense ``ticks`` random pose sets on both paths; returns how many blobs and fiducial
    items were seen (so a test can check it compared something)."""
    fast, public = sensing_of(spec), sensing_of(spec)
    rng = np.random.default_rng(seed)
    seen = 0
    for _ in range(ticks):
        poses = random_poses(spec, rng, crowd)
        a = sensed(fast, poses, "_sense_compiled")
        b = sensed(public, poses, "_sense_public")
        assert_same_readings(a, b)
        assert a.blobs is not None and a.fiducials is not None
        seen += sum(map(len, a.blobs)) + sum(map(len, a.fiducials))
    return seen


@compiled_only
def test_compiled_path_reads_what_the_public_functions_read_in_the_papers_world() -> None:
    assert compare_paths(default_spec(), ticks=60, seed=1) > 0


@compiled_only
def test_compiled_path_matches_with_robots_pressed_into_each_other() -> None:
    assert compare_paths(default_spec(), ticks=40, seed=2, crowd=True) > 0


@compiled_only
def test_compiled_path_matches_with_offset_sensors_pan_and_all_colours() -> None:
    spec = default_spec(laser={"pose": [0.12, -0.05, 10]},
                        blobfinder={"pan": 25, "colors": None})
    assert spec.laser.pose[0] != 0 and spec.blobfinder.pan != 0
    assert compare_paths(spec, ticks=40, seed=3) > 0


@compiled_only
def test_compiled_path_matches_with_laser_noise_drawn_from_the_same_streams() -> None:
    spec = default_spec(laser={"range_noise": 0.05})
    assert compare_paths(spec, ticks=20, seed=4) > 0


@compiled_only
def test_compiled_path_matches_without_beacons() -> None:
    spec = default_spec(beacons=[])
    fast = sensed(sensing_of(spec), random_poses(spec, np.random.default_rng(5)),
                  "_sense_compiled")
    assert fast.fiducials == [()] * len(spec.robots)
    compare_paths(spec, ticks=10, seed=5)


@compiled_only
def test_compiled_path_matches_in_a_large_world_that_uses_the_segment_grid() -> None:
    spec = parse_world(generated_world(70, seed=1))
    sensing = sensing_of(spec)
    assert sensing.static.size + 4 * sensing.n >= raycast.GRID_MIN_SEGMENTS
    assert compare_paths(spec, ticks=3, seed=6) > 0


@compiled_only
def test_compiled_path_rejects_non_finite_poses_like_build_scene() -> None:
    spec = default_spec()
    poses = random_poses(spec, np.random.default_rng(7))
    poses[2, 1] = np.nan
    with pytest.raises(ValueError, match="build_scene: poses must be finite"):
        sensed(sensing_of(spec), poses, "_sense_compiled")


def test_without_numba_a_tick_is_the_public_functions_with_the_numpy_kernel(
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(_compiled, "AVAILABLE", False)
    monkeypatch.setattr(raycast, "DEFAULT_KERNEL", "numpy")
    spec = default_spec()
    sensing = sensing_of(spec)
    poses = random_poses(spec, np.random.default_rng(8))
    frame = Frame(truth=poses)
    sensing.sense(poses, frame, dict.fromkeys(("scene", "laser", "blobfinder", "fiducial"), 0.0))
    m = spec.model
    scene = build_scene(sensing.static, poses, m.length, m.width, sensing.side_colors,  # type: ignore[arg-type]
                        m.origin_x)
    ranges, intensity = laser_scans(scene, poses, sensing.laser_spec, sensing.exclude,
                                    kernel="numpy")
    assert frame.laser_ranges is not None and frame.laser_intensity is not None
    assert frame.laser_ranges.tobytes() == ranges.tobytes()
    assert frame.laser_intensity.tobytes() == intensity.tobytes()
    assert frame.blobs == blobfinder_scans(scene, poses, sensing.blob_spec, sensing.exclude,
                                           kernel="numpy")
    assert frame.fiducials == fiducial_scans(scene, poses, sensing.fiducial_spec,
                                             sensing.exclude, sensing.beacon_xy,
                                             sensing.beacon_ids, kernel="numpy")


@compiled_only
def test_a_robot_standing_still_gets_last_ticks_fiducial_items_again() -> None:
    spec = default_spec()
    fast, public = sensing_of(spec), sensing_of(spec)
    poses = random_poses(spec, np.random.default_rng(9))
    poses[0] = (-1.0, 0.7, math.pi)  # both beacons in view of robot 0, neither straight ahead
    first = sensed(fast, poses, "_sense_compiled")
    second = sensed(fast, poses, "_sense_compiled")
    assert first.fiducials is not None and second.fiducials is not None
    assert first.fiducials[0] and second.fiducials[0] == first.fiducials[0]
    assert all(a is b for a, b in zip(second.fiducials[0], first.fiducials[0], strict=True))
    sensed(public, poses, "_sense_public")
    assert_same_readings(second, sensed(public, poses, "_sense_public"))


def regroup_calls(ticks: list[tuple[list[list[int]], list[list[float]]]], robots: int
                  ) -> list[list[list[int]]]:
    """The ``changed`` rows :func:`_compiled.regroup` reports for each tick's results."""
    cap = 8
    prev_i, prev_f = np.zeros((cap, 2), np.int64), np.zeros((cap, 1))
    start, prev_start = np.zeros(robots + 1, np.int64), np.zeros(robots + 1, np.int64)
    changed = np.zeros((robots, 3), np.int64)
    reports = []
    for ints, floats in ticks:
        a_i, a_f = np.zeros((cap, 2), np.int64), np.zeros((cap, 1))
        a_i[:len(ints)] = ints
        a_f[:len(floats)] = floats
        m = _compiled.regroup(a_i, a_f, len(ints), start, prev_i, prev_f, prev_start, changed)
        reports.append(changed[:m].tolist())
    return reports


@compiled_only
def test_regroup_reports_robots_whose_results_changed_bit_for_bit() -> None:
    same = ([[0, 7], [2, 5], [2, 6]], [[1.5], [0.0], [2.0]])
    reports = regroup_calls([
        same,                                           # first tick: robots 0 and 2 are new
        same,                                           # nothing changed
        ([[0, 7], [2, 5], [2, 6]], [[1.5], [-0.0], [2.0]]),  # only a zero's sign: robot 2
        ([[0, 7], [2, 5]], [[1.5], [-0.0]]),            # robot 2 lost an item
        ([[0, 8], [2, 5]], [[1.5], [-0.0]]),            # robot 0's id changed
        ([[1, 3]], [[4.0]]),                            # 0 and 2 see nothing now, 1 sees one
    ], robots=3)
    assert reports == [[[0, 0, 1], [2, 1, 3]], [], [[2, 1, 3]], [[2, 1, 2]], [[0, 0, 1]],
                       [[0, 0, 0], [1, 0, 1], [2, 1, 1]]]


@compiled_only
def test_compiled_path_matches_tick_after_tick_when_some_robots_stand_still() -> None:
    # Readings kept from last tick (robots that did not move) and new ones must both be the
    # public functions' readings.
    spec = default_spec()
    fast, public = sensing_of(spec), sensing_of(spec)
    rng = np.random.default_rng(12)
    poses = random_poses(spec, rng)
    kept = 0
    for tick in range(60):
        moving = rng.random(len(poses)) < 0.4
        poses[moving] = random_poses(spec, rng)[moving]
        before = fast._blob_tuples, fast._item_tuples
        a = sensed(fast, poses, "_sense_compiled")
        assert_same_readings(a, sensed(public, poses, "_sense_public"))
        assert a.blobs is not None and a.fiducials is not None
        kept += sum(x is y and x != () for x, y in zip(a.blobs, before[0], strict=True))
        kept += sum(x is y and x != () for x, y in zip(a.fiducials, before[1], strict=True))
        assert tick or kept == 0
    assert kept > 0


def sensed_through_sense(sensing: Sensing, poses: np.ndarray) -> tuple[Frame, dict[str, float]]:
    frame = Frame(truth=poses)
    timing = dict.fromkeys(("scene", "laser", "blobfinder", "fiducial"), 0.0)
    sensing.sense(np.array(poses), frame, timing)
    return frame, timing


def test_a_world_without_sonar_casts_no_sonar_rays() -> None:
    spec = default_spec()
    frame, timing = sensed_through_sense(sensing_of(spec),
                                         random_poses(spec, np.random.default_rng(8)))
    assert frame.sonar_ranges is None and "sonar" not in timing


@compiled_only
@pytest.mark.parametrize("crowd", [False, True])
def test_sonar_reads_the_same_on_the_compiled_and_the_numpy_path(
        monkeypatch: pytest.MonkeyPatch, crowd: bool) -> None:
    spec = default_spec(pioneer2dx={"sonar": True})
    rng = np.random.default_rng(9)
    compiled, public = sensing_of(spec), sensing_of(spec)
    echoes = 0
    for _ in range(20):
        poses = random_poses(spec, rng, crowd)
        a, timing = sensed_through_sense(compiled, poses)
        with monkeypatch.context() as m:
            m.setattr(raycast, "DEFAULT_KERNEL", "numpy")
            b, _ = sensed_through_sense(public, poses)
        assert a.sonar_ranges is not None and b.sonar_ranges is not None
        assert a.sonar_ranges.shape == (len(spec.robots), 16)
        assert a.sonar_ranges.tobytes() == b.sonar_ranges.tobytes()
        assert not a.sonar_ranges.flags.writeable
        echoes += int((a.sonar_ranges < 5.0).sum())
        assert timing["sonar"] > 0.0
    assert echoes > 0


@compiled_only
def test_sonar_in_a_large_world_reads_what_it_reads_without_the_grid(
        monkeypatch: pytest.MonkeyPatch) -> None:
    value = generated_world(70, seed=1).value
    value.setdefault("pioneer2dx", {})["sonar"] = True
    spec = parse_world(ConfigNode(value, "large.yaml"))
    poses = random_poses(spec, np.random.default_rng(10))
    a, _ = sensed_through_sense(sensing_of(spec), poses)
    monkeypatch.setattr(raycast, "DEFAULT_KERNEL", "numpy")
    b, _ = sensed_through_sense(sensing_of(spec), poses)
    assert a.sonar_ranges is not None and b.sonar_ranges is not None
    assert a.sonar_ranges.tobytes() == b.sonar_ranges.tobytes()
