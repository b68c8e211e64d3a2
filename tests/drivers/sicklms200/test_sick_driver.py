"""The SICK LMS200 driver against the fake LMS on a real pty (and TCP for link drops)."""

from __future__ import annotations

import math
import os
import termios
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest

from pshal.drivers.sicklms200 import protocol as p
from pshal.drivers.sicklms200.driver import SickLms200Driver
from pshal.drivers.sicklms200.fake import FakeSickLms200
from pshal.hal import registry
from pshal.hal.clock import WallClock
from pshal.hal.config import ConfigNode
from pshal.hal.errors import (
    ConfigError,
    DeviceError,
    DeviceTimeout,
    DisconnectedError,
    GaveUpError,
)
from pshal.hal.interfaces.laser import LaserData

FAST = {"settle_s": 0.0, "timeout_s": 0.3, "retries": 2, "reconnect_s": 0.1,
        "data_timeout_s": 0.5}


def wait_until(cond: Callable[[], Any], timeout_s: float = 3.0) -> Any:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = cond()
        if value:
            return value
        time.sleep(0.01)
    raise AssertionError(f"condition not met within {timeout_s} s")


class StubClock:
    def now(self) -> float:
        return 123.5


def make(url: str, clock: Any = None, **options: Any) -> SickLms200Driver:
    node = ConfigNode({"driver": "sicklms200", "port": url, **FAST, **options}, "robot.yaml",
                      ("devices", "laser:0"))
    return SickLms200Driver("laser:0", node, {}, clock or WallClock())


@pytest.fixture
def lms() -> Iterator[FakeSickLms200]:
    with FakeSickLms200(rate_hz=25) as fake:
        yield fake


@pytest.fixture
def tcp_lms() -> Iterator[FakeSickLms200]:
    with FakeSickLms200(transport="tcp", rate_hz=25) as fake:
        yield fake


@pytest.fixture
def running(lms: FakeSickLms200) -> Iterator[SickLms200Driver]:
    driver = make(lms.url)
    driver.configure()
    driver.activate()
    yield driver
    driver.close()


def next_scan(driver: SickLms200Driver, after: int = 0) -> LaserData:
    def fresh() -> LaserData | None:
        scan = driver.device.latest()
        return scan if scan is not None and scan.id > after else None
    result: LaserData = wait_until(fresh)
    return result


def matches_a_sent_scan(scan: LaserData, fake: FakeSickLms200) -> bool:
    return any(np.array_equal(s.ranges_mm.astype(np.float32) / np.float32(1000), scan.ranges)
               and np.array_equal(s.intensity, scan.intensity) for s in list(fake.sent))


# -- start-up ------------------------------------------------------------------------------------

def test_registry_name_sicklms200_loads_this_driver() -> None:
    assert registry.load("sicklms200") is SickLms200Driver


def test_finds_the_lms_at_9600_and_switches_it_to_38400(lms: FakeSickLms200) -> None:
    driver = make(lms.url)
    driver.configure()
    fd = os.open(lms.path, os.O_RDWR | os.O_NOCTTY)
    try:
        line = termios.tcgetattr(fd)[5]
        assert (driver.found_baud, lms.baud, line) == (9600, 38400, termios.B38400)
    finally:
        os.close(fd)
        driver.close()


def test_finds_an_lms_left_at_38400_by_trying_the_rates_in_order() -> None:
    with FakeSickLms200(baud=38400) as fake:
        driver = make(fake.url, connect_rates=[9600, 38400], timeout_s=0.15, retries=1)
        driver.configure()
        driver.close()
        assert driver.found_baud == 38400
        assert [r.payload for r in fake.requests].count(bytes([0x20, 0x40])) == 0


def test_start_up_follows_players_request_order() -> None:
    with FakeSickLms200(resolution_deg=1.0) as lms:  # variant and config both differ
        driver = make(lms.url)
        driver.configure()
        driver.close()
    commands = [r.payload[:2] if r.command == 0x20 else r.payload[:1] for r in lms.requests]
    assert commands[:8] == [b"\x20\x25", b"\x20\x40", b"\x3a", b"\x20\x00", b"\x31",
                            b"\x3b", b"\x74", b"\x77"]


def test_start_up_puts_the_lms_in_mm_with_intensity(lms: FakeSickLms200) -> None:
    driver = make(lms.url)
    driver.configure()
    driver.close()
    assert (lms.config.units, lms.config.intensity) == (p.Units.MM, True)


def test_start_up_reads_the_type_string(lms: FakeSickLms200) -> None:
    driver = make(lms.url)
    driver.configure()
    driver.close()
    assert driver.type_string == "LMS200;30106"


def test_configured_variant_100_degrees_quarter_degree_reaches_the_lms(lms: FakeSickLms200
                                                                       ) -> None:
    driver = make(lms.url, fov_deg=100, resolution_deg=0.25)
    driver.configure()
    driver.activate()
    try:
        scan = next_scan(driver)
    finally:
        driver.close()
    assert lms.variant == (100, 25)
    assert scan.ranges.size == 401
    assert scan.min_angle == pytest.approx(math.radians(-50))
    assert scan.resolution == pytest.approx(math.radians(0.25))


def test_cm_units_report_80_m_max_range_and_ranges_in_metres(lms: FakeSickLms200) -> None:
    driver = make(lms.url, units="cm")
    driver.configure()
    driver.activate()
    try:
        scan = next_scan(driver)
    finally:
        driver.close()
    assert lms.config.units is p.Units.CM
    assert scan.max_range == 80.0
    assert np.allclose(scan.ranges, 3.0)


# -- streaming -----------------------------------------------------------------------------------

def test_streamed_scans_match_the_fakes(running: SickLms200Driver, lms: FakeSickLms200) -> None:
    scan = next_scan(running, after=2)
    assert matches_a_sent_scan(scan, lms)


def test_scan_geometry_is_players_for_180_degrees_at_half_degree(
        running: SickLms200Driver) -> None:
    scan = next_scan(running)
    assert (scan.ranges.size, scan.max_range) == (361, 8.0)
    assert scan.min_angle == pytest.approx(-math.pi / 2)
    assert scan.max_angle == pytest.approx(math.pi / 2)
    assert scan.resolution == pytest.approx(math.radians(0.5))


def test_reflector_bits_arrive_as_intensity(running: SickLms200Driver) -> None:
    scan = next_scan(running)
    assert 1 <= int(np.count_nonzero(scan.intensity)) <= 10


def test_scan_ids_increase(running: SickLms200Driver) -> None:
    first = next_scan(running)
    assert next_scan(running, after=first.id).id > first.id


def test_scans_are_stamped_by_the_drivers_clock(lms: FakeSickLms200) -> None:
    driver = make(lms.url, clock=StubClock())
    driver.configure()
    driver.activate()
    try:
        assert next_scan(driver).timestamp == 123.5
    finally:
        driver.close()


def test_intensity_off_publishes_no_intensities(lms: FakeSickLms200) -> None:
    driver = make(lms.url, intensity=False)
    driver.configure()
    driver.activate()
    try:
        assert next_scan(driver).intensity.size == 0
    finally:
        driver.close()


def test_deactivate_stops_the_stream(running: SickLms200Driver, lms: FakeSickLms200) -> None:
    next_scan(running)
    running.deactivate()
    assert lms.streaming is False


def test_counters_count_scans(running: SickLms200Driver) -> None:
    next_scan(running, after=3)
    c = running.counters
    assert c.scans >= 4 and c.telegrams > c.scans and c.crc_errors == 0


# -- faults --------------------------------------------------------------------------------------

def test_an_lms_that_never_answers_times_out_naming_the_port(lms: FakeSickLms200) -> None:
    lms.silent = True
    driver = make(lms.url, timeout_s=0.1, retries=1)
    t0 = time.monotonic()
    with pytest.raises(DeviceTimeout, match=lms.path):
        driver.configure()
    assert time.monotonic() - t0 < 1.5


def test_a_port_that_does_not_exist_fails_naming_it() -> None:
    driver = make("/dev/does-not-exist-pshal")
    with pytest.raises(DeviceError, match="does-not-exist-pshal"):
        driver.configure()


def test_garbage_between_telegrams_is_skipped_and_counted(lms: FakeSickLms200) -> None:
    lms.scan_filter = lambda raw: b"\xff\x02\x80\x99junk\x02" + raw
    driver = make(lms.url)
    driver.configure()
    driver.activate()
    try:
        scan = next_scan(driver, after=3)
        assert matches_a_sent_scan(scan, lms)
        assert driver.counters.garbage_bytes > 0
    finally:
        driver.close()


def corrupt_every_other() -> Callable[[bytes], bytes]:
    n = [0]

    def mangle(raw: bytes) -> bytes:
        n[0] += 1
        return raw[:-1] + bytes([raw[-1] ^ 0x5A]) if n[0] % 2 else raw
    return mangle


def test_scans_with_bad_crcs_are_dropped_and_counted(lms: FakeSickLms200) -> None:
    lms.scan_filter = corrupt_every_other()
    driver = make(lms.url)
    driver.configure()
    driver.activate()
    try:
        scan = next_scan(driver, after=3)
        assert matches_a_sent_scan(scan, lms)
        assert driver.counters.crc_errors >= 3
        assert driver.counters.scans < lms.scans_sent
    finally:
        driver.close()


def test_truncated_scans_do_not_swallow_the_next_one(lms: FakeSickLms200) -> None:
    n = [0]

    def truncate(raw: bytes) -> bytes:
        n[0] += 1
        return raw[: len(raw) // 2] if n[0] % 2 else raw
    lms.scan_filter = truncate
    driver = make(lms.url)
    driver.configure()
    driver.activate()
    try:
        next_scan(driver, after=3)
        # Every complete scan after a truncated one is still decoded.
        assert driver.counters.scans >= (lms.scans_sent // 2) - 2
    finally:
        driver.close()


def test_a_dropped_link_raises_disconnected_once_then_reconnects(tcp_lms: FakeSickLms200
                                                                  ) -> None:
    driver = make(tcp_lms.url, baud=9600)  # a raw bridge: its own baud, no switch
    driver.configure()
    driver.activate()
    try:
        before = next_scan(driver)
        tcp_lms.drop_connection()
        wait_until(lambda: driver.counters.disconnects == 1)
        with pytest.raises(DisconnectedError, match="127.0.0.1"):
            driver.check()
        after = next_scan(driver, after=before.id)
        driver.check()  # raised once; the link is back
        assert after.id > before.id and driver.counters.reconnects >= 1
    finally:
        driver.close()


def test_a_stream_that_stops_counts_as_disconnected_and_recovers(lms: FakeSickLms200) -> None:
    driver = make(lms.url, data_timeout_s=0.25)
    driver.configure()
    driver.activate()
    try:
        before = next_scan(driver)
        lms.silent, lms.streaming = True, False
        wait_until(lambda: driver.counters.disconnects == 1)
        with pytest.raises(DisconnectedError, match="no scan"):
            driver.check()
        lms.silent = False
        assert next_scan(driver, after=before.id).id > before.id
    finally:
        driver.close()


# -- options -------------------------------------------------------------------------------------

def test_unknown_option_is_rejected_naming_it() -> None:
    with pytest.raises(ConfigError, match="bauds"):
        make("/dev/null", bauds=38400)


def test_quarter_degree_needs_the_100_degree_scan() -> None:
    with pytest.raises(ConfigError, match="resolution_deg"):
        make("/dev/null", fov_deg=180, resolution_deg=0.25)


def test_baud_must_be_an_lms_rate() -> None:
    with pytest.raises(ConfigError, match="baud"):
        make("/dev/null", baud=115200)


@pytest.mark.parametrize("baud", [19200, 500000])
def test_switches_to_any_configured_transfer_rate(lms: FakeSickLms200, baud: int) -> None:
    driver = make(lms.url, baud=baud)
    driver.configure()
    driver.activate()
    try:
        next_scan(driver)
    finally:
        driver.close()
    assert lms.baud == baud


class BrokenClock:
    def now(self) -> float:
        raise RuntimeError("clock broke")


def test_an_unexpected_reader_error_reaches_check(lms: FakeSickLms200) -> None:
    driver = make(lms.url, clock=BrokenClock())
    driver.configure()
    driver.activate()
    try:
        wait_until(lambda: driver._thread is not None and not driver._thread.is_alive())
        with pytest.raises(RuntimeError, match="clock broke"):
            driver.check()
    finally:
        driver.close()


def test_deactivate_and_close_are_safe_to_repeat(running: SickLms200Driver) -> None:
    running.deactivate()
    running.deactivate()
    running.close()
    running.close()
    assert not running.connected


def test_a_restart_tries_the_speed_it_left_the_lms_at_first(lms: FakeSickLms200) -> None:
    driver = make(lms.url)
    driver.configure()
    driver.close()
    garbled = lms.garbled_bytes
    driver.configure()  # the LMS is still at 38400: no request at 9600 this time
    driver.close()
    assert (driver.found_baud, lms.garbled_bytes) == (38400, garbled)


# -- the fake's start-up delay and cable; giving up --------------------------------------------

def test_a_laser_still_starting_answers_nothing_until_its_start_up_delay_has_passed() -> None:
    with FakeSickLms200(startup_delay_s=3.0) as lms:
        early = make(lms.url, connect_rates=[9600], retries=2)
        with pytest.raises(DeviceTimeout, match="did not answer"):
            early.configure()
        assert lms.starting and lms.lost_bytes > 0 and lms.requests == []
        wait_until(lambda: not lms.starting, timeout_s=4.0)
        driver = make(lms.url, connect_rates=[9600])
        driver.configure()
        driver.close()
        assert driver.found_baud == 9600 and lms.requests


def test_the_drivers_delay_s_waits_out_the_lasers_start_up() -> None:
    with FakeSickLms200(startup_delay_s=0.8) as lms:
        driver = make(lms.url, connect_rates=[9600], retries=1, delay_s=1.0)
        driver.configure()
        driver.close()
        assert driver.found_baud == 9600 and lms.lost_bytes == 0


def test_a_pulled_cable_loses_the_link_and_the_plugged_cable_brings_the_scans_back(
        lms: FakeSickLms200) -> None:
    driver = make(lms.url)
    driver.configure()
    driver.activate()
    try:
        before = next_scan(driver)
        lms.pull_cable()
        wait_until(lambda: driver.counters.disconnects == 1)
        with pytest.raises(DisconnectedError, match="no scan"):
            driver.check()
        wait_until(lambda: driver.counts()["failed_reconnects"] >= 1, timeout_s=5.0)
        assert not driver.connected and lms.streaming  # the laser itself carries on
        lms.plug_cable()
        after = next_scan(driver, after=before.id)
        wait_until(lambda: driver.reconnects == 1, timeout_s=5.0)
        driver.check()
        assert after.id > before.id and driver.connected and lms.lost_bytes > 0
    finally:
        driver.close()


def test_a_power_cycled_laser_is_found_again_at_9600_and_switched_back(
        lms: FakeSickLms200) -> None:
    driver = make(lms.url)
    driver.configure()
    driver.activate()
    try:
        before = next_scan(driver)
        assert lms.baud == 38400
        lms.power_cycle()
        assert (lms.baud, lms.streaming) == (9600, False)
        after = wait_until(lambda: driver.reconnects == 1 and next_scan(driver, before.id),
                           timeout_s=8.0)
        assert after.id > before.id and lms.baud == 38400 and driver.found_baud == 9600
    finally:
        driver.close()


def test_after_max_reconnects_failed_tries_the_driver_gives_up_naming_the_laser_and_port(
        lms: FakeSickLms200) -> None:
    driver = make(lms.url, connect_rates=[9600], retries=1)
    driver.max_reconnects = 2
    driver.configure()
    driver.activate()
    try:
        next_scan(driver)
        lms.pull_cable()
        wait_until(lambda: driver.gave_up, timeout_s=6.0)
        with pytest.raises(DisconnectedError, match="no scan"):
            driver.check()
        with pytest.raises(GaveUpError) as info:
            driver.check()
        assert str(info.value).startswith(
            f"sicklms200 laser:0 on {lms.url}: gave up after 2 failed reconnects; last error: ")
        assert driver.counts()["failed_reconnects"] == 2 and driver.reconnects == 0
        lms.plug_cable()
        time.sleep(0.3)
        assert not driver.connected  # nobody tries any more
    finally:
        driver.close()


# -- a transport that cannot change baud ---------------------------------------------------------

BAUD_CHANGES = {bytes([0x20, mode]) for mode in p.MODE_BAUDS}


def baud_changes(fake: FakeSickLms200) -> list[bytes]:
    return [r.payload[:2] for r in fake.requests if r.payload[:2] in BAUD_CHANGES]


def test_a_baud_switch_over_a_raw_socket_bridge_is_refused_at_configure_naming_port_and_baud(
        tcp_lms: FakeSickLms200) -> None:
    driver = make(tcp_lms.url)  # no baud: the default 38400, a switch from 9600
    with pytest.raises(ConfigError) as info:
        driver.configure()
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith("robot.yaml: devices.laser:0.baud: got '<missing>'; expected "
                              f"baud: the baud of the bridge at {tcp_lms.url!r}: ")
    assert "switching the LMS to 38400" in message
    assert f"rfc2217://127.0.0.1:{tcp_lms.port}, which can change it" in message
    assert tcp_lms.requests == [] and not driver.connected


def test_connect_rates_other_than_the_bridges_baud_are_refused_over_a_raw_bridge(
        tcp_lms: FakeSickLms200) -> None:
    driver = make(tcp_lms.url, baud=9600, connect_rates=[9600, 38400])
    with pytest.raises(ConfigError, match=r"devices.laser:0.connect_rates: got \[9600, 38400\]; "
                                          r"expected \[9600\] \(only baud:\)"):
        driver.configure()


def test_over_a_raw_bridge_the_driver_talks_at_the_given_baud_and_never_switches(
        tcp_lms: FakeSickLms200) -> None:
    driver = make(tcp_lms.url, baud=9600)
    driver.configure()
    driver.activate()
    try:
        next_scan(driver)
        assert baud_changes(tcp_lms) == [] and tcp_lms.baud == 9600
        assert driver.found_baud == 9600 and driver.fixed_baud
    finally:
        driver.close()


def test_a_laser_already_at_the_bridges_38400_is_used_as_it_is() -> None:
    with FakeSickLms200(transport="tcp", baud=38400, rate_hz=25) as lms:
        driver = make(lms.url, baud=38400, connect_rates=[38400])
        driver.configure()
        driver.activate()
        try:
            next_scan(driver)
            assert baud_changes(lms) == [] and lms.baud == 38400
        finally:
            driver.close()


def test_rfc2217_and_a_serial_port_may_switch(lms: FakeSickLms200) -> None:
    remote = make("rfc2217://127.0.0.1:9")  # nobody listens: a device error, not a refusal
    assert not remote.fixed_baud
    with pytest.raises(DeviceError) as info:
        remote.configure()
    assert not isinstance(info.value, ConfigError)
    local = make(lms.url)
    local.configure()
    local.close()
    assert baud_changes(lms) == [bytes([0x20, 0x40])] and lms.baud == 38400


@pytest.mark.filterwarnings("ignore::DeprecationWarning")  # pyserial's own setDaemon
def test_over_rfc2217_the_bridge_follows_the_switch_to_38400(
        lms: FakeSickLms200, rfc2217_bridge: Callable[[str], str]) -> None:
    driver = make(rfc2217_bridge(lms.path), timeout_s=1.0)
    try:
        driver.configure()
        driver.activate()
        next_scan(driver)
        assert (driver.found_baud, lms.baud, lms._line_baud()) == (9600, 38400, 38400)
        assert baud_changes(lms) == [bytes([0x20, 0x40])]
    finally:
        driver.close()
