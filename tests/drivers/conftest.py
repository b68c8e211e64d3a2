"""What the driver tests share: an RFC 2217 server in front of a fake device's pty."""

from __future__ import annotations

import socket
import threading
from collections.abc import Callable, Iterator
from typing import Any

import pytest
import serial
import serial.rfc2217


class PtyPort:
    """A serial port on a pty for the RFC 2217 server: a pty has a line speed (termios) but
    no modem lines, so those read False and setting them does nothing."""

    _NO_LINES = frozenset({"rts", "dtr", "break_condition"})

    def __init__(self, port: Any) -> None:
        object.__setattr__(self, "_port", port)

    cts = dsr = ri = cd = False

    def __getattr__(self, name: str) -> Any:
        return getattr(self._port, name)

    def __setattr__(self, name: str, value: Any) -> None:
        if name not in self._NO_LINES:
            setattr(self._port, name, value)


class Rfc2217Bridge:
    """An RFC 2217 server (pyserial's PortManager, as its rfc2217_server example) on
    127.0.0.1 in front of the fake's pty: a baud change by the client sets the pty's speed."""

    def __init__(self, device: str) -> None:
        self.listener = socket.create_server(("127.0.0.1", 0))
        self.port = self.listener.getsockname()[1]
        self.device = device
        self.stop = threading.Event()
        self.threads: list[threading.Thread] = []
        self.conn: socket.socket | None = None
        self.threads.append(threading.Thread(target=self._serve, daemon=True))
        self.threads[0].start()

    def write(self, data: bytes) -> None:  # the PortManager's connection
        conn = self.conn
        if conn is not None:
            try:
                conn.sendall(data)
            except OSError:  # the client went away: the serve loop notices
                self.conn = None

    def _serve(self) -> None:
        self.listener.settimeout(0.1)
        while not self.stop.is_set():
            try:
                conn, _ = self.listener.accept()
            except TimeoutError:
                continue
            self.conn = conn
            ser = serial.serial_for_url(self.device, baudrate=9600, timeout=0.05)
            manager = serial.rfc2217.PortManager(PtyPort(ser), self)
            out = threading.Thread(target=self._to_client, args=(ser, manager), daemon=True)
            out.start()
            conn.settimeout(0.1)
            try:
                while not self.stop.is_set():
                    try:
                        data = conn.recv(1024)
                    except TimeoutError:
                        continue
                    if not data:
                        break
                    ser.write(b"".join(manager.filter(data)))
            finally:
                self.conn = None
                conn.close()
                out.join(1.0)
                ser.close()

    def _to_client(self, ser: Any, manager: Any) -> None:
        while not self.stop.is_set() and self.conn is not None:
            try:
                data = ser.read(ser.in_waiting or 1)
            except (serial.SerialException, OSError, TypeError):
                return  # the port closed under us: the bridge ends
            if data:
                self.write(b"".join(manager.escape(data)))

    def close(self) -> None:
        self.stop.set()
        for t in self.threads:
            t.join(2.0)
        self.listener.close()


@pytest.fixture
def rfc2217_bridge() -> Iterator[Callable[[str], str]]:
    """Serve a pty path over RFC 2217 on 127.0.0.1; returns the driver's port URL."""
    bridges: list[Rfc2217Bridge] = []

    def serve(path: str) -> str:
        bridge = Rfc2217Bridge(path)
        bridges.append(bridge)
        return f"rfc2217://127.0.0.1:{bridge.port}"
    yield serve
    for bridge in bridges:
        bridge.close()
