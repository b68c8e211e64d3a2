"""bumper (Player interface 14): contact switches around a robot, such as a Pioneer's bumper
rings (5 front, 5 rear on a 2DX).

Data: one bit per bumper, ``True`` while it is pressed (``player_bumper_data_t``), in bumper
order: front bumpers then rear, as P2OS reports them. Geometry: each bumper's pose on the
robot (x, y in m, yaw in rad, robot frame), its length (m) and, for a curved bumper, its radius
of curvature (m, 0 for straight; ``player_bumper_define_t``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from pshal.hal.geometry import Pose2d


@dataclass(frozen=True, slots=True)
class BumperData:
    """``player_bumper_data_t`` plus its timestamp (s, producing clock)."""

    timestamp: float
    bumpers: tuple[bool, ...]

    @property
    def pressed(self) -> bool:
        """Any bumper pressed."""
        return any(self.bumpers)


@dataclass(frozen=True, slots=True)
class BumperDefinition:
    """``player_bumper_define_t``: one bumper's pose, length and radius of curvature."""

    pose: Pose2d
    length: float
    radius: float = 0.0


@dataclass(frozen=True, slots=True)
class BumperGeometry:
    """``player_bumper_geom_t``: every bumper, in bumper order."""

    bumpers: tuple[BumperDefinition, ...]


@runtime_checkable
class Bumper(Protocol):
    """What a controller may call on a bumper device."""

    address: str

    def latest(self) -> BumperData | None:
        """The newest sample, or ``None`` before the first one. Never blocks."""
        ...

    def geometry(self) -> BumperGeometry:
        """The bumpers' poses and sizes (``PLAYER_BUMPER_REQ_GET_GEOM``)."""
        ...
