"""laser (Player interface 6): a scanning range finder such as the SICK LMS200.

Angles in radians in the sensor frame (0 straight ahead, counter-clockwise positive); ranges in
metres; ``intensity`` is the reflector value per beam (0 = none; the LMS200 reports 0–7).
Beam ``i`` points at ``min_angle + i * resolution``.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from pshal.hal.geometry import Pose2d
from pshal.hal.interfaces.codec import struct_schema
from pshal.hal.interfaces.spec import Codec, Device, InterfaceSpec, RequestSpec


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
class Laser(Device, Protocol):
    address: str

    def latest(self) -> LaserData | None:
        """The newest scan, or ``None`` before the first. Never blocks."""
        ...

    def pose(self) -> Pose2d:
        """Where the laser sits on the robot (robot frame)."""
        ...


# -- in a log -------------------------------------------------------------------------------

#: The exact laser channel is binary: JSON cost ~10 µs per 361-beam scan against ~1 µs for a
#: struct (``benchmarks/bench_mcap.py``), which mattered more than readability in a viewer.
LASER_HEAD = struct.Struct("<dddddqII")
LASER_LAYOUT = (
    b"pshal.LaserData, little-endian, no padding:\n"
    b"  float64 timestamp (s), float64 min_angle, float64 max_angle, float64 resolution (rad),\n"
    b"  float64 max_range (m), int64 id, uint32 n_ranges, uint32 n_intensity,\n"
    b"  float32 ranges[n_ranges] (m), uint8 intensity[n_intensity]\n"
)


def encode_laser(s: LaserData) -> bytes:
    """The exact binary form of a scan (layout: :data:`LASER_LAYOUT`)."""
    ranges, intensity = s.ranges, s.intensity
    return (LASER_HEAD.pack(s.timestamp, s.min_angle, s.max_angle, s.resolution, s.max_range,
                            s.id, ranges.size, intensity.size)
            + ranges.astype("<f4", copy=False).tobytes() + intensity.tobytes())


def decode_laser(data: bytes) -> LaserData:
    t, lo, hi, res, max_range, scan_id, n, m = LASER_HEAD.unpack_from(data)
    start = LASER_HEAD.size
    if len(data) != start + 4 * n + m:
        raise ValueError(f"laser record of {len(data)} bytes for {n} ranges, {m} intensities")
    ranges = np.frombuffer(data, "<f4", n, start)
    intensity = np.frombuffer(data, "u1", m, start + 4 * n)
    return LaserData(t, lo, hi, res, max_range, ranges, intensity, scan_id)


def _encode_mount(pose: Pose2d) -> list[float]:
    return [pose.x, pose.y, pose.yaw]


def _decode_mount(value: Any) -> Pose2d:
    return Pose2d(*(float(v) for v in value))


SPEC = InterfaceSpec(
    name="laser", code=6, data=LaserData, protocol=Laser,
    codec=Codec(encode_laser, decode_laser),
    schema=struct_schema("pshal.LaserData", LASER_LAYOUT),
    requests=(RequestSpec("pose", _encode_mount, _decode_mount, default=Pose2d),),
)
