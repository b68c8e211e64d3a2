"""SI ↔ P2OS units for a differential drive: odometry from SIPs, velocity commands as Player
maps them (p2os.md §3.7, §3.9). Pure: no I/O, no clock.

Odometry tracks the robot's position *unwrapped*: XPOS/YPOS are 15-bit counters and THPOS
12-bit, so each new value is taken as the shorter way round its circle from the previous one
and the changes are summed. A reset on the robot (SETO) is seen as a jump back to zero, which
is what it is. After :meth:`Odometry.rebase` (a reconnect: the robot may have restarted) the
next SIP continues from the previous pose instead.

    >>> from drivers.p2os.params import lookup
    >>> speed_turn(0.2, 0.1, max_speed_m_s=0.5, max_turn_rad_s=1.0)
    (200, 6)
    >>> vel2_wheels(200, 6, lookup("Pioneer", "p2dx"), max_speed_mm_s=500)
    (10, 9)
"""

from __future__ import annotations

import math

from pshal.drivers.p2os.params import RobotParams
from pshal.drivers.p2os.protocol import Sip
from pshal.hal.geometry import Pose2d, Velocity2d, normalize_angle

POS_BITS = 15
POS_MODULUS = 1 << POS_BITS
TH_MODULUS = 4096


def _wrap_delta(new: int, old: int, modulus: int) -> int:
    """``new − old`` the shorter way round a counter of ``modulus`` values."""
    d = (new - old) % modulus
    return d - modulus if d >= modulus // 2 else d


def _signed(value: int, modulus: int) -> int:
    v = value % modulus
    return v - modulus if v >= modulus // 2 else v


def inverse(p: Pose2d) -> Pose2d:
    c, s = math.cos(p.yaw), math.sin(p.yaw)
    return Pose2d(-(c * p.x + s * p.y), -(-s * p.x + c * p.y), -p.yaw)


class Odometry:
    """Turns a stream of SIPs into pose (m, rad), velocity (m/s, rad/s) and stall."""

    def __init__(self, params: RobotParams) -> None:
        self.params = params
        self._last: tuple[int, int, int] | None = None
        self._x_counts = 0
        self._y_counts = 0
        self._th_counts = 0
        self._continue = False
        self._offset = Pose2d()

    def rebase(self) -> None:
        """The next SIP continues the current pose (no jump), e.g. after a reconnect."""
        if self._last is not None:
            self._continue = True

    def raw_pose(self) -> Pose2d:
        """The robot's own odometric pose, unwrapped, before :meth:`set_pose`'s offset."""
        k = self.params.dist_conv / 1000.0
        return Pose2d(self._x_counts * k, self._y_counts * k,
                      normalize_angle(self._th_counts * self.params.angle_conv))

    def pose(self) -> Pose2d:
        return self._offset.compose(self.raw_pose())

    def set_pose(self, pose: Pose2d) -> None:
        """Make the current pose read as ``pose`` (Player's SET_ODOM: local offsets only)."""
        self._offset = pose.compose(inverse(self.raw_pose()))

    def clear_offset(self) -> None:
        """Report the robot's own pose again (after SETO zeroes it)."""
        self._offset = Pose2d()

    def update(self, sip: Sip) -> tuple[Pose2d, Velocity2d, bool]:
        x = sip.xpos & (POS_MODULUS - 1)
        y = sip.ypos & (POS_MODULUS - 1)
        th = sip.thpos % TH_MODULUS
        if self._last is None:
            self._x_counts = _signed(x, POS_MODULUS)
            self._y_counts = _signed(y, POS_MODULUS)
            self._th_counts = _signed(th, TH_MODULUS)
        elif self._continue:
            self._continue = False
        else:
            lx, ly, lth = self._last
            self._x_counts += _wrap_delta(x, lx, POS_MODULUS)
            self._y_counts += _wrap_delta(y, ly, POS_MODULUS)
            self._th_counts += _wrap_delta(th, lth, TH_MODULUS)
        self._last = (x, y, th)
        return self.pose(), velocity(sip, self.params), sip.stall


def velocity(sip: Sip, params: RobotParams) -> Velocity2d:
    """vx = mean wheel speed, va = (vR − vL)·DiffConvFactor/2 (Player's conversion)."""
    left = sip.lvel * params.vel_conv
    right = sip.rvel * params.vel_conv
    return Velocity2d((left + right) / 2000.0, 0.0, (right - left) * params.diff_conv / 2.0)


def speed_turn(vx_m_s: float, va_rad_s: float, *, max_speed_m_s: float,
               max_turn_rad_s: float) -> tuple[int, int]:
    """Clamp to the limits and convert as Player does: (mm/s, whole deg/s)."""
    vx = min(max(vx_m_s, -max_speed_m_s), max_speed_m_s)
    va = min(max(va_rad_s, -max_turn_rad_s), max_turn_rad_s)
    return round(vx * 1000.0), round(math.degrees(va))


def vel2_wheels(speed_mm_s: int, turn_deg_s: int, params: RobotParams, *,
                max_speed_mm_s: float) -> tuple[int, int]:
    """Player's direct wheel mapping: ``(right, left)`` in VEL2 units.

    L = speed − rot, R = speed + rot with rot = turn(rad)/DiffConvFactor; if either wheel is
    beyond the maximum both are scaled so the faster one equals it; each is clamped to
    ±126·Vel2Divisor, then divided by Vel2Divisor truncating toward zero.
    """
    rot = math.radians(turn_deg_s) / params.diff_conv
    left = speed_mm_s - rot
    right = speed_mm_s + rot
    fastest = max(abs(left), abs(right))
    if fastest > max_speed_mm_s > 0:
        scale = max_speed_mm_s / fastest
        left *= scale
        right *= scale
    limit = 126 * params.vel2_divisor
    left = min(max(left, -limit), limit)
    right = min(max(right, -limit), limit)
    return int(right / params.vel2_divisor), int(left / params.vel2_divisor)


def battery_v(sip: Sip) -> float:
    """Battery voltage: the BATTERY byte is in tenths of volts."""
    return sip.battery / 10.0


def sonar_ranges_mm(sip: Sip, params: RobotParams) -> dict[int, float]:
    """This SIP's new sonar readings, sonar number → range in mm (raw × RangeConvFactor)."""
    return {number: raw * params.range_conv for number, raw in sip.sonars}
