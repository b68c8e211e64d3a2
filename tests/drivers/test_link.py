"""The link base every driver stands on: addresses, the reader thread's error hand-off,
reconnect, counters, and the latest sample with connected and age_s on every device."""

from __future__ import annotations

import queue
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import pytest

from pshal.drivers.link import LinkDevice, LinkDriver, canonical_addresses
from pshal.hal.errors import ConfigError, DeviceError, DeviceTimeout, DisconnectedError


@dataclass(frozen=True)
class Sample:
    timestamp: float
    value: int


class ManualClock:
    def __init__(self) -> None:
        self.t = 100.0

    def now(self) -> float:
        return self.t


class Scripted(LinkDriver):
    """A driver whose link is a script: each _poll takes the next step from a queue."""

    PROVIDES = ("power", "sonar")
    NAME = "scripted"

    def __init__(self, addresses: Any = ("power:0",), clock: Any = None) -> None:
        super().__init__(addresses, clock or ManualClock(), reconnect_s=0.01)
        self.devices = {a: LinkDevice(self, a) for a in self.addresses}
        self.steps: queue.Queue[Callable[[], None]] = queue.Queue()
        self.opens = 0
        self.closes = 0
        self.handshakes: list[bool] = []
        self.refuse_open = False

    def _open(self) -> None:
        if self.refuse_open:
            raise DeviceTimeout("scripted: nobody answers")
        self.opens += 1

    def _handshake(self, first: bool) -> None:
        self.handshakes.append(first)

    def _poll(self) -> None:
        try:
            step = self.steps.get(timeout=0.01)
        except queue.Empty:
            return
        step()

    def _close(self) -> None:
        self.closes += 1

    def publish(self, value: int) -> None:
        self.steps.put(lambda: self._publish("power:0", Sample(self._clock.now(), value)))

    def lose(self, message: str) -> None:
        def raise_() -> None:
            raise DisconnectedError(message)
        self.steps.put(raise_)


def wait_until(condition: Callable[[], bool], timeout_s: float = 2.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.002)
    return condition()


@pytest.fixture
def driver() -> Iterator[Scripted]:
    d = Scripted()
    d._connect(first=True)
    d._start_reader()
    yield d
    d._stop_reader(2.0)
    d._disconnect()


def test_addresses_are_made_canonical_and_a_bare_string_is_one_address() -> None:
    assert canonical_addresses(["power", "sonar:1"], ("power", "sonar"), "x") == (
        "power:0", "sonar:1")
    assert canonical_addresses("power:0", ("power",), "x") == ("power:0",)


@pytest.mark.parametrize("addresses", [["laser:0"], ["power:0", "power"], [], ["power:x"]])
def test_an_address_the_driver_cannot_provide_is_a_config_error(addresses: list[str]) -> None:
    with pytest.raises(ConfigError, match="provides"):
        canonical_addresses(addresses, ("power", "sonar"), "scripted")


def test_the_primary_address_is_the_first_and_device_is_its_device() -> None:
    d = Scripted(("sonar:0", "power:0"))
    assert d.address == "sonar:0" and d.device is d.devices["sonar:0"]


def test_a_published_sample_is_the_devices_latest_and_its_age_follows_the_clock(
        driver: Scripted) -> None:
    device = driver.devices["power:0"]
    assert device.latest() is None and device.age_s() is None
    driver.publish(7)
    assert wait_until(lambda: device.latest() is not None)
    assert device.latest() == Sample(100.0, 7)
    clock = driver._clock
    assert isinstance(clock, ManualClock)
    clock.t = 102.5
    assert device.age_s() == pytest.approx(2.5)
    assert device.connected is True


def test_a_lost_link_is_raised_once_counted_and_reconnected(driver: Scripted) -> None:
    driver.lose("cable pulled")
    assert wait_until(lambda: driver.counts()["reconnects"] == 1)
    with pytest.raises(DisconnectedError, match="cable pulled"):
        driver.check()
    driver.check()
    assert driver.counts()["disconnects"] == 1
    assert driver.handshakes == [True, False]
    assert driver.connected


def test_the_first_error_since_the_last_check_wins(driver: Scripted) -> None:
    driver.lose("first")
    driver.lose("second")
    assert wait_until(lambda: driver.counts()["disconnects"] == 2)
    with pytest.raises(DisconnectedError, match="first"):
        driver.check()
    driver.check()


def test_samples_freeze_and_devices_read_disconnected_while_the_link_is_down(
        driver: Scripted) -> None:
    driver.publish(1)
    assert wait_until(lambda: driver.devices["power:0"].latest() is not None)
    driver.refuse_open = True
    driver.lose("down")
    assert wait_until(lambda: not driver.devices["power:0"].connected)
    assert driver.devices["power:0"].latest() == Sample(100.0, 1)


def test_a_bug_in_the_reader_thread_reaches_check_and_closes_the_link(
        driver: Scripted) -> None:
    def bug() -> None:
        raise ZeroDivisionError("decoder bug")
    driver.steps.put(bug)
    thread = driver.thread
    assert thread is not None
    assert wait_until(lambda: not thread.is_alive())
    with pytest.raises(ZeroDivisionError, match="decoder bug"):
        driver.check()
    assert not driver.connected and driver.closes == 1


def test_a_failed_handshake_closes_what_was_opened() -> None:
    class Mute(Scripted):
        def _handshake(self, first: bool) -> None:
            raise DeviceError("no answer")
    d = Mute()
    with pytest.raises(DeviceError, match="no answer"):
        d._connect(first=True)
    assert (d.opens, d.closes, d.connected) == (1, 1, False)
