"""SimBackend: construction, lifecycle, devices and samples, time, determinism, timing."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from pshal.hal.backend import SteppedBackend, running
from pshal.hal.clock import SimClock
from pshal.hal.errors import DeviceError
from pshal.hal.interfaces import Blobfinder, Fiducial, GroundTruth, Laser, Position2d
from pshal.hal.registry import load
from pshal.sim_backend.world import SimBackend
from pshal.sim_backend.worldfile import Beacon, default_world_path

DEVICES = ("position2d:0", "laser:0", "blobfinder:0", "fiducial:0", "comms:0",
           "groundtruth:0")


def scripted(backend: SimBackend, ticks: int) -> None:
    """A fixed command pattern: every robot drives and turns, differently."""
    for k in range(ticks):
        for i, r in enumerate(backend.robots):
            r.position2d().set_cmd_vel(0.4 * math.cos(0.05 * k + i), 0.8 * math.sin(0.1 * k - i))
        backend.step()


def test_default_world_backend_is_a_stepped_backend() -> None:
    backend = SimBackend.from_file()
    assert isinstance(backend, SteppedBackend)
    assert isinstance(backend.clock, SimClock)
    assert backend.dt_s == pytest.approx(0.1)


def test_registry_name_sim_is_this_backend() -> None:
    assert load("sim") is SimBackend


def test_robots_have_ids_in_file_order_and_names_from_the_file() -> None:
    backend = SimBackend.from_file(default_world_path())
    assert [(r.id, r.name) for r in backend.robots] == [(i, f"r{i}") for i in range(5)]


def test_every_robot_provides_every_device() -> None:
    for r in SimBackend.from_file().robots:
        assert set(r.addresses) == set(DEVICES)


def test_devices_implement_the_hal_protocols() -> None:
    r = SimBackend.from_file().robots[0]
    assert isinstance(r.position2d(), Position2d)
    assert isinstance(r.laser(), Laser)
    assert isinstance(r.blobfinder(), Blobfinder)
    assert isinstance(r.fiducial(), Fiducial)
    assert isinstance(r.groundtruth(), GroundTruth)


def test_beacons_and_arena_size_are_exposed() -> None:
    backend = SimBackend.from_file()
    assert backend.arena_size == (8.0, 6.0)
    assert all(isinstance(b, Beacon) for b in backend.beacons)
    assert {b.name for b in backend.beacons} == {"source", "sink"}
    with pytest.raises(dataclasses.FrozenInstanceError):
        backend.beacons[0].x = 0.0  # type: ignore[misc]


def test_samples_exist_after_configure_before_any_step() -> None:
    backend = SimBackend.from_file()
    r = backend.robots[0]
    assert r.laser().latest() is None
    backend.configure()
    for device in (r.position2d(), r.laser(), r.blobfinder(), r.fiducial(), r.groundtruth()):
        sample = device.latest()
        assert sample is not None and sample.timestamp == 0.0


def test_time_advances_only_by_stepping() -> None:
    backend = SimBackend.from_file()
    with running(backend):
        assert backend.clock.now() == 0.0
        assert backend.clock.now() == 0.0
        for _ in range(3):
            backend.step()
        assert backend.clock.now() == pytest.approx(0.3)


def test_samples_are_stamped_with_the_sim_time_of_their_tick() -> None:
    backend = SimBackend.from_file()
    with running(backend):
        for _ in range(4):
            backend.step()
        r = backend.robots[1]
        stamps = {d.latest().timestamp for d in (r.position2d(), r.laser(), r.blobfinder(),
                                                  r.fiducial(), r.groundtruth())}
        assert stamps == {backend.clock.now()}


def test_latest_is_one_immutable_sample_per_tick() -> None:
    backend = SimBackend.from_file()
    with running(backend):
        backend.step()
        laser = backend.robots[0].laser()
        scan = laser.latest()
        assert laser.latest() is scan
        assert not scan.ranges.flags.writeable
        with pytest.raises(ValueError):
            scan.ranges[0] = 0.0
        kept = scan.ranges.copy()
        backend.step()
        assert laser.latest() is not scan
        assert np.array_equal(scan.ranges, kept)  # an old sample never changes


def test_scan_ids_increase_every_tick() -> None:
    backend = SimBackend.from_file()
    with running(backend):
        ids = []
        for _ in range(3):
            backend.step()
            ids.append(backend.robots[0].laser().latest().id)
        assert ids[1] == ids[0] + 1 and ids[2] == ids[1] + 1


def test_groundtruth_reports_the_true_pose(sim) -> None:
    backend = sim(robots=[{"name": "r0", "pose": [1.0, -1.0, 45]}])
    pose = backend.robots[0].groundtruth().latest().pose
    assert (pose.x, pose.y, pose.yaw) == pytest.approx((1.0, -1.0, math.pi / 4))
    assert backend.truth_poses().tolist() == [pytest.approx([1.0, -1.0, math.pi / 4])]


def test_truth_poses_is_a_copy() -> None:
    backend = SimBackend.from_file()
    poses = backend.truth_poses()
    poses[:] = 99.0
    assert backend.truth_poses()[0, 0] != 99.0


def test_geometry_is_the_pioneer_footprint() -> None:
    geom = SimBackend.from_file().robots[0].position2d().geometry()
    assert (geom.size.length, geom.size.width) == (0.44, 0.38)
    assert geom.pose.x == pytest.approx(-0.04)


def test_deactivate_stops_every_robot_and_ignores_commands_until_activate() -> None:
    backend = SimBackend.from_file()
    backend.activate()
    pos = backend.robots[0].position2d()
    pos.set_cmd_vel(0.5, 0.0)
    for _ in range(3):
        backend.step()
    backend.deactivate()
    before = backend.truth_poses()
    pos.set_cmd_vel(0.5, 0.0)
    for _ in range(3):
        backend.step()
    assert np.array_equal(backend.truth_poses(), before)
    backend.activate()
    pos.set_cmd_vel(0.5, 0.0)
    backend.step()
    assert backend.truth_poses()[0, 0] > before[0, 0]


def test_deactivate_is_safe_twice_and_before_configure() -> None:
    backend = SimBackend.from_file()
    backend.deactivate()
    backend.deactivate()
    backend.close()
    backend.close()


def test_step_after_close_raises() -> None:
    backend = SimBackend.from_file()
    with running(backend):
        backend.step()
    with pytest.raises(DeviceError, match="closed"):
        backend.step()


def test_step_on_a_fresh_backend_configures_and_activates_it() -> None:
    backend = SimBackend.from_file()
    backend.robots[0].position2d().set_cmd_vel(0.3, 0.0)
    backend.step()
    assert backend.active
    backend.robots[0].position2d().set_cmd_vel(0.3, 0.0)
    backend.step()
    assert backend.truth_poses()[0, 0] > -2.0


def test_same_seed_gives_identical_truth_and_odometry() -> None:
    runs = []
    for _ in range(2):
        backend = SimBackend.from_file(seed=5)
        scripted(backend, 40)
        odom = [r.position2d().latest().pose for r in backend.robots]
        runs.append((backend.truth_poses(), odom))
    assert np.array_equal(runs[0][0], runs[1][0])
    assert runs[0][1] == runs[1][1]


def test_different_seeds_give_different_odometry() -> None:
    odoms = []
    for seed in (1, 2):
        backend = SimBackend.from_file(seed=seed)  # the default world has odometry noise on
        scripted(backend, 40)
        odoms.append([r.position2d().latest().pose for r in backend.robots])
    assert odoms[0] != odoms[1]


def test_seed_defaults_to_the_world_files_seed(world_node) -> None:
    a = SimBackend.from_config(world_node(seed=9, odometry={"trans_noise": 0.1}))
    b = SimBackend.from_config(world_node(odometry={"trans_noise": 0.1}), seed=9)
    for backend in (a, b):
        backend.robots[0].position2d().set_cmd_vel(0.5, 0.0)
        for _ in range(10):
            backend.step()
    assert a.seed == b.seed == 9
    assert a.robots[0].position2d().latest().pose == b.robots[0].position2d().latest().pose


def test_laser_noise_is_seeded_per_run(sim) -> None:
    scans = []
    for seed in (3, 3, 4):
        backend = sim(seed=seed, laser={"range_noise": 0.02})
        backend.step()
        scans.append(backend.robots[0].laser().latest().ranges.copy())
    assert np.array_equal(scans[0], scans[1])
    assert not np.array_equal(scans[0], scans[2])


def test_timing_accumulates_per_section() -> None:
    backend = SimBackend.from_file()
    with running(backend):
        for _ in range(3):
            backend.step()
    for section in ("physics", "laser", "blobfinder", "fiducial", "comms"):
        assert backend.timing[section] > 0.0


def test_laser_sees_the_wall_ahead_at_its_distance(sim) -> None:
    backend = sim(robots=[{"name": "r0", "pose": [1.0, 0.0, 0]}])  # wall at x = 3
    scan = backend.robots[0].laser().latest()
    middle = scan.ranges.size // 2
    assert scan.ranges[middle] == pytest.approx(2.0, abs=0.01)
    assert scan.min_angle == pytest.approx(-math.pi / 2)
    assert scan.max_range == 8.0


def test_laser_reports_beacon_reflectance_as_intensity(sim) -> None:
    beacons = [{"name": "source", "id": 7, "pose": [2.0, 0.0], "reflect": 3}]
    backend = sim(beacons=beacons)
    scan = backend.robots[0].laser().latest()
    hits = np.flatnonzero(scan.intensity == 3)
    assert hits.size > 0
    assert np.all(np.abs(scan.bearings[hits]) < 0.1)
    assert scan.ranges[hits].min() == pytest.approx(2.0 - 0.075, abs=0.01)


def test_fiducial_sees_and_identifies_a_beacon(sim) -> None:
    beacons = [{"name": "source", "id": 7, "pose": [2.0, 1.0]}]
    backend = sim(beacons=beacons)
    (item,) = backend.robots[0].fiducial().latest().items
    assert item.id == 7
    assert item.range == pytest.approx(math.hypot(2.0, 1.0))
    assert item.bearing == pytest.approx(math.atan2(1.0, 2.0))


def test_fiducial_does_not_see_a_beacon_behind_a_robot(sim) -> None:
    beacons = [{"name": "source", "id": 7, "pose": [2.0, 0.0]}]
    robots = [{"name": "r0", "pose": [0, 0, 0]}, {"name": "r1", "pose": [1.0, 0.0, 90]}]
    backend = sim(beacons=beacons, robots=robots)
    assert backend.robots[0].fiducial().latest().items == ()


def test_blobfinder_sees_the_markings_of_a_robot_ahead(sim) -> None:
    # r1 stands 1.5 m ahead facing +y, so its left side (red) faces r0
    robots = [{"name": "r0", "pose": [0, 0, 0]}, {"name": "r1", "pose": [1.5, 0.0, 90]}]
    backend = sim(robots=robots)
    blobs = backend.robots[0].blobfinder().latest().blobs
    assert [b.color for b in blobs] == [0xFF0000]
    assert blobs[0].range == pytest.approx(1.5 - 0.19, abs=0.02)


def test_blobfinder_sees_yellow_on_a_robot_facing_away(sim) -> None:
    robots = [{"name": "r0", "pose": [0, 0, 0]}, {"name": "r1", "pose": [1.5, 0.0, 0]}]
    backend = sim(robots=robots)
    colors = {b.color for b in backend.robots[0].blobfinder().latest().blobs}
    assert colors == {0xFFFF00}


def test_truth_yaw_is_wrapped_even_before_configure(world_node) -> None:
    backend = SimBackend.from_config(world_node(robots=[{"name": "r0", "pose": [0, 0, 270]}]))
    assert backend.truth_poses()[0, 2] == pytest.approx(-math.pi / 2)


def test_many_worlds_can_be_made_and_closed_in_one_process() -> None:
    for seed in range(20):
        backend = SimBackend.from_file(seed=seed)
        with running(backend):
            backend.step()
    assert backend.clock.now() == pytest.approx(0.1)


@pytest.mark.slow
def test_runs_are_identical_across_processes_and_hash_seeds() -> None:
    import os
    import subprocess
    import sys

    script = (
        "import hashlib, math\n"
        "from sim_backend.world import SimBackend\n"
        "b = SimBackend.from_file(None, seed=3)\n"
        "for k in range(100):\n"
        "    for i, r in enumerate(b.robots):\n"
        "        r.position2d().set_cmd_vel(0.5 * math.cos(0.05 * k + i),"
        " 1.2 * math.sin(0.1 * k - i))\n"
        "    b.step()\n"
        "data = b.truth_poses().tobytes() + b.odometry.pose.tobytes()\n"
        "print(hashlib.sha256(data).hexdigest())\n"
    )
    digests = {
        subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                       check=True, env={**os.environ, "PYTHONHASHSEED": str(h)}
                       ).stdout.split()[-1]
        for h in (1, 2)
    }
    assert len(digests) == 1
