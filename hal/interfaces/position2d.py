"""position2d (Player interface 4): a planar mobile base.

Data: odometric pose (x, y in m, yaw in rad, in the odometry frame), velocity (vx, vy in m/s in
the robot frame, va in rad/s) and ``stall`` (the motors are pushing against something).
Commands: velocity (vx, va; vy is ignored by a differential drive), motor power, set odometry.

**Motor power.** The motors are on while a backend is active (the lifecycle's ``activate``:
the simulator from the start, as Stage; a P2OS robot when the run starts) unless the
controller turned them off, and stopped after ``deactivate``. A controller need not call
``set_motor_power`` at all. ``set_motor_power(False)`` makes the base ignore velocity commands
until ``set_motor_power(True)`` (a choice made before ``activate`` stands), and the first
non-zero velocity commanded in each such powered-off period logs a warning.

**Validation.** Every backend checks its commands with the functions below, so the simulator,
P2OS and replay accept and refuse the same ones:

- a velocity (``check_cmd_vel``) is three real numbers (``int``, ``float`` or a numpy scalar),
  finite; ``bool`` is refused (``set_cmd_vel(True, 0)`` is a bug, not 1 m/s), as are strings
  and ``None``. Limits are the backend's business (it clamps).
- a motor state (``check_motor_power``) is a ``bool`` (``numpy.bool_`` too) and nothing else:
  Player's ``state`` is a uint8 on the wire, but ``set_motor_power(1)`` in Python hides a
  mistake as often as it means "on", and ``"off"`` would be truthy.
- a pose (``check_pose``) is a :class:`Pose2d` (or anything with ``x``, ``y``, ``yaw``) of
  finite real numbers.

Each raises :class:`~pshal.hal.errors.CommandError` naming ``where`` (the backend says which
robot and device, e.g. ``"robot 'r0' position2d:0"``), the command, the argument and the value.
"""

from __future__ import annotations

import math
import numbers
import struct
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from pshal.hal.errors import CommandError
from pshal.hal.geometry import Pose2d, Size2d, Velocity2d
from pshal.hal.interfaces.codec import (
    CDR_LE,
    NUM,
    check_cdr,
    json_schema,
    loads,
    ros2msg_schema,
)
from pshal.hal.interfaces.codec import num as _num
from pshal.hal.interfaces.spec import Codec, CommandSpec, Device, InterfaceSpec, RequestSpec


@dataclass(frozen=True, slots=True)
class Position2dData:
    """``player_position2d_data_t`` plus the time it was produced (s, producing clock)."""

    timestamp: float
    pose: Pose2d
    velocity: Velocity2d
    stall: bool


@dataclass(frozen=True, slots=True)
class Position2dGeometry:
    """``player_position2d_geom_t``: the body's pose in the robot frame and its footprint."""

    pose: Pose2d
    size: Size2d


@runtime_checkable
class Position2d(Device, Protocol):
    """What a controller may call on a position2d device."""

    address: str

    def latest(self) -> Position2dData | None:
        """The newest sample, or ``None`` before the first one. Never blocks."""
        ...

    def set_cmd_vel(self, vx: float, va: float, vy: float = 0.0) -> None:
        """Command a velocity (m/s, rad/s). Non-finite values raise :class:`CommandError`;
        values beyond the configured limits are clamped."""
        ...

    def set_motor_power(self, on: bool) -> None:
        """Enable or disable the motors (``PLAYER_POSITION2D_REQ_MOTOR_POWER``); they are on
        after activation (see the module docstring)."""
        ...

    def set_odometry(self, pose: Pose2d) -> None:
        """Set the odometric pose (``PLAYER_POSITION2D_REQ_SET_ODOM``)."""
        ...

    def reset_odometry(self) -> None:
        """Set the odometric pose to (0, 0, 0) (``PLAYER_POSITION2D_REQ_RESET_ODOM``)."""
        ...

    def geometry(self) -> Position2dGeometry:
        """The robot's footprint (``PLAYER_POSITION2D_REQ_GET_GEOM``)."""
        ...


_isfinite = math.isfinite
_PLAIN = (float, int)   # bool is a subclass of int, but not ``int`` itself


def _real(value: Any, where: str, what: str) -> float:
    """``value`` as a float if it is a finite real number (not a bool), else CommandError."""
    if (isinstance(value, numbers.Real) and not isinstance(value, bool)
            and _isfinite(value)):
        return float(value)
    raise CommandError(f"{where} {what}: got {value!r}; expected a finite number")


def check_cmd_vel(vx: Any, va: Any, vy: Any = 0.0, *, where: str) -> tuple[float, float, float]:
    """``(vx, va, vy)`` as floats if a velocity command may be sent, else
    :class:`CommandError` naming ``where``.

    >>> check_cmd_vel(0.5, 0, where="robot 'r0' position2d:0")
    (0.5, 0.0, 0.0)
    """
    # The common case (plain floats/ints, finite) costs three class tests and three isfinite
    # calls: the simulator calls this for every robot every tick.
    if (vx.__class__ in _PLAIN and va.__class__ in _PLAIN and vy.__class__ in _PLAIN
            and _isfinite(vx) and _isfinite(va) and _isfinite(vy)):
        return (float(vx), float(va), float(vy))
    w = where + " set_cmd_vel"
    return (_real(vx, w, "vx"), _real(va, w, "va"), _real(vy, w, "vy"))


def check_motor_power(on: Any, *, where: str) -> bool:
    """``on`` if it is a ``bool`` (or ``numpy.bool_``), else :class:`CommandError`."""
    if on.__class__ is bool:
        return bool(on)
    if isinstance(on, np.bool_):
        return bool(on)
    raise CommandError(f"{where} set_motor_power on: got {on!r}; expected True or False")


def check_pose(pose: Any, *, where: str) -> Pose2d:
    """``pose`` as a :class:`Pose2d` of floats if its x, y, yaw are finite real numbers,
    else :class:`CommandError`."""
    w = where + " set_odometry"
    try:
        x, y, yaw = pose.x, pose.y, pose.yaw
    except AttributeError:
        raise CommandError(f"{w} pose: got {pose!r}; expected a Pose2d") from None
    return Pose2d(_real(x, w, "x"), _real(y, w, "y"), _real(yaw, w, "yaw"))


# -- in a log -------------------------------------------------------------------------------

#: The exact position2d channel is ROS 2 CDR (XCDR1, little endian, the encapsulation header
#: then the fields; float64s need no padding after it), its ``ros2msg`` definition stored as
#: the schema: Foxglove and Lichtblick decode it natively.
POSITION2D_CDR = struct.Struct("<4s7d?")
pack_position2d = POSITION2D_CDR.pack
POSITION2D_ROS2MSG = (
    b"# position2d sample (pshal): odometric pose (m, rad), velocity (m/s, rad/s, robot\n"
    b"# frame), stall; t = timestamp (s)\n"
    b"float64 t\nfloat64 x\nfloat64 y\nfloat64 yaw\nfloat64 vx\nfloat64 vy\n"
    b"float64 va\nbool stall\n")


def encode_position2d(s: Position2dData) -> dict[str, Any]:
    """The JSON form (logs written before position2d was CDR; :func:`decode_position2d`)."""
    p, v = s.pose, s.velocity
    return {"t": s.timestamp, "x": p.x, "y": p.y, "yaw": p.yaw,
            "vx": v.vx, "vy": v.vy, "va": v.va, "stall": bool(s.stall)}


def decode_position2d(d: Mapping[str, Any]) -> Position2dData:
    return Position2dData(_num(d["t"]), Pose2d(_num(d["x"]), _num(d["y"]), _num(d["yaw"])),
                          Velocity2d(_num(d["vx"]), _num(d["vy"]), _num(d["va"])),
                          bool(d["stall"]))


def encode_position2d_cdr(s: Position2dData) -> bytes:
    """The exact position2d message (:data:`POSITION2D_CDR`)."""
    p, v = s.pose, s.velocity
    return pack_position2d(CDR_LE, s.timestamp, p.x, p.y, p.yaw, v.vx, v.vy, v.va,
                           bool(s.stall))


def decode_position2d_message(data: bytes) -> Position2dData:
    """An exact position2d message: CDR, or the JSON of older logs."""
    if data[:1] == b"{":
        return decode_position2d(loads(data))
    check_cdr(data, POSITION2D_CDR, "position2d")
    _, t, x, y, yaw, vx, vy, va, stall = POSITION2D_CDR.unpack(data)
    return Position2dData(t, Pose2d(x, y, yaw), Velocity2d(vx, vy, va), stall)


def encode_geometry(g: Position2dGeometry) -> dict[str, Any]:
    return {"x": g.pose.x, "y": g.pose.y, "yaw": g.pose.yaw,
            "length": g.size.length, "width": g.size.width}


def decode_geometry(d: Mapping[str, Any]) -> Position2dGeometry:
    return Position2dGeometry(Pose2d(_num(d["x"]), _num(d["y"]), _num(d["yaw"])),
                              Size2d(_num(d["length"]), _num(d["width"])))


GEOMETRY_SCHEMA = json_schema(
    "pshal.Position2dGeometry", "body pose in the robot frame and footprint (m)",
    {k: NUM for k in ("x", "y", "yaw", "length", "width")})


def _record_pose(pose: Any, *, where: str) -> tuple[float, float, float]:
    p = check_pose(pose, where=where)
    return (p.x, p.y, p.yaw)


SPEC = InterfaceSpec(
    name="position2d", code=4, data=Position2dData, protocol=Position2d,
    codec=Codec(encode_position2d_cdr, decode_position2d_message),
    schema=ros2msg_schema("pshal_msgs/msg/Position2dData", POSITION2D_ROS2MSG),
    commands=(
        CommandSpec(
            "cmd_vel", "set_cmd_vel", (("vx", "float"), ("va", "float"), ("vy", "float")),
            check_cmd_vel,
            json_schema("pshal.CmdVel", "set_cmd_vel as the controller called it (m/s, rad/s)",
                        {"vx": NUM, "va": NUM, "vy": NUM}, ("vx", "va", "vy")),
            lambda a: {"vx": a[0], "va": a[1], "vy": a[2]},
            lambda d: (_num(d["vx"]), _num(d["va"]), _num(d["vy"]))),
        CommandSpec(
            "motor_power", "set_motor_power", (("on", "bool"),),
            lambda on, *, where: (check_motor_power(on, where=where),),
            json_schema("pshal.MotorPower", "set_motor_power", {"on": {"type": "boolean"}},
                        ("on",)),
            lambda a: {"on": bool(a[0])},
            lambda d: (bool(d["on"]),)),
        CommandSpec(
            "set_odometry", "set_odometry", (("pose", "Pose2d"),),
            _record_pose,
            json_schema("pshal.SetOdometry", "set_odometry (m, rad)",
                        {k: NUM for k in ("x", "y", "yaw")}, ("x", "y", "yaw")),
            lambda a: {"x": a[0], "y": a[1], "yaw": a[2]},
            lambda d: (_num(d["x"]), _num(d["y"]), _num(d["yaw"]))),
    ),
    requests=(RequestSpec("geometry", encode_geometry, decode_geometry),),
)
