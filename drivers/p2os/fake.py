"""A fake Pioneer 2 that speaks real P2OS bytes, for tests and hardware-free demos.

It answers the SYNC0/1/2 handshake with a configurable name/class/subclass, opens on OPEN,
then streams a standard SIP every ``sip_period_s`` (100 ms like P2OS) and obeys ENABLE, VEL,
RVEL, VEL2, STOP, SETO, PULSE and CLOSE with differential-drive kinematics and the robot's own
watchdog (it stops if no packet arrives for ``watchdog_s``, 2 s by default). Every command it
receives is kept in :attr:`~FakeP2osRobot.commands` (SETA, SETRA, SETV, SETRV too).

**Sensors it can be told.** The battery voltage (:meth:`~FakeP2osRobot.set_battery`, 12.1 V
at start), the bumper bits (:meth:`~FakeP2osRobot.set_bumpers`) and the sonar ranges
(:meth:`~FakeP2osRobot.set_sonar_ranges`, m, 5 m at start). After SONAR 1 each SIP carries
the next ``sonars_per_sip`` transducers' readings in firing order (as P2OS sends only the
sonars that fired since the last SIP); after SONAR 0, or before SONAR 1, none.

Transports — one at a time, chosen by a method before :meth:`FakeP2osRobot.start`:

* :meth:`~FakeP2osRobot.pty` opens a pseudo-terminal and returns the slave path for the
  driver (``/dev/pts/N``);
* :meth:`~FakeP2osRobot.serve_tcp` listens on 127.0.0.1 and returns the port (the driver
  opens ``socket://127.0.0.1:PORT``); after the client goes away it accepts the next one;
* :meth:`~FakeP2osRobot.attach` takes any pyserial-like object (``read``, ``write``; give it a
  short ``timeout``).

**The cable.** :meth:`~FakeP2osRobot.pull_cable` / :meth:`~FakeP2osRobot.plug_cable` stand
for the serial cable between host and robot on every transport: the link (pty, socket) stays
open, but every byte either way is lost (counted in ``lost_bytes``) — no command reaches the
robot, no SIP reaches the host. The robot carries on at its last velocity until its firmware
watchdog stops it (``watchdog_s`` after the last packet it received; ``watchdog_trips``), and
stays open (streaming SIPs into the void), so a driver that reconnects finds it open and
closes it first (p2os.md §3.5). A pty cannot be reopened on its path, so this, not closing
the pty, is the cable pull a driver on a pty can recover from; over TCP
:meth:`~FakeP2osRobot.drop_connection` closes the connection instead.

**Baud rate.** A pty moves bytes at any speed, so the fake *models* a UART that only
understands its configured ``baud``: before reading, it looks at the slave side's termios
speed (``termios.tcgetattr`` on the slave fd it keeps open). When that speed is not ``baud``
the bytes are dropped unanswered and no SIP is written, just as a robot at 9600 hears noise
from a host at 38400 and the host hears nothing it can parse. So a driver only finds this fake
by setting the slave to the right rate. ``baud=None`` (and every transport but the pty)
accepts any rate.

**A simulated body.** Given ``body`` (any :class:`hal.interfaces.Position2d`), the fake
forwards motor power and velocity to it and reports the body's odometry (relative to where it
was at start or at the last SETO) and stall in its SIPs, so sim → fake device → driver → HAL →
controller runs without the drivers importing the simulator.

    fake = FakeP2osRobot(baud=38400)
    path = fake.pty()
    with fake:                                 # start() … stop()
        ...  # P2osDriver(..., ConfigNode({"port": path}, ...), ...)
"""

from __future__ import annotations

import contextlib
import math
import os
import select
import socket
import termios
import threading
import time
import tty
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import structlog

from pshal.drivers.fakethread import FakeDeviceThread
from pshal.drivers.p2os import protocol as p
from pshal.drivers.p2os.kinematics import inverse
from pshal.drivers.p2os.params import ROBOT_PARAMS, RobotParams
from pshal.hal.geometry import Pose2d, normalize_angle
from pshal.hal.interfaces.position2d import Position2d

log = structlog.get_logger(__name__)

_POLL_S = 0.02

#: termios speed constants → bits per second.
_SPEEDS = {getattr(termios, f"B{b}"): b for b in (
    1200, 2400, 4800, 9600, 19200, 38400, 57600, 115200, 230400) if hasattr(termios, f"B{b}")}


class LinkClosed(Exception):
    """The other side went away."""


class _Link(Protocol):
    def read(self, timeout_s: float) -> bytes: ...
    def write(self, data: bytes) -> None: ...
    def baud(self) -> int | None: ...
    def close(self) -> None: ...


class _PtyLink:
    def __init__(self) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)  # no echo of our own SIPs before the driver opens the port
        self.path = os.ttyname(self.slave)

    def read(self, timeout_s: float) -> bytes:
        ready, _, _ = select.select([self.master], [], [], timeout_s)
        if not ready:
            return b""
        try:
            data = os.read(self.master, 4096)
        except OSError as exc:
            raise LinkClosed(str(exc)) from None
        if not data:
            raise LinkClosed("pty closed")
        return data

    def write(self, data: bytes) -> None:
        os.write(self.master, data)

    def baud(self) -> int | None:
        attrs = termios.tcgetattr(self.slave)
        return _SPEEDS.get(attrs[5])

    def close(self) -> None:
        for fd in (self.master, self.slave):
            with contextlib.suppress(OSError):
                os.close(fd)


class _SocketLink:
    def __init__(self, conn: socket.socket) -> None:
        self.conn = conn

    def read(self, timeout_s: float) -> bytes:
        ready, _, _ = select.select([self.conn], [], [], timeout_s)
        if not ready:
            return b""
        try:
            data = self.conn.recv(4096)
        except OSError as exc:
            raise LinkClosed(str(exc)) from None
        if not data:
            raise LinkClosed("peer closed the connection")
        return data

    def write(self, data: bytes) -> None:
        self.conn.sendall(data)

    def baud(self) -> int | None:
        return None

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self.conn.close()


class _SerialLink:
    def __init__(self, port: Any) -> None:
        self.port = port

    def read(self, timeout_s: float) -> bytes:
        data: bytes = self.port.read(max(1, getattr(self.port, "in_waiting", 0) or 1))
        return data

    def write(self, data: bytes) -> None:
        self.port.write(data)

    def baud(self) -> int | None:
        return None

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.port.close()


@dataclass(frozen=True, slots=True)
class ReceivedCommand:
    """A command the fake received: monotonic time (s), number, decoded argument."""

    t: float
    number: int
    arg: int | bytes | tuple[int, int] | None


class FakeP2osRobot(FakeDeviceThread):
    """A P2OS robot in a thread. All state readers are thread-safe snapshots."""

    thread_name = "fake-p2os"

    def __init__(self, *, name: str = "FakeBot", robot_class: str = "Pioneer",
                 subclass: str = "p2dx", baud: int | None = None, sip_period_s: float = 0.1,
                 watchdog_s: float = 2.0, body: Position2d | None = None,
                 params: RobotParams | None = None, sonars_per_sip: int = 4) -> None:
        self.robot_id = p.RobotId(name, robot_class, subclass)
        self.params = params or ROBOT_PARAMS.get(subclass.lower(), ROBOT_PARAMS["p2dx"])
        self.baud = baud
        self.sip_period_s = sip_period_s
        self.watchdog_s = watchdog_s
        self.body = body
        self._lock = threading.RLock()
        super().__init__()
        self._link: _Link | None = None
        self._server: socket.socket | None = None
        self._requests: deque[str] = deque()
        self._inject: deque[bytes] = deque()
        self._silent = False
        self._to_robot = True   # the host → robot wire carries bytes
        self._to_host = True    # the robot → host wire carries bytes
        self.lost_bytes = 0
        self._parser = p.PacketParser()
        # robot state
        self._stage = 0  # 0 closed, 1 after SYNC0, 2 after SYNC1, 3 after SYNC2
        self._open = False
        self._motors = False
        self._left = 0.0  # wheel speeds, mm/s
        self._right = 0.0
        self._x_mm = 0.0
        self._y_mm = 0.0
        self._yaw = 0.0
        self._stall = False
        self._battery_v = 12.1
        self._front_bumpers = 0   # bit i: front bumper i (bumper order) pressed
        self._rear_bumpers = 0
        self._sonar_on = False
        self._sonar_m = [5.0] * len(self.params.sonar_poses)
        self._next_sonar = 0
        self.sonars_per_sip = sonars_per_sip
        self._sip_pose = Pose2d()
        self._body_origin: Pose2d | None = None
        self._last_t = time.monotonic()
        self._last_packet_t = self._last_t
        self._commands: deque[ReceivedCommand] = deque(maxlen=4096)
        self.pulses = 0
        self.sips_sent = 0
        self.watchdog_trips = 0
        self.wrong_baud_bytes = 0
        self.bytes_received = 0
        self.connections = 0

    # -- transports --------------------------------------------------------------------------
    def pty(self) -> str:
        """Serve on a new pseudo-terminal; return the path the driver should open."""
        link = _PtyLink()
        self._set_link(link)
        return link.path

    def serve_tcp(self, port: int = 0, host: str = "127.0.0.1") -> int:
        """Listen on ``host:port`` (0 = any free port); return the port. Call again after
        :meth:`drop_connection` to come back on the same port."""
        server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        server.bind((host, port))
        server.listen(1)
        with self._lock:
            self._server = server
        bound: int = server.getsockname()[1]
        return bound

    def attach(self, port: Any) -> None:
        """Serve over a pyserial-like object (``read(n)`` with a short timeout, ``write``)."""
        self._set_link(_SerialLink(port))

    def _set_link(self, link: _Link) -> None:
        with self._lock:
            if self._link is not None:
                self._link.close()
            self._link = link
            self.connections += 1

    def drop_connection(self, timeout_s: float = 1.0) -> None:
        """Pull the cable: close the current link and stop listening; the robot itself keeps
        its state (and its watchdog stops it). Returns once done."""
        with self._lock:
            self._requests.append("drop")
        if self._thread is None or not self._thread.is_alive():
            self._service_requests()
            return
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self._lock:
                if "drop" not in self._requests:
                    return
            time.sleep(0.005)

    # -- lifecycle ---------------------------------------------------------------------------
    def start(self) -> FakeP2osRobot:
        if self._thread is not None:
            return self
        self._last_t = self._last_packet_t = time.monotonic()
        self._start_thread()
        return self

    def stop(self) -> None:
        self._stop_thread()
        with self._lock:
            if self._link is not None:
                self._link.close()
                self._link = None
            if self._server is not None:
                self._server.close()
                self._server = None

    # -- state readers -----------------------------------------------------------------------
    @property
    def pose(self) -> Pose2d:
        """The fake's odometric pose now (m, rad), in its odometry frame."""
        with self._lock:
            return self._odom_pose()

    @property
    def sip_pose(self) -> Pose2d:
        """The pose the last SIP reported (before encoder rounding)."""
        with self._lock:
            return self._sip_pose

    @property
    def wheel_speeds_mm_s(self) -> tuple[float, float]:
        """(left, right) commanded wheel speeds, mm/s."""
        with self._lock:
            return self._left, self._right

    @property
    def motors_enabled(self) -> bool:
        with self._lock:
            return self._motors

    @property
    def is_open(self) -> bool:
        with self._lock:
            return self._open

    @property
    def connected(self) -> bool:
        with self._lock:
            return self._link is not None

    @property
    def commands(self) -> tuple[ReceivedCommand, ...]:
        with self._lock:
            return tuple(self._commands)

    def inject(self, raw: bytes) -> None:
        """Write ``raw`` bytes as they are (garbage, a corrupted packet) before the next
        SIP — for fault tests."""
        with self._lock:
            self._inject.append(bytes(raw))

    def set_silent(self, silent: bool) -> None:
        """Stop (or resume) answering and sending SIPs while the link stays up: a robot
        that hangs or loses power behind a still-present USB adapter."""
        with self._lock:
            self._silent = silent

    def pull_cable(self, *, to_robot: bool = True, to_host: bool = True) -> None:
        """Unplug the serial cable: every byte either way is lost until :meth:`plug_cable`;
        the robot keeps its state (its watchdog stops the wheels). ``to_robot=False`` or
        ``to_host=False`` leaves that wire whole: a cable with one broken wire."""
        with self._lock:
            self._to_robot = not to_robot
            self._to_host = not to_host

    def plug_cable(self) -> None:
        """Plug the serial cable back in (both wires)."""
        with self._lock:
            self._to_robot = self._to_host = True
            self._parser.reset()

    @property
    def cable(self) -> bool:
        """The cable is plugged in, both wires whole (see :meth:`pull_cable`)."""
        with self._lock:
            return self._to_robot and self._to_host

    def set_stall(self, stalled: bool) -> None:
        """Report both wheels stalled (or not) in the SIPs."""
        with self._lock:
            self._stall = stalled

    def set_battery(self, volts: float) -> None:
        """Report ``volts`` in the SIPs (tenths of a volt on the wire, 0–25.5 V)."""
        if not 0.0 <= volts <= 25.5:
            raise ValueError(f"battery voltage must be 0..25.5 V; got {volts!r}")
        with self._lock:
            self._battery_v = volts

    def set_bumpers(self, front: tuple[bool, ...] = (), rear: tuple[bool, ...] = ()) -> None:
        """Press bumpers: ``front[i]``/``rear[i]`` for bumper i of each ring in the order
        the driver reports them (the ring's highest bit first on the wire)."""
        nf, nr = self.params.num_front_bumpers, self.params.num_rear_bumpers
        if len(front) > nf or len(rear) > nr:
            raise ValueError(f"this robot has {nf} front and {nr} rear bumpers")
        with self._lock:
            self._front_bumpers = sum(1 << (nf - 1 - i) for i, on in enumerate(front) if on)
            self._rear_bumpers = sum(1 << (nr - 1 - i) for i, on in enumerate(rear) if on)

    def set_sonar_ranges(self, ranges_m: Sequence[float]) -> None:
        """What each transducer will read (m), from the next firing on."""
        if len(ranges_m) != len(self._sonar_m):
            raise ValueError(f"this robot has {len(self._sonar_m)} sonars; got "
                             f"{len(ranges_m)} ranges")
        with self._lock:
            self._sonar_m = [float(r) for r in ranges_m]

    @property
    def sonar_on(self) -> bool:
        with self._lock:
            return self._sonar_on

    # -- the robot ---------------------------------------------------------------------------
    def _run(self) -> None:
        next_sip = time.monotonic() + self.sip_period_s
        while not self._stop.is_set():
            self._service_requests()
            with self._lock:
                link, server = self._link, self._server
            if link is None:
                if server is not None:
                    self._accept(server)
                else:
                    self._stop.wait(_POLL_S)
                self._advance(time.monotonic())
                continue
            wait = min(max(next_sip - time.monotonic(), 0.0), _POLL_S)
            try:
                data = link.read(wait)
                baud_ok = self.baud is None or link.baud() in (None, self.baud)
            except (LinkClosed, OSError) as exc:
                log.info("fake p2os link lost", reason=str(exc))
                self._lose_link(link)
                continue
            with self._lock:
                silent = self._silent
                to_robot, to_host = self._to_robot, self._to_host
                injected = list(self._inject) if to_host else []
                if to_host:
                    self._inject.clear()
            if data and not to_robot:
                self.lost_bytes += len(data)
                data = b""
            for raw in injected:
                try:
                    link.write(raw)
                except OSError:
                    self._lose_link(link)
            if data:
                self.bytes_received += len(data)
                if baud_ok and not silent:
                    for packet in self._parser.feed(data):
                        self._handle(packet, link)
                elif not baud_ok:
                    self.wrong_baud_bytes += len(data)
            now = time.monotonic()
            self._advance(now)
            if now >= next_sip:
                next_sip = max(next_sip + self.sip_period_s, now)
                with self._lock:
                    send = self._open and baud_ok and not self._silent
                if send:
                    self._send(link, self._make_sip())

    def _service_requests(self) -> None:
        with self._lock:
            while self._requests:
                request = self._requests[0]
                if request == "drop":
                    if self._link is not None:
                        self._link.close()
                        self._link = None
                    if self._server is not None:
                        self._server.close()
                        self._server = None
                self._requests.popleft()

    def _accept(self, server: socket.socket) -> None:
        try:
            ready, _, _ = select.select([server], [], [], _POLL_S)
            if ready:
                conn, _ = server.accept()
                conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                self._parser.reset()
                self._set_link(_SocketLink(conn))
        except (OSError, ValueError):  # the server was closed under us by drop_connection
            return

    def _lose_link(self, link: _Link) -> None:
        with self._lock:
            link.close()
            if self._link is link:
                self._link = None
            self._parser.reset()

    def _send(self, link: _Link, data: bytes) -> None:
        with self._lock:
            to_host = self._to_host
        if not to_host:  # the cable is pulled: into the void
            self.lost_bytes += len(data) + 5  # FA FB, count, checksum
            return
        try:
            link.write(p.encode_packet(data))
        except OSError as exc:
            self._lose_link(link)
            log.info("fake p2os write failed", reason=str(exc))

    def _handle(self, data: bytes, link: _Link) -> None:
        now = time.monotonic()
        try:
            cmd = p.decode_command(data)
        except p.ProtocolError:
            return
        reply: bytes | None = None
        with self._lock:
            self._last_packet_t = now
            self._commands.append(ReceivedCommand(now, cmd.number, cmd.arg))
            n = cmd.number
            if not self._open:
                if n == p.Command.SYNC0:
                    self._stage, reply = 1, bytes([0])
                elif n == p.Command.SYNC1 and self._stage == 3:
                    self._open = True
                elif n == p.Command.SYNC1 and self._stage >= 1:
                    self._stage, reply = 2, bytes([1])
                elif n == p.Command.SYNC2 and self._stage == 2:
                    self._stage, reply = 3, p.encode_sync2_reply(self.robot_id)
            elif n == p.Command.PULSE:
                self.pulses += 1
            elif n == p.Command.CLOSE:
                self._open, self._stage = False, 0
                self._sonar_on = False
                self._set_motors(False)
            elif n == p.Command.ENABLE:
                self._set_motors(cmd.arg == 1)
            elif n == p.Command.SETO:
                self._reset_odometry()
            elif n == p.Command.SONAR:
                self._sonar_on = cmd.arg == 1
            elif n == p.Command.STOP:
                self._set_wheels(0.0, 0.0)
            elif n == p.Command.VEL and isinstance(cmd.arg, int):
                w = (self._right - self._left) / 2.0
                self._set_wheels(cmd.arg - w, cmd.arg + w)
            elif n == p.Command.RVEL and isinstance(cmd.arg, int):
                v = (self._left + self._right) / 2.0
                w = math.radians(cmd.arg) / self.params.diff_conv
                self._set_wheels(v - w, v + w)
            elif n == p.Command.VEL2 and isinstance(cmd.arg, tuple):
                right, left = cmd.arg
                div = self.params.vel2_divisor
                self._set_wheels(left * div, right * div)
        if reply is not None:
            self._send(link, reply)

    def _set_motors(self, on: bool) -> None:
        self._motors = on
        if self.body is not None:
            self.body.set_motor_power(on)
        if not on:
            self._set_wheels(0.0, 0.0)

    def _set_wheels(self, left: float, right: float) -> None:
        if not self._motors and (left or right):
            return  # a robot with its motors off does not move
        self._advance(time.monotonic())
        limit = self.params.max_velocity_mm_s
        self._left = min(max(left, -limit), limit)
        self._right = min(max(right, -limit), limit)
        if self.body is not None:
            v = (self._left + self._right) / 2000.0
            w = (self._right - self._left) * self.params.diff_conv / 2.0
            self.body.set_cmd_vel(v, w)

    def _reset_odometry(self) -> None:
        self._x_mm = self._y_mm = self._yaw = 0.0
        if self.body is not None:
            sample = self.body.latest()
            self._body_origin = sample.pose if sample is not None else Pose2d()

    def _advance(self, now: float) -> None:
        """Integrate the wheels to ``now`` and run the watchdog."""
        with self._lock:
            if (self._left or self._right) and now - self._last_packet_t > self.watchdog_s:
                self.watchdog_trips += 1
                self._left = self._right = 0.0
                if self.body is not None:
                    self.body.set_cmd_vel(0.0, 0.0)
            dt = now - self._last_t
            self._last_t = now
            if self.body is not None or dt <= 0:
                return
            v = (self._left + self._right) / 2.0
            w = (self._right - self._left) * self.params.diff_conv / 2.0
            if abs(w) < 1e-9:
                self._x_mm += v * dt * math.cos(self._yaw)
                self._y_mm += v * dt * math.sin(self._yaw)
            else:  # exact arc
                r = v / w
                yaw1 = self._yaw + w * dt
                self._x_mm += r * (math.sin(yaw1) - math.sin(self._yaw))
                self._y_mm -= r * (math.cos(yaw1) - math.cos(self._yaw))
                self._yaw = yaw1
            self._yaw = normalize_angle(self._yaw)

    def _fire_sonars(self) -> tuple[tuple[int, int], ...]:
        """The next transducers' readings in raw units (the caller holds the lock)."""
        if not self._sonar_on or not self._sonar_m:
            return ()
        out = []
        for _ in range(min(self.sonars_per_sip, len(self._sonar_m))):
            i = self._next_sonar
            self._next_sonar = (i + 1) % len(self._sonar_m)
            raw = round(self._sonar_m[i] * 1000.0 / self.params.range_conv)
            out.append((i, min(max(raw, 0), 0xFFFF)))
        return tuple(out)

    def _odom_pose(self) -> Pose2d:
        if self.body is None:
            return Pose2d(self._x_mm / 1000.0, self._y_mm / 1000.0, self._yaw)
        sample = self.body.latest()
        pose = sample.pose if sample is not None else Pose2d()
        if self._body_origin is None:
            self._body_origin = pose
        return inverse(self._body_origin).compose(pose)

    def _make_sip(self) -> bytes:
        with self._lock:
            pose = self._odom_pose()
            self._sip_pose = pose
            left, right, stall = self._left, self._right, self._stall
            if self.body is not None:
                sample = self.body.latest()
                if sample is not None:
                    v = sample.velocity.vx * 1000.0
                    w = sample.velocity.va / self.params.diff_conv
                    left, right, stall = v - w, v + w, stall or sample.stall
            prm = self.params
            th = round(pose.yaw / prm.angle_conv)
            sip = p.Sip(
                status=p.SIP_MOVING if (left or right) else p.SIP_STOPPED,
                xpos=round(pose.x * 1000.0 / prm.dist_conv) & 0x7FFF,
                ypos=round(pose.y * 1000.0 / prm.dist_conv) & 0x7FFF,
                thpos=(th + 2048) % 4096 - 2048,
                lvel=round(left / prm.vel_conv),
                rvel=round(right / prm.vel_conv),
                battery=round(self._battery_v * 10),
                stall_lo=(1 if stall else 0) | self._rear_bumpers << 1,
                stall_hi=(1 if stall else 0) | self._front_bumpers << 1,
                sonars=self._fire_sonars(),
                flags=1 if self._motors else 0,
            )
            self.sips_sent += 1
        return p.encode_sip(sip)
