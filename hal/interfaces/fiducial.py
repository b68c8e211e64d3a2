"""fiducial (Player interface 10): identified landmarks (here: reflective beacons).

Each item's pose is in the sensor frame: ``pose.px, pose.py`` in metres, ``pose.pyaw`` the
landmark's orientation in radians. ``id`` is -1 when the landmark was seen but not identified.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

from pshal.hal.geometry import Pose3d


@dataclass(frozen=True, slots=True)
class FiducialItem:
    """``player_fiducial_item_t``: id, pose and pose uncertainty, sensor frame."""

    id: int
    pose: Pose3d
    upose: Pose3d = field(default_factory=Pose3d)

    @classmethod
    def from_polar(cls, id: int, range_m: float, bearing_rad: float, yaw_rad: float = 0.0
                   ) -> FiducialItem:
        return cls(id, Pose3d(range_m * math.cos(bearing_rad), range_m * math.sin(bearing_rad),
                              0.0, 0.0, 0.0, yaw_rad))

    @property
    def range(self) -> float:
        """Distance to the landmark, metres."""
        return math.hypot(self.pose.px, self.pose.py)

    @property
    def bearing(self) -> float:
        """Bearing of the landmark in the sensor frame, radians."""
        return math.atan2(self.pose.py, self.pose.px)


@dataclass(frozen=True, slots=True)
class FiducialData:
    timestamp: float
    items: tuple[FiducialItem, ...]


@runtime_checkable
class Fiducial(Protocol):
    address: str

    def latest(self) -> FiducialData | None:
        ...
