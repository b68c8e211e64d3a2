"""The ACTS driver against the fake ACTS server over real TCP on 127.0.0.1."""

from __future__ import annotations

import socket
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest

from pshal.drivers.acts import protocol as a
from pshal.drivers.acts.driver import ActsDriver, ActsVersionError
from pshal.drivers.acts.fake import FakeActsServer
from pshal.hal import registry
from pshal.hal.clock import WallClock
from pshal.hal.config import ConfigNode, parse_yaml
from pshal.hal.errors import ConfigError, DeviceError, DeviceTimeout, DisconnectedError
from pshal.hal.interfaces.blobfinder import Blob, BlobfinderData

FAST = {"timeout_s": 0.3, "reconnect_s": 0.1, "rate_hz": 50.0}


def wait_until(cond: Callable[[], Any], timeout_s: float = 3.0) -> Any:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = cond()
        if value:
            return value
        time.sleep(0.01)
    raise AssertionError(f"condition not met within {timeout_s} s")


def make(port: int, **options: Any) -> ActsDriver:
    node = ConfigNode({"driver": "acts", "host": "127.0.0.1", "port": port, **FAST, **options},
                      "robot.yaml", ("devices", "blobfinder:0"))
    return ActsDriver("blobfinder:0", node, {}, WallClock())


@pytest.fixture(params=["1.0", "1.2", "2.0"])
def acts(request: pytest.FixtureRequest) -> Iterator[FakeActsServer]:
    with FakeActsServer(version=request.param) as fake:
        yield fake


def frames_after(driver: ActsDriver, n: int) -> BlobfinderData:
    wait_until(lambda: driver.counters.frames > n)
    data = driver.device.latest()
    assert data is not None
    return data


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def test_registry_name_acts_loads_this_driver() -> None:
    assert registry.load("acts") is ActsDriver


def test_blobs_arrive_as_blobfinder_data_in_every_version(acts: FakeActsServer) -> None:
    driver = make(acts.port, version=acts.version.value, channels=["red", "green"])
    driver.configure()
    driver.activate()
    try:
        data = frames_after(driver, 3)
        expected = {(b.channel, b.x, b.area) for sent in acts.sent for b in sent}
        assert {(b.id, b.x, b.area) for b in data.blobs} <= expected
        assert [b.color for b in data.blobs] == [0xFF0000, 0x00FF00]
    finally:
        driver.close()


def test_image_size_comes_from_the_options() -> None:
    with FakeActsServer() as acts:
        driver = make(acts.port, width=320, height=240)
        driver.configure()
        driver.close()
        data = driver.device.latest()
        assert data is not None and (data.width, data.height) == (320, 240)


def test_one_request_per_frame_at_the_configured_rate() -> None:
    with FakeActsServer() as acts:
        driver = make(acts.port, rate_hz=20.0)
        driver.configure()
        driver.activate()
        time.sleep(0.5)
        driver.close()
        assert acts.requests == acts.frames_sent
        assert 5 <= acts.frames_sent <= 14  # 1 (configure) + 20 Hz for 0.5 s; slack for load


def test_channels_accept_numbers_and_names() -> None:
    driver = make(1, channels=[0x123456, "yellow"])
    assert driver.settings.colors == (0x123456, 0xFFFF00)


def test_yaml_version_1_2_read_as_a_number_is_accepted() -> None:
    node = parse_yaml("driver: acts\nversion: 1.2\n", "robot.yaml")
    assert ActsDriver("blobfinder:0", node, {}, WallClock()).settings.version is a.Version.V1_2


class StubCamera:
    address = "blobfinder:0"

    def latest(self) -> BlobfinderData:
        return BlobfinderData(0.0, 160, 120, (Blob(0, 0x00FF00, 50, 30, 40, 25, 35, 35, 45),))


def test_a_simulated_blobfinder_can_drive_the_fake() -> None:
    with FakeActsServer(source=StubCamera(), colors=[0xFF0000, 0x00FF00]) as acts:
        driver = make(acts.port, channels=["red", "green"])
        driver.configure()
        driver.close()
    data = driver.device.latest()
    assert data is not None
    assert data.blobs == (Blob(1, 0x00FF00, 50, 30, 40, 25, 35, 35, 45),)


# -- faults --------------------------------------------------------------------------------------

def test_a_server_that_never_answers_times_out_naming_host_and_port() -> None:
    with FakeActsServer() as acts:
        acts.silent = True
        driver = make(acts.port, timeout_s=0.2)
        with pytest.raises(DeviceTimeout, match=f"127.0.0.1:{acts.port}"):
            driver.configure()


def test_nothing_listening_fails_naming_host_and_port() -> None:
    port = free_port()
    with pytest.raises(DeviceError, match=f"127.0.0.1:{port}"):
        make(port).configure()


def test_a_dropped_connection_raises_disconnected_once_then_reconnects() -> None:
    with FakeActsServer() as acts:
        driver = make(acts.port)
        driver.configure()
        driver.activate()
        try:
            frames_after(driver, 2)
            acts.drop_connections()
            wait_until(lambda: driver.counters.disconnects == 1)
            with pytest.raises(DisconnectedError, match="closed the connection"):
                driver.check()
            wait_until(lambda: driver.counters.reconnects == 1)
            before = driver.counters.frames
            frames_after(driver, before + 2)
            driver.check()
        finally:
            driver.close()


def test_a_malformed_packet_is_counted_and_the_link_restarted() -> None:
    sent = [0]

    def break_third(packet: bytes) -> bytes:
        sent[0] += 1
        return b"\x00" + packet[1:] if sent[0] == 3 else packet

    with FakeActsServer(packet_filter=break_third) as acts:
        driver = make(acts.port)
        driver.configure()
        driver.activate()
        try:
            wait_until(lambda: driver.counters.protocol_errors == 1)
            with pytest.raises(DisconnectedError, match="bad packet"):
                driver.check()
            frames_after(driver, driver.counters.frames + 2)
        finally:
            driver.close()


def test_a_reply_that_stops_coming_counts_as_a_timeout_and_disconnect() -> None:
    with FakeActsServer() as acts:
        driver = make(acts.port, timeout_s=0.15)
        driver.configure()
        driver.activate()
        try:
            frames_after(driver, 2)
            acts.silent = True
            wait_until(lambda: driver.counters.timeouts >= 1)
            with pytest.raises(DisconnectedError, match="did not answer"):
                driver.check()
            acts.silent = False
            frames_after(driver, driver.counters.frames + 2)
        finally:
            driver.close()


# -- options -------------------------------------------------------------------------------------

def test_unknown_option_is_rejected_naming_it() -> None:
    with pytest.raises(ConfigError, match="colours"):
        make(5001, colours=["red"])


def test_unknown_colour_name_is_rejected() -> None:
    with pytest.raises(ConfigError, match="channels"):
        make(5001, channels=["purple-ish"])


def test_unknown_version_is_rejected() -> None:
    with pytest.raises(ConfigError, match="version"):
        make(5001, version="3.0")


class BrokenClock:
    def now(self) -> float:
        raise RuntimeError("clock broke")


def test_an_unexpected_reader_error_reaches_check() -> None:
    with FakeActsServer() as acts:
        node = ConfigNode({"host": "127.0.0.1", "port": acts.port, **FAST}, "robot.yaml")
        driver = ActsDriver("blobfinder:0", node, {}, WallClock())
        driver.configure()
        driver._clock = BrokenClock()
        driver.activate()
        try:
            wait_until(lambda: not driver._thread or not driver._thread.is_alive())
            with pytest.raises(RuntimeError, match="clock broke"):
                driver.check()
        finally:
            driver.close()


def test_counters_count_frames_and_reader_cpu() -> None:
    with FakeActsServer() as acts:
        driver = make(acts.port)
        driver.configure()
        driver.activate()
        try:
            frames_after(driver, 4)
            c = driver.counters
        finally:
            driver.close()
    assert c.frames >= 5 and c.reader_cpu_s > 0 and c.disconnects == 0


def test_deactivate_and_close_are_safe_to_repeat() -> None:
    with FakeActsServer() as acts:
        driver = make(acts.port)
        driver.configure()
        driver.activate()
        driver.deactivate()
        driver.deactivate()
        driver.close()
        driver.close()
        assert not driver.connected


# -- a version mismatch said as such ------------------------------------------------------------

@pytest.mark.parametrize(("server", "configured", "spoken"), [
    ("1.0", "1.2", "1.0"), ("1.0", "2.0", "1.0"),
    ("1.2", "1.0", "1.2 or 2.0 (the same bytes)"), ("2.0", "1.0", "1.2 or 2.0 (the same bytes)")])
def test_configure_says_which_version_the_server_speaks_and_which_the_robot_file_says(
        server: str, configured: str, spoken: str) -> None:
    with FakeActsServer(version=server) as fake:
        driver = make(fake.port, version=configured)
        with pytest.raises(ActsVersionError) as info:
            driver.configure()
        driver.close()
    assert str(info.value) == (
        f"robot.yaml: devices.blobfinder:0.version: the ACTS server at 127.0.0.1:{fake.port} "
        f"speaks version {spoken}; the robot file says {configured}")
    assert isinstance(info.value, ConfigError) and not isinstance(info.value, DeviceTimeout)


@pytest.mark.parametrize("server", ["1.0", "1.2"])
def test_a_mismatch_is_found_with_no_blobs_and_with_many(server: str) -> None:
    many = [a.ActsBlob(ch, 50, 20, 20, 15, 25, 15, 25) for ch in range(4) for _ in range(5)]
    configured = "1.2" if server == "1.0" else "1.0"
    for blobs in ([], many):
        with FakeActsServer(version=server) as fake:
            fake._blobs = lambda blobs=blobs: tuple(blobs)  # type: ignore[method-assign]
            driver = make(fake.port, version=configured)
            with pytest.raises(ActsVersionError, match=f"the robot file says {configured}$"):
                driver.configure()
            driver.close()


def test_1_2_and_2_0_send_the_same_bytes_and_work_with_either_setting() -> None:
    with FakeActsServer(version="2.0") as fake:
        driver = make(fake.port, version="1.2")
        driver.configure()
        driver.activate()
        try:
            assert frames_after(driver, 1).blobs
        finally:
            driver.close()


def test_a_server_of_the_other_version_after_a_reconnect_is_the_reason_of_the_lost_link(
        ) -> None:
    port = free_port()
    with FakeActsServer(version="1.2", port=port):
        driver = make(port, version="1.2")
        driver.configure()
        driver.activate()
        frames_after(driver, 1)
    try:
        with FakeActsServer(version="1.0", port=port):
            wait_until(lambda: driver.counters.protocol_errors >= 1 or
                       driver.counters.timeouts >= 2, timeout_s=5.0)
            messages = []
            for _ in range(3):
                try:
                    driver.check()
                except DisconnectedError as exc:
                    messages.append(str(exc))
                time.sleep(0.3)
            assert any("speaks version 1.0; the robot file says 1.2" in m for m in messages), \
                messages
    finally:
        driver.close()


def test_identify_version_tells_the_two_wire_formats_apart() -> None:
    blob = a.ActsBlob(0, 100, 80, 60, 75, 85, 55, 65)
    for version in a.Version:
        for blobs in ((), (blob,), (blob,) * 10):
            packet = a.encode_packet(blobs, version)
            spoken = a.identify_version(packet)
            assert spoken is not None and a.same_wire_format(spoken, version)
            assert a.identify_version(packet[:-1]) is None
            assert a.identify_version(packet + b"\x01") is None
