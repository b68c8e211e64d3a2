"""The ``player`` driver: a pshal robot's devices from a Player server over TCP.

    position2d:0:
      driver: player
      host: robot1.lab          # the Player server (Player on the robot, Stage, pshal serve)
      port: 6665
      provides: [laser:0, blobfinder:0, fiducial:0, comms:0]

One connection provides every listed address (the entry's key, then ``provides``). Each
address is subscribed at the same interface and index on the server (``index: N`` picks
index N of each instead: a server with every robot on one port, robot N at index N), except
``comms``, which travels as ``opaque`` (Player has no comms interface), and — with
``laser: ranger`` — ``laser``, read from a Stage 4 ``ranger`` (its GET_CONFIG gives the scan's
angles). Units stay SI; samples carry this computer's clock at their arrival.

**Modes.** ``mode: push`` (default): the server sends each sample as it is made. ``mode:
pull``: the reader asks for one frame (REQ DATA … SYNCH) ``rate_hz`` times a second, as
libplayerc ≥ 2.1 does.

**Faults** are the link base's (:mod:`drivers.link`): a connection that closes, a reply that
does not come within ``timeout_s`` or no data for ``data_timeout_s`` loses the link — every
device reads ``connected`` False, the next ``check()`` raises it once — and the reader
reconnects every ``reconnect_s`` (banner, data mode, subscriptions again). A velocity
command while the link is down goes nowhere; the server stops a robot whose client went away.
A device the server does not have (NACK to the subscription) is a
:class:`~hal.errors.ConfigError` at ``configure`` naming the robot file's key.

Options: host (localhost), port (6665), index (each address's own), mode (push | pull),
rate_hz (10, pull), laser (laser | ranger), timeout_s (2.0), data_timeout_s (2.0),
reconnect_s (1.0).
"""

from __future__ import annotations

import contextlib
import socket
import threading
import time
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from pshal.drivers.link import LinkDevice, LinkDriver, connect_tcp
from pshal.drivers.player import codec as c
from pshal.drivers.player import xdr
from pshal.hal.clock import Clock
from pshal.hal.config import ConfigNode
from pshal.hal.errors import DeviceError, DeviceTimeout, DisconnectedError
from pshal.hal.geometry import Pose2d, Size2d
from pshal.hal.hardware import driver_options
from pshal.hal.interfaces.comms import CommsMessage, check_send
from pshal.hal.interfaces.laser import LaserData
from pshal.hal.interfaces.position2d import (
    Position2dGeometry,
    check_cmd_vel,
    check_motor_power,
    check_pose,
)
from pshal.hal.robot import parse_address

OPTIONS: dict[str, Any] = {
    "host": "localhost",
    "port": xdr.DEFAULT_PORT,
    "index": None,
    "mode": "push",
    "rate_hz": 10.0,
    "laser": "laser",
    "timeout_s": 2.0,
    "data_timeout_s": 2.0,
    "reconnect_s": 1.0,
}

#: Messages a comms inbox keeps (the oldest dropped beyond).
INBOX_SIZE = 64

#: pshal interface → the Player interface it is read from.
REMOTE: dict[str, str] = {"position2d": "position2d", "laser": "laser", "sonar": "sonar",
                          "blobfinder": "blobfinder", "fiducial": "fiducial",
                          "bumper": "bumper", "power": "power", "comms": "opaque"}


@dataclass(frozen=True, slots=True)
class PlayerSettings:
    host: str
    port: int
    index: int | None
    pull: bool
    lockstep: bool
    rate_hz: float
    laser_from_ranger: bool
    timeout_s: float
    data_timeout_s: float
    reconnect_s: float
    source: str = ""

    @classmethod
    def from_options(cls, options: ConfigNode) -> PlayerSettings:
        driver_options(options, OPTIONS)
        index = options.get("index", None)
        mode = options.string("mode", OPTIONS["mode"], choices=("push", "pull", "lockstep"))
        return cls(
            host=options.string("host", OPTIONS["host"]),
            port=options.integer("port", OPTIONS["port"], min=1, max=65535),
            index=None if index is None else options.integer("index", 0, min=0, max=0xFFFF),
            pull=mode != "push",
            lockstep=mode == "lockstep",
            rate_hz=options.number("rate_hz", OPTIONS["rate_hz"], positive=True),
            laser_from_ranger=options.string("laser", OPTIONS["laser"],
                                             choices=("laser", "ranger")) == "ranger",
            timeout_s=options.number("timeout_s", OPTIONS["timeout_s"], positive=True),
            data_timeout_s=options.number("data_timeout_s", OPTIONS["data_timeout_s"],
                                          positive=True),
            reconnect_s=options.number("reconnect_s", OPTIONS["reconnect_s"], positive=True),
        )

    @property
    def where(self) -> str:
        return f"{self.host}:{self.port}"


class PlayerPosition2d(LinkDevice):
    """``position2d`` on a Player server: odometry, velocity commands, motor power, odometry
    set/reset (requests answered by the server), the geometry it gave at the subscription."""

    _driver: PlayerDriver

    def set_cmd_vel(self, vx: float, va: float, vy: float = 0.0) -> None:
        vx, va, vy = check_cmd_vel(vx, va, vy, where=self._where)
        self._driver.command(self.address, c.POSITION2D_CMD_VEL,
                             c.encode_cmd_vel(c.CmdVel(vx, vy, va, 1)))

    def set_motor_power(self, on: bool) -> None:
        state = check_motor_power(on, where=self._where)
        self._driver.request(self.address, c.POSITION2D_REQ_MOTOR_POWER,
                             c.encode_u32(1 if state else 0))

    def set_odometry(self, pose: Pose2d) -> None:
        self._driver.request(self.address, c.POSITION2D_REQ_SET_ODOM,
                             c.encode_pose2d(check_pose(pose, where=self._where)))

    def reset_odometry(self) -> None:
        self._driver.request(self.address, c.POSITION2D_REQ_RESET_ODOM, b"")

    def geometry(self) -> Position2dGeometry:
        g: Position2dGeometry = self._driver.geometry(self.address)
        return g

    @property
    def _where(self) -> str:
        return f"player {self._driver.settings.where} {self.address}"


class PlayerLaser(LinkDevice):
    _driver: PlayerDriver

    def pose(self) -> Pose2d:
        g: Position2dGeometry = self._driver.geometry(self.address)
        return g.pose


class PlayerSensor(LinkDevice):
    """sonar, bumper: the latest sample and the geometry the server gave."""

    _driver: PlayerDriver

    def geometry(self) -> Any:
        return self._driver.geometry(self.address)


class PlayerComms(LinkDevice):
    """``comms`` over ``opaque``: ``send`` is a CMD DATA, each DATA STATE a received
    message (Player carries no sender: ``sender`` -1, its pose unknown, the origin)."""

    _driver: PlayerDriver

    def __init__(self, driver: PlayerDriver, address: str) -> None:
        super().__init__(driver, address)
        self._inbox: deque[CommsMessage] = deque()
        self._lock = threading.Lock()
        self.dropped = 0

    @property
    def robot_id(self) -> int:
        return -1

    def send(self, payload: bytes) -> None:
        (data,) = check_send(payload, where=f"player {self._driver.settings.where} "
                                            f"{self.address}")
        self._driver.command(self.address, c.OPAQUE_CMD_DATA, c.encode_opaque(data))

    def receive(self) -> tuple[CommsMessage, ...]:
        with self._lock:
            out = tuple(self._inbox)
            self._inbox.clear()
        return out

    def deliver(self, message: CommsMessage) -> None:
        with self._lock:
            if len(self._inbox) >= INBOX_SIZE:
                self._inbox.popleft()
                self.dropped += 1
            self._inbox.append(message)


_DEVICE_CLASSES: dict[str, type[LinkDevice]] = {
    "position2d": PlayerPosition2d, "laser": PlayerLaser, "sonar": PlayerSensor,
    "bumper": PlayerSensor, "comms": PlayerComms,
}

_DECODERS = {
    (c.POSITION2D, c.POSITION2D_DATA_STATE): c.decode_position2d,
    (c.LASER, c.LASER_DATA_SCAN): c.decode_laser,
    (c.SONAR, c.SONAR_DATA_RANGES): c.decode_sonar,
    (c.BLOBFINDER, c.BLOBFINDER_DATA_BLOBS): c.decode_blobfinder,
    (c.FIDUCIAL, c.FIDUCIAL_DATA_SCAN): c.decode_fiducial,
    (c.BUMPER, c.BUMPER_DATA_STATE): c.decode_bumper,
    (c.POWER, c.POWER_DATA_STATE): c.decode_power,
}


class PlayerDriver(LinkDriver):
    """A Player server's devices as pshal devices; see the module docstring."""

    PROVIDES = ("position2d", "laser", "sonar", "blobfinder", "fiducial", "bumper", "power",
                "comms")
    NAME = "player"

    def __init__(self, addresses: Sequence[str] | str, options: ConfigNode,
                 devices: Mapping[str, Any], clock: Clock) -> None:
        self.settings = PlayerSettings.from_options(options)
        self._options = options
        super().__init__(addresses, clock, reconnect_s=self.settings.reconnect_s)
        self.devices = {a: _DEVICE_CLASSES.get(a.partition(":")[0], LinkDevice)(self, a)
                        for a in self.addresses}
        self._log = self._log.bind(player=self.settings.where)
        #: local address → (Player code, index) subscribed on the server.
        self.remote: dict[str, tuple[int, int]] = {}
        for address in self.addresses:
            interface, index = parse_address(address)
            name = REMOTE[interface]
            if interface == "laser" and self.settings.laser_from_ranger:
                name = "ranger"
            remote_index = index if self.settings.index is None else self.settings.index
            self.remote[address] = (c.INTERFACES[name], remote_index)
        self._local = {remote: address for address, remote in self.remote.items()}
        self._sock: socket.socket | None = None
        self._buf = bytearray()
        self._send_lock = threading.Lock()
        self._reply_lock = threading.Lock()          # one request in flight
        self._waiting: tuple[int, int, int] | None = None
        self._reply: xdr.Header | None = None
        self._reply_body = b""
        self._reply_ready = threading.Event()
        self._geometry: dict[str, Any] = {}
        self._ranger_config: c.RangerConfig | None = None
        self._pending_ranges: tuple[float, np.ndarray] | None = None
        self._last_data = 0.0
        self._next_pull = 0.0
        self._scan_id = 0
        self._counts.update(messages=0, bad_messages=0)
        self._frame = threading.Event()            # lockstep: the frame asked for is in
        self._asked_at: float | None = None

    @property
    def where(self) -> str:
        return self.settings.where

    # -- lifecycle --------------------------------------------------------------------------
    def configure(self) -> None:
        if not self.connected:
            self._connect(first=True)
        if self._thread is None:
            self._start_reader()

    def activate(self) -> None:
        if not self.connected and self._thread is None:
            self.configure()

    def deactivate(self) -> None:
        for address in self.addresses:
            if address.startswith("position2d") and self.connected:
                with contextlib.suppress(DeviceError):
                    self.devices[address].set_cmd_vel(0.0, 0.0)

    def close(self) -> None:
        self.deactivate()
        self._stop_reader(max(2.0, 2 * self.settings.timeout_s))
        self._disconnect()

    # -- the link ---------------------------------------------------------------------------
    def _open(self) -> None:
        s = self.settings
        sock = connect_tcp(s.host, s.port, s.timeout_s, "the Player server", s.where)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._sock = sock
        self._buf = bytearray()
        banner = self._recv_exactly(xdr.BANNER_SIZE, s.timeout_s)
        if not banner.startswith(b"Player v."):
            self._close()
            raise DisconnectedError(f"{s.where} is not a Player server (it said "
                                    f"{banner[:16]!r})")

    def _handshake(self, first: bool) -> None:
        s = self.settings
        mode = c.DATAMODE_PULL if s.pull else c.DATAMODE_PUSH
        self._transact(c.PLAYER, 0, c.PLAYER_REQ_DATAMODE, c.encode_u32(mode), "data mode")
        for address, (code, index) in self.remote.items():
            req = c.DeviceRequest(c.DevAddr(0, 0, code, index), c.OPEN_MODE)
            ok, _ = self._transact(c.PLAYER, 0, c.PLAYER_REQ_DEV, c.encode_device_req(req),
                                   f"subscribe {c.NAMES.get(code, code)}:{index}",
                                   nack_ok=True)
            if not ok:
                what = f"{c.NAMES.get(code, code)}:{index}"
                if first:
                    raise self._options.error(address, f"a device the Player server at "
                                              f"{s.where} has (it refused {what})")
                raise DisconnectedError(f"the Player server at {s.where} no longer has {what}")
        for address, (code, index) in self.remote.items():
            self._fetch_geometry(address, code, index)
        self._last_data = time.monotonic()
        self._next_pull = time.monotonic()

    def _fetch_geometry(self, address: str, code: int, index: int) -> None:
        if code == c.POSITION2D:
            _, body = self._transact(code, index, c.POSITION2D_REQ_GET_GEOM, b"", "geometry")
            self._geometry[address] = c.decode_geom(body)
        elif code == c.LASER:
            ok, body = self._transact(code, index, c.LASER_REQ_GET_GEOM, b"", "geometry",
                                      nack_ok=True)
            self._geometry[address] = c.decode_geom(body) if ok else Position2dGeometry(
                Pose2d(), Size2d(0.0, 0.0))
        elif code == c.RANGER:
            ok, body = self._transact(code, index, c.RANGER_REQ_GET_GEOM, b"", "geometry",
                                      nack_ok=True)
            self._geometry[address] = c.decode_ranger_geom(body) if ok else (
                Position2dGeometry(Pose2d(), Size2d(0.0, 0.0)))
            _, body = self._transact(code, index, c.RANGER_REQ_GET_CONFIG, b"", "config")
            self._ranger_config = c.decode_ranger_config(body)
        elif code == c.SONAR:
            _, body = self._transact(code, index, c.SONAR_REQ_GET_GEOM, b"", "geometry")
            self._geometry[address] = c.decode_sonar_geom(body)
        elif code == c.BUMPER:
            _, body = self._transact(code, index, c.BUMPER_REQ_GET_GEOM, b"", "geometry")
            self._geometry[address] = c.decode_bumper_geom(body)

    def _close(self) -> None:
        sock, self._sock = self._sock, None
        if sock is not None:
            with contextlib.suppress(OSError):
                sock.close()
        self._pending_ranges = None

    def _poll(self) -> None:
        s = self.settings
        if s.lockstep:
            # Frames come when asked for (request_frame); a frame asked for and not come
            # within data_timeout_s loses the link.
            self._read_one(min(s.data_timeout_s, 0.5))
            if (self._asked_at is not None
                    and time.monotonic() - self._asked_at > s.data_timeout_s):
                raise DeviceTimeout(f"the Player server at {s.where} sent no frame for "
                                    f"{s.data_timeout_s:g} s")
            return
        if s.pull:
            now = time.monotonic()
            if now < self._next_pull:
                self._stop.wait(self._next_pull - now)
                return
            self._next_pull = max(self._next_pull + 1.0 / s.rate_hz, now)
            self._send(xdr.Header(c.PLAYER, 0, xdr.REQ, c.PLAYER_REQ_DATA, time.time()), b"")
            while not self._stop.is_set():
                header, _ = self._read_one(s.data_timeout_s)
                if header.type == xdr.SYNCH:
                    return
        else:
            self._read_one(min(s.data_timeout_s, 0.5))
            if time.monotonic() - self._last_data > s.data_timeout_s:
                raise DeviceTimeout(f"no data from the Player server at {s.where} for "
                                    f"{s.data_timeout_s:g} s")

    # -- messages ---------------------------------------------------------------------------
    def _recv_exactly(self, n: int, timeout_s: float) -> bytes:
        """Bytes from the buffer and the socket until ``n`` are there."""
        sock = self._sock
        if sock is None:
            raise DisconnectedError(f"not connected to the Player server at "
                                    f"{self.settings.where}")
        deadline = time.monotonic() + timeout_s
        while len(self._buf) < n:
            left = deadline - time.monotonic()
            if left <= 0:
                raise DeviceTimeout(f"the Player server at {self.settings.where} sent "
                                    f"nothing for {timeout_s:g} s")
            sock.settimeout(left)
            try:
                chunk = sock.recv(65536)
            except TimeoutError:
                continue
            except OSError as exc:
                raise DisconnectedError(f"the Player server at {self.settings.where}: "
                                        f"{exc.strerror or exc}") from None
            if not chunk:
                raise DisconnectedError(f"the Player server at {self.settings.where} "
                                        "closed the connection")
            self._buf += chunk
        out = bytes(self._buf[:n])
        del self._buf[:n]
        return out

    def _read_one(self, timeout_s: float) -> tuple[xdr.Header, bytes]:
        """One message, dispatched: data published, a reply handed to its requester."""
        try:
            header = xdr.unpack_header(self._recv_exactly(xdr.HEADER_SIZE, timeout_s))
        except DeviceTimeout:
            if self.settings.pull and not self.settings.lockstep:
                raise
            return xdr.Header(0, 0, 0, 0), b""      # PUSH: quiet for a moment (the caller
            #                                         keeps its own deadlines)
        except xdr.XdrError as exc:
            raise DisconnectedError(f"the Player server at {self.settings.where} sent "
                                    f"garbage: {exc}") from None
        if header.size > xdr.MAX_XDR_MESSAGE_SIZE:
            raise DisconnectedError(f"the Player server at {self.settings.where} announced "
                                    f"a {header.size}-byte message")
        body = self._recv_exactly(header.size, self.settings.timeout_s)
        self._count("messages")
        self._dispatch(header, body)
        return header, body

    def _dispatch(self, header: xdr.Header, body: bytes) -> None:
        if header.type in (xdr.RESP_ACK, xdr.RESP_NACK):
            if self._waiting == (header.interf, header.index, header.subtype):
                self._reply, self._reply_body = header, body
                self._waiting = None
                self._reply_ready.set()
            return
        if header.type == xdr.SYNCH:
            self._asked_at = None
            self._frame.set()
            return
        if header.type != xdr.DATA:
            return
        address = self._local.get((header.interf, header.index))
        if address is None:
            return
        # Lockstep: the server's time (the world's) stamps the samples; else their arrival.
        now = header.timestamp if self.settings.lockstep else self._clock.now()
        self._last_data = time.monotonic()
        try:
            if header.interf == c.OPAQUE and header.subtype == c.OPAQUE_DATA_STATE:
                device = self.devices[address]
                assert isinstance(device, PlayerComms)
                device.deliver(CommsMessage(now, -1, Pose2d(), c.decode_opaque(body)))
            elif header.interf == c.RANGER:
                self._ranger_data(address, header, body, now)
            else:
                decode = _DECODERS.get((header.interf, header.subtype))
                if decode is not None:
                    self._publish(address, decode(body, now))
        except (xdr.XdrError, ValueError) as exc:
            self._count("bad_messages")
            self._log.warning("player data that does not decode", error=str(exc),
                              interf=header.interf, subtype=header.subtype)

    def _ranger_data(self, address: str, header: xdr.Header, body: bytes, now: float) -> None:
        """A Stage 4 ranger as a laser: the ranges, with the intensities of the same
        timestamp when they follow (else none)."""
        if header.subtype == c.RANGER_DATA_RANGE:
            if self._pending_ranges is not None:
                self._publish_ranger(address, self._pending_ranges[1], None, now)
            self._pending_ranges = (header.timestamp, c.decode_ranger_ranges(body))
        elif header.subtype == c.RANGER_DATA_INTNS and self._pending_ranges is not None:
            stamp, ranges = self._pending_ranges
            self._pending_ranges = None
            intensity = c.decode_ranger_intensities(body)
            self._publish_ranger(address, ranges,
                                 intensity if stamp == header.timestamp else None, now)

    def _publish_ranger(self, address: str, ranges: np.ndarray, intensity: np.ndarray | None,
                        now: float) -> None:
        cfg = self._ranger_config
        assert cfg is not None
        n = ranges.size
        inten = (np.clip(np.rint(intensity), 0, 255).astype(np.uint8)
                 if intensity is not None and intensity.size == n else np.zeros(0, np.uint8))
        self._scan_id += 1
        self._publish(address, LaserData(now, cfg.min_angle, cfg.max_angle, cfg.angular_res,
                                         cfg.max_range, ranges.astype(np.float32), inten,
                                         self._scan_id))

    def _send(self, header: xdr.Header, body: bytes) -> None:
        sock = self._sock
        if sock is None:
            raise DisconnectedError(f"not connected to the Player server at "
                                    f"{self.settings.where}")
        msg = xdr.message(header, body)
        with self._send_lock:
            try:
                sock.sendall(msg)
            except OSError as exc:
                raise DisconnectedError(f"the Player server at {self.settings.where}: "
                                        f"{exc.strerror or exc}") from None

    def _transact(self, interf: int, index: int, subtype: int, body: bytes, what: str, *,
                  nack_ok: bool = False) -> tuple[bool, bytes]:
        """A request and its reply read here (at configure, or in the reader thread):
        (ACK?, body); a NACK is a :class:`DeviceError` unless ``nack_ok``."""
        self._waiting = (interf, index, subtype)
        self._reply_ready.clear()
        self._send(xdr.Header(interf, index, xdr.REQ, subtype, time.time(),
                              robot=self.settings.port), body)
        deadline = time.monotonic() + self.settings.timeout_s
        while not self._reply_ready.is_set():
            left = deadline - time.monotonic()
            if left <= 0:
                self._waiting = None
                raise DeviceTimeout(f"the Player server at {self.settings.where} did not "
                                    f"answer {what} within {self.settings.timeout_s:g} s")
            self._read_one(left)
        assert self._reply is not None
        ok = self._reply.type == xdr.RESP_ACK
        if not ok and not nack_ok:
            raise DeviceError(f"the Player server at {self.settings.where} refused {what}")
        return ok, self._reply_body

    # -- lockstep -------------------------------------------------------------------------
    def request_frame(self) -> None:
        """Lockstep: ask for the next frame (REQ DATA). The commands sent before it are
        applied in the tick that makes it."""
        self._frame.clear()
        self._asked_at = time.monotonic()
        self._send(xdr.Header(c.PLAYER, 0, xdr.REQ, c.PLAYER_REQ_DATA, time.time(),
                              robot=self.settings.port), b"")

    def wait_frame(self) -> None:
        """Lockstep: wait until the frame asked for is in (its SYNCH), published."""
        if not self._frame.wait(self.settings.data_timeout_s):
            raise DeviceTimeout(f"the Player server at {self.settings.where} sent no frame "
                                f"within {self.settings.data_timeout_s:g} s")

    # -- for the devices --------------------------------------------------------------------
    def geometry(self, address: str) -> Any:
        try:
            return self._geometry[address]
        except KeyError:
            raise DeviceError(f"player {self.settings.where} {address}: no geometry yet "
                              "(not connected)") from None

    def command(self, address: str, subtype: int, body: bytes) -> None:
        """A CMD to the device behind ``address``; dropped while the link is down."""
        if not self._up:
            return
        code, index = self.remote[address]
        with contextlib.suppress(DisconnectedError):   # the reader notices the loss
            self._send(xdr.Header(code, index, xdr.CMD, subtype, time.time(),
                                  robot=self.settings.port), body)

    def request(self, address: str, subtype: int, body: bytes) -> bytes:
        """A REQ answered by the server; its reply's body (a NACK: :class:`DeviceError`)."""
        code, index = self.remote[address]
        what = f"request {subtype} of {address}"
        if self._thread is None or threading.get_ident() == self._reader_ident:
            return self._transact(code, index, subtype, body, what)[1]
        with self._reply_lock:
            if not self._up:
                raise DisconnectedError(f"player {self.settings.where} {address}: not "
                                        "connected")
            self._reply_ready.clear()
            self._waiting = (code, index, subtype)
            self._send(xdr.Header(code, index, xdr.REQ, subtype, time.time(),
                                  robot=self.settings.port), body)
            if not self._reply_ready.wait(self.settings.timeout_s):
                self._waiting = None
                raise DeviceTimeout(f"the Player server at {self.settings.where} did not "
                                    f"answer {what} within {self.settings.timeout_s:g} s")
            assert self._reply is not None
            if self._reply.type != xdr.RESP_ACK:
                raise DeviceError(f"the Player server at {self.settings.where} refused "
                                  f"{what}")
            return self._reply_body
