"""The SICK LMS200 driver: provides ``laser`` from an LMS200 on a serial port.

    laser:0: {driver: sicklms200, port: /dev/ttyS1, baud: 38400, resolution_deg: 0.5}

``configure`` follows Player's ``sicklms200`` start-up (sicklms200.md §4.6): find the speed the
LMS is at by trying each of ``connect_rates`` with a "stop streaming" request, switch it to
``baud``, read its type, enter installation mode, set the variant (``fov_deg`` /
``resolution_deg``) and the configuration (``units``, ``intensity``) when they differ.
``activate`` asks for continuous output and starts the reader thread, which decodes every 0xB0
scan into :class:`~hal.interfaces.laser.LaserData` stamped with the driver's clock.

If the link drops (the port fails, or no scan arrives for ``data_timeout_s``) the next
``check()`` raises :class:`~hal.errors.DisconnectedError` once, and the reader keeps trying to
reopen the port and run the start-up again every ``reconnect_s``; scans resume when the laser
is back. A laser has no motors: ``deactivate`` stops the stream.

**A transport that cannot change baud.** Over a raw TCP serial bridge (``socket://``, e.g.
ser2net) setting the port's baud does nothing: the bridge's serial side stays at the speed
the bridge was configured with. Switching the LMS to ``baud`` would then leave the laser at a
speed the bridge does not speak, and the laser unreachable. So over ``socket://`` the driver
never switches: it talks at ``baud`` only, which must be the bridge's (and the laser's), and
``configure`` refuses with a :class:`~hal.errors.ConfigError` naming the port and the baud a
robot file that leaves ``baud`` out (the default 38400 means "switch from 9600") or lists
other ``connect_rates``. Set the bridge's baud (ser2net's configuration) to the laser's and
give it as ``baud:`` (an LMS powers on at 9600), or use ``rfc2217://``, which changes the
bridge's baud as a local port does. A real serial port and ``rfc2217://`` switch as Player
does; other pyserial URLs (``loop://``, ``spy://``, ``hwgrep://``) are treated as serial
ports.

Options (all but ``port`` optional):

=================  ==========================  ====================================================
key                default                     meaning
=================  ==========================  ====================================================
port               —                           device or pyserial URL (``socket://host:4001``)
baud               38400                       transfer rate: 9600, 19200, 38400 or 500000
connect_rates      [9600, 38400, 500000]       speeds tried, in order, to find the LMS
fov_deg            180                         scan width, 180 or 100 (° )
resolution_deg     0.5                         0.25 (100° only), 0.5 or 1
units              mm                          mm (8 m max range) or cm (80 m)
intensity          true                        reflector bits as intensity
timeout_s          1.0                         wait for each reply
retries            3                           tries per request (Player's 3)
delay_s            0.0                         wait after opening (a Pioneer powers the laser:
                                               32–35 s)
settle_s           1.0                         wait after a baud change (Player: 1 s)
data_timeout_s     2.0                         no scan for this long while streaming = link down
reconnect_s        1.0                         pause between reconnection attempts
pose               [0, 0, 0]                   laser pose on the robot [x m, y m, yaw °]
=================  ==========================  ====================================================
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import select
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import serial

from pshal.drivers.link import LinkDevice, LinkDriver
from pshal.drivers.sicklms200 import protocol as p
from pshal.hal.clock import Clock
from pshal.hal.config import ConfigNode
from pshal.hal.errors import ConfigError, DeviceError, DeviceTimeout, DisconnectedError
from pshal.hal.geometry import Pose2d
from pshal.hal.hardware import driver_options
from pshal.hal.interfaces.laser import LaserData

OPTIONS: dict[str, Any] = {
    "port": None,
    "baud": 38400,
    "connect_rates": [9600, 38400, 500000],
    "fov_deg": 180,
    "resolution_deg": 0.5,
    "units": "mm",
    "intensity": True,
    "timeout_s": 1.0,
    "retries": 3,
    "delay_s": 0.0,
    "settle_s": 1.0,
    "data_timeout_s": 2.0,
    "reconnect_s": 1.0,
    "pose": [0.0, 0.0, 0.0],
}

_READ_CHUNK = 65536
_POLL_S = 0.1


@dataclass(frozen=True, slots=True)
class SickCounters:
    """A snapshot of what the driver has seen since it was made."""

    scans: int
    telegrams: int
    crc_errors: int
    garbage_bytes: int
    naks: int
    bad_scans: int
    disconnects: int
    reconnects: int
    reader_cpu_s: float


@dataclass(frozen=True, slots=True)
class SickSettings:
    port: str
    baud: int
    connect_rates: tuple[int, ...]
    fov_deg: int
    resolution_centideg: int
    units: p.Units
    intensity: bool
    timeout_s: float
    retries: int
    delay_s: float
    settle_s: float
    data_timeout_s: float
    reconnect_s: float
    pose: Pose2d

    @classmethod
    def from_options(cls, options: ConfigNode) -> SickSettings:
        driver_options(options, OPTIONS)
        port = options.string("port")
        bauds = sorted(p.BAUD_MODES)
        baud = options.integer("baud", OPTIONS["baud"])
        if baud not in p.BAUD_MODES:
            raise options.error(baud, f"one of {bauds}", "baud")
        rates: list[int] = []
        for node in options.sequence("connect_rates", OPTIONS["connect_rates"]):
            if not isinstance(node.value, int) or isinstance(node.value, bool) or (
                    node.value not in p.BAUD_MODES):
                raise node.error(node.value, f"one of {bauds}")
            rates.append(int(node.value))
        if not rates:
            raise options.error([], "at least one baud rate", "connect_rates")
        fov = options.integer("fov_deg", OPTIONS["fov_deg"])
        if fov not in (100, 180):
            raise options.error(fov, "180 or 100", "fov_deg")
        res_deg = options.number("resolution_deg", OPTIONS["resolution_deg"], positive=True)
        res = round(res_deg * 100)
        if (fov, res) not in p.VARIANTS or abs(res_deg * 100 - res) > 1e-6:
            allowed = ", ".join(str(r / 100) for a, r in p.VARIANTS if a == fov)
            raise options.error(res_deg, f"a resolution for a {fov}° scan: {allowed}",
                                "resolution_deg")
        units = options.string("units", OPTIONS["units"], choices=("mm", "cm"))
        x, y, yaw_deg = options.vector("pose", 3, OPTIONS["pose"], what="[x, y, yaw_deg]")
        return cls(
            port=port,
            baud=baud,
            connect_rates=tuple(rates),
            fov_deg=fov,
            resolution_centideg=res,
            units=p.Units.MM if units == "mm" else p.Units.CM,
            intensity=options.boolean("intensity", OPTIONS["intensity"]),
            timeout_s=options.number("timeout_s", OPTIONS["timeout_s"], positive=True),
            retries=options.integer("retries", OPTIONS["retries"], min=1),
            delay_s=options.number("delay_s", OPTIONS["delay_s"], min=0.0),
            settle_s=options.number("settle_s", OPTIONS["settle_s"], min=0.0),
            data_timeout_s=options.number("data_timeout_s", OPTIONS["data_timeout_s"],
                                          positive=True),
            reconnect_s=options.number("reconnect_s", OPTIONS["reconnect_s"], positive=True),
            pose=Pose2d(x, y, math.radians(yaw_deg)),
        )

    @property
    def beams(self) -> int:
        return p.VARIANTS[(self.fov_deg, self.resolution_centideg)]


def _is_rfc2217(port: str) -> bool:
    return port.partition("://")[0].lower() == "rfc2217"


def _fixed_baud(port: str) -> bool:
    """The transport cannot change its baud: a raw TCP bridge (``socket://``)."""
    scheme, sep, _ = port.partition("://")
    return bool(sep) and scheme.lower() == "socket"


def _fixed_baud_problem(options: ConfigNode, s: SickSettings) -> ConfigError | None:
    """What is wrong with a robot file that would switch the LMS over a fixed-baud bridge."""
    host = s.port.partition("://")[2]
    why = (f"a raw socket:// bridge cannot change its baud, so switching the LMS to {s.baud} "
           f"would leave the bridge at its own and the laser unreachable; set the bridge's "
           f"baud (ser2net) to the laser's and give it as baud:, or use rfc2217://{host}, "
           "which can change it")
    if not options.has("baud"):
        return options.error("<missing>", f"baud: the baud of the bridge at {s.port!r}: {why}",
                             "baud")
    rates = options.get("connect_rates", None)
    if rates is not None and list(s.connect_rates) != [s.baud]:
        return options.error(list(s.connect_rates), f"[{s.baud}] (only baud:) over the bridge "
                             f"at {s.port!r}: {why}", "connect_rates")
    return None


class SickLaser(LinkDevice):
    """The ``laser`` device: the newest scan, never blocking."""

    def __init__(self, driver: SickLms200Driver, address: str, pose: Pose2d) -> None:
        super().__init__(driver, address)
        self._pose = pose

    def latest(self) -> LaserData | None:
        data: LaserData | None = self._driver.sample(self.address)
        return data

    def pose(self) -> Pose2d:
        return self._pose


class SickLms200Driver(LinkDriver):
    """Player's ``sicklms200`` driver: an LMS200 on a serial port → ``laser``."""

    PROVIDES = ("laser",)
    NAME = "sicklms200"

    def __init__(self, addresses: Sequence[str] | str, options: ConfigNode,
                 devices: Mapping[str, Any], clock: Clock) -> None:
        self.settings = SickSettings.from_options(options)
        #: The transport keeps one baud (``socket://``): the LMS is never switched.
        self.fixed_baud = _fixed_baud(self.settings.port)
        self._fixed_baud_error = (_fixed_baud_problem(options, self.settings)
                                  if self.fixed_baud else None)
        if self.fixed_baud:
            self.settings = dataclasses.replace(self.settings,
                                                connect_rates=(self.settings.baud,))
        super().__init__(addresses, clock, reconnect_s=self.settings.reconnect_s)
        self.devices = {a: SickLaser(self, a, self.settings.pose) for a in self.addresses}
        self._log = self._log.bind(port=self.settings.port)
        self._parser = p.TelegramParser(replies=True)
        self._serial: Any = None
        self._fd: int | None = None
        self._active = False
        self._counts.update(scans=0, bad_scans=0)
        self._last_scan = 0.0
        #: Telegrams that arrived in the same read as a reply, for the reader to publish.
        self._pending: list[p.Telegram] = []
        #: The type string the LMS reported, e.g. ``"LMS200;30106"``.
        self.type_string = ""
        #: The speed the LMS was found at during the last start-up.
        self.found_baud: int | None = None
        self._left_at: int | None = None  # the speed the LMS was last switched to

    # -- the contract -----------------------------------------------------------------------
    @property
    def where(self) -> str:
        """The port (``/dev/ttyS1``, ``socket://host:port``) or ``host:port``."""
        return self.settings.port

    @property
    def counters(self) -> SickCounters:
        c, n = self._parser.counters, self._counts
        return SickCounters(
            scans=n["scans"], telegrams=c.telegrams, crc_errors=c.crc_errors,
            garbage_bytes=c.garbage_bytes, naks=c.naks, bad_scans=n["bad_scans"],
            disconnects=n["disconnects"], reconnects=n["reconnects"],
            reader_cpu_s=self._reader_cpu_s,
        )

    def configure(self) -> None:
        """Open the port and run the start-up up to (not including) streaming. A baud switch
        on a transport that cannot change baud is refused first (a ConfigError)."""
        if self._fixed_baud_error is not None:
            raise self._fixed_baud_error
        if not self.connected:
            self._connect(first=True)

    def activate(self) -> None:
        if self._active:
            return
        if not self.connected:
            self.configure()
        self._request(p.start_streaming(), p.Reply.MODE, "start continuous output")
        self._last_scan = time.monotonic()
        self._active = True
        self._start_reader()

    def deactivate(self) -> None:
        self._stop_reader(max(2.0, 3 * self.settings.timeout_s))
        if self._active and self.connected:
            try:
                # Every try the settings allow, as for any request: a reply lost in the
                # stream's bytes (or late on a loaded machine) is asked for again.
                self._request(p.stop_streaming(), p.Reply.MODE, "stop continuous output")
            except DeviceError as exc:  # the stream stops anyway when we close the port
                self._log.warning("could not stop the LMS stream", error=str(exc))
        self._active = False

    def close(self) -> None:
        self.deactivate()
        self._disconnect()

    # -- start-up (Player's MainSetup) ----------------------------------------------------
    def _open(self) -> None:
        s = self.settings
        try:
            # pyserial's rfc2217:// has no write timeout (it refuses to open with one)
            port = serial.serial_for_url(s.port, baudrate=s.connect_rates[0], timeout=0,
                                         write_timeout=None if _is_rfc2217(s.port)
                                         else max(1.0, s.timeout_s))
        except (serial.SerialException, OSError, ValueError) as exc:
            raise DisconnectedError(f"cannot open SICK LMS200 port {s.port!r}: {exc}") from None
        self._serial = port
        try:
            self._fd = port.fileno()
        except (AttributeError, NotImplementedError, serial.SerialException, OSError):
            self._fd = None  # e.g. loop:// or rfc2217://: poll instead of select
        self._parser.reset()

    def _close(self) -> None:
        port, self._serial, self._fd = self._serial, None, None
        if port is not None:
            with contextlib.suppress(Exception):
                port.close()

    def _handshake(self, first: bool) -> None:
        """Player's start-up; after a reconnect the stream is started again too."""
        if self.settings.delay_s:
            self._pause(self.settings.delay_s)
        self._startup()
        if not first:
            self._request(p.start_streaming(), p.Reply.MODE, "start continuous output")
            self._last_scan = time.monotonic()

    def _startup(self) -> None:
        s = self.settings
        # After a link drop the LMS is most likely still at the speed we left it at.
        rates = list(s.connect_rates)
        if self._left_at is not None:
            rates = [self._left_at, *(r for r in rates if r != self._left_at)]
        self.found_baud = None
        for rate in rates:
            self._set_baud(rate)
            answer = self._transact(p.stop_streaming(), p.Reply.MODE)
            if answer is not None:
                self.found_baud = rate
                break
        if self.found_baud is None:
            tried = ", ".join(str(r) for r in s.connect_rates)
            hint = (f"; over a socket:// bridge the bridge and the laser must both be at "
                    f"{s.baud} baud (an LMS powers on at 9600)" if self.fixed_baud else "")
            raise DeviceTimeout(
                f"SICK LMS200 on {s.port!r} did not answer at {tried} baud "
                f"({s.retries} × {s.timeout_s:g} s each); is it powered and connected?{hint}"
            )
        self._log.debug("lms found", baud=self.found_baud)
        self._left_at = self.found_baud
        if self.found_baud != s.baud:
            self._require(p.decode_mode_reply(
                self._request(p.set_baud(s.baud), p.Reply.MODE, f"switch to {s.baud} baud")),
                f"switch to {s.baud} baud")
            self._set_baud(s.baud)
            self._left_at = s.baud
            if s.settle_s:
                self._pause(s.settle_s)
        self.type_string = p.decode_type_reply(
            self._request(p.request_type(), p.Reply.TYPE, "get type"))
        password = b"SICK_" + self.type_string[:3].encode("ascii", "replace")
        self._require(p.decode_mode_reply(
            self._request(p.installation_mode(password.ljust(8, b"_")), p.Reply.MODE,
                          "enter installation mode")), "enter installation mode")
        status = p.decode_status_reply(self._request(p.request_status(), p.Reply.STATUS,
                                                     "get status"))
        wanted = (s.fov_deg, s.resolution_centideg)
        if (status.angle_deg, status.resolution_centideg) != wanted:
            self._require(p.decode_variant_reply(
                self._request(p.set_variant(*wanted), p.Reply.VARIANT, "set variant")),
                f"set variant {s.fov_deg}°/{s.resolution_centideg / 100}°")
        config = p.decode_config_reply(self._request(p.request_config(), p.Reply.GET_CONFIG,
                                                     "get configuration"))
        if config.units != s.units or config.intensity != s.intensity:
            patched = config.with_(units=s.units, intensity=s.intensity)
            self._require(p.decode_set_config_reply(
                self._request(p.write_config(patched), p.Reply.SET_CONFIG,
                              "write configuration")), "write configuration")

    def _require(self, ok: bool, what: str) -> None:
        if not ok:
            raise DeviceError(f"SICK LMS200 on {self.settings.port!r} refused to {what}")

    def _set_baud(self, rate: int) -> None:
        try:
            self._serial.baudrate = rate
        except (serial.SerialException, OSError, ValueError) as exc:
            raise DeviceError(f"cannot set {self.settings.port!r} to {rate} baud: {exc}"
                              ) from None
        self._parser.reset()

    def _request(self, telegram: p.Telegram, expect: int, what: str,
                 retries: int | None = None) -> p.Telegram:
        answer = self._transact(telegram, expect, retries)
        if answer is None:
            raise DeviceTimeout(
                f"SICK LMS200 on {self.settings.port!r} did not answer '{what}' "
                f"within {self.settings.timeout_s:g} s"
            )
        return answer

    def _transact(self, telegram: p.Telegram, expect: int, retries: int | None = None
                  ) -> p.Telegram | None:
        """Send ``telegram``; return the reply with code ``expect``, or None after
        ``retries`` timeouts. A NAK byte ends a try early; a 0x92 reply raises."""
        raw = p.encode_telegram(telegram)
        self._pending = []
        for _ in range(retries or self.settings.retries):
            with contextlib.suppress(serial.SerialException, OSError):
                self._serial.reset_input_buffer()
            self._parser.reset()
            self._write(raw)
            naks = self._parser.counters.naks
            deadline = time.monotonic() + self.settings.timeout_s
            while (left := deadline - time.monotonic()) > 0:
                got = self._parser.feed(self._read_some(min(left, _POLL_S)))
                for i, answer in enumerate(got):
                    if answer.command == expect:
                        self._pending = got[i + 1:]  # the first scans after "start streaming"
                        return answer
                    if answer.command == p.NOT_ACKNOWLEDGED:
                        raise DeviceError(
                            f"SICK LMS200 on {self.settings.port!r} rejected request "
                            f"0x{telegram.command:02X} (reply 0x92)"
                        )
                if self._parser.counters.naks != naks:
                    break  # the LMS saw a corrupted request: send it again
                if self._stop.is_set() and threading.get_ident() == self._reader_ident:
                    return None  # deactivating while the reader reconnects
        return None

    # -- I/O ------------------------------------------------------------------------------
    def _write(self, data: bytes) -> None:
        try:
            self._serial.write(data)
        except (serial.SerialException, OSError) as exc:
            raise DisconnectedError(f"writing to {self.settings.port!r} failed: {exc}"
                                    ) from None

    def _read_some(self, wait_s: float) -> bytes:
        """What has arrived, waiting up to ``wait_s`` for the first byte."""
        port = self._serial
        try:
            if self._fd is not None:
                ready, _, _ = select.select([self._fd], [], [], wait_s)
                return bytes(port.read(_READ_CHUNK)) if ready else b""
            data = bytes(port.read(port.in_waiting or 0))
            if not data:
                time.sleep(min(wait_s, 0.01))
            return data
        except (serial.SerialException, OSError, ValueError, TypeError) as exc:
            raise DisconnectedError(f"reading {self.settings.port!r} failed: {exc}") from None

    # -- the reader thread ----------------------------------------------------------------
    def _poll(self) -> None:
        data = self._read_some(_POLL_S)
        now = time.monotonic()
        telegrams, self._pending = self._pending + self._parser.feed(data), []
        for telegram in telegrams:
            if telegram.command == p.Reply.SCAN:
                self._publish_scan(telegram)
                self._last_scan = now
        if now - self._last_scan > self.settings.data_timeout_s:
            raise DisconnectedError(
                f"no scan from SICK LMS200 on {self.settings.port!r} for "
                f"{self.settings.data_timeout_s:g} s"
            )

    def _publish_scan(self, telegram: p.Telegram) -> None:
        s = self.settings
        try:
            scan = p.decode_scan(telegram)
        except p.ProtocolError as exc:
            self._counts["bad_scans"] += 1
            self._log.warning("bad scan", error=str(exc))
            return
        if scan.ranges_mm.size != s.beams:
            self._counts["bad_scans"] += 1
            self._log.warning("scan has the wrong number of values",
                              values=int(scan.ranges_mm.size), expected=s.beams)
            return
        half = math.radians(s.fov_deg / 2)
        self._counts["scans"] += 1
        scan_data = LaserData(
            timestamp=self._clock.now(),
            min_angle=-half,
            max_angle=half,
            resolution=math.radians(s.resolution_centideg / 100),
            max_range=s.units.max_range_m,
            ranges=scan.ranges_mm.astype(np.float32) / np.float32(1000.0),
            intensity=scan.intensity if s.intensity else np.zeros(0, np.uint8),
            id=self._counts["scans"],
        )
        for address in self.addresses:
            self._publish(address, scan_data)
