"""``p2os``: a Pioneer 2 (P2OS firmware) on a serial port, providing ``position2d``,
``sonar``, ``bumper`` and ``power`` from one link (Player's ``p2os``).

    position2d:0: {driver: p2os, port: /dev/ttyS0}
    position2d:0: {driver: p2os, port: "socket://bridge:8101", use_vel2: false}

Every SIP carries the odometry, the battery voltage, the bumper bits and the sonar readings
that are new since the last SIP; the driver publishes each address it provides from it:

* ``position2d`` — odometry pose, velocity, stall (:class:`P2osPosition2d`);
* ``sonar`` — one range (m) per transducer of the model's ring, each transducer's last
  reading kept (a SIP carries only the new ones), :data:`SONAR_MAX_RANGE_M` before the
  first; geometry: the model's sonar poses (ARIA's table in :mod:`~drivers.p2os.params`).
  The sonars are switched on (SONAR 1) only when the driver provides ``sonar``;
* ``bumper`` — the front bumpers then the rear (Player's order: within each ring the
  highest bit first); geometry: 5 straight front and 5 rear segments dividing the robot's
  width, on its front and rear faces (derived from the model's size, not from a table);
* ``power`` — the battery voltage (V).

Options (all but ``port`` optional):

=============== ===================================================================== ========
port            anything :func:`serial.serial_for_url` opens (``/dev/ttyS0``,
                ``socket://host:port``, ``rfc2217://…``, ``loop://``)                  required
baud            bits/s; default: try Player's order 9600, 38400, 19200, 115200, 57600
max_speed       m/s; commands beyond it are clamped                                    0.5
max_turn        rad/s; commands beyond it are clamped (Player: 100°/s)                  1.745
use_vel2        true: wheel speeds (VEL2, Player's default); false: VEL + RVEL          true
watchdog_s      no ``set_cmd_vel`` for this long → the driver commands zero velocity    0.5
robot_type      parameter set to use instead of the SYNC2 reply (``p2dx``, ``p2de``)
timeout_s       wait for each handshake reply, s (Player's cycle: 0.2 s)               0.3
sync_attempts   SYNC0 tries per baud rate                                              3
pulse_s         send PULSE when nothing was sent for this long (robot watchdog: 2 s)    0.5
sip_timeout_s   no SIP for this long while open → link lost (counted as a timeout)      1.0
reconnect_s     retry period after the link was lost                                   0.5
max_xaccel      m/s², ≥ 0: the robot's translational acceleration (SETA); 0: its own     0
max_xdecel      m/s², ≤ 0: its translational deceleration (SETA −); 0: its own           0
max_yawaccel    rad/s², ≥ 0: its rotational acceleration (SETRA); 0: its own             0
max_yawdecel    rad/s², ≤ 0: its rotational deceleration (SETRA −); 0: its own           0
top_xspeed      m/s: the robot's own top translational speed (SETV); default its FLASH
top_yawspeed    rad/s: its own top rotational speed (SETRV); default its FLASH
=============== ===================================================================== ========

The acceleration options have Player's names, units (SI) and meaning (0 leaves the robot's
FLASH value, as in Player); ``top_xspeed``/``top_yawspeed`` set the firmware's own limits,
which ``max_speed``/``max_turn`` (Player's ``max_xspeed``/``max_yawspeed``, clamping each
command here) do not. All are sent after the handshake, at start-up and after every reconnect
(the robot forgets them when it is closed).

Lifecycle: :meth:`P2osDriver.configure` opens the port, finds the baud rate, does the SYNC
handshake, OPEN, and sets the sonars (on only when ``sonar`` is provided), motors **off**,
odometry to zero and the speed settings; the link base's reader thread
(:mod:`drivers.link`) then parses SIPs into the devices' samples and sends the commands.
Built as ``P2osDriver(addresses, options, devices, clock)`` with the addresses of the robot
file's entry (its key, then ``provides``); ``devices`` maps each to its device (``device`` is
the primary address's, for the one-device contract).

**Motor power.** :meth:`~P2osDriver.activate` turns the motors **on** (the position2d
interface's default, the simulator's too), so a controller that never calls
``set_motor_power`` drives here as it does in simulation. ``set_motor_power(False)`` turns
them off (also when called before ``activate``: the controller's choice stands until it calls
``set_motor_power(True)``); a non-zero velocity commanded meanwhile is ignored by the robot
and logs one warning per powered-off period. :meth:`~P2osDriver.deactivate` stops the robot
and turns the motors off, :meth:`~P2osDriver.close` sends motors off, STOP and CLOSE, and a
reader thread that fails sends motors off and STOP before it closes the port.

If the link drops (the port raises or hits EOF, or SIPs stop) :meth:`check` raises
:class:`~hal.errors.DisconnectedError` once, samples stop updating, nothing is written until
the driver has reopened the port and redone the handshake (it restores the motor power the
controller asked for, with zero velocity; odometry continues where it stopped). Commands
given while disconnected are dropped.

**Two watchdogs.** With the link up, the driver's own ``watchdog_s`` (0.5 s) covers a
controller that stops calling: no ``set_cmd_vel`` for that long and the driver sends zero
velocity itself (counted in ``watchdog_stops``). With the link itself gone nothing the host
does reaches the robot: it keeps the last velocity it was given until **its firmware
watchdog** stops it — by default 2 s after the last packet it received (p2os.md §3.1). That
time is one of the robot's own FLASH parameters, set with its configuration tool; no P2OS
command sets it (p2os.md §3.4), so this driver cannot shorten it: if 2 s of coasting at
``max_speed`` (1 m at 0.5 m/s) is too far, lower it in the robot's FLASH. What the driver
does: it notices the loss within ``sip_timeout_s`` (1 s) of the last SIP; it sends zero
velocity and STOP before it closes the port (that reaches the robot when only the robot's
replies were lost, e.g. a broken receive line); and it logs a warning that the robot coasts
until its watchdog stops it, with the last velocity it was sent. Keep ``pulse_s`` (0.5 s)
well below the robot's watchdog: PULSE keeps the connection open while nothing else is sent;
it cannot keep a robot moving longer than ``watchdog_s``, after which the driver sends zero.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import serial

from pshal.drivers.link import LinkDevice, LinkDriver
from pshal.drivers.p2os import protocol as p
from pshal.drivers.p2os.kinematics import Odometry, speed_turn, vel2_wheels
from pshal.drivers.p2os.params import RobotParams, by_type, lookup
from pshal.hal.clock import Clock
from pshal.hal.config import ConfigNode
from pshal.hal.errors import DeviceError, DeviceTimeout, DisconnectedError
from pshal.hal.geometry import Pose2d, Size2d
from pshal.hal.hardware import driver_options
from pshal.hal.interfaces.bumper import BumperData, BumperDefinition, BumperGeometry
from pshal.hal.interfaces.position2d import (
    Position2dData,
    Position2dGeometry,
    check_cmd_vel,
    check_motor_power,
    check_pose,
)
from pshal.hal.interfaces.power import PowerData
from pshal.hal.interfaces.sonar import SonarData, SonarGeometry

#: The order in which Player's p2os tries baud rates (p2os.md §3.1).
BAUD_RATES: tuple[int, ...] = (9600, 38400, 19200, 115200, 57600)

OPTIONS: Mapping[str, str] = {
    "port": "serial port or URL",
    "baud": "bits/s",
    "max_speed": "m/s",
    "max_turn": "rad/s",
    "use_vel2": "bool",
    "watchdog_s": "s",
    "robot_type": "p2dx|p2de",
    "timeout_s": "s",
    "sync_attempts": "count",
    "pulse_s": "s",
    "sip_timeout_s": "s",
    "reconnect_s": "s",
    "max_xaccel": "m/s²",
    "max_xdecel": "m/s²",
    "max_yawaccel": "rad/s²",
    "max_yawdecel": "rad/s²",
    "top_xspeed": "m/s",
    "top_yawspeed": "rad/s",
}

#: What a sonar reads before its first echo (m): the Pioneer sonar's 5 m range.
SONAR_MAX_RANGE_M = 5.0

#: How long one port read may block (s): the latency of commands and of close().
_POLL_S = 0.02
#: Bytes held this long without the rest of their packet are a truncated packet.
_IDLE_FLUSH_S = 0.05
#: SIPs after a SETO before the robot's odometry surely reads zero: the first may have left
#: the robot before the SETO arrived. A set_odometry waits for them.
_SETO_SIPS = 2


@dataclass(frozen=True, slots=True)
class P2osCounters:
    """Error and traffic counters since the driver was built."""

    packets: int = 0
    sips: int = 0
    other_packets: int = 0
    bad_checksums: int = 0
    garbage_bytes: int = 0
    truncated: int = 0
    bad_length: int = 0
    bad_sips: int = 0
    timeouts: int = 0
    disconnects: int = 0
    reconnects: int = 0
    failed_reconnects: int = 0
    watchdog_stops: int = 0
    dropped_commands: int = 0
    bytes_sent: int = 0
    bytes_received: int = 0


class _LinkDown(DisconnectedError):
    """The port failed; the reader thread turns this into a disconnect."""


@dataclass(slots=True)
class _Commands:
    """What the controller asked for, handed from its thread to the reader thread."""

    speed_turn: tuple[int, int] = (0, 0)
    seq: int = 0
    sent_seq: int = 0
    last_cmd_t: float = 0.0
    moving: bool = False
    motor_wanted: bool = False          # what the robot should have now
    motor_sent: bool | None = None
    power_on: bool = True               # the controller's choice (set_motor_power); default on
    #: a non-zero velocity went to motors turned off, and that was logged (until back on)
    warned_unpowered: bool = False
    reset_odometry: bool = False
    stop_now: bool = False
    done: threading.Condition = field(default_factory=threading.Condition)


class P2osPosition2d(LinkDevice):
    """The ``position2d`` device a :class:`P2osDriver` provides."""

    _driver: P2osDriver

    def latest(self) -> Position2dData | None:
        return self._driver.latest()

    def set_cmd_vel(self, vx: float, va: float, vy: float = 0.0) -> None:
        self._driver.set_cmd_vel(vx, va, vy)

    def set_motor_power(self, on: bool) -> None:
        self._driver.set_motor_power(on)

    def set_odometry(self, pose: Pose2d) -> None:
        self._driver.set_odometry(pose)

    def reset_odometry(self) -> None:
        """SETO on the robot and zero here (Player's RESET_ODOM)."""
        self._driver.reset_odometry()

    def geometry(self) -> Position2dGeometry:
        return self._driver.geometry()

    @property
    def counters(self) -> P2osCounters:
        return self._driver.counters


class P2osSonar(LinkDevice):
    """The ``sonar`` device: the ring's ranges (m), each transducer's last reading."""

    _driver: P2osDriver

    def latest(self) -> SonarData | None:
        data: SonarData | None = self._driver.sample(self.address)
        return data

    def geometry(self) -> SonarGeometry:
        return sonar_geometry(self._driver.model())


class P2osBumper(LinkDevice):
    """The ``bumper`` device: front bumpers then rear, ``True`` while pressed."""

    _driver: P2osDriver

    def latest(self) -> BumperData | None:
        data: BumperData | None = self._driver.sample(self.address)
        return data

    def geometry(self) -> BumperGeometry:
        return bumper_geometry(self._driver.model())


class P2osPower(LinkDevice):
    """The ``power`` device: the battery voltage of every SIP."""

    def latest(self) -> PowerData | None:
        data: PowerData | None = self._driver.sample(self.address)
        return data


def sonar_geometry(params: RobotParams) -> SonarGeometry:
    """Each transducer's pose (m, rad) from the model's table (mm, deg)."""
    return SonarGeometry(tuple(Pose2d(s.x_mm / 1000.0, s.y_mm / 1000.0,
                                      math.radians(s.theta_deg)) for s in params.sonar_poses))


def bumper_geometry(params: RobotParams) -> BumperGeometry:
    """The front ring's segments on the front face (x = RobotLengthFront), left (+y) to
    right, facing forward; the rear ring's on the rear face, right to left as seen from
    behind, facing back: each ring divides the robot's width into equal straight segments."""
    width = params.robot_width_mm / 1000.0
    out: list[BumperDefinition] = []
    for count, x, yaw, side in (
            (params.num_front_bumpers, params.robot_length_front_mm / 1000.0, 0.0, 1.0),
            (params.num_rear_bumpers, -params.robot_length_rear_mm / 1000.0, math.pi, -1.0)):
        length = width / count if count else 0.0
        for i in range(count):
            y = side * (width / 2 - length * (i + 0.5))
            out.append(BumperDefinition(Pose2d(x, y, yaw), length))
    return BumperGeometry(tuple(out))


def bumper_bits(sip: p.Sip, params: RobotParams) -> tuple[bool, ...]:
    """Front bumpers then rear from the stall/bump bytes (bit 0 is the wheel stall), each
    ring highest bit first (p2os.md §3.7, Player's order)."""
    front, rear = sip.stall_hi >> 1, sip.stall_lo >> 1
    nf, nr = params.num_front_bumpers, params.num_rear_bumpers
    return (tuple(bool(front >> (nf - 1 - i) & 1) for i in range(nf))
            + tuple(bool(rear >> (nr - 1 - i) & 1) for i in range(nr)))


class P2osDriver(LinkDriver):
    """Pioneer 2 over P2OS; see the module docstring for options and behaviour."""

    PROVIDES = ("position2d", "sonar", "bumper", "power")
    NAME = "p2os"

    def __init__(self, addresses: Sequence[str] | str, options: ConfigNode,
                 devices: Mapping[str, Any], clock: Clock) -> None:
        driver_options(options, OPTIONS)
        super().__init__(addresses, clock,
                         reconnect_s=options.number("reconnect_s", 0.5, positive=True))
        self.clock = clock
        self.port = options.string("port")
        if options.has("baud"):
            baud = options.integer("baud")
            if baud not in BAUD_RATES:
                raise options.error(baud, "one of " + ", ".join(map(str, BAUD_RATES)), "baud")
            self._bauds: Sequence[int] = (baud,)
        else:
            self._bauds = BAUD_RATES
        self.max_speed_m_s = options.number("max_speed", 0.5, positive=True)
        self.max_turn_rad_s = options.number("max_turn", math.radians(100.0), positive=True)
        self.use_vel2 = options.boolean("use_vel2", True)
        self.watchdog_s = options.number("watchdog_s", 0.5, positive=True)
        self._robot_type = options.string("robot_type", "") or None
        if self._robot_type is not None:
            try:
                by_type(self._robot_type)
            except DeviceError:
                raise options.error(self._robot_type, "p2dx or p2de", "robot_type") from None
        self.timeout_s = options.number("timeout_s", 0.3, positive=True)
        self.sync_attempts = options.integer("sync_attempts", 3, min=1)
        self.pulse_s = options.number("pulse_s", 0.5, positive=True)
        self.sip_timeout_s = options.number("sip_timeout_s", 1.0, positive=True)
        self._settings = _settings_packets(options)

        kinds = {"position2d": P2osPosition2d, "sonar": P2osSonar, "bumper": P2osBumper,
                 "power": P2osPower}
        self.devices = {a: kinds[a.partition(":")[0]](self, a) for a in self.addresses}
        by_interface = {a.partition(":")[0]: a for a in reversed(self.addresses)}
        self._position_address = by_interface.get("position2d", "position2d:0")
        self._sonar_address = by_interface.get("sonar")
        self._bumper_address = by_interface.get("bumper")
        self._power_address = by_interface.get("power")
        self._sonar_ranges: np.ndarray[Any, np.dtype[np.float32]] | None = None
        self.params: RobotParams | None = None
        self.robot_id: p.RobotId | None = None
        self.baud: int | None = None
        self._ser: Any = None
        self._try_bauds: list[int] = list(self._bauds)
        self._parser = p.PacketParser()
        self._rx: deque[bytes] = deque()
        self._odometry: Odometry | None = None
        self._odom_lock = threading.Lock()
        self._sips_since_seto = 0
        self._pending_pose: Pose2d | None = None   # a set_odometry waiting for a SETO
        self._cmd = _Commands()
        self._counts.update(dict.fromkeys(
            ("sips", "other_packets", "bad_sips", "timeouts", "watchdog_stops",
             "dropped_commands", "bytes_sent", "bytes_received"), 0))
        self._last_tx = 0.0
        self._last_rx = 0.0
        self._last_sip = 0.0
        self._log = self._log.bind(port=self.port)
        self._where = f"{self.address} ({self.port}):"

    # -- lifecycle ---------------------------------------------------------------------------
    def configure(self) -> None:
        """Open the port, find the robot, start the reader thread. Raises
        :class:`DeviceTimeout` naming the port if nothing answers."""
        if self._thread is not None:
            return
        self._stop.clear()
        self._connect(first=True)
        self._start_reader()

    def activate(self) -> None:
        """Motors on, unless the controller turned them off (SIPs already stream); waits
        (≤ 1 s) until sent and until a pending ``set_odometry`` shows in the samples, so the
        controller's first step finds the motors on and the pose it was given."""
        cmd = self._cmd
        with cmd.done:
            cmd.motor_wanted = cmd.power_on
        self._wait_sent(lambda: cmd.motor_sent is not cmd.motor_wanted
                        or self._pending_pose is not None)

    def deactivate(self) -> None:
        """Zero velocity and motors off; waits (≤ 1 s) until sent. Safe to repeat."""
        cmd = self._cmd
        with cmd.done:
            cmd.speed_turn = (0, 0)
            cmd.seq += 1
            cmd.motor_wanted = False
            cmd.stop_now = True
        self._wait_sent(lambda: cmd.stop_now or cmd.motor_sent is not False)

    def _wait_sent(self, pending: Callable[[], bool], timeout_s: float = 1.0) -> None:
        """Wait while the reader thread runs, the link is up and ``pending()`` (read under
        the command lock) holds, at most ``timeout_s``."""
        if self._thread is None or not self._thread.is_alive():
            return
        deadline = time.monotonic() + timeout_s
        cmd = self._cmd
        with cmd.done:
            while self._up and pending() and time.monotonic() < deadline:
                cmd.done.wait(0.05)

    def close(self) -> None:
        """Stop the reader thread, send STOP and CLOSE, close the port."""
        self._stop_reader(5.0)
        with self._cmd.done:  # a driver configured again starts from the default
            self._cmd.motor_wanted = self._cmd.warned_unpowered = False
            self._cmd.power_on = True
        if self._ser is not None and self._up:
            with contextlib.suppress(_LinkDown):
                self._write(p.enable(False) + p.stop() + p.close())
        self._disconnect()

    # -- state -------------------------------------------------------------------------------
    @property
    def where(self) -> str:
        """The port (``/dev/ttyS0``, ``socket://host:port``)."""
        return self.port

    @property
    def counters(self) -> P2osCounters:
        s = self._parser.stats
        return P2osCounters(packets=s.packets, bad_checksums=s.bad_checksums,
                            garbage_bytes=s.garbage_bytes, truncated=s.truncated,
                            bad_length=s.bad_length, **self._counts)

    def latest(self) -> Position2dData | None:
        data: Position2dData | None = self._samples.get(self._position_address)
        return data

    def model(self) -> RobotParams:
        """The robot's parameters: from its SYNC2 reply once connected, else ``robot_type``
        (p2dx by default)."""
        return self.params or by_type(self._robot_type or "p2dx")

    def geometry(self) -> Position2dGeometry:
        prm = self.model()
        return Position2dGeometry(Pose2d(-0.1, 0.0, 0.0),
                                  Size2d(prm.robot_length_mm / 1000.0,
                                         prm.robot_width_mm / 1000.0))

    # -- commands (controller's thread) ------------------------------------------------------
    def set_cmd_vel(self, vx: float, va: float, vy: float = 0.0) -> None:
        vx, va, vy = check_cmd_vel(vx, va, vy, where=self._where)
        command = speed_turn(vx, va, max_speed_m_s=self.max_speed_m_s,
                             max_turn_rad_s=self.max_turn_rad_s)
        cmd = self._cmd
        if command != (0, 0) and not cmd.power_on and not cmd.warned_unpowered:
            with cmd.done:
                warn = not cmd.power_on and not cmd.warned_unpowered
                cmd.warned_unpowered = True
            if warn:
                self._log.warning("velocity commanded while the motors are off; the robot "
                                  "will not move until set_motor_power(True)",
                                  vx=float(vx), va=float(va))
        if not self._up:
            self._counts["dropped_commands"] += 1
            return
        with cmd.done:
            cmd.speed_turn = command
            cmd.seq += 1
            cmd.last_cmd_t = time.monotonic()

    def set_motor_power(self, on: bool) -> None:
        """Motors on or off now; :meth:`activate` keeps this choice (the default is on)."""
        on = check_motor_power(on, where=self._where)
        cmd = self._cmd
        with cmd.done:
            cmd.power_on = cmd.motor_wanted = bool(on)
            if on:
                cmd.warned_unpowered = False
            else:
                cmd.speed_turn = (0, 0)
                cmd.seq += 1

    def set_odometry(self, pose: Pose2d) -> None:
        """The current pose reads as ``pose`` from now on (a local offset; Player's SET_ODOM).
        Before ``configure``, or just after a SETO, it is applied once the robot's own
        odometry reads zero (a few SIPs)."""
        pose = check_pose(pose, where=self._where)
        with self._odom_lock:
            if self._odometry is None or self._sips_since_seto < _SETO_SIPS:
                self._pending_pose = pose
            else:
                self._odometry.set_pose(pose)

    def reset_odometry(self) -> None:
        """SETO: the robot zeroes its odometry and any local offset is dropped; samples read
        zero from the first SIP the robot sends after receiving it (≤ one cycle)."""
        with self._cmd.done:
            self._cmd.reset_odometry = True
        with self._odom_lock:
            self._sips_since_seto = 0
            self._pending_pose = None
            if self._odometry is not None:
                self._odometry.clear_offset()

    # -- connection --------------------------------------------------------------------------
    def _open(self) -> None:
        bauds = list(self._bauds)
        if self.baud in bauds:  # the rate that worked last time goes first
            bauds.remove(self.baud)
            bauds.insert(0, self.baud)
        self._try_bauds = bauds
        try:
            # pyserial's rfc2217:// has no write timeout (it refuses to open with one)
            rfc2217 = self.port.partition("://")[0].lower() == "rfc2217"
            self._ser = serial.serial_for_url(self.port, baudrate=bauds[0], timeout=_POLL_S,
                                              write_timeout=None if rfc2217 else 1.0)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise DeviceError(f"{self.port}: cannot open port: {exc}") from None

    def _close(self) -> None:
        ser, self._ser = self._ser, None
        if ser is not None:
            with contextlib.suppress(serial.SerialException, OSError):
                ser.close()

    def _handshake(self, first: bool) -> None:
        """Find the baud rate and handshake; leave the robot open and streaming."""
        bauds = self._try_bauds
        try:
            robot = None
            for baud in bauds:
                if self._stop.is_set():
                    break
                try:
                    self._ser.baudrate = baud
                except (serial.SerialException, OSError, ValueError) as exc:
                    raise DeviceError(f"{self.port}: cannot set {baud} baud: {exc}") from None
                robot = self._sync()
                if robot is not None:
                    self.baud = baud
                    break
            if robot is None:
                self._counts["timeouts"] += 1
                raise DeviceTimeout(
                    f"{self.port}: no P2OS robot answered SYNC0 at "
                    f"{', '.join(map(str, bauds))} baud ({self.sync_attempts} tries of "
                    f"{self.timeout_s:g} s each)")
            self._start_session(robot, first)
        except _LinkDown as exc:
            raise DeviceError(f"{self.port}: {exc} during the handshake") from None

    def _sync(self) -> p.RobotId | None:
        """SYNC0/1/2 at the current baud; the robot's id strings, or None on no answer."""
        ser = self._ser
        ser.reset_input_buffer()
        self._parser.reset()
        self._rx.clear()
        stage, failures, closes = 0, 0, 0
        while failures < self.sync_attempts and not self._stop.is_set():
            self._write(p.command(stage))
            deadline = time.monotonic() + self.timeout_s
            while True:
                data = self._read_packet(deadline)
                if data is None:
                    failures += 1
                    break
                kind = data[0]
                if kind == stage:
                    if stage == p.Command.SYNC2:
                        return p.decode_sync2_reply(data)
                    stage += 1
                    break
                if kind in (0, 1, 2):
                    continue  # a late echo of an earlier try
                # The robot is still open from an earlier session (it streams SIPs): close it
                # and start again, as Player does.
                if closes >= 2:
                    failures += 1
                    break
                closes += 1
                self._write(p.close())
                time.sleep(min(self.timeout_s, 0.1))
                ser.reset_input_buffer()
                self._parser.reset()
                self._rx.clear()
                stage = 0
                break
        return None

    def _start_session(self, robot: p.RobotId, first: bool) -> None:
        if self._robot_type is not None:
            params = by_type(self._robot_type)
        else:
            params = lookup(robot.robot_class, robot.subclass)
        self.robot_id, self.params = robot, params
        self._write(p.open_() + p.pulse())
        deadline = time.monotonic() + max(5 * self.timeout_s, 0.5)
        sip = None
        while sip is None:
            data = self._read_packet(deadline)
            if data is None:
                self._counts["timeouts"] += 1
                raise DeviceTimeout(
                    f"{self.port}: robot {robot.name!r} answered the handshake but sent no "
                    f"SIP after OPEN within {max(5 * self.timeout_s, 0.5):g} s")
            if data[0] in p.SIP_TYPES:
                sip = data
        with self._cmd.done:
            motors = self._cmd.motor_wanted if not first else False
            self._cmd.motor_sent = motors
            self._cmd.sent_seq = self._cmd.seq
            self._cmd.moving = False
        setup = p.sonar(self._sonar_address is not None) + p.enable(motors)
        if first:
            setup += p.seto()
        self._write(setup + self._settings)
        with self._odom_lock:
            if first:
                self._sips_since_seto = 0
            if self._odometry is None or self._odometry.params != params:
                self._odometry = Odometry(params)
            else:
                self._odometry.rebase()
        if self._sonar_ranges is None or self._sonar_ranges.size != len(params.sonar_poses):
            self._sonar_ranges = np.full(len(params.sonar_poses), SONAR_MAX_RANGE_M, np.float32)
        now = time.monotonic()
        self._last_sip = self._last_rx = now
        self._log.info("p2os connected", baud=self.baud, name=robot.name,
                       robot_class=robot.robot_class, subclass=robot.subclass)

    # -- I/O ---------------------------------------------------------------------------------
    def _write(self, data: bytes) -> None:
        try:
            self._ser.write(data)
        except (serial.SerialException, OSError) as exc:
            raise _LinkDown(str(exc) or f"write failed: {type(exc).__name__}") from None
        self._counts["bytes_sent"] += len(data)
        self._last_tx = time.monotonic()

    def _read_chunk(self) -> bytes:
        ser = self._ser
        try:
            chunk: bytes = ser.read(ser.in_waiting or 1)
        except (serial.SerialException, OSError) as exc:
            raise _LinkDown(str(exc) or f"read failed: {type(exc).__name__}") from None
        if chunk:
            self._counts["bytes_received"] += len(chunk)
            self._last_rx = time.monotonic()
        return chunk

    def _read_packet(self, deadline: float) -> bytes | None:
        """The next valid packet, or None at ``deadline`` (handshake only)."""
        while not self._rx:
            if time.monotonic() >= deadline or self._stop.is_set():
                return None
            chunk = self._read_chunk()
            self._rx.extend(self._parser.feed(chunk) if chunk else self._parser.flush())
        return self._rx.popleft()

    # -- the reader thread's template methods -----------------------------------------------
    def _lost_error(self, exc: DeviceError) -> DisconnectedError:
        return DisconnectedError(f"{self.port}: link to the robot lost ({exc}); reconnecting")

    def _on_losing_link(self, exc: DeviceError) -> None:
        with self._cmd.done:
            speed, turn = self._cmd.speed_turn
            moving = self._cmd.moving
            motors = bool(self._cmd.motor_sent)
        since = time.monotonic() - self._last_tx
        if moving and motors:
            self._log.warning(
                "p2os link lost while the robot moves: nothing may reach it, it coasts at its "
                "last velocity until its firmware watchdog stops it (2 s after the last "
                "packet it received, by default; set in its FLASH, not by the host)",
                speed_mm_s=speed, turn_deg_s=turn, since_last_sent_s=round(since, 2))
        else:
            self._log.warning(
                "p2os link lost: nothing may reach the robot until it is back; a robot that "
                "moves coasts until its firmware watchdog stops it (2 s by default)",
                motors=motors)
        if self._ser is not None:
            with contextlib.suppress(_LinkDown):  # the line may be dead both ways: try
                self._write(self._velocity_packets(0, 0) + p.stop())

    def _on_link_lost(self) -> None:
        with self._cmd.done:
            self._cmd.sent_seq = self._cmd.seq  # commands from before the loss are stale
            self._cmd.stop_now = False
            self._cmd.done.notify_all()

    def _reader_failed(self, exc: BaseException) -> BaseException:
        return DeviceError(f"{self.port}: p2os reader thread failed: {exc!r}")

    def _on_reader_failed(self) -> None:
        if self._ser is not None:
            with contextlib.suppress(_LinkDown):  # nobody will stop the robot after this
                self._write(p.enable(False) + p.stop())

    def _poll(self) -> None:
        chunk = self._read_chunk()
        now = time.monotonic()
        if chunk:
            self._rx.extend(self._parser.feed(chunk))
        elif self._parser.pending and now - self._last_rx > _IDLE_FLUSH_S:
            self._rx.extend(self._parser.flush())
        while self._rx:
            self._on_packet(self._rx.popleft())
        if now - self._last_sip > self.sip_timeout_s:
            self._counts["timeouts"] += 1
            raise _LinkDown(f"no SIP for {self.sip_timeout_s:g} s")
        self._send_commands(now)

    def _on_packet(self, data: bytes) -> None:
        if data[0] not in p.SIP_TYPES:
            self._counts["other_packets"] += 1
            return
        try:
            sip = p.decode_sip(data)
        except p.ProtocolError:
            self._counts["bad_sips"] += 1
            return
        self._counts["sips"] += 1
        self._last_sip = time.monotonic()
        with self._odom_lock:
            odometry = self._odometry
            assert odometry is not None
            pose, velocity, stall = odometry.update(sip)
            self._sips_since_seto += 1
            if self._pending_pose is not None and self._sips_since_seto >= _SETO_SIPS:
                odometry.set_pose(self._pending_pose)
                self._pending_pose = None
                pose = odometry.pose()
        now = self.clock.now()
        self._publish(self._position_address, Position2dData(now, pose, velocity, stall))
        if self._sonar_address is not None:
            self._publish_sonar(sip, odometry.params, now)
        if self._bumper_address is not None:
            self._publish(self._bumper_address,
                          BumperData(now, bumper_bits(sip, odometry.params)))
        if self._power_address is not None:
            self._publish(self._power_address, PowerData(now, sip.battery / 10.0))

    def _publish_sonar(self, sip: p.Sip, params: RobotParams, now: float) -> None:
        ranges = self._sonar_ranges
        assert ranges is not None and self._sonar_address is not None
        for number, raw in sip.sonars:
            if number < ranges.size:
                ranges[number] = raw * params.range_conv / 1000.0
        self._publish(self._sonar_address, SonarData(now, ranges.copy()))

    def _velocity_packets(self, speed_mm_s: int, turn_deg_s: int) -> bytes:
        if self.use_vel2:
            assert self.params is not None
            right, left = vel2_wheels(speed_mm_s, turn_deg_s, self.params,
                                      max_speed_mm_s=self.max_speed_m_s * 1000.0)
            return p.vel2(right, left)
        return p.vel(speed_mm_s) + p.rvel(turn_deg_s)

    def _send_commands(self, now: float) -> None:
        cmd = self._cmd
        out = b""
        with cmd.done:
            if cmd.reset_odometry:
                cmd.reset_odometry = False
                out += p.seto()
                with self._odom_lock:  # count the SIPs from this SETO on
                    self._sips_since_seto = 0
            if cmd.motor_sent is not cmd.motor_wanted:
                cmd.motor_sent = cmd.motor_wanted
                out += p.enable(cmd.motor_wanted)
            if cmd.seq != cmd.sent_seq:
                cmd.sent_seq = cmd.seq
                out += self._velocity_packets(*cmd.speed_turn)
                cmd.moving = cmd.speed_turn != (0, 0)
            elif cmd.moving and now - cmd.last_cmd_t > self.watchdog_s:
                # The controller went quiet: stop rather than keep the last command forever.
                cmd.moving = False
                self._counts["watchdog_stops"] += 1
                out += self._velocity_packets(0, 0)
                self._log.warning("no velocity command; stopping", watchdog_s=self.watchdog_s)
            if cmd.stop_now:
                cmd.stop_now = False
                out += p.stop()
            if not out and now - self._last_tx > self.pulse_s:
                out = p.pulse()
            if out:
                self._write(out)
            cmd.done.notify_all()


def _settings_packets(options: ConfigNode) -> bytes:
    """SETA, SETRA, SETV and SETRV as the options ask (Player's names, SI units)."""
    out = b""
    accel: tuple[tuple[str, bool, Callable[[int], bytes], float], ...] = (
        ("max_xaccel", True, p.seta, 1000.0), ("max_xdecel", False, p.seta, 1000.0),
        ("max_yawaccel", True, p.setra, math.degrees(1.0)),
        ("max_yawdecel", False, p.setra, math.degrees(1.0)))
    for key, accelerating, make, scale in accel:
        if accelerating:
            value = round(options.number(key, 0.0, min=0.0) * scale)
        else:
            value = round(options.number(key, 0.0, max=0.0) * scale)
        if value:
            out += _setting(options, key, make, value)
    top: tuple[tuple[str, Callable[[int], bytes], float], ...] = (
        ("top_xspeed", p.setv, 1000.0), ("top_yawspeed", p.setrv, math.degrees(1.0)))
    for key, make, scale in top:
        if options.has(key):
            out += _setting(options, key, make, round(options.number(key, positive=True) * scale))
    return out


def _setting(options: ConfigNode, key: str, make: Callable[[int], bytes], value: int) -> bytes:
    try:
        return make(value)
    except p.ProtocolError:
        raise options.error(options.get(key), "a value that fits a P2OS argument "
                            "(|x| < 65.536 in the robot's units)", key) from None
