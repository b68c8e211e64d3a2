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
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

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

    def geometry(self) -> Position2dGeometry:
        """The robot's footprint (``PLAYER_POSITION2D_REQ_GET_GEOM``)."""
        ...
