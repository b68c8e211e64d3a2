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
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from pshal.hal.errors import CommandError
from pshal.hal.geometry import Pose2d, Size2d, Velocity2d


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
class Position2d(Protocol):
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
