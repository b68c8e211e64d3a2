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

**The version.** ACTS says nothing about its version; the two wire formats differ in size
(1.0: a 64-byte header and 10-byte blobs; 1.2 and 2.0: 128 and 16 — acts.md §5), so a server
of the other format sends a reply that is too short (a timeout) or too long (bytes left
over) for the configured one. When a reply does not frame in the configured version, the
driver checks whether the bytes that came are exactly one packet of the other
(:func:`~drivers.acts.protocol.identify_version`) and, if so, says so:
``robot.yaml: devices.blobfinder:0.version: the ACTS server at localhost:5001 speaks version
1.0; the robot file says 1.2`` — a :class:`ActsVersionError` (a
:class:`~hal.errors.ConfigError`) at ``configure``, the reason of the lost link afterwards.
``configure`` also waits briefly (:data:`SETTLE_S`) after the first packet for bytes beyond
it. 1.2 and 2.0 send the same bytes: either setting works with either server.

Options: host (localhost), port (5001), version ("1.0" | "1.2" | "2.0", default "1.2"),
width (160), height (120), channels ([]), rate_hz (10), timeout_s (1.0), reconnect_s (1.0).
"""

from __future__ import annotations

import contextlib
import socket
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from pshal.drivers.acts import protocol as a
from pshal.drivers.link import LinkDevice, LinkDriver, connect_tcp
from pshal.hal.clock import Clock
from pshal.hal.config import ConfigNode
from pshal.hal.errors import ConfigError, DeviceError, DeviceTimeout, DisconnectedError, PshalError
from pshal.hal.hardware import driver_options
from pshal.hal.interfaces.blobfinder import BlobfinderData


class _BadPacket(DisconnectedError):
    """A malformed ACTS packet: the link is restarted (and counted as a protocol error)."""


class ActsVersionError(ConfigError):
    """The ACTS server speaks another wire format than the robot file's ``version``."""

    def __init__(self, where: str, server: str, spoken: a.Version, configured: a.Version,
                 source: str, key_path: str) -> None:
        self.source, self.key_path = source, key_path
        self.value, self.spoken = configured.value, spoken
        self.expected = f"the version the ACTS server at {server} speaks"
        said = "1.0" if spoken is a.Version.V1_0 else "1.2 or 2.0 (the same bytes)"
        PshalError.__init__(self, f"{where}: the ACTS server at {server} speaks version "
                                  f"{said}; the robot file says {configured.value}")


#: After the first packet at configure: how long to wait for bytes beyond it (s).
SETTLE_S = 0.05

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
    #: The robot file and key path of ``version``, for the mismatch message.
    version_source: str = ""
    version_key: str = "version"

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
        located = version_node.error(version_node.value, "")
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
            version_source=located.source,
            version_key=located.key_path,
        )

    @property
    def where(self) -> str:
        return f"{self.host}:{self.port}"


class ActsBlobfinder(LinkDevice):
    """The ``blobfinder`` device: the newest packet's blobs, never blocking."""

    def latest(self) -> BlobfinderData | None:
        data: BlobfinderData | None = self._driver.sample(self.address)
        return data


class ActsDriver(LinkDriver):
    """Player's ``acts`` driver: an ACTS server → ``blobfinder``."""

    PROVIDES = ("blobfinder",)
    NAME = "acts"

    def __init__(self, addresses: Sequence[str] | str, options: ConfigNode,
                 devices: Mapping[str, Any], clock: Clock) -> None:
        self.settings = ActsSettings.from_options(options)
        super().__init__(addresses, clock, reconnect_s=self.settings.reconnect_s)
        self.devices = {a: ActsBlobfinder(self, a) for a in self.addresses}
        self._log = self._log.bind(acts=self.settings.where)
        self._sock: socket.socket | None = None
        self._next_at = 0.0
        for name in ("frames", "protocol_errors", "timeouts"):
            self._counts[name] = 0

    @property
    def where(self) -> str:
        """The port (``/dev/ttyS1``, ``socket://host:port``) or ``host:port``."""
        return self.settings.where

    @property
    def counters(self) -> ActsCounters:
        c = self._counts
        return ActsCounters(c["frames"], c["protocol_errors"], c["timeouts"],
                            c["disconnects"], c["reconnects"], self._reader_cpu_s)

    # -- lifecycle --------------------------------------------------------------------------
    def configure(self) -> None:
        """Connect and fetch one packet."""
        if self.connected:
            return
        try:
            self._connect(first=True)
        except DeviceError as exc:
            with self._lock:
                self._count_loss(exc)
            raise

    def activate(self) -> None:
        if self._thread is not None:
            return
        if not self.connected:
            self.configure()
        self._next_at = time.monotonic()
        self._start_reader()

    def deactivate(self) -> None:
        self._stop_reader(max(2.0, 2 * self.settings.timeout_s))

    def close(self) -> None:
        self.deactivate()
        self._disconnect()

    # -- the link ---------------------------------------------------------------------------
    def _open(self) -> None:
        s = self.settings
        sock = connect_tcp(s.host, s.port, s.timeout_s, "ACTS", s.where)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.settimeout(s.timeout_s)
        self._sock = sock

    def _handshake(self, first: bool) -> None:
        if first:
            self._fetch(first=True)  # configure proves the server answers, in our version
        self._next_at = time.monotonic()

    def _poll(self) -> None:
        """One request, one packet, then wait for the next period of ``rate_hz``."""
        self._fetch()  # timeouts too lose the link: the framing is lost either way
        self._next_at += 1.0 / self.settings.rate_hz
        now = time.monotonic()
        if self._next_at < now:  # fell behind: do not try to catch up in a burst
            self._next_at = now
        self._stop.wait(self._next_at - now)

    def _close(self) -> None:
        sock, self._sock = self._sock, None
        if sock is not None:
            with contextlib.suppress(OSError):
                sock.close()

    def _count_loss(self, exc: DeviceError) -> None:
        if isinstance(exc, DeviceTimeout):
            self._counts["timeouts"] += 1
        elif isinstance(exc, _BadPacket):
            self._counts["protocol_errors"] += 1

    # -- I/O ------------------------------------------------------------------------------
    def _recv_into(self, buf: bytearray, n: int) -> None:
        """Receive until ``buf`` holds ``n`` bytes (a TimeoutError keeps what came)."""
        assert self._sock is not None
        while len(buf) < n:
            chunk = self._sock.recv(n - len(buf))
            if not chunk:
                raise DisconnectedError(f"ACTS at {self.settings.where} closed the connection")
            buf += chunk

    def _drain(self, quiet_s: float) -> bytes:
        """Whatever else arrives until the connection is quiet for ``quiet_s``."""
        assert self._sock is not None
        out = bytearray()
        self._sock.settimeout(quiet_s)
        try:
            while len(out) <= 2 * a.MAX_PACKET:
                chunk = self._sock.recv(a.MAX_PACKET)
                if not chunk:
                    break
                out += chunk
        except (TimeoutError, OSError):
            pass
        finally:
            with contextlib.suppress(OSError):
                self._sock.settimeout(self.settings.timeout_s)
        return bytes(out)

    def _check_version(self, got: bytes, first: bool) -> None:
        """Raise the version mismatch if ``got`` is exactly a packet of the other format."""
        s = self.settings
        spoken = a.identify_version(got)
        if spoken is None or a.same_wire_format(spoken, s.version):
            return
        where = f"{s.version_source}: {s.version_key}" if s.version_source else s.version_key
        error = ActsVersionError(where, s.where, spoken, s.version, s.version_source,
                                 s.version_key)
        if first:
            raise error
        raise _BadPacket(str(error))

    def _fetch(self, first: bool = False) -> None:
        """One request, one packet, published (``first``: at configure, also checked for
        bytes beyond the packet)."""
        s = self.settings
        if self._sock is None:
            raise DisconnectedError(f"not connected to ACTS at {s.where}")
        got = bytearray()
        try:
            self._sock.sendall(a.REQUEST_PACKET)
            self._recv_into(got, s.version.header_size)
            header = a.decode_header(got, s.version)
            self._recv_into(got, a.packet_size(header, s.version))
            blobs = a.decode_blobs(header, bytes(got[s.version.header_size:]), s.version)
            if first:
                extra = self._drain(SETTLE_S)
                if extra:
                    got += extra
                    raise a.ProtocolError(f"{len(extra)} bytes after the packet")
        except TimeoutError:
            self._check_version(bytes(got), first)
            raise DeviceTimeout(f"ACTS at {s.where} did not answer a request within "
                                f"{s.timeout_s:g} s") from None
        except a.ProtocolError as exc:
            got += self._drain(SETTLE_S)
            self._check_version(bytes(got), first)
            # The byte stream has no framing to resynchronise on: start a new connection.
            raise _BadPacket(f"ACTS at {s.where} sent a bad packet: {exc}") from None
        except OSError as exc:
            raise DisconnectedError(f"ACTS at {s.where}: {exc.strerror or exc}") from None
        self._counts["frames"] += 1
        data = a.to_blobfinder(blobs, s.colors, s.width, s.height, self._clock.now())
        for address in self.addresses:
            self._publish(address, data)
