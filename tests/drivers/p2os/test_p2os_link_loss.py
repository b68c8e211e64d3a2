"""The P2OS link itself gone: nothing reaches the robot, only its firmware watchdog stops it.
The driver says so, sends what may still get through, recovers when the cable is back and can
give up after ``max_reconnects``. A real pty with the fake robot's cable pulled."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from p2os_support import connected, fake_robot, wait_for_sips, wait_until
from structlog.testing import capture_logs

from pshal.drivers.p2os import protocol as p
from pshal.hal.errors import DisconnectedError, GaveUpError

REPO = Path(__file__).resolve().parents[3]


def moving(fake_left_right: tuple[float, float]) -> bool:
    return any(abs(v) > 0 for v in fake_left_right)


def test_a_pulled_cable_leaves_the_robot_coasting_until_its_firmware_watchdog() -> None:
    fake = fake_robot(watchdog_s=2.0)  # P2OS's default
    path = fake.pty()
    # The host's own watchdog (0.5 s by default) kept out of it: on a loaded machine noticing
    # the loss can take longer, and the host would have "stopped" the robot by then.
    with connected(fake, path, watchdog_s=10.0) as driver, capture_logs() as logs:
        driver.device.set_cmd_vel(0.2, 0.0)
        assert wait_until(lambda: moving(fake.wheel_speeds_mm_s))
        pulled = time.monotonic()
        n_commands = len(fake.commands)
        fake.pull_cable()
        assert wait_until(lambda: not driver.connected)
        for _ in range(5):  # the controller keeps asking: nothing of it reaches the robot
            driver.device.set_cmd_vel(0.3, 0.0)
            time.sleep(0.02)
        assert moving(fake.wheel_speeds_mm_s)  # the host noticed; the robot still drives
        assert wait_until(lambda: fake.watchdog_trips == 1, timeout_s=4.0)
        stopped_after = time.monotonic() - pulled
        assert not moving(fake.wheel_speeds_mm_s) and stopped_after >= 1.9
        assert len(fake.commands) == n_commands and driver.counters.dropped_commands == 5
        with pytest.raises(DisconnectedError, match=f"{path}: link to the robot lost"):
            driver.check()
    warnings = [e for e in logs if e["log_level"] == "warning"
                and "firmware watchdog" in e["event"]]
    assert len(warnings) == 1
    assert "coasts at its last velocity" in warnings[0]["event"]
    assert (warnings[0]["speed_mm_s"], warnings[0]["turn_deg_s"]) == (200, 0)


def test_a_robot_standing_still_when_the_link_drops_gets_the_short_warning() -> None:
    fake = fake_robot()
    path = fake.pty()
    with connected(fake, path) as driver, capture_logs() as logs:
        wait_for_sips(driver, 1)
        fake.pull_cable()
        assert wait_until(lambda: not driver.connected)
    (warning,) = [e for e in logs if "firmware watchdog" in e["event"]]
    assert warning["event"].startswith("p2os link lost: nothing may reach the robot")


def test_when_only_the_robots_replies_are_lost_zero_velocity_and_stop_reach_it_at_once(
        ) -> None:
    fake = fake_robot(watchdog_s=2.0)
    path = fake.pty()
    with connected(fake, path, sip_timeout_s=0.3) as driver:
        driver.device.set_cmd_vel(0.2, 0.0)
        assert wait_until(lambda: moving(fake.wheel_speeds_mm_s))
        pulled = time.monotonic()
        fake.pull_cable(to_robot=False)  # the robot → host wire broke; host → robot works
        assert wait_until(lambda: not moving(fake.wheel_speeds_mm_s), timeout_s=2.0)
        stopped_after = time.monotonic() - pulled
        assert fake.watchdog_trips == 0 and stopped_after < 1.5
        assert any(c.number == p.Command.STOP and c.t >= pulled for c in fake.commands)


def test_after_the_cable_is_back_the_driver_resyncs_and_commands_reach_the_robot() -> None:
    fake = fake_robot(watchdog_s=1.0)
    path = fake.pty()
    with connected(fake, path) as driver:
        driver.device.set_cmd_vel(0.2, 0.0)
        assert wait_until(lambda: moving(fake.wheel_speeds_mm_s))
        fake.pull_cable()
        assert wait_until(lambda: not driver.connected)
        time.sleep(0.3)
        plugged = time.monotonic()
        fake.plug_cable()
        assert wait_until(lambda: driver.connected, timeout_s=5.0)
        with pytest.raises(DisconnectedError):
            driver.check()
        after = [c.number for c in fake.commands if c.t >= plugged]
        # The robot stayed open: the driver closes it, then SYNC0, SYNC1, SYNC2 and OPEN.
        close = after.index(p.Command.CLOSE)
        sync = [p.Command.SYNC0, p.Command.SYNC1, p.Command.SYNC2, p.Command.OPEN]
        assert any(after[i:i + 4] == sync for i in range(close + 1, len(after))), after
        driver.device.set_cmd_vel(0.1, 0.0)
        assert wait_until(lambda: moving(fake.wheel_speeds_mm_s))
        assert driver.counters.reconnects == 1 and fake.motors_enabled


def test_after_max_reconnects_the_p2os_driver_gives_up_naming_the_port() -> None:
    fake = fake_robot()
    path = fake.pty()
    with connected(fake, path, sync_attempts=1) as driver:
        driver.max_reconnects = 1
        wait_for_sips(driver, 1)
        fake.pull_cable()
        assert wait_until(lambda: driver.gave_up, timeout_s=5.0)
        with pytest.raises(DisconnectedError):
            driver.check()
        with pytest.raises(GaveUpError, match=f"^p2os position2d:0 on {path}: gave up after 1 "
                                              "failed reconnect; last error: "):
            driver.check()
        assert driver.counters.failed_reconnects == 1


def test_the_robot_file_and_the_docstring_say_which_watchdog_stops_the_robot() -> None:
    from pshal.drivers.p2os import driver as module
    doc = " ".join((module.__doc__ or "").split())
    assert "firmware watchdog" in doc and "2 s" in doc and "watchdog_s" in doc
    text = " ".join((REPO / "drivers" / "robots" / "pioneer2dx.yaml").read_text().split())
    assert "firmware watchdog" in text and "2 s" in text
