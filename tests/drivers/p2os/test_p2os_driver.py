"""P2osDriver against FakeP2osRobot on a real pty: handshake, driving, commands, lifecycle."""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import cast

import pytest
from p2os_support import connected, fake_robot, make_driver, wait_for_sips, wait_until

from pshal.drivers.p2os import protocol as p
from pshal.drivers.p2os.driver import BAUD_RATES, P2osDriver
from pshal.drivers.p2os.fake import FakeP2osRobot
from pshal.drivers.p2os.params import UnknownRobotError
from pshal.hal import registry
from pshal.hal.errors import CommandError, ConfigError, DeviceTimeout
from pshal.hal.geometry import Pose2d, Velocity2d
from pshal.hal.hardware import Driver, load_robot_file
from pshal.hal.interfaces.position2d import Position2d, Position2dData


def numbers(fake: FakeP2osRobot) -> list[int]:
    return [c.number for c in fake.commands]


def last_arg(fake: FakeP2osRobot, number: int) -> object:
    return [c.arg for c in fake.commands if c.number == number][-1]


def test_registry_name_p2os_loads_the_driver() -> None:
    assert registry.load("p2os") is P2osDriver


def test_driver_follows_the_hal_driver_contract() -> None:
    assert isinstance(make_driver("/dev/null"), Driver)


def test_driver_provides_a_position2d_device() -> None:
    assert isinstance(make_driver("/dev/null").device, Position2d)


def test_unknown_option_is_a_config_error_naming_the_key() -> None:
    with pytest.raises(ConfigError, match=r"position2d:0.max_sped.*max_speed"):
        make_driver("/dev/null", max_sped=1.0)


def test_missing_port_is_a_config_error() -> None:
    from pshal.hal.clock import WallClock
    from pshal.hal.config import ConfigNode
    with pytest.raises(ConfigError, match="port"):
        P2osDriver("position2d:0", ConfigNode({"driver": "p2os"}, "robot.yaml"), {},
                   WallClock())


def test_unknown_robot_type_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="robot_type"):
        make_driver("/dev/null", robot_type="p3dx")


def test_player_baud_order_is_9600_38400_19200_115200_57600() -> None:
    assert BAUD_RATES == (9600, 38400, 19200, 115200, 57600)


def test_driver_finds_the_fake_at_a_non_default_baud() -> None:
    fake = fake_robot(baud=19200)
    path = fake.pty()
    with connected(fake, path) as driver:
        # 9600 and 38400 were tried first; the fake heard them at the wrong rate and ignored them
        assert (driver.baud, fake.wrong_baud_bytes > 0, driver.robot_id) == (
            19200, True, p.RobotId("FakeBot", "Pioneer", "p2dx"))


def test_driver_at_a_fixed_wrong_baud_times_out_naming_the_port() -> None:
    fake = fake_robot(baud=19200)
    path = fake.pty()
    fake.start()
    driver = make_driver(path, baud=9600)
    try:
        with pytest.raises(DeviceTimeout, match=f"{path}: no P2OS robot answered SYNC0 at 9600"):
            driver.configure()
    finally:
        driver.close()
        fake.stop()


def test_handshake_opens_the_robot_with_motors_off_sonars_off_and_odometry_reset() -> None:
    fake = fake_robot()
    path = fake.pty()
    fake.start()
    driver = make_driver(path)
    try:
        driver.configure()  # configured, not yet activated
        wait_for_sips(driver, 1)
        sent = numbers(fake)
        assert (fake.is_open, fake.motors_enabled, sent[:3], sent[-3:]) == (
            True, False, [0, 1, 2], [p.Command.SONAR, p.Command.ENABLE, p.Command.SETO])
    finally:
        driver.close()
        fake.stop()


def test_unknown_robot_subclass_fails_configure_suggesting_robot_type() -> None:
    fake = fake_robot(subclass="p3dx")
    path = fake.pty()
    fake.start()
    driver = make_driver(path)
    try:
        with pytest.raises(UnknownRobotError, match="robot_type"):
            driver.configure()
    finally:
        driver.close()
        fake.stop()


def test_robot_type_overrides_the_sync2_subclass() -> None:
    fake = fake_robot(subclass="p3dx")
    path = fake.pty()
    with connected(fake, path, robot_type="p2de") as driver:
        assert driver.params is not None and driver.params.subclass == "p2de"


def test_velocity_commands_do_nothing_while_the_motors_are_off() -> None:
    fake = fake_robot()
    path = fake.pty()
    with connected(fake, path) as driver:
        driver.device.set_motor_power(False)
        assert wait_until(lambda: not fake.motors_enabled)
        driver.device.set_cmd_vel(0.3, 0.0)
        wait_for_sips(driver, 2)
        assert fake.wheel_speeds_mm_s == (0.0, 0.0)


def test_reported_pose_matches_the_fake_within_encoder_resolution() -> None:
    fake = fake_robot()
    path = fake.pty()
    with connected(fake, path) as driver:
        pos = driver.device
        pos.set_motor_power(True)
        for _ in range(8):
            pos.set_cmd_vel(0.4, 0.8)
            time.sleep(0.05)
        pos.set_cmd_vel(0.0, 0.0)
        assert wait_until(lambda: fake.wheel_speeds_mm_s == (0.0, 0.0))
        wait_for_sips(driver, 2)
        sample = pos.latest()
        truth = fake.sip_pose
        assert sample is not None
        assert truth.distance_to(Pose2d()) > 0.05  # it really moved
        assert abs(sample.pose.x - truth.x) <= 0.84e-3 / 2 + 1e-9
        assert abs(sample.pose.y - truth.y) <= 0.84e-3 / 2 + 1e-9
        assert abs(math.remainder(sample.pose.yaw - truth.yaw, 2 * math.pi)) <= 0.001534 / 2


def test_velocity_is_reported_from_the_wheel_speeds() -> None:
    fake = fake_robot()
    path = fake.pty()
    with connected(fake, path) as driver:
        driver.device.set_motor_power(True)
        driver.device.set_cmd_vel(0.2, 0.1)    # VEL2 R=10 L=9 → 200, 180 mm/s
        assert wait_until(lambda: fake.wheel_speeds_mm_s == (180.0, 200.0))
        wait_for_sips(driver, 2)
        sample = driver.device.latest()
        assert sample is not None
        assert (sample.velocity.vx, sample.velocity.va) == pytest.approx(
            (0.19, 20 * 0.0056 / 2))


def test_default_mapping_sends_vel2_as_player_does() -> None:
    fake = fake_robot()
    path = fake.pty()
    with connected(fake, path) as driver:
        driver.device.set_motor_power(True)
        driver.device.set_cmd_vel(0.2, 0.1)
        assert wait_until(lambda: p.Command.VEL2 in numbers(fake))
        assert last_arg(fake, p.Command.VEL2) == (10, 9)


def test_use_vel2_false_sends_vel_and_rvel() -> None:
    fake = fake_robot()
    path = fake.pty()
    with connected(fake, path, use_vel2=False) as driver:
        driver.device.set_motor_power(True)
        driver.device.set_cmd_vel(0.2, -0.1)
        assert wait_until(lambda: p.Command.RVEL in numbers(fake))
        assert (last_arg(fake, p.Command.VEL), last_arg(fake, p.Command.RVEL)) == (200, -6)


def test_commands_beyond_the_limits_are_clamped() -> None:
    fake = fake_robot()
    path = fake.pty()
    with connected(fake, path, use_vel2=False, max_speed=0.3, max_turn=0.5) as driver:
        driver.device.set_motor_power(True)
        driver.device.set_cmd_vel(5.0, -9.0)
        assert wait_until(lambda: p.Command.RVEL in numbers(fake))
        assert (last_arg(fake, p.Command.VEL), last_arg(fake, p.Command.RVEL)) == (
            300, -round(math.degrees(0.5)))


@pytest.mark.parametrize(("vx", "va", "vy"), [
    (math.nan, 0.0, 0.0), (0.0, math.inf, 0.0), (0.0, 0.0, -math.inf)])
def test_non_finite_velocity_is_a_command_error(vx: float, va: float, vy: float) -> None:
    driver = make_driver("/dev/ttyFAKE")
    with pytest.raises(CommandError, match=r"position2d:0 \(/dev/ttyFAKE\)"):
        driver.device.set_cmd_vel(vx, va, vy)


def test_samples_carry_the_drivers_clock() -> None:
    class FixedClock:
        def now(self) -> float:
            return 42.5

    fake = fake_robot()
    path = fake.pty()
    fake.start()
    driver = make_driver(path, clock=FixedClock())
    try:
        driver.configure()
        assert wait_for_sips(driver, 1)
        sample = driver.device.latest()
        assert isinstance(sample, Position2dData) and sample.timestamp == 42.5
    finally:
        driver.close()
        fake.stop()


def test_stall_bits_reach_the_sample() -> None:
    fake = fake_robot()
    path = fake.pty()
    with connected(fake, path) as driver:
        fake.set_stall(True)
        assert wait_until(lambda: (s := driver.device.latest()) is not None and s.stall)


def test_reset_odometry_sends_seto_and_reads_zero() -> None:
    fake = fake_robot()
    path = fake.pty()
    with connected(fake, path) as driver:
        driver.device.set_motor_power(True)
        driver.device.set_cmd_vel(0.5, 0.0)
        time.sleep(0.3)
        driver.device.set_cmd_vel(0.0, 0.0)
        # the robot must have stopped first, or it moves on after SETO (seen under load)
        assert wait_until(lambda: fake.wheel_speeds_mm_s == (0, 0))
        count = numbers(fake).count(p.Command.SETO)
        driver.device.reset_odometry()
        assert wait_until(lambda: numbers(fake).count(p.Command.SETO) == count + 1)
        wait_for_sips(driver, 2)
        sample = driver.device.latest()
        assert sample is not None and sample.pose == Pose2d(0.0, 0.0, 0.0)


def test_set_odometry_changes_only_the_reported_pose() -> None:
    fake = fake_robot()
    path = fake.pty()
    with connected(fake, path) as driver:
        wait_for_sips(driver, 1)
        setos = numbers(fake).count(p.Command.SETO)
        driver.device.set_odometry(Pose2d(1.0, -2.0, 0.25))
        wait_for_sips(driver, 2)
        sample = driver.device.latest()
        assert sample is not None
        assert (sample.pose.x, sample.pose.y, sample.pose.yaw) == pytest.approx(
            (1.0, -2.0, 0.25))
        assert numbers(fake).count(p.Command.SETO) == setos


def test_geometry_is_players_p2dx_footprint() -> None:
    geom = make_driver("/dev/null").geometry()
    assert (geom.pose, geom.size.length, geom.size.width) == (Pose2d(-0.1, 0.0, 0.0), 0.511,
                                                              0.425)


def test_our_watchdog_stops_the_robot_when_the_controller_goes_quiet() -> None:
    fake = fake_robot(watchdog_s=10.0)
    path = fake.pty()
    with connected(fake, path, watchdog_s=0.3) as driver:
        driver.device.set_motor_power(True)
        t_last_command = time.monotonic()
        driver.device.set_cmd_vel(0.3, 0.0)
        assert wait_until(lambda: fake.wheel_speeds_mm_s != (0.0, 0.0))
        assert wait_until(lambda: fake.wheel_speeds_mm_s == (0.0, 0.0), timeout_s=2.0)
        elapsed = time.monotonic() - t_last_command
        assert (0.3 <= elapsed < 0.5, driver.counters.watchdog_stops, fake.watchdog_trips) == (
            True, 1, 0)


def test_pulses_keep_the_robots_watchdog_from_firing() -> None:
    fake = fake_robot(watchdog_s=0.2)
    path = fake.pty()
    with connected(fake, path, watchdog_s=5.0, pulse_s=0.05) as driver:
        driver.device.set_motor_power(True)
        driver.device.set_cmd_vel(0.2, 0.0)
        time.sleep(0.5)   # no further commands from the controller: > 2 robot watchdog periods
        assert (fake.wheel_speeds_mm_s != (0.0, 0.0), fake.watchdog_trips, fake.pulses > 3) == (
            True, 0, True)


def test_without_pulses_the_robots_own_watchdog_stops_it() -> None:
    # The fake's watchdog is real: prove it fires when the driver is gone.
    fake = fake_robot(watchdog_s=0.2)
    path = fake.pty()
    fake.start()
    driver = make_driver(path)
    try:
        driver.configure()
        driver.device.set_motor_power(True)
        driver.device.set_cmd_vel(0.2, 0.0)
        assert wait_until(lambda: fake.wheel_speeds_mm_s != (0.0, 0.0))
        driver._stop.set()  # freeze the reader thread: nothing more is sent
        assert wait_until(lambda: fake.watchdog_trips == 1)
    finally:
        driver.close()
        fake.stop()


def test_deactivate_stops_and_disables_the_motors() -> None:
    fake = fake_robot()
    path = fake.pty()
    with connected(fake, path) as driver:
        driver.device.set_motor_power(True)
        driver.device.set_cmd_vel(0.3, 0.0)
        assert wait_until(lambda: fake.wheel_speeds_mm_s != (0.0, 0.0))
        sent = driver.counters.bytes_sent
        driver.deactivate()
        # deactivate returns once the bytes are written; the robot then obeys them
        assert driver.counters.bytes_sent > sent
        assert wait_until(lambda: (fake.wheel_speeds_mm_s, fake.motors_enabled) == (
            (0.0, 0.0), False))


def test_close_sends_motors_off_stop_then_close() -> None:
    fake = fake_robot()
    path = fake.pty()
    fake.start()
    driver = make_driver(path)
    try:
        driver.configure()
        driver.activate()
        driver.close()  # without deactivate
        assert wait_until(lambda: not fake.is_open)
        assert ([(c.number, c.arg) for c in fake.commands[-3:]], fake.motors_enabled) == (
            [(p.Command.ENABLE, 0), (p.Command.STOP, None), (p.Command.CLOSE, None)], False)
    finally:
        fake.stop()


class Body:
    """A stand-in simulated body: integrates the commanded velocity on demand."""

    address = "position2d:0"

    def __init__(self) -> None:
        self.pose = Pose2d(3.0, 1.0, 0.5)
        self.cmd = Velocity2d()
        self.power = False

    def latest(self) -> Position2dData:
        return Position2dData(0.0, self.pose, self.cmd, False)

    def set_cmd_vel(self, vx: float, va: float, vy: float = 0.0) -> None:
        self.cmd = Velocity2d(vx, 0.0, va)

    def set_motor_power(self, on: bool) -> None:
        self.power = on

    def step(self, dt: float) -> None:
        x, y, yaw = self.pose.x, self.pose.y, self.pose.yaw
        self.pose = Pose2d(x + self.cmd.vx * dt * math.cos(yaw),
                           y + self.cmd.vx * dt * math.sin(yaw), yaw + self.cmd.va * dt)


def test_a_simulated_body_is_driven_through_the_fake_and_reported_back() -> None:
    body = Body()
    fake = fake_robot(body=body)
    path = fake.pty()
    with connected(fake, path) as driver:
        driver.device.set_motor_power(True)
        driver.device.set_cmd_vel(0.4, 0.0)
        assert wait_until(lambda: body.cmd.vx == pytest.approx(0.4))
        body.step(1.0)  # the simulator moves the body 0.4 m along its heading
        wait_for_sips(driver, 2)
        sample = driver.device.latest()
        assert (body.power, sample is not None) == (True, True)
        assert sample is not None
        assert (sample.pose.x, sample.pose.y) == pytest.approx((0.4, 0.0), abs=0.84e-3)


def test_a_baud_rate_p2os_does_not_use_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match=r"baud: got 12345; expected one of 9600, 38400"):
        make_driver("/dev/null", baud=12345)


def test_device_counters_are_the_drivers() -> None:
    fake = fake_robot()
    path = fake.pty()
    with connected(fake, path) as driver:
        wait_for_sips(driver, 2)
        assert driver.device.counters.sips >= 2
        assert driver.device.connected is True


def test_a_robot_file_builds_a_working_p2os_robot(tmp_path: Path) -> None:
    fake = fake_robot(baud=38400)
    path = fake.pty()
    robot_file = tmp_path / "pioneer.yaml"
    robot_file.write_text(
        "name: p1\n"
        "devices:\n"
        f"  position2d:0: {{driver: p2os, port: {path}, timeout_s: 0.05, watchdog_s: 0.3}}\n")
    with fake:
        backend = load_robot_file(robot_file)
        backend.configure()
        try:
            backend.activate()
            pos = backend.robots[0].position2d()
            pos.set_motor_power(True)
            pos.set_cmd_vel(0.25, 0.0)
            assert wait_until(lambda: fake.wheel_speeds_mm_s == (240.0, 240.0))
            backend.check()
            backend.deactivate()
            assert wait_until(lambda: not fake.motors_enabled)
        finally:
            backend.close()


def test_a_robot_files_pose_is_the_odometry_from_the_first_sample_after_activate(
        tmp_path: Path) -> None:
    fake = fake_robot()
    path = fake.pty()
    robot_file = tmp_path / "pioneer.yaml"
    robot_file.write_text(
        "name: p1\n"
        "pose: [1.0, 2.0, 90]\n"
        "devices:\n"
        f"  position2d:0: {{driver: p2os, port: {path}, timeout_s: 0.05}}\n")
    with fake:
        earlier = make_driver(path)              # an earlier run left the robot's odometry
        earlier.configure()                      # far from zero
        earlier.activate()
        earlier.device.set_cmd_vel(0.5, 0.0)
        assert wait_until(lambda: fake.sip_pose.x > 0.1)
        earlier.deactivate()
        earlier.close()
        backend = load_robot_file(robot_file)
        backend.configure()
        try:
            backend.activate()
            pos = backend.robots[0].position2d()
            first = pos.latest()
            wait_for_sips(backend.drivers[0], 2)  # type: ignore[arg-type]
            later = pos.latest()
            assert first is not None and later is not None
            for sample in (first, later):
                assert (sample.pose.x, sample.pose.y, sample.pose.yaw) == pytest.approx(
                    (1.0, 2.0, math.pi / 2), abs=2e-3)
        finally:
            backend.deactivate()
            backend.close()


def test_simulator_to_fake_robot_to_driver_to_controller() -> None:
    world = pytest.importorskip("pshal.sim_backend.world")
    backend = world.SimBackend.from_file(None, seed=1)
    backend.configure()
    backend.activate()
    body = backend.robots[0].position2d()
    fake = fake_robot(body=body)
    path = fake.pty()
    try:
        with connected(fake, path) as driver:
            pos = driver.device
            pos.set_motor_power(True)
            for _ in range(15):                      # 1.5 s of simulated time
                pos.set_cmd_vel(0.3, 0.2)
                time.sleep(0.01)
                backend.step()
            pos.set_cmd_vel(0.0, 0.0)
            assert wait_until(lambda: fake.wheel_speeds_mm_s == (0.0, 0.0))
            for _ in range(3):
                backend.step()
            wait_for_sips(driver, 2)
            sample, truth = pos.latest(), fake.sip_pose
            assert sample is not None
            assert truth.x > 0.2                     # the simulated robot really drove
            assert sample.pose.distance_to(truth) <= 0.84e-3
            assert abs(math.remainder(sample.pose.yaw - truth.yaw, 2 * math.pi)) <= 0.001534
    finally:
        backend.deactivate()
        backend.close()


def test_numpy_scalars_are_valid_velocities() -> None:
    import numpy as np
    driver = make_driver("/dev/null")
    driver.device.set_cmd_vel(cast(float, np.float32(0.1)), np.float64(0.0))  # dropped
    assert driver.counters.dropped_commands == 1


def test_a_closed_driver_can_be_configured_again() -> None:
    fake = fake_robot()
    path = fake.pty()
    with fake:
        driver = make_driver(path)
        driver.configure()
        driver.close()
        assert wait_until(lambda: not fake.is_open)
        driver.configure()
        try:
            assert (driver.connected, fake.is_open) == (True, True)
        finally:
            driver.close()
