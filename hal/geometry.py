"""Poses and velocities, Player's ``player_pose2d_t`` / ``player_pose3d_t``.

Metres and radians; yaw counter-clockwise from the x axis; frames as in Player (x forward,
y left).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


def normalize_angle(a_rad: float) -> float:
    """Wrap an angle to [-π, π)."""
    return (a_rad + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True, slots=True)
class Pose2d:
    """x, y in metres and yaw in radians."""

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0

    def distance_to(self, other: Pose2d) -> float:
        return math.hypot(other.x - self.x, other.y - self.y)

    def bearing_to(self, x: float, y: float) -> float:
        """Bearing of the point (x, y) seen from this pose, in [-π, π)."""
        return normalize_angle(math.atan2(y - self.y, x - self.x) - self.yaw)

    def compose(self, local: Pose2d) -> Pose2d:
        """The pose ``local`` (given in this pose's frame) expressed in the parent frame."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return Pose2d(
            self.x + c * local.x - s * local.y,
            self.y + s * local.x + c * local.y,
            normalize_angle(self.yaw + local.yaw),
        )


@dataclass(frozen=True, slots=True)
class Velocity2d:
    """vx, vy in m/s (robot frame) and va in rad/s."""

    vx: float = 0.0
    vy: float = 0.0
    va: float = 0.0


@dataclass(frozen=True, slots=True)
class Pose3d:
    """Player's ``player_pose3d_t``: px, py, pz in metres; roll, pitch, yaw in radians."""

    px: float = 0.0
    py: float = 0.0
    pz: float = 0.0
    proll: float = 0.0
    ppitch: float = 0.0
    pyaw: float = 0.0


@dataclass(frozen=True, slots=True)
class Size2d:
    """Footprint: length along x and width along y, in metres (Player's bbox sl, sw)."""

    length: float
    width: float
