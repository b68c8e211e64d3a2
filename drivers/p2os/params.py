"""Robot parameters: the conversion factors between P2OS units and SI, per robot model.

Values from p2os.md §3.8 (Player's ``robot_params.cc`` entries, identical to ARIA's
``params/p2dx.p``). A robot is looked up by the class and subclass strings of its SYNC2 reply,
case-insensitively, as Player does::

    >>> lookup("Pioneer", "P2DX").dist_conv
    0.84
"""

from __future__ import annotations

from dataclasses import dataclass

from pshal.hal.errors import DeviceError


@dataclass(frozen=True, slots=True)
class SonarPose:
    x_mm: float
    y_mm: float
    theta_deg: float


@dataclass(frozen=True, slots=True)
class RobotParams:
    """One robot model's parameters; names follow ARIA's ``.p`` files, units in the suffix."""

    robot_class: str
    subclass: str
    #: rad per heading unit (2π/4096)
    angle_conv: float
    #: mm per encoder unit of XPOS/YPOS
    dist_conv: float
    #: mm/s per wheel-velocity unit
    vel_conv: float
    #: mm per sonar range unit
    range_conv: float
    #: ω = (vR − vL)·diff_conv/2, wheel speeds in mm/s (so the wheel base is 2/diff_conv mm)
    diff_conv: float
    #: mm/s per VEL2 unit
    vel2_divisor: int
    #: absolute maximum translational speed, mm/s
    max_velocity_mm_s: float
    #: absolute maximum rotational speed, deg/s
    max_rvelocity_deg_s: float
    robot_radius_mm: float
    robot_diagonal_mm: float
    robot_width_mm: float
    robot_length_mm: float
    #: length from the robot's centre of rotation to its front / rear (ARIA's
    #: RobotLengthFront / RobotLengthRear)
    robot_length_front_mm: float
    robot_length_rear_mm: float
    num_front_bumpers: int
    num_rear_bumpers: int
    sonar_poses: tuple[SonarPose, ...]

    @property
    def wheel_base_mm(self) -> float:
        return 2.0 / self.diff_conv


_PIONEER2_SONARS = tuple(SonarPose(x, y, t) for x, y, t in (
    (69, 136, 90), (114, 119, 50), (148, 78, 30), (166, 27, 10), (166, -27, -10),
    (148, -78, -30), (114, -119, -50), (69, -136, -90), (-157, -136, -90), (-203, -119, -130),
    (-237, -78, -150), (-255, -27, -170), (-255, 27, 170), (-237, 78, 150), (-203, 119, 130),
    (-157, 136, 90),
))


def _pioneer2(subclass: str, dist_conv: float) -> RobotParams:
    return RobotParams(
        robot_class="Pioneer", subclass=subclass, angle_conv=0.001534, dist_conv=dist_conv,
        vel_conv=1.0, range_conv=0.268, diff_conv=0.0056, vel2_divisor=20,
        max_velocity_mm_s=2200.0, max_rvelocity_deg_s=500.0, robot_radius_mm=250.0,
        robot_diagonal_mm=120.0, robot_width_mm=425.0, robot_length_mm=511.0,
        robot_length_front_mm=210.0, robot_length_rear_mm=301.0,
        num_front_bumpers=5, num_rear_bumpers=5, sonar_poses=_PIONEER2_SONARS,
    )


#: subclass (lower case) → parameters.
ROBOT_PARAMS: dict[str, RobotParams] = {
    "p2dx": _pioneer2("p2dx", 0.84),
    "p2de": _pioneer2("p2de", 0.969),
}


class UnknownRobotError(DeviceError):
    """A robot's SYNC2 class/subclass is not in :data:`ROBOT_PARAMS`."""


def lookup(robot_class: str, subclass: str) -> RobotParams:
    """The parameters of the robot that answered SYNC2 with ``robot_class``/``subclass``.

    Player falls back to the first table entry with a warning; driving a robot with another
    model's conversion factors gives wrong odometry, so this refuses instead.
    """
    params = ROBOT_PARAMS.get(subclass.strip().lower())
    if params is None or params.robot_class.lower() != robot_class.strip().lower():
        known = ", ".join(f"{p.robot_class}/{p.subclass}" for p in ROBOT_PARAMS.values())
        raise UnknownRobotError(
            f"no parameters for robot class {robot_class!r} subclass {subclass!r}; known: "
            f"{known} (set the driver option robot_type to one of "
            f"{', '.join(ROBOT_PARAMS)} to override)")
    return params


def by_type(robot_type: str) -> RobotParams:
    """The parameters for a subclass name given by the user (option ``robot_type``)."""
    try:
        return ROBOT_PARAMS[robot_type.lower()]
    except KeyError:
        raise UnknownRobotError(
            f"unknown robot_type {robot_type!r}; known: {', '.join(ROBOT_PARAMS)}") from None
