"""A fake ACTS server: a real TCP server on 127.0.0.1 answering ``'0'`` with one blob packet.

    with FakeActsServer(version="1.2") as acts:        # port 0: an ephemeral port
        options = {"host": "127.0.0.1", "port": acts.port, "version": "1.2"}

Each ``'0'`` from a client gets one packet in the configured version; ``'1'`` (quit) closes
that client's connection (the fake keeps serving others). With a ``source`` (any
:class:`hal.interfaces.Blobfinder`, e.g. a simulated camera) the packet carries the source's
latest blobs, each on the channel whose colour it has in ``colors`` (else on channel
``blob.id``); without one it carries synthetic blobs: a red blob (channel 0) sweeping across
the image one step per packet and a fixed green one (channel 1).

Faults: ``silent = True`` reads requests and answers nothing; ``drop_connections()`` closes
every client; ``packet_filter`` maps each packet's bytes to the bytes sent.
"""

from __future__ import annotations

import collections
import contextlib
import select
import socket
import threading
from collections.abc import Callable, Sequence
from typing import Any

import structlog

from pshal.drivers.acts import protocol as a
from pshal.drivers.fakethread import FakeDeviceThread
from pshal.hal.interfaces.blobfinder import Blobfinder

log = structlog.get_logger(__name__)

SYNTHETIC_COLORS = (0xFF0000, 0x00FF00, 0xFFFF00)


class FakeActsServer(FakeDeviceThread):
    thread_name = "fake-acts"

    def __init__(
        self,
        *,
        version: str = "1.2",
        host: str = "127.0.0.1",
        port: int = 0,
        width: int = a.DEFAULT_WIDTH,
        height: int = a.DEFAULT_HEIGHT,
        colors: Sequence[int] = SYNTHETIC_COLORS,
        source: Blobfinder | None = None,
        packet_filter: Callable[[bytes], bytes] | None = None,
        history: int = 50,
    ) -> None:
        self.version = a.Version.parse(version)
        if width < 1 or height < 1:
            raise ValueError(f"an image of {width} × {height} pixels has no pixels")
        self.width = width
        self.height = height
        self.colors = tuple(colors)
        self.source = source
        self.packet_filter = packet_filter
        self.silent = False
        self.frames_sent = 0
        self.requests = 0
        #: The blobs of each packet sent, newest last.
        self.sent: collections.deque[tuple[a.ActsBlob, ...]] = collections.deque(maxlen=history)
        self._host = host
        self._requested_port = port
        self._listener: socket.socket | None = None
        self._clients: list[socket.socket] = []
        self._lock = threading.Lock()
        super().__init__()
        self.port = 0

    def start(self) -> FakeActsServer:
        self._listener = socket.create_server((self._host, self._requested_port))
        self._listener.setblocking(False)
        self.port = self._listener.getsockname()[1]
        self._start_thread()
        return self

    def stop(self) -> None:
        self._stop_thread()
        self.drop_connections()
        if self._listener is not None:
            self._listener.close()
            self._listener = None

    @property
    def clients(self) -> int:
        with self._lock:
            return len(self._clients)

    def drop_connections(self) -> None:
        with self._lock:
            clients, self._clients = self._clients, []
        for c in clients:
            with contextlib.suppress(OSError):
                c.shutdown(socket.SHUT_RDWR)
            c.close()

    def _run(self) -> None:
        assert self._listener is not None
        while not self._stop.is_set():
            with self._lock:
                socks: list[Any] = [self._listener, *self._clients]
            try:
                ready, _, _ = select.select(socks, [], [], 0.05)
            except (ValueError, OSError):  # a client was dropped meanwhile
                continue
            for sock in ready:
                if sock is self._listener:
                    client, _ = self._listener.accept()
                    with self._lock:
                        self._clients.append(client)
                else:
                    self._serve(sock)

    def _serve(self, client: socket.socket) -> None:
        try:
            data = client.recv(64)
        except OSError:
            data = b""
        if not data:
            self._forget(client)
            return
        for byte in data:
            self.requests += 1
            if byte == a.REQUEST_QUIT[0]:
                self._forget(client)
                return
            if byte == a.REQUEST_PACKET[0] and not self.silent:
                packet = self._packet()
                if self.packet_filter is not None:
                    packet = self.packet_filter(packet)
                try:
                    client.sendall(packet)
                except OSError:
                    self._forget(client)
                    return

    def _forget(self, client: socket.socket) -> None:
        with self._lock:
            if client in self._clients:
                self._clients.remove(client)
        client.close()

    def _packet(self) -> bytes:
        blobs = self._blobs()
        self.sent.append(blobs)
        self.frames_sent += 1
        return a.encode_packet(blobs, self.version)

    def _blobs(self) -> tuple[a.ActsBlob, ...]:
        if self.source is not None:
            data = self.source.latest()
            return () if data is None else a.from_blobfinder(data, self.colors, self.version)
        # Within ACTS 1.0's byte (0 … 254), every coordinate inside the image.
        w, h = min(self.width, 254), min(self.height, 254)
        x = 10 + (self.frames_sent * 3) % max(1, w - 20)
        red = _synthetic_blob(0, 100, x, h // 2, 5, w, h)
        green = _synthetic_blob(1, 36, w // 4, h // 4, 3, w, h)
        return (red, green)


def _synthetic_blob(channel: int, area: int, x: int, y: int, half: int, width: int,
                    height: int) -> a.ActsBlob:
    """A square blob of half-side ``half`` around (x, y), cut to a ``width`` × ``height``
    image."""
    def cx(v: int) -> int:
        return max(0, min(v, width - 1))

    def cy(v: int) -> int:
        return max(0, min(v, height - 1))

    return a.ActsBlob(channel, area, cx(x), cy(y), cx(x - half), cx(x + half), cy(y - half),
                      cy(y + half))
