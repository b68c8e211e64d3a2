"""The fake LMS200 behaves like the device: handshake bytes, baud, scans from a source."""

from __future__ import annotations

import math
import time
from collections.abc import Iterator

import numpy as np
import pytest
import serial

from pshal.drivers.sicklms200 import protocol as p
from pshal.drivers.sicklms200.fake import FakeSickLms200
from pshal.hal.geometry import Pose2d
from pshal.hal.interfaces.laser import LaserData


def exchange(port: serial.Serial, telegram: p.Telegram, wait_s: float = 0.3,
             until_reply: bool = True) -> bytes:
    """Send ``telegram``; collect what comes back for ``wait_s`` (or until one reply)."""
    port.reset_input_buffer()
    port.write(p.encode_telegram(telegram))
    deadline = time.monotonic() + wait_s
    out = b""
    parser = p.TelegramParser()
    while time.monotonic() < deadline:
        chunk = port.read(4096)
        out += chunk
        if parser.feed(chunk) and until_reply:
            break
    return out


@pytest.fixture
def lms() -> Iterator[FakeSickLms200]:
    with FakeSickLms200(rate_hz=50) as fake:
        yield fake


def open_at(fake: FakeSickLms200, baud: int) -> serial.Serial:
    return serial.serial_for_url(fake.url, baudrate=baud, timeout=0.02)


def test_answers_ack_then_the_reply_telegram(lms: FakeSickLms200) -> None:
    with open_at(lms, 9600) as port:
        got = exchange(port, p.stop_streaming())
    assert got == bytes([p.ACK]) + p.encode_telegram(p.mode_reply(True))


def test_a_request_with_a_bad_crc_gets_nak(lms: FakeSickLms200) -> None:
    raw = bytearray(p.encode_telegram(p.stop_streaming()))
    raw[-1] ^= 1
    with open_at(lms, 9600) as port:
        port.write(bytes(raw))
        time.sleep(0.1)
        assert port.read(16) == bytes([p.NAK])


def test_ignores_a_host_at_the_wrong_speed(lms: FakeSickLms200) -> None:
    with open_at(lms, 38400) as port:
        assert exchange(port, p.stop_streaming(), 0.15) == b""
    assert lms.garbled_bytes > 0


def test_after_a_baud_change_answers_only_at_the_new_speed(lms: FakeSickLms200) -> None:
    with open_at(lms, 9600) as port:
        exchange(port, p.set_baud(38400))
        assert exchange(port, p.request_type(), 0.15) == b""
        port.baudrate = 38400
        got = exchange(port, p.request_type())
    assert p.TelegramParser().feed(got) == [p.type_reply("LMS200;30106")]


def test_streams_scans_at_its_rate_once_asked(lms: FakeSickLms200) -> None:
    with open_at(lms, 9600) as port:
        got = exchange(port, p.start_streaming(), 0.5, until_reply=False)
    scans = [t for t in p.TelegramParser().feed(got) if t.command == p.Reply.SCAN]
    assert 10 <= len(scans) <= 35  # 50 Hz for 0.5 s; slack for a loaded machine


def test_speaks_over_tcp_too() -> None:
    with FakeSickLms200(transport="tcp") as fake, open_at(fake, 9600) as port:
        got = exchange(port, p.request_type())
    assert p.TelegramParser().feed(got) == [p.type_reply("LMS200;30106")]


class StubLaser:
    """A simulated laser: 181 beams over 180°, ranges 1..181 cm, every tenth reflective."""

    address = "laser:0"

    def __init__(self) -> None:
        ranges = np.arange(1, 182) / 100.0
        intensity = np.where(np.arange(181) % 10 == 0, 3, 0)
        self.scan = LaserData(0.0, -math.pi / 2, math.pi / 2, math.radians(1.0), 8.0, ranges,
                              intensity, 1)

    def latest(self) -> LaserData:
        return self.scan

    def pose(self) -> Pose2d:
        return Pose2d()


def test_a_source_laser_drives_the_scans_resampled_to_the_variant() -> None:
    source = StubLaser()
    with FakeSickLms200(source=source, resolution_deg=1.0, units="mm", intensity=True,
                        rate_hz=50) as fake, open_at(fake, 9600) as port:
        exchange(port, p.start_streaming(), 0.1, until_reply=False)
    sent = fake.sent[-1]
    assert sent.ranges_mm.tolist() == list(range(10, 1820, 10))
    assert sent.intensity.tolist() == source.scan.intensity.tolist()


def test_without_a_source_it_sees_a_circle_of_3_m_with_one_reflector(lms: FakeSickLms200
                                                                     ) -> None:
    with open_at(lms, 9600) as port:
        exchange(port, p.start_streaming(), 0.1, until_reply=False)
    sent = lms.sent[-1]
    assert set(sent.ranges_mm.tolist()) == {3000}
