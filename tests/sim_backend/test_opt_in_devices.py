"""sonar:0, bumper:0 and power:0 in the simulator: on the robots whose type asks for them,
absent otherwise; readings from the world as it is (walls and robots echo, contacts press
bumpers, the battery discharges with simulated time); the hal protocols."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pshal.hal.errors import UnknownInterfaceError
from pshal.hal.interfaces import Bumper, Power, Sonar
from pshal.hal.interfaces.bumper import BumperData
from pshal.hal.interfaces.power import PowerData
from pshal.hal.interfaces.sonar import SonarData
from pshal.sim_backend.world import SimBackend
from pshal.sim_backend.worldfile import P2DX_SONAR_POSES_MM_DEG, shipped_world_path

ALL_ON = {"sonar": True, "bumper": True, "power": {"volts": 12.6, "discharge": 0.6}}


def run(backend: SimBackend, ticks: int, vx: float = 0.0) -> None:
    for _ in range(ticks):
        for robot in backend.robots:
            robot.position2d().set_cmd_vel(vx, 0.0)
        backend.step()


def test_the_default_world_has_none_of_them() -> None:
    backend = SimBackend.from_file(None, seed=1)
    for robot in backend.robots:
        for address in ("sonar:0", "bumper:0", "power:0"):
            assert not robot.has(address)
        with pytest.raises(UnknownInterfaceError):
            robot.device("sonar:0")
    assert "sonar" not in backend.timing and "bumper" not in backend.timing


def test_a_robot_type_that_asks_gets_all_three_on_every_robot(sim) -> None:
    backend = sim(pioneer2dx=ALL_ON,
                  robots=[{"name": "a", "pose": [0, 0, 0]}, {"name": "b", "pose": [1, 1, 0]}])
    for robot in backend.robots:
        assert isinstance(robot.device("sonar:0"), Sonar)
        assert isinstance(robot.device("bumper:0"), Bumper)
        assert isinstance(robot.device("power:0"), Power)


def test_only_the_devices_asked_for_are_there(sim) -> None:
    robot = sim(pioneer2dx={"power": True}).robots[0]
    assert robot.has("power:0")
    assert not robot.has("sonar:0") and not robot.has("bumper:0")


def test_samples_exist_from_configure_and_are_stamped_with_the_tick(sim) -> None:
    backend = sim(pioneer2dx=ALL_ON)
    robot = backend.robots[0]
    sonar, bumper, power = (robot.device(a) for a in ("sonar:0", "bumper:0", "power:0"))
    for device, kind in ((sonar, SonarData), (bumper, BumperData), (power, PowerData)):
        sample = device.latest()
        assert isinstance(sample, kind) and sample.timestamp == 0.0
    run(backend, 3)
    for device in (sonar, bumper, power):
        assert device.latest().timestamp == pytest.approx(0.3)
        assert device.latest() is device.latest()          # one sample per tick
        assert device.connected
        assert device.age_s() == 0.0


def test_before_configure_there_is_no_sample_and_no_age(world_node) -> None:
    backend = SimBackend.from_config(world_node(pioneer2dx=ALL_ON))
    try:
        for address in ("sonar:0", "bumper:0", "power:0"):
            device = backend.robots[0].device(address)
            assert device.latest() is None
            assert device.age_s() is None
            assert device.connected
    finally:
        backend.close()


def test_sonar_geometry_is_the_p2dx_ring(sim) -> None:
    geometry = sim(pioneer2dx=ALL_ON).robots[0].device("sonar:0").geometry()
    assert len(geometry.poses) == 16
    for pose, (x, y, t) in zip(geometry.poses, P2DX_SONAR_POSES_MM_DEG, strict=True):
        assert (pose.x, pose.y) == pytest.approx((x / 1000, y / 1000))
        assert pose.yaw == pytest.approx(math.radians(t))


def test_sonar_hears_the_walls_and_the_robot_behind(sim) -> None:
    # A 6 × 4 m arena: robot a at the centre facing +x, robot b 1 m behind it.
    backend = sim(pioneer2dx=ALL_ON, robots=[{"name": "a", "pose": [0, 0, 0]},
                                             {"name": "b", "pose": [-1, 0, 0]}])
    ranges = backend.robots[0].device("sonar:0").latest().ranges
    assert ranges.dtype == np.float32 and ranges.shape == (16,)
    assert not ranges.flags.writeable
    # Transducers 3, 4 look 10° off +x from x = 0.166; their cones' rays at ±2.5° are the
    # nearest echo off the wall at x = 3.
    assert ranges[3] == pytest.approx((3 - 0.166) / math.cos(math.radians(2.5)), abs=0.01)
    assert ranges[4] == ranges[3]
    # 0 looks left from y = 0.136: the wall at y = 2.
    assert ranges[0] == pytest.approx(2 - 0.136, abs=0.01)
    # 11, 12 look back (±170°) from x = -0.255 at b, whose front face is at x = -1 + 0.18.
    assert ranges[11] < 0.6 and ranges[12] < 0.6


def test_a_robot_driven_into_a_wall_presses_its_front_bumpers(sim) -> None:
    backend = sim(pioneer2dx=ALL_ON)          # 6 × 4 m: the wall 3 m ahead
    bumper = backend.robots[0].device("bumper:0")
    run(backend, 10, vx=0.4)
    assert not bumper.latest().pressed        # free space
    run(backend, 80, vx=0.4)
    bits = bumper.latest().bumpers
    assert all(bits[:5]) and not any(bits[5:])
    run(backend, 5, vx=-0.4)
    assert not bumper.latest().pressed


def test_a_robot_reversed_into_a_wall_presses_its_rear_bumpers(sim) -> None:
    backend = sim(pioneer2dx=ALL_ON)
    run(backend, 90, vx=-0.4)
    bits = backend.robots[0].device("bumper:0").latest().bumpers
    assert all(bits[5:]) and not any(bits[:5])


def test_bumper_geometry_is_the_outline_rings(sim) -> None:
    backend = sim(pioneer2dx=ALL_ON)
    geometry = backend.robots[0].device("bumper:0").geometry()
    m = backend.spec.model
    assert len(geometry.bumpers) == 10
    assert all(b.pose.x == pytest.approx(m.origin_x + m.length / 2) for b in geometry.bumpers[:5])
    assert all(b.pose.x == pytest.approx(m.origin_x - m.length / 2) for b in geometry.bumpers[5:])
    assert sum(b.length for b in geometry.bumpers) == pytest.approx(2 * m.width)
    assert all(b.radius == 0.0 for b in geometry.bumpers)


def test_the_battery_loses_the_discharge_per_simulated_hour(sim) -> None:
    backend = sim(pioneer2dx=ALL_ON, interval_sim=1000)    # 1 s ticks
    power = backend.robots[0].device("power:0")
    assert power.latest().volts == 12.6
    run(backend, 600)                                       # 10 simulated minutes
    sample = power.latest()
    assert sample.timestamp == pytest.approx(600.0)
    assert sample.volts == pytest.approx(12.6 - 0.6 / 6)
    assert sample.charging is False and sample.percent is None


def test_a_battery_without_discharge_stays_at_its_start_voltage(sim) -> None:
    backend = sim(pioneer2dx={"power": {"volts": 12.1}}, interval_sim=1000)
    run(backend, 100)
    assert backend.robots[0].device("power:0").latest().volts == 12.1


def test_a_battery_never_reads_below_zero(sim) -> None:
    backend = sim(pioneer2dx={"power": {"volts": 1.0, "discharge": 3600}}, interval_sim=1000)
    run(backend, 5)
    assert backend.robots[0].device("power:0").latest().volts == 0.0


def test_with_the_new_devices_a_seeded_run_is_the_same_run_twice() -> None:
    def trace() -> list[bytes]:
        backend = SimBackend.from_file(shipped_world_path("sonar_demo"), seed=4)
        out = []
        for _ in range(40):
            for robot in backend.robots:
                robot.position2d().set_cmd_vel(0.5, 0.3)
            backend.step()
            for robot in backend.robots:
                out.append(robot.device("sonar:0").latest().ranges.tobytes()
                           + bytes(robot.device("bumper:0").latest().bumpers))
        out.append(backend.truth_poses().tobytes())
        return out
    assert trace() == trace()


def test_turning_the_new_devices_on_changes_no_motion_or_other_reading() -> None:
    from pshal.hal.config import ConfigNode, load_yaml
    from pshal.sim_backend.worldfile import default_world_path

    def poses(extra: dict[str, object]) -> tuple[bytes, bytes]:
        value = load_yaml(default_world_path()).value
        value["pioneer2dx"].update(extra)
        backend = SimBackend.from_config(ConfigNode(value, "w.yaml"), seed=2)
        for _ in range(50):
            for robot in backend.robots:
                robot.position2d().set_cmd_vel(0.5, 0.4)
            backend.step()
        scans = b"".join(r.laser().latest().ranges.tobytes() for r in backend.robots)
        return backend.truth_poses().tobytes(), scans
    assert poses(ALL_ON) == poses({})
