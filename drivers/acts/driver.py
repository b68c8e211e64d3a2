"""The ACTS driver: provides ``blobfinder`` from an ACTS colour tracker over TCP.

    blobfinder:0: {driver: acts, host: localhost, port: 5001, version: "2.0",
                   channels: [red, green, 0xFFFF00], width: 160, height: 120}

The reader thread asks for one packet (``'0'``), reads the header and the blob records the
header announces, publishes them as :class:`~hal.interfaces.blobfinder.BlobfinderData`, and
asks again at ``rate_hz`` (acts.md: one request, one reply; no streaming). ACTS sends no image
size and no colours: ``width``/``height`` and the channel → colour table come from the
options (colours as 0xRRGGBB numbers or names; channels not listed are 0xFF0000 as in Player).
Each blob's ``id`` is its channel.

``configure`` connects and fetches one packet (a :class:`~hal.errors.DeviceTimeout` naming
host:port if nothing answers). A dropped connection, a reply that does not come within
``timeout_s`` or a malformed packet makes the next ``check()`` raise
:class:`~hal.errors.DisconnectedError` once; the reader reconnects every ``reconnect_s``.
``deactivate`` stops asking; the driver never sends ``'1'``, which would make ACTS quit.

Options: host (localhost), port (5001), version ("1.0" | "1.2" | "2.0", default "1.2"),
width (160), height (120), channels ([]), rate_hz (10), timeout_s (1.0), reconnect_s (1.0).
"""

from __future__ import annotations

import contextlib
import socket
import threading
import time
from dataclasses import dataclass
from typing import Any

import structlog

from pshal.drivers.acts import protocol as a
from pshal.hal.clock import Clock
from pshal.hal.config import ConfigNode
from pshal.hal.errors import DeviceError, DeviceTimeout, DisconnectedError
from pshal.hal.hardware import driver_options
from pshal.hal.interfaces.blobfinder import BlobfinderData

log = structlog.get_logger(__name__)


class _BadPacket(DisconnectedError):
    """A malformed ACTS packet: the link is restarted (and counted as a protocol error)."""

OPTIONS: dict[str, Any] = {
    "host": "localhost",
    "port": a.DEFAULT_PORT,
    "version": "1.2",
    "width": a.DEFAULT_WIDTH,
    "height": a.DEFAULT_HEIGHT,
    "channels": [],
    "rate_hz": 10.0,
    "timeout_s": 1.0,
    "reconnect_s": 1.0,
}

#: Colour names accepted in ``channels``.
COLOR_NAMES: dict[str, int] = {
    "red": 0xFF0000,
    "green": 0x00FF00,
    "blue": 0x0000FF,
    "yellow": 0xFFFF00,
    "cyan": 0x00FFFF,
    "magenta": 0xFF00FF,
    "orange": 0xFF8000,
    "white": 0xFFFFFF,
    "black": 0x000000,
}


@dataclass(frozen=True, slots=True)
class ActsCounters:
    frames: int
    protocol_errors: int
    timeouts: int
    disconnects: int
    reconnects: int
    reader_cpu_s: float


@dataclass(frozen=True, slots=True)
class ActsSettings:
    host: str
    port: int
    version: a.Version
    width: int
    height: int
    colors: tuple[int, ...]
    rate_hz: float
    timeout_s: float
    reconnect_s: float

    @classmethod
    def from_options(cls, options: ConfigNode) -> ActsSettings:
        driver_options(options, OPTIONS)
        version_node = options.child("version", OPTIONS["version"])
        version_text = version_node.value
        if isinstance(version_text, float | int) and not isinstance(version_text, bool):
            version_text = f"{version_text:.1f}"  # YAML reads 1.2 as a number
        try:
            version = a.Version.parse(str(version_text))
        except ValueError:
            raise version_node.error(version_node.value, '"1.0", "1.2" or "2.0"') from None
        colors: list[int] = []
        channels = options.sequence("channels", OPTIONS["channels"])
        if len(channels) > a.CHANNELS:
            raise options.error(len(channels), f"at most {a.CHANNELS} channels", "channels")
        for node in channels:
            v = node.value
            if isinstance(v, str) and v.lower() in COLOR_NAMES:
                colors.append(COLOR_NAMES[v.lower()])
            elif isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= 0xFFFFFF:
                colors.append(v)
            else:
                raise node.error(v, "a colour 0xRRGGBB or one of " + ", ".join(COLOR_NAMES))
        return cls(
            host=options.string("host", OPTIONS["host"]),
            port=options.integer("port", OPTIONS["port"], min=1, max=65535),
            version=version,
            width=options.integer("width", OPTIONS["width"], min=1, max=4096),
            height=options.integer("height", OPTIONS["height"], min=1, max=4096),
            colors=tuple(colors),
            rate_hz=options.number("rate_hz", OPTIONS["rate_hz"], positive=True),
            timeout_s=options.number("timeout_s", OPTIONS["timeout_s"], positive=True),
            reconnect_s=options.number("reconnect_s", OPTIONS["reconnect_s"], positive=True),
        )

    @property
    def where(self) -> str:
        return f"{self.host}:{self.port}"


class ActsBlobfinder:
    """The ``blobfinder`` device: the newest packet's blobs, never blocking."""

    def __init__(self, address: str) -> None:
        self.address = address
        self._lock = threading.Lock()
        self._latest: BlobfinderData | None = None

    def latest(self) -> BlobfinderData | None:
        with self._lock:
            return self._latest

    def _publish(self, data: BlobfinderData) -> None:
        with self._lock:
            self._latest = data


class ActsDriver:
    """Player's ``acts`` driver: an ACTS server → ``blobfinder``."""

    def __init__(self, address: str, options: ConfigNode, devices: dict[str, Any],
                 clock: Clock) -> None:
        self.settings = ActsSettings.from_options(options)
        self.address = address
        self._clock = clock
        self._device = ActsBlobfinder(address)
        self._log = log.bind(acts=self.settings.where, address=address)
        self._sock: socket.socket | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()
        self._error: BaseException | None = None
        self._frames = 0
        self._protocol_errors = 0
        self._timeouts = 0
        self._disconnects = 0
        self._reconnects = 0
        self._reader_cpu_s = 0.0

    @property
    def device(self) -> ActsBlobfinder:
        return self._device

    @property
    def connected(self) -> bool:
        return self._sock is not None

    @property
    def counters(self) -> ActsCounters:
        return ActsCounters(self._frames, self._protocol_errors, self._timeouts,
                            self._disconnects, self._reconnects, self._reader_cpu_s)

    # -- lifecycle --------------------------------------------------------------------------
    def configure(self) -> None:
        """Connect and fetch one packet."""
        if self._sock is not None:
            return
        try:
            self._connect()
            self._fetch()
        except DeviceError as exc:
            with self._lock:
                self._count_fault(exc)
            self._close_socket()
            raise

    def activate(self) -> None:
        if self._thread is not None:
            return
        if self._sock is None:
            self.configure()
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name=f"acts {self.address}",
                                        daemon=True)
        self._thread.start()

    def deactivate(self) -> None:
        self._stop.set()
        thread, self._thread = self._thread, None
        if thread is not None:
            thread.join(timeout=max(2.0, 2 * self.settings.timeout_s))

    def close(self) -> None:
        self.deactivate()
        self._close_socket()

    def check(self) -> None:
        with self._lock:
            error, self._error = self._error, None
        if error is not None:
            raise error

    # -- I/O ------------------------------------------------------------------------------
    def _connect(self) -> None:
        s = self.settings
        try:
            sock = socket.create_connection((s.host, s.port), timeout=s.timeout_s)
        except TimeoutError:
            raise DeviceTimeout(f"ACTS at {s.where} did not accept a connection within "
                                f"{s.timeout_s:g} s") from None
        except OSError as exc:
            raise DisconnectedError(f"cannot connect to ACTS at {s.where}: {exc.strerror or exc}"
                                    ) from None
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.settimeout(s.timeout_s)
        self._sock = sock

    def _close_socket(self) -> None:
        sock, self._sock = self._sock, None
        if sock is not None:
            with contextlib.suppress(OSError):
                sock.close()

    def _recv_exact(self, n: int) -> bytes:
        assert self._sock is not None
        buf = bytearray(n)
        view = memoryview(buf)
        got = 0
        while got < n:
            k = self._sock.recv_into(view[got:], n - got)
            if k == 0:
                raise DisconnectedError(f"ACTS at {self.settings.where} closed the connection")
            got += k
        return bytes(buf)

    def _fetch(self) -> None:
        """One request, one packet, published."""
        s = self.settings
        if self._sock is None:
            raise DisconnectedError(f"not connected to ACTS at {s.where}")
        try:
            self._sock.sendall(a.REQUEST_PACKET)
            header_bytes = self._recv_exact(s.version.header_size)
            header = a.decode_header(header_bytes, s.version)
            body = self._recv_exact(header.total * s.version.blob_size) if header.total else b""
            blobs = a.decode_blobs(header, body, s.version)
        except TimeoutError:
            raise DeviceTimeout(f"ACTS at {s.where} did not answer a request within "
                                f"{s.timeout_s:g} s") from None
        except a.ProtocolError as exc:
            # The byte stream has no framing to resynchronise on: start a new connection.
            raise _BadPacket(f"ACTS at {s.where} sent a bad packet: {exc}") from None
        except OSError as exc:
            raise DisconnectedError(f"ACTS at {s.where}: {exc.strerror or exc}") from None
        self._frames += 1
        self._device._publish(a.to_blobfinder(blobs, s.colors, s.width, s.height,
                                              self._clock.now()))

    # -- the reader thread ----------------------------------------------------------------
    def _run(self) -> None:
        t0 = time.thread_time()
        base = self._reader_cpu_s
        period = 1.0 / self.settings.rate_hz
        next_at = time.monotonic()
        try:
            while not self._stop.is_set():
                if self._sock is None:
                    if self._stop.wait(self.settings.reconnect_s):
                        break
                    try:
                        self._connect()
                    except DisconnectedError:
                        continue
                    self._reconnects += 1
                    self._log.info("acts link back")
                    next_at = time.monotonic()
                try:
                    self._fetch()
                except DeviceError as exc:  # timeouts too: the framing is lost either way
                    self._disconnected(exc)
                    continue
                finally:
                    self._reader_cpu_s = base + time.thread_time() - t0
                next_at += period
                now = time.monotonic()
                if next_at < now:  # fell behind: do not try to catch up in a burst
                    next_at = now
                self._stop.wait(next_at - now)
        except BaseException as exc:  # a bug: hand it to check() rather than dying silently
            self._log.error("acts reader failed", error=repr(exc))
            with self._lock:
                self._error = self._error or exc
        finally:
            self._reader_cpu_s = base + time.thread_time() - t0

    def _count_fault(self, exc: DeviceError) -> None:
        """Count a timeout or a malformed packet (the caller holds the lock)."""
        if isinstance(exc, DeviceTimeout):
            self._timeouts += 1
        elif isinstance(exc, _BadPacket):
            self._protocol_errors += 1

    def _disconnected(self, exc: DeviceError) -> None:
        err = exc if type(exc) is DisconnectedError else DisconnectedError(str(exc))
        # Count and queue the error together, so a counter that shows the fault always comes
        # with the error check() raises.
        with self._lock:
            self._error = self._error or err
            self._disconnects += 1
            self._count_fault(exc)
        self._log.warning("acts link down", error=str(exc))
        self._close_socket()
