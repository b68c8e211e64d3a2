"""laser (Player interface 6): a scanning range finder such as the SICK LMS200.

Angles in radians in the sensor frame (0 straight ahead, counter-clockwise positive); ranges in
metres; ``intensity`` is the reflector value per beam (0 = none; the LMS200 reports 0–7).
Beam ``i`` points at ``min_angle + i * resolution``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from pshal.hal.geometry import Pose2d


def readonly(array: npt.ArrayLike, dtype: npt.DTypeLike) -> npt.NDArray[np.generic]:
    """A read-only copy of ``array`` with ``dtype``: samples are immutable.

    An array that is already read-only with the right dtype is taken as it is (no copy): its
    producer promises not to write to it, as the simulator does with its per-tick arrays.
    """
    if (isinstance(array, np.ndarray) and array.dtype == np.dtype(dtype)
            and not array.flags.writeable):
        return array
    out = np.array(array, dtype=dtype, copy=True)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, slots=True, eq=False)
class LaserData:
    """``player_laser_data_t`` plus its timestamp (s, producing clock)."""

    timestamp: float
    min_angle: float
    max_angle: float
    resolution: float
    max_range: float
    ranges: npt.NDArray[np.float32] = field(repr=False)
    intensity: npt.NDArray[np.uint8] = field(repr=False)
    id: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "ranges", readonly(self.ranges, np.float32))
        object.__setattr__(self, "intensity", readonly(self.intensity, np.uint8))
        if self.intensity.size not in (0, self.ranges.size):
            raise ValueError(
                f"laser scan: {self.intensity.size} intensities for {self.ranges.size} ranges; "
                "Player requires 0 or one per range"
            )

    @property
    def bearings(self) -> npt.NDArray[np.float64]:
        """Bearing of each beam in radians (Player's ``min_angle + i * resolution``)."""
        index = np.arange(self.ranges.size, dtype=np.float64)
        return np.float64(self.min_angle) + index * self.resolution

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, LaserData):
            return NotImplemented
        scalars = ("timestamp", "min_angle", "max_angle", "resolution", "max_range", "id")
        return (
            all(getattr(self, k) == getattr(other, k) for k in scalars)
            and np.array_equal(self.ranges, other.ranges)
            and np.array_equal(self.intensity, other.intensity)
        )

    __hash__ = None  # type: ignore[assignment]


@dataclass(frozen=True, slots=True)
class LaserConfig:
    """``player_laser_config_t``: scan geometry and options."""

    min_angle: float
    max_angle: float
    resolution: float
    max_range: float
    range_res: float = 0.01
    intensity: bool = True
    scanning_frequency: float = 10.0


@runtime_checkable
class Laser(Protocol):
    address: str

    def latest(self) -> LaserData | None:
        """The newest scan, or ``None`` before the first. Never blocks."""
        ...

    def pose(self) -> Pose2d:
        """Where the laser sits on the robot (robot frame)."""
        ...
