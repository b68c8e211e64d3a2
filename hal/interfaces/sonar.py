"""sonar (Player interface 5): a ring of ultrasonic range finders, such as a Pioneer's 16.

Data: one range (m) per transducer, in transducer order (``player_sonar_data_t``); a
transducer that has not fired yet reads its last value, or the maximum range before its first
reading. Geometry: each transducer's pose on the robot (x, y in m, yaw in rad, robot frame;
``player_sonar_geom_t``), the Pioneer 2DX's from ARIA's p2dx table.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from pshal.hal.geometry import Pose2d
from pshal.hal.interfaces.laser import readonly


@dataclass(frozen=True, slots=True, eq=False)
class SonarData:
    """``player_sonar_data_t`` plus its timestamp (s, producing clock): ranges in m."""

    timestamp: float
    ranges: npt.NDArray[np.float32] = field(repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "ranges", readonly(self.ranges, np.float32))


@dataclass(frozen=True, slots=True)
class SonarGeometry:
    """``player_sonar_geom_t``: each transducer's pose in the robot frame."""

    poses: tuple[Pose2d, ...]


@runtime_checkable
class Sonar(Protocol):
    """What a controller may call on a sonar device."""

    address: str

    def latest(self) -> SonarData | None:
        """The newest sample, or ``None`` before the first one. Never blocks."""
        ...

    def geometry(self) -> SonarGeometry:
        """The transducers' poses (``PLAYER_SONAR_REQ_GET_GEOM``)."""
        ...
