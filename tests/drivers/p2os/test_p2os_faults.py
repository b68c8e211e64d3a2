"""P2osDriver under faults: noise on the line, a silent device, a pulled cable, a bug in the
reader thread. Real pty and real TCP sockets on 127.0.0.1."""

from __future__ import annotations

import os
import time

import pytest
from p2os_support import connected, fake_robot, make_driver, wait_for_sips, wait_until

from pshal.drivers.p2os import protocol as p
from pshal.hal.errors import DeviceError, DeviceTimeout, DisconnectedError


def test_a_device_that_never_answers_times_out_naming_the_port() -> None:
    master, slave = os.openpty()
    path = os.ttyname(slave)
    driver = make_driver(path, timeout_s=0.02, sync_attempts=1)
    try:
        start = time.monotonic()
        with pytest.raises(DeviceTimeout, match=f"^{path}: no P2OS robot answered SYNC0 at "
                                                "9600, 38400, 19200, 115200, 57600 baud"):
            driver.configure()
        assert (time.monotonic() - start < 1.0, driver.counters.timeouts) == (True, 1)
    finally:
        driver.close()
        os.close(master)
        os.close(slave)


def test_a_port_that_cannot_be_opened_is_a_device_error_naming_it() -> None:
    driver = make_driver("/dev/does-not-exist-p2os")
    with pytest.raises(DeviceError, match="^/dev/does-not-exist-p2os: cannot open port"):
        driver.configure()


def test_a_refused_tcp_bridge_is_a_device_error_naming_the_url() -> None:
    fake = fake_robot()
    port = fake.serve_tcp(0)
    fake.stop()  # nothing listens there now
    driver = make_driver(f"socket://127.0.0.1:{port}")
    with pytest.raises(DeviceError, match=f"socket://127.0.0.1:{port}: cannot open port"):
        driver.configure()


BAD_CHECKSUM = p.vel(200)[:-1] + b"\x00"
TRUNCATED = p.encode_packet(p.encode_sip(p.Sip()))[:12]


def test_garbage_between_sips_is_skipped_and_counted() -> None:
    fake = fake_robot()
    path = fake.pty()
    with connected(fake, path) as driver:
        wait_for_sips(driver, 1)
        for _ in range(3):
            fake.inject(b"\x00\x13\xfa\x99\xfb\x55\x01")
            wait_for_sips(driver, 1)
        assert wait_for_sips(driver, 2)
        assert driver.counters.garbage_bytes >= 21


def test_bad_checksums_are_counted_and_later_sips_still_arrive() -> None:
    fake = fake_robot()
    path = fake.pty()
    with connected(fake, path) as driver:
        wait_for_sips(driver, 1)
        fake.inject(BAD_CHECKSUM + BAD_CHECKSUM)
        assert wait_for_sips(driver, 2)
        assert (driver.counters.bad_checksums, driver.connected) == (2, True)


def test_truncated_packets_are_counted_and_later_sips_still_arrive() -> None:
    fake = fake_robot()
    path = fake.pty()
    with connected(fake, path) as driver:
        wait_for_sips(driver, 1)
        fake.inject(TRUNCATED)
        assert wait_for_sips(driver, 2)
        assert driver.counters.truncated == 1


def test_an_oversize_count_is_counted_as_bad_length() -> None:
    fake = fake_robot()
    path = fake.pty()
    with connected(fake, path) as driver:
        wait_for_sips(driver, 1)
        fake.inject(b"\xfa\xfb\xf0")
        assert wait_for_sips(driver, 2)
        assert driver.counters.bad_length == 1


def test_noise_does_not_disturb_odometry() -> None:
    fake = fake_robot()
    path = fake.pty()
    with connected(fake, path) as driver:
        driver.device.set_motor_power(True)
        driver.device.set_cmd_vel(0.3, 0.3)
        for _ in range(4):
            fake.inject(b"\xfa\xfb\x20\x00\x01" + BAD_CHECKSUM + TRUNCATED)
            wait_for_sips(driver, 1)
        driver.device.set_cmd_vel(0.0, 0.0)
        assert wait_until(lambda: fake.wheel_speeds_mm_s == (0.0, 0.0))
        wait_for_sips(driver, 2)
        sample, truth = driver.device.latest(), fake.sip_pose
        assert sample is not None
        assert sample.pose.distance_to(truth) < 1e-3


def test_a_robot_that_goes_silent_is_a_timeout_and_a_disconnect() -> None:
    fake = fake_robot()
    path = fake.pty()
    with connected(fake, path, sip_timeout_s=0.3) as driver:
        wait_for_sips(driver, 1)
        fake.set_silent(True)
        assert wait_until(lambda: not driver.connected, timeout_s=2.0)
        with pytest.raises(DisconnectedError, match="no SIP for 0.3 s"):
            driver.check()
        assert driver.counters.timeouts >= 1


def test_pulling_the_pty_cable_raises_disconnected_once() -> None:
    fake = fake_robot()
    path = fake.pty()
    with connected(fake, path) as driver:
        wait_for_sips(driver, 1)
        fake.drop_connection()
        assert wait_until(lambda: not driver.connected)
        with pytest.raises(DisconnectedError, match=f"{path}: link to the robot lost"):
            driver.check()
        driver.check()  # told once, not on every call
        assert driver.device.connected is False


def test_reader_thread_errors_reach_the_caller_through_check() -> None:
    fake = fake_robot()
    path = fake.pty()
    with connected(fake, path) as driver:
        def broken(data: bytes) -> None:
            raise RuntimeError("decoder bug")
        driver._on_packet = broken  # type: ignore[method-assign]
        assert wait_until(lambda: driver.thread is None or not driver.thread.is_alive())
        with pytest.raises(DeviceError, match="reader thread failed: RuntimeError"):
            driver.check()


class TestCablePulledOverTcp:
    """The robot sits behind a TCP serial bridge that goes away and comes back."""

    def test_disconnect_is_reported_samples_freeze_and_nothing_is_sent(self) -> None:
        fake = fake_robot()
        port = fake.serve_tcp(0)
        url = f"socket://127.0.0.1:{port}"
        with connected(fake, url, reconnect_s=0.05) as driver:
            driver.device.set_motor_power(True)
            driver.device.set_cmd_vel(0.2, 0.0)
            wait_for_sips(driver, 2)
            fake.drop_connection()
            assert wait_until(lambda: not driver.connected)
            with pytest.raises(DisconnectedError, match=url):
                driver.check()
            before = driver.latest()
            sent = driver.counters.bytes_sent
            for _ in range(5):
                driver.device.set_cmd_vel(0.4, 0.0)
                time.sleep(0.04)
            after = driver.counters
            assert (driver.latest() is before, after.bytes_sent, after.dropped_commands) == (
                True, sent, 5)

    def test_driver_reconnects_when_the_bridge_returns(self) -> None:
        fake = fake_robot()
        port = fake.serve_tcp(0)
        url = f"socket://127.0.0.1:{port}"
        with connected(fake, url, reconnect_s=0.05) as driver:
            driver.device.set_motor_power(True)
            driver.device.set_cmd_vel(0.2, 0.0)
            wait_for_sips(driver, 2)
            fake.drop_connection()
            assert wait_until(lambda: not driver.connected)
            with pytest.raises(DisconnectedError):
                driver.check()
            driver.device.set_cmd_vel(0.4, 0.0)   # while down: dropped, never sent later
            time.sleep(0.1)
            fake.serve_tcp(port)
            assert wait_until(lambda: driver.connected, timeout_s=3.0)
            assert wait_for_sips(driver, 2)
            sample = driver.latest()
            assert sample is not None
            vel2_args = [c.arg for c in fake.commands if c.number == p.Command.VEL2]
            assert (driver.counters.reconnects, fake.connections, (20, 20) in vel2_args,
                    fake.motors_enabled) == (1, 2, False, True)
            driver.check()  # nothing new is pending after a clean reconnect

    def test_reconnect_closes_a_robot_left_open_before_syncing(self) -> None:
        fake = fake_robot()
        port = fake.serve_tcp(0)
        url = f"socket://127.0.0.1:{port}"
        with connected(fake, url, reconnect_s=0.05) as driver:
            wait_for_sips(driver, 1)
            fake.drop_connection()
            assert wait_until(lambda: not driver.connected)
            n = len(fake.commands)
            fake.serve_tcp(port)
            assert wait_until(lambda: driver.connected, timeout_s=3.0)
            resync = [c.number for c in fake.commands[n:]]
            # the robot was still open and streaming SIPs: the driver's SYNC0 probe found it
            # so and it sent CLOSE, then a fresh handshake. Under load a probe or SYNC0 may be
            # retried, so SYNC0s may repeat; the order may not change.
            close = resync.index(p.Command.CLOSE)
            assert close >= 1 and set(resync[:close]) == {p.Command.SYNC0}
            after = resync[close + 1:]
            sync1 = after.index(p.Command.SYNC1)
            assert sync1 >= 1 and set(after[:sync1]) == {p.Command.SYNC0}
            assert after[sync1 + 1] == p.Command.SYNC2
