"""FakeP2osRobot on its own, spoken to in raw bytes over a pty (and a pyserial-like object)."""

from __future__ import annotations

import os
import select
import socket
import termios
import threading
import time
import tty
from collections.abc import Iterator
from contextlib import contextmanager

import pytest
from p2os_support import fake_robot, make_driver, wait_until

from pshal.drivers.p2os import protocol as p
from pshal.drivers.p2os.fake import FakeP2osRobot


@contextmanager
def host_side(path: str, baud: int = 9600) -> Iterator[int]:
    """Open the pty slave like a host would: raw, at ``baud``."""
    fd = os.open(path, os.O_RDWR | os.O_NOCTTY)
    try:
        tty.setraw(fd)
        set_baud(fd, baud)
        yield fd
    finally:
        os.close(fd)


def set_baud(fd: int, baud: int) -> None:
    attrs = termios.tcgetattr(fd)
    attrs[4] = attrs[5] = getattr(termios, f"B{baud}")
    termios.tcsetattr(fd, termios.TCSANOW, attrs)


def packets_from(fd: int, timeout_s: float = 0.3) -> list[bytes]:
    """Every packet that arrives within ``timeout_s``."""
    parser = p.PacketParser()
    out: list[bytes] = []
    deadline = time.monotonic() + timeout_s
    while (left := deadline - time.monotonic()) > 0:
        ready, _, _ = select.select([fd], [], [], left)
        if ready:
            out += parser.feed(os.read(fd, 4096))
    return out


def exchange(fd: int, packet: bytes, timeout_s: float = 0.3) -> bytes | None:
    """Send ``packet``; the first packet back (framed), or None."""
    os.write(fd, packet)
    parser = p.PacketParser()
    deadline = time.monotonic() + timeout_s
    while (left := deadline - time.monotonic()) > 0:
        ready, _, _ = select.select([fd], [], [], left)
        if ready:
            got = parser.feed(os.read(fd, 4096))
            if got:
                return p.encode_packet(got[0])
    return None


def open_robot(fd: int) -> None:
    for packet in (p.sync0(), p.sync1(), p.sync2()):
        assert exchange(fd, packet) is not None
    os.write(fd, p.open_())


def test_fake_echoes_sync0_and_sync1_byte_exact() -> None:
    fake = fake_robot()
    path = fake.pty()
    with fake, host_side(path) as fd:
        assert (exchange(fd, p.sync0()), exchange(fd, p.sync1())) == (p.sync0(), p.sync1())


def test_fake_sync2_reply_is_the_worked_example() -> None:
    fake = fake_robot(name="MyRobot", robot_class="Pioneer", subclass="p2dx")
    path = fake.pty()
    with fake, host_side(path) as fd:
        exchange(fd, p.sync0())
        exchange(fd, p.sync1())
        assert exchange(fd, p.sync2()) == bytes.fromhex(
            "FAFB18024D79526F626F7400" "50696F6E65657200" "7032647800" "42DF")


def test_fake_is_silent_at_the_wrong_baud_and_answers_at_its_own() -> None:
    fake = fake_robot(baud=38400)
    path = fake.pty()
    with fake, host_side(path, baud=9600) as fd:
        silent = exchange(fd, p.sync0(), timeout_s=0.15)
        set_baud(fd, 38400)
        assert (silent, exchange(fd, p.sync0()), fake.wrong_baud_bytes) == (
            None, p.sync0(), len(p.sync0()))


def test_fake_streams_sips_after_open() -> None:
    fake = fake_robot(sip_period_s=0.05)
    path = fake.pty()
    with fake, host_side(path) as fd:
        open_robot(fd)
        sips = [d for d in packets_from(fd, 0.3) if d[0] in p.SIP_TYPES]
        assert 4 <= len(sips) <= 7
        assert p.decode_sip(sips[-1]).motors_enabled is False


def test_fake_ignores_velocity_while_its_motors_are_off() -> None:
    fake = fake_robot()
    path = fake.pty()
    with fake, host_side(path) as fd:
        open_robot(fd)
        os.write(fd, p.vel(300))
        assert not wait_until(lambda: fake.wheel_speeds_mm_s != (0.0, 0.0), timeout_s=0.2)


def test_fake_drives_forward_at_the_commanded_speed() -> None:
    fake = fake_robot()
    path = fake.pty()
    with fake, host_side(path) as fd:
        open_robot(fd)
        os.write(fd, p.enable(True) + p.vel(200))
        assert wait_until(lambda: fake.wheel_speeds_mm_s == (200.0, 200.0))
        t0, x0 = time.monotonic(), fake.pose.x
        time.sleep(0.3)
        speed = (fake.pose.x - x0) / (time.monotonic() - t0)
        assert speed == pytest.approx(0.2, rel=0.1)


def test_fake_turns_counter_clockwise_on_positive_rvel() -> None:
    fake = fake_robot()
    path = fake.pty()
    with fake, host_side(path) as fd:
        open_robot(fd)
        os.write(fd, p.enable(True) + p.rvel(30))
        assert wait_until(lambda: fake.wheel_speeds_mm_s[1] > 0)
        left, right = fake.wheel_speeds_mm_s
        time.sleep(0.1)
        assert (left < 0 < right, fake.pose.yaw > 0) == (True, True)


def test_fake_watchdog_stops_it_without_packets() -> None:
    fake = fake_robot(watchdog_s=0.15)
    path = fake.pty()
    with fake, host_side(path) as fd:
        open_robot(fd)
        os.write(fd, p.enable(True) + p.vel2(10, 10))
        assert wait_until(lambda: fake.wheel_speeds_mm_s == (200.0, 200.0))
        assert wait_until(lambda: fake.watchdog_trips == 1, timeout_s=1.0)
        assert fake.wheel_speeds_mm_s == (0.0, 0.0)


def test_fake_closes_on_close_and_stops_streaming() -> None:
    fake = fake_robot()
    path = fake.pty()
    with fake, host_side(path) as fd:
        open_robot(fd)
        packets_from(fd, 0.1)
        os.write(fd, p.close())
        assert wait_until(lambda: not fake.is_open)
        packets_from(fd, 0.06)  # anything already in flight
        assert packets_from(fd, 0.15) == []


class SocketPort:
    """A minimal pyserial-like object over a connected socket."""

    def __init__(self, conn: socket.socket) -> None:
        self.conn = conn
        conn.settimeout(0.02)

    def read(self, n: int) -> bytes:
        try:
            return self.conn.recv(n)
        except TimeoutError:
            return b""

    def write(self, data: bytes) -> None:
        self.conn.sendall(data)

    def close(self) -> None:
        self.conn.close()


def test_fake_serves_a_driver_over_an_attached_pyserial_like_port() -> None:
    server = socket.create_server(("127.0.0.1", 0))
    port = server.getsockname()[1]
    fake = FakeP2osRobot(sip_period_s=0.05)
    driver = make_driver(f"socket://127.0.0.1:{port}")
    try:
        # the driver's handshake retries until the fake is attached to the accepted socket
        def serve() -> None:
            conn, _ = server.accept()
            fake.attach(SocketPort(conn))
            fake.start()

        t = threading.Thread(target=serve)
        t.start()
        driver.configure()
        t.join()
        assert driver.robot_id == p.RobotId("FakeBot", "Pioneer", "p2dx")
    finally:
        driver.close()
        fake.stop()
        server.close()
