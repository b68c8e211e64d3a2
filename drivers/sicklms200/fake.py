"""A fake SICK LMS200 that speaks the real bytes over a pty or TCP, for tests and demos.

    with FakeSickLms200(rate_hz=10) as lms:          # a new pty, 9600 baud, not streaming
        driver = SickLms200Driver("laser:0", ConfigNode({"port": lms.url}, "demo"), {}, clock)

It answers every request Player's ``sicklms200`` driver sends (§4.6 of sicklms200.md) with an
ACK byte and the reply telegram, honours the baud-change request, and once asked for continuous
output streams 0xB0 scans at ``rate_hz``.

**Baud on a pty.** A pty has no line speed, but its termios still records the speed the
driver set on the slave side, and on Linux ``tcgetattr`` on the master returns the slave's
settings. The fake keeps its own baud (9600 at power-on; changed only by a 0x20 0x4x request,
after the reply) and compares it with the slave's speed before every read and write: when
they differ, bytes from the host are discarded (a real LMS sees framing errors) and bytes to
the host are replaced by random bytes of the same length (what a UART at the wrong speed
delivers). So a driver that does not find the right speed, or does not follow a baud change,
gets no answers. Over TCP there is no speed and the baud is only recorded.

**Scans.** With a ``source`` (any :class:`hal.interfaces.Laser`, e.g. a simulated one) each scan
is the source's latest scan resampled to the configured variant's beams (nearest beam),
ranges rounded to the configured units, intensity (0–7) in the reflector bits. Without one it
is a synthetic scan: a circle of radius 3 m around the sensor with a 0.15 m reflector (intensity
1) that starts straight ahead and moves one beam per scan.

**Start-up.** A real LMS200 answers nothing for tens of seconds after power-on (a Pioneer
powers it when the port opens: 32–35 s). ``startup_delay_s`` models that: from :meth:`start`
(power on) until the delay has passed the fake reads and drops every byte the host sends and
sends nothing; ``starting`` reads True meanwhile. :meth:`power_cycle` powers it off and on
again: 9600 baud, not streaming, out of installation mode, and the start-up delay again.

**The cable.** :meth:`pull_cable` / :meth:`plug_cable` stand for the serial cable between the
host and the laser, on both transports. A pty cannot be unplugged and plugged back on the same
path (closing the master ends the pty; a new one gets a new path the driver does not know), so
a pulled cable is a dead line: the pty (or the TCP connection, as a ser2net bridge whose laser
side was unplugged) stays open, every byte either way is lost (counted in ``lost_bytes``), and
the laser carries on as it was (still streaming, at the same baud). The driver sees no scan for
its ``data_timeout_s`` (2 s by default; give a shorter one to notice sooner), reports the link
lost and keeps reconnecting — opening the port, finding the laser's speed — which fails until
the cable is plugged back, when its start-up finds the laser streaming at the speed it left it
and scans resume. ``cable`` reads False while pulled.

**Faults.** ``silent = True`` makes it ignore everything; ``scan_filter`` maps the bytes of
each outgoing scan telegram to the bytes actually sent (insert garbage, break the CRC,
truncate); ``send_raw`` injects bytes; ``drop_connection`` closes the TCP client.
"""

from __future__ import annotations

import collections
import contextlib
import errno
import os
import select
import socket
import termios
import threading
import time
import tty
from collections.abc import Callable
from typing import Any

import numpy as np
import structlog

from pshal.drivers.fakethread import FakeDeviceThread
from pshal.drivers.sicklms200 import protocol as p
from pshal.hal.interfaces.laser import Laser

log = structlog.get_logger(__name__)

_TERMIOS_BAUDS: dict[int, int] = {
    getattr(termios, f"B{b}"): b
    for b in (1200, 2400, 4800, 9600, 19200, 38400, 57600, 115200, 230400, 500000)
    if hasattr(termios, f"B{b}")
}

SYNTHETIC_RADIUS_MM = 3000
SYNTHETIC_REFLECTOR_M = 0.15


class FakeSickLms200(FakeDeviceThread):
    """A fake LMS200 on a new pty (``transport="pty"``) or a TCP port on 127.0.0.1."""

    thread_name = "fake-sicklms200"

    def __init__(
        self,
        *,
        transport: str = "pty",
        host: str = "127.0.0.1",
        port: int = 0,
        rate_hz: float = 5.0,
        baud: int = 9600,
        fov_deg: int = 180,
        resolution_deg: float = 0.5,
        units: str = "cm",
        intensity: bool = False,
        type_string: str = "LMS200;30106",
        source: Laser | None = None,
        scan_filter: Callable[[bytes], bytes] | None = None,
        seed: int = 0,
        history: int = 50,
        startup_delay_s: float = 0.0,
    ) -> None:
        if transport not in ("pty", "tcp"):
            raise ValueError(f"transport must be 'pty' or 'tcp'; got {transport!r}")
        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be positive; got {rate_hz!r}")
        if baud not in p.BAUD_MODES:
            raise ValueError(f"baud must be one of {sorted(p.BAUD_MODES)}; got {baud!r}")
        variant = (int(fov_deg), round(resolution_deg * 100))
        if variant not in p.VARIANTS:
            raise ValueError(f"no LMS200 variant {fov_deg}°/{resolution_deg}°")
        if not startup_delay_s >= 0:
            raise ValueError(f"startup_delay_s must be ≥ 0; got {startup_delay_s!r}")
        self.startup_delay_s = float(startup_delay_s)
        self._ready_at = 0.0  # monotonic time the start-up ends (set at start)
        #: The serial cable is plugged in (see pull_cable).
        self.cable = True
        #: Bytes lost either way while the cable was pulled or the laser was starting.
        self.lost_bytes = 0
        self.transport = transport
        self.rate_hz = float(rate_hz)
        self.baud = baud
        self.variant = variant
        self.config = p.LmsConfig.default({"cm": p.Units.CM, "mm": p.Units.MM}[units], intensity)
        self.type_string = type_string
        self.source = source
        self.scan_filter = scan_filter
        self.silent = False
        self.streaming = False
        self.installation = False
        #: Scans sent, newest last (as the driver should decode them).
        self.sent: collections.deque[p.Scan] = collections.deque(maxlen=history)
        self.scans_sent = 0
        self.requests: list[p.Telegram] = []
        self.garbled_bytes = 0
        self.dropped_bytes = 0
        self._rng = np.random.default_rng(seed)
        self._parser = p.TelegramParser(replies=False)
        super().__init__()
        self._lock = threading.Lock()
        self._host = host
        self._port = port
        self._master: int | None = None
        self._slave: int | None = None
        self._listener: socket.socket | None = None
        self._client: socket.socket | None = None
        self.path = ""
        self.port = 0

    # -- lifecycle --------------------------------------------------------------------------
    def start(self) -> FakeSickLms200:
        self._ready_at = time.monotonic() + self.startup_delay_s
        if self.transport == "pty":
            self._master, self._slave = os.openpty()
            tty.setraw(self._slave)  # no echo, no line editing before the driver opens it
            os.set_blocking(self._master, False)
            self.path = os.ttyname(self._slave)
        else:
            self._listener = socket.create_server((self._host, self._port))
            self._listener.setblocking(False)
            self.port = self._listener.getsockname()[1]
        self._start_thread()
        return self

    def stop(self) -> None:
        self._stop_thread()
        for fd in (self._master, self._slave):
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self._master = self._slave = None
        for sock in (self._client, self._listener):
            if sock is not None:
                sock.close()
        self._client = self._listener = None

    @property
    def url(self) -> str:
        """What to pass as the driver's ``port``."""
        if self.transport == "pty":
            return self.path
        return f"socket://{self._host}:{self.port}"

    # -- faults -----------------------------------------------------------------------------
    def send_raw(self, data: bytes) -> None:
        """Write ``data`` to the host as it is (subject to the baud check)."""
        with self._lock:
            self._write(data)

    @property
    def starting(self) -> bool:
        """Within ``startup_delay_s`` of power-on: nothing is answered yet."""
        return time.monotonic() < self._ready_at

    def pull_cable(self) -> None:
        """Unplug the serial cable: every byte either way is lost until :meth:`plug_cable`;
        the laser keeps its state (streaming, baud)."""
        self.cable = False

    def plug_cable(self) -> None:
        """Plug the serial cable back in."""
        self.cable = True

    def power_cycle(self) -> None:
        """Power off and on: 9600 baud, not streaming, not in installation mode, and the
        start-up delay before it answers again."""
        with self._lock:
            self.baud = 9600
            self.streaming = False
            self.installation = False
            self._parser.reset()
            self._ready_at = time.monotonic() + self.startup_delay_s

    def drop_connection(self) -> None:
        """Close the TCP client's connection (the fake keeps listening)."""
        with self._lock:
            if self._client is not None:
                self._client.close()
                self._client = None

    # -- the device -------------------------------------------------------------------------
    def _line_baud(self) -> int | None:
        """The speed the host set on the slave side of the pty (None over TCP)."""
        if self._master is None:
            return None
        try:
            return _TERMIOS_BAUDS.get(termios.tcgetattr(self._master)[5])
        except termios.error:
            return None

    def _in_step(self) -> bool:
        line = self._line_baud()
        return line is None or line == self.baud

    def _run(self) -> None:
        period = 1.0 / self.rate_hz
        next_scan = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            if self.streaming and now >= next_scan:
                with self._lock:
                    self._send_scan()
                next_scan = next_scan + period if now - next_scan < period else now + period
            wait = max(0.0, min(next_scan - time.monotonic(), 0.05)) if self.streaming else 0.05
            data = self._read(wait)
            if data:
                with self._lock:
                    self._handle(data)

    def _read(self, wait_s: float) -> bytes:
        if self._master is not None:
            ready, _, _ = select.select([self._master], [], [], wait_s)
            if not ready:
                return b""
            try:
                return os.read(self._master, 4096)
            except OSError as exc:
                if exc.errno in (errno.EAGAIN, errno.EIO):
                    return b""
                raise
        assert self._listener is not None
        socks: list[Any] = [self._listener]
        if self._client is not None:
            socks.append(self._client)
        try:
            ready, _, _ = select.select(socks, [], [], wait_s)
        except (ValueError, OSError):  # the client was dropped while we were waiting
            return b""
        if self._listener in ready:
            accepted, _ = self._listener.accept()
            accepted.setblocking(False)
            with self._lock:
                if self._client is not None:
                    self._client.close()
                self._client = accepted
            self._parser.reset()
        client = self._client
        if client is not None and client in ready:
            try:
                data = client.recv(4096)
            except OSError:
                data = b""
            if not data:
                with self._lock:
                    if self._client is client:
                        client.close()
                        self._client = None
            return data
        return b""

    def _write(self, data: bytes) -> None:
        if not self.cable or self.starting:
            self.lost_bytes += len(data)
            return
        if not self._in_step():
            data = self._rng.integers(0, 256, len(data), dtype=np.uint8).tobytes()
        try:
            if self._master is not None:
                written = os.write(self._master, data)
            elif self._client is not None:
                written = self._client.send(data)
            else:
                written = 0
        except (BlockingIOError, InterruptedError):
            written = 0
        except OSError:
            written = 0
        self.dropped_bytes += len(data) - written

    def _answer(self, telegram: p.Telegram) -> None:
        self._write(bytes([p.ACK]) + p.encode_telegram(telegram))

    def _handle(self, data: bytes) -> None:
        if not self.cable or self.starting:
            self.lost_bytes += len(data)
            return
        if self.silent:
            return
        if not self._in_step():
            self.garbled_bytes += len(data)
            return
        errors = self._parser.counters.crc_errors
        requests = self._parser.feed(data)
        if self._parser.counters.crc_errors > errors:
            self._write(bytes([p.NAK]))
        for req in requests:
            self.requests.append(req)
            self._respond(req)

    def _respond(self, req: p.Telegram) -> None:
        cmd, data = req.command, req.data
        if cmd == p.Command.MODE and data:
            self._mode(data[0], data[1:])
        elif cmd == p.Command.TYPE:
            self._answer(p.type_reply(self.type_string))
        elif cmd == p.Command.STATUS:
            self._answer(p.status_reply(*self.variant))
        elif cmd == p.Command.VARIANT and len(data) >= 4:
            wanted = (data[0] | data[1] << 8, data[2] | data[3] << 8)
            ok = wanted in p.VARIANTS
            if ok:
                self.variant = wanted
            self._answer(p.variant_reply(ok, *self.variant))
        elif cmd == p.Command.GET_CONFIG:
            self._answer(p.config_reply(self.config))
        elif cmd == p.Command.SET_CONFIG:
            ok = self.installation and len(data) == len(self.config.raw)
            if ok:
                candidate = p.LmsConfig(data)
                try:
                    candidate.units  # noqa: B018 - validates the units byte
                except p.ProtocolError:
                    ok = False
                else:
                    self.config = candidate
            self._answer(p.set_config_reply(ok, self.config))
        elif cmd == p.Command.MEASURED_VALUES:
            self._send_scan(ack=True)
        else:
            self._answer(p.reply(bytes([p.NOT_ACKNOWLEDGED])))

    def _mode(self, mode: int, rest: bytes) -> None:
        if mode == p.Mode.ON_REQUEST:
            self.streaming = False
            self._answer(p.mode_reply(True))
        elif mode == p.Mode.CONTINUOUS_ALL:
            self._answer(p.mode_reply(True))
            self.streaming = True
            self.installation = False
        elif mode in p.MODE_BAUDS:
            self._answer(p.mode_reply(True))  # at the old speed; then switch
            self.baud = p.MODE_BAUDS[mode]
            log.debug("fake lms baud changed", baud=self.baud)
        elif mode == p.Mode.INSTALLATION:
            ok = rest == b"SICK_" + self.type_string[:3].encode("ascii")
            self.installation = self.installation or ok
            self._answer(p.mode_reply(ok))
        else:  # partial scans (0x27) and the other modes are not modelled
            self._answer(p.mode_reply(False))

    def _send_scan(self, ack: bool = False) -> None:
        ranges_mm, intensity = self._scan_values()
        units = self.config.units
        if not self.config.intensity:
            intensity = np.zeros_like(intensity)
        telegram = p.encode_scan(ranges_mm, intensity, units)
        raw = p.encode_telegram(telegram)
        self.sent.append(p.decode_scan(telegram))
        self.scans_sent += 1
        if self.scan_filter is not None:
            raw = self.scan_filter(raw)
        self._write((bytes([p.ACK]) if ack else b"") + raw)

    def _scan_values(self) -> tuple[np.ndarray, np.ndarray]:
        angle_deg, res_centi = self.variant
        n = p.VARIANTS[self.variant]
        beams = np.radians(-angle_deg / 2 + np.arange(n) * res_centi / 100)
        if self.source is not None:
            scan = self.source.latest()
            if scan is not None and scan.ranges.size:
                i = np.rint((beams - scan.min_angle) / scan.resolution).astype(np.int64)
                i = np.clip(i, 0, scan.ranges.size - 1)
                mm = np.asarray(scan.ranges, dtype=np.float64)[i] * 1000.0
                bits = (np.clip(scan.intensity[i], 0, 7) if scan.intensity.size
                        else np.zeros(n, np.uint8))
                return mm, bits.astype(np.uint8)
            return np.full(n, p.RANGE_MASK, np.float64), np.zeros(n, np.uint8)
        mm = np.full(n, float(SYNTHETIC_RADIUS_MM))
        bits = np.zeros(n, np.uint8)
        half = SYNTHETIC_REFLECTOR_M / 2 / (SYNTHETIC_RADIUS_MM / 1000)
        centre = beams[(n // 2 + self.scans_sent) % n]  # starts straight ahead
        bits[np.abs(beams - centre) <= half] = 1
        return mm, bits
