"""Motor power on a P2OS robot: on at activate (as in the simulator), off at deactivate, close
and on a failing reader thread, and one warning when velocities go to motors that are off."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from p2os_support import connected, fake_robot, make_driver, wait_for_sips, wait_until
from structlog.testing import capture_logs

from pshal.drivers.p2os import protocol as p
from pshal.drivers.p2os.driver import P2osDriver

UNPOWERED = "velocity commanded while the motors are off"


@contextmanager
def captured_driver(**options: Any) -> Iterator[tuple[P2osDriver, list[dict[str, Any]]]]:
    """An activated driver on a fake whose log lines are captured (the driver binds its
    logger when built, so it is built inside the capture)."""
    fake = fake_robot()
    path = fake.pty()
    with capture_logs() as logs, connected(fake, path, **options) as driver:
        yield driver, logs


def unpowered_warnings(logs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [e for e in logs if e["log_level"] == "warning" and UNPOWERED in e["event"]]


def test_activate_turns_the_motors_on_without_the_controller_asking() -> None:
    fake = fake_robot()
    path = fake.pty()
    with connected(fake, path):
        assert wait_until(lambda: fake.motors_enabled)
        assert (p.Command.ENABLE, 1) in [(c.number, c.arg) for c in fake.commands]


def test_activate_returns_once_the_motors_on_is_written() -> None:
    fake = fake_robot()
    path = fake.pty()
    with connected(fake, path) as driver:
        assert driver._cmd.motor_sent is True


def test_motors_turned_off_before_activate_stay_off() -> None:
    fake = fake_robot()
    path = fake.pty()
    fake.start()
    driver = make_driver(path)
    try:
        driver.configure()
        driver.device.set_motor_power(False)   # e.g. in the controller's constructor
        driver.activate()
        wait_for_sips(driver, 2)
        assert (p.Command.ENABLE, 1) not in [(c.number, c.arg) for c in fake.commands]
        driver.device.set_motor_power(True)
        assert wait_until(lambda: fake.motors_enabled)
    finally:
        driver.deactivate()
        driver.close()
        fake.stop()


def test_a_controller_that_never_asks_for_motor_power_drives() -> None:
    fake = fake_robot()
    path = fake.pty()
    with connected(fake, path) as driver:
        driver.device.set_cmd_vel(0.25, 0.0)
        assert wait_until(lambda: fake.wheel_speeds_mm_s == (240.0, 240.0))


def test_deactivate_after_the_default_turns_the_motors_off() -> None:
    fake = fake_robot()
    path = fake.pty()
    with connected(fake, path) as driver:
        driver.device.set_cmd_vel(0.25, 0.0)
        assert wait_until(lambda: fake.wheel_speeds_mm_s != (0.0, 0.0))
        driver.deactivate()
        assert wait_until(lambda: (fake.motors_enabled, fake.wheel_speeds_mm_s) == (
            False, (0.0, 0.0)))


def test_a_failing_reader_thread_turns_the_motors_off_and_stops_the_robot() -> None:
    fake = fake_robot()
    path = fake.pty()
    with connected(fake, path) as driver:
        driver.device.set_cmd_vel(0.25, 0.0)
        assert wait_until(lambda: fake.wheel_speeds_mm_s != (0.0, 0.0))

        def broken(data: bytes) -> None:
            raise RuntimeError("decoder bug")
        driver._on_packet = broken  # type: ignore[method-assign]
        assert wait_until(lambda: driver.thread is None or not driver.thread.is_alive())
        assert (fake.motors_enabled, fake.wheel_speeds_mm_s) == (False, (0.0, 0.0))


def test_a_velocity_to_motors_turned_off_logs_one_warning_not_one_per_command() -> None:
    with captured_driver() as (driver, logs):
        driver.device.set_motor_power(False)
        for _ in range(5):
            driver.device.set_cmd_vel(0.3, 0.1)
        (warning,) = unpowered_warnings(logs)
        assert (warning["port"], warning["address"], warning["vx"], warning["va"]) == (
            driver.port, "position2d:0", 0.3, 0.1)


def test_a_zero_velocity_to_motors_turned_off_does_not_warn() -> None:
    with captured_driver() as (driver, logs):
        driver.device.set_motor_power(False)
        driver.device.set_cmd_vel(0.0, 0.0)
        driver.device.set_cmd_vel(0.0004, 0.0)  # rounds to 0 mm/s: nothing would move
        assert unpowered_warnings(logs) == []


def test_velocities_with_the_motors_on_do_not_warn() -> None:
    with captured_driver() as (driver, logs):
        for _ in range(3):
            driver.device.set_cmd_vel(0.3, 0.1)
        wait_for_sips(driver, 1)
        assert unpowered_warnings(logs) == []


def test_each_powered_off_period_warns_once() -> None:
    with captured_driver() as (driver, logs):
        pos = driver.device
        pos.set_motor_power(False)
        pos.set_cmd_vel(0.3, 0.0)
        pos.set_motor_power(False)     # still the same period
        pos.set_cmd_vel(0.3, 0.0)
        pos.set_motor_power(True)
        pos.set_cmd_vel(0.3, 0.0)
        pos.set_motor_power(False)     # a new period
        pos.set_cmd_vel(0.3, 0.0)
        assert len(unpowered_warnings(logs)) == 2


def test_the_reconnect_restores_the_motors_on_default() -> None:
    fake = fake_robot()
    port = fake.serve_tcp(0)
    with connected(fake, f"socket://127.0.0.1:{port}") as driver:
        assert wait_until(lambda: fake.motors_enabled)
        fake.drop_connection()
        assert wait_until(lambda: not driver.connected)
        fake.serve_tcp(port)
        assert wait_until(lambda: driver.connected, timeout_s=3.0)
        assert wait_for_sips(driver, 2)
        assert (fake.connections, fake.motors_enabled) == (2, True)


def test_the_reconnect_keeps_motors_the_controller_turned_off_off() -> None:
    fake = fake_robot()
    port = fake.serve_tcp(0)
    with connected(fake, f"socket://127.0.0.1:{port}") as driver:
        driver.device.set_motor_power(False)
        assert wait_until(lambda: not fake.motors_enabled)
        fake.drop_connection()
        assert wait_until(lambda: not driver.connected)
        fake.serve_tcp(port)
        assert wait_until(lambda: driver.connected, timeout_s=3.0)
        assert wait_for_sips(driver, 2)
        enables = [c.arg for c in fake.commands if c.number == p.Command.ENABLE]
        assert (fake.connections, fake.motors_enabled, enables[-1]) == (2, False, 0)
