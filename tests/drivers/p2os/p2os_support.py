"""Helpers for the P2OS tests: build drivers with short periods, wait for conditions."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from pshal.drivers.p2os.driver import P2osDriver
from pshal.drivers.p2os.fake import FakeP2osRobot
from pshal.hal.clock import Clock, WallClock
from pshal.hal.config import ConfigNode

#: Options that keep the tests fast: short handshake replies and periods.
FAST = {"timeout_s": 0.05, "reconnect_s": 0.05, "pulse_s": 0.1, "sip_timeout_s": 0.5}


def make_driver(port: str, clock: Clock | None = None, **options: Any) -> P2osDriver:
    node = ConfigNode({"driver": "p2os", "port": port, **FAST, **options}, "robot.yaml",
                      ("devices", "position2d:0"))
    return P2osDriver("position2d:0", node, {}, clock or WallClock())


def wait_until(condition: Callable[[], bool], timeout_s: float = 2.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.005)
    return condition()


@contextmanager
def connected(fake: FakeP2osRobot, port: str, **options: Any) -> Iterator[P2osDriver]:
    """A configured driver talking to a running fake; closed afterwards."""
    fake.start()
    driver = make_driver(port, **options)
    try:
        driver.configure()
        driver.activate()
        yield driver
    finally:
        driver.deactivate()
        driver.close()
        fake.stop()


def wait_for_sips(driver: P2osDriver, n: int = 2, timeout_s: float = 2.0) -> bool:
    """Wait until ``n`` more SIPs have been decoded."""
    start = driver.counters.sips
    return wait_until(lambda: driver.counters.sips >= start + n, timeout_s)


def fake_robot(**kwargs: Any) -> FakeP2osRobot:
    """A fake robot streaming SIPs every 50 ms (P2OS's fast cycle) to keep the tests short."""
    kwargs.setdefault("sip_period_s", 0.05)
    return FakeP2osRobot(**kwargs)
