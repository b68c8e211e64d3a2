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
from pshal.hal.errors import (
    ConfigError,
    DeviceError,
    DeviceTimeout,
    DisconnectedError,
    GaveUpError,
)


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

    @property
    def where(self) -> str:
        return "script://bench"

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


def test_without_max_reconnects_the_reader_never_gives_up(driver: Scripted) -> None:
    assert driver.max_reconnects is None
    driver.refuse_open = True
    driver.lose("cable pulled")
    assert wait_until(lambda: driver.counts()["failed_reconnects"] >= 20)
    thread = driver.thread
    assert thread is not None and thread.is_alive() and not driver.gave_up
    with pytest.raises(DisconnectedError, match="cable pulled") as info:
        driver.check()
    assert not isinstance(info.value, GaveUpError)
    driver.check()
    driver.refuse_open = False
    assert wait_until(lambda: driver.connected and driver.reconnects == 1)


def test_after_max_reconnects_failed_tries_the_reader_gives_up_and_check_says_so(
        driver: Scripted) -> None:
    driver.max_reconnects = 3
    driver.refuse_open = True
    driver.lose("cable pulled")
    thread = driver.thread
    assert thread is not None
    assert wait_until(lambda: not thread.is_alive())
    assert driver.gave_up and not driver.connected
    assert driver.counts()["failed_reconnects"] == 3 and driver.reconnects == 0
    with pytest.raises(DisconnectedError, match="cable pulled"):  # the loss first, once
        driver.check()
    for _ in range(2):  # then the give-up, at every call
        with pytest.raises(GaveUpError) as info:
            driver.check()
        assert str(info.value) == ("scripted power:0 on script://bench: gave up after 3 "
                                   "failed reconnects; last error: scripted: nobody answers")
        assert (info.value.device, info.value.where, info.value.tries) == (
            "scripted power:0", "script://bench", 3)
    driver.refuse_open = False
    time.sleep(0.05)
    assert driver.counts()["failed_reconnects"] == 3 and not driver.connected


def test_a_successful_reconnect_starts_the_count_of_failed_tries_again(
        driver: Scripted) -> None:
    driver.max_reconnects = 2

    class Flaky:
        """Refuses one open in two: never two failures in a row."""
        n = 0

        def __call__(self) -> None:
            self.n += 1
            if self.n % 2:
                raise DeviceTimeout("scripted: nobody answers")
    flaky = Flaky()
    original = driver._open
    def open_() -> None:
        flaky()
        original()
    driver._open = open_  # type: ignore[method-assign]
    for _ in range(4):
        driver.lose("glitch")
        before = driver.reconnects
        assert wait_until(lambda b=before: driver.reconnects == b + 1)
    assert not driver.gave_up and driver.counts()["failed_reconnects"] == 4


def test_max_reconnects_zero_gives_up_at_the_loss_without_trying(driver: Scripted) -> None:
    driver.max_reconnects = 0
    opens = driver.opens
    driver.lose("cable pulled")
    thread = driver.thread
    assert thread is not None
    assert wait_until(lambda: not thread.is_alive())
    assert driver.opens == opens and driver.gave_up
    with pytest.raises(DisconnectedError, match="cable pulled"):
        driver.check()
    with pytest.raises(GaveUpError, match="gave up after 0 failed reconnects$"):
        driver.check()


def test_configuring_again_clears_a_give_up() -> None:
    d = Scripted()
    d.max_reconnects = 0
    d._connect(first=True)
    d._start_reader()
    d.lose("cable pulled")
    assert wait_until(lambda: d.gave_up)
    d._stop_reader(2.0)
    d._connect(first=True)
    assert not d.gave_up and d.connected
    d._disconnect()


def test_max_reconnects_is_a_keyword_of_the_link_base() -> None:
    class Limited(Scripted):
        def __init__(self) -> None:
            LinkDriver.__init__(self, ("power:0",), ManualClock(), reconnect_s=0.01,
                                max_reconnects=5)
    assert Limited().max_reconnects == 5
