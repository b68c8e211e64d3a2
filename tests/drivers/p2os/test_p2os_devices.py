"""One P2OS link, four devices: position2d, sonar, bumper and power from the SIPs of a fake
robot on a real pty, read through the HAL's Robot as a controller reads them."""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from p2os_support import FAST, fake_robot, wait_until

from pshal.drivers.p2os import protocol as p
from pshal.drivers.p2os.driver import SONAR_MAX_RANGE_M, P2osDriver, bumper_bits
from pshal.drivers.p2os.fake import FakeP2osRobot
from pshal.drivers.p2os.params import ROBOT_PARAMS
from pshal.hal.backend import running
from pshal.hal.clock import WallClock
from pshal.hal.config import ConfigNode
from pshal.hal.errors import ConfigError
from pshal.hal.hardware import load_robot_file
from pshal.hal.interfaces.bumper import Bumper
from pshal.hal.interfaces.power import Power
from pshal.hal.interfaces.sonar import Sonar
from pshal.hal.robot import Robot

ALL = ("position2d:0", "sonar:0", "bumper:0", "power:0")
P2DX = ROBOT_PARAMS["p2dx"]


def make(port: str, addresses: tuple[str, ...] = ALL, **options: Any) -> P2osDriver:
    node = ConfigNode({"driver": "p2os", "port": port, **FAST, **options}, "robot.yaml",
                      ("devices", "position2d:0"))
    return P2osDriver(addresses, node, {}, WallClock())


@contextmanager
def robot_on(fake: FakeP2osRobot, addresses: tuple[str, ...] = ALL,
             **options: Any) -> Iterator[tuple[Robot, P2osDriver]]:
    path = fake.pty()
    fake.start()
    driver = make(path, addresses, **options)
    try:
        driver.configure()
        driver.activate()
        yield Robot("r0", 0, driver.devices), driver
    finally:
        driver.deactivate()
        driver.close()
        fake.stop()


def test_the_driver_provides_every_address_it_is_given_with_the_interfaces_protocols() -> None:
    driver = make("/dev/null")
    assert tuple(driver.devices) == ALL
    assert isinstance(driver.devices["sonar:0"], Sonar)
    assert isinstance(driver.devices["bumper:0"], Bumper)
    assert isinstance(driver.devices["power:0"], Power)
    assert driver.device is driver.devices["position2d:0"]


def test_an_address_of_an_interface_p2os_does_not_provide_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="laser:0.*position2d, sonar, bumper, power"):
        make("/dev/null", ("position2d:0", "laser:0"))


def test_the_fakes_sonar_ranges_battery_and_bumpers_reach_the_controller_through_the_hal(
        ) -> None:
    fake = fake_robot()
    ranges = [0.5 + 0.25 * i for i in range(16)]
    fake.set_sonar_ranges(ranges)
    fake.set_battery(11.7)
    fake.set_bumpers(front=(False, True), rear=(True,))
    with robot_on(fake) as (robot, _):
        want = np.round(np.array(ranges) * 1000 / P2DX.range_conv) * P2DX.range_conv / 1000

        def ring_complete() -> bool:
            sample = robot.sonar().latest()
            return sample is not None and np.allclose(sample.ranges, want, atol=1e-6)
        assert wait_until(ring_complete)
        power = robot.power().latest()
        assert power is not None and power.volts == pytest.approx(11.7)
        bumper = robot.bumper().latest()
        assert bumper is not None
        assert bumper.bumpers == (False, True, False, False, False,
                                  True, False, False, False, False)
        assert robot.position2d().latest() is not None


def test_sonars_are_switched_on_only_when_the_driver_provides_sonar() -> None:
    fake = fake_robot()
    with robot_on(fake, ("position2d:0",)) as (_, driver):
        assert wait_until(lambda: driver.counters.sips >= 2)
        assert [c.arg for c in fake.commands if c.number == p.Command.SONAR] == [0]
        assert not fake.sonar_on
    fake = fake_robot()
    with robot_on(fake, ("position2d:0", "sonar:0")):
        assert wait_until(lambda: fake.sonar_on)
        assert [c.arg for c in fake.commands if c.number == p.Command.SONAR] == [1]


def test_a_transducer_keeps_its_last_reading_and_reads_max_range_before_its_first() -> None:
    fake = fake_robot(sonars_per_sip=1)
    fake.set_sonar_ranges([1.0] * 16)
    with robot_on(fake) as (robot, _):
        assert wait_until(lambda: robot.sonar().latest() is not None)
        first = robot.sonar().latest()
        assert first is not None
        assert first.ranges[15] == pytest.approx(SONAR_MAX_RANGE_M)
        assert wait_until(lambda: _ranges(robot)[1] < 1.01)
        fake.set_sonar_ranges([2.0] * 16)  # only the next firings carry the new ranges
        assert wait_until(lambda: bool((np.abs(_ranges(robot) - 2.0) < 0.01).any()))
        # SIPs that carry transducer k's new reading leave the others' earlier ones standing
        assert (np.abs(_ranges(robot) - 1.0) < 0.01).any()


def _ranges(robot: Robot) -> np.ndarray[Any, Any]:
    sample = robot.sonar().latest()
    assert sample is not None
    return np.asarray(sample.ranges)


def test_sonar_geometry_is_the_models_ring_in_metres_and_radians() -> None:
    poses = make("/dev/null").devices["sonar:0"].geometry().poses
    assert len(poses) == 16
    assert (poses[0].x, poses[0].y, poses[0].yaw) == pytest.approx((0.069, 0.136, math.pi / 2))
    assert (poses[11].x, poses[11].y) == pytest.approx((-0.255, -0.027))
    assert poses[11].yaw == pytest.approx(math.radians(-170))


def test_bumper_geometry_is_five_front_and_five_rear_segments_across_the_body() -> None:
    bumpers = make("/dev/null").devices["bumper:0"].geometry().bumpers
    assert len(bumpers) == 10
    front, rear = bumpers[:5], bumpers[5:]
    assert all(b.pose.x == pytest.approx(0.210) and b.pose.yaw == 0.0 for b in front)
    assert all(b.pose.x == pytest.approx(-0.301) and b.pose.yaw == pytest.approx(math.pi)
               for b in rear)
    assert sum(b.length for b in front) == pytest.approx(0.425)
    assert front[0].pose.y > front[4].pose.y and front[2].pose.y == pytest.approx(0.0)


def test_bumper_bits_are_front_then_rear_each_ring_highest_bit_first() -> None:
    # stall_hi 0b100001: right wheel stalled (bit 0), front bit 4 → front bumper 0
    sip = p.Sip(stall_lo=0b000011, stall_hi=0b100001)
    assert bumper_bits(sip, P2DX) == (True, False, False, False, False,
                                      False, False, False, False, True)


def test_every_device_reports_the_link_and_its_samples_age() -> None:
    fake = fake_robot()
    with robot_on(fake) as (robot, _):
        assert wait_until(lambda: robot.power().latest() is not None)
        for address in ALL:
            device = robot.device(address)
            assert device.connected is True
            age = device.age_s()
            assert age is not None and 0.0 <= age < 1.0
        fake.drop_connection()
        assert wait_until(lambda: not robot.sonar().connected)
        assert not robot.position2d().connected
    assert make("/dev/null").devices["power:0"].age_s() is None


def test_a_robot_file_entry_providing_four_addresses_builds_one_p2os_link(
        tmp_path: Path) -> None:
    fake = fake_robot()
    fake.set_battery(12.3)
    path = fake.pty()
    robot_file = tmp_path / "robot.yaml"
    robot_file.write_text(
        "name: pioneer\n"
        "devices:\n"
        f"  position2d:0: {{driver: p2os, port: {path}, timeout_s: 0.05, pulse_s: 0.1,\n"
        "                 provides: [sonar:0, bumper:0, power:0]}\n")
    with fake:
        backend = load_robot_file(robot_file)
        assert len(backend.drivers) == 1
        with running(backend):
            robot = backend.robots[0]
            assert wait_until(lambda: robot.power().latest() is not None)
            power = robot.power().latest()
            assert power is not None and power.volts == pytest.approx(12.3)
            assert wait_until(lambda: robot.sonar().latest() is not None)
            assert robot.bumper().latest() is not None
            assert fake.sonar_on
