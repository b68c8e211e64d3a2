"""sonar (Player interface 5): a ring of ultrasonic range finders, such as a Pioneer's 16.

Data: one range (m) per transducer, in transducer order (``player_sonar_data_t``); a
transducer that has not fired yet reads its last value, or the maximum range before its first
reading. Geometry: each transducer's pose on the robot (x, y in m, yaw in rad, robot frame;
``player_sonar_geom_t``), the Pioneer 2DX's from ARIA's p2dx table.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from pshal.hal.geometry import Pose2d
from pshal.hal.interfaces.codec import B64, NUMBER, b64, json_codec, json_schema, unb64
from pshal.hal.interfaces.codec import num as _num
from pshal.hal.interfaces.laser import readonly
from pshal.hal.interfaces.spec import Device, InterfaceSpec, RequestSpec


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
class Sonar(Device, Protocol):
    """What a controller may call on a sonar device."""

    address: str

    def latest(self) -> SonarData | None:
        """The newest sample, or ``None`` before the first one. Never blocks."""
        ...

    def geometry(self) -> SonarGeometry:
        """The transducers' poses (``PLAYER_SONAR_REQ_GET_GEOM``)."""
        ...


# -- in a log -------------------------------------------------------------------------------

def encode_sonar(s: SonarData) -> dict[str, Any]:
    """JSON; the ranges as the base64 of their little-endian float32 bytes (exact)."""
    return {"t": s.timestamp, "ranges": b64(s.ranges, "<f4")}


def decode_sonar(d: Mapping[str, Any]) -> SonarData:
    return SonarData(_num(d["t"]), unb64(d["ranges"], "<f4"))


def encode_sonar_geometry(g: SonarGeometry) -> list[dict[str, float]]:
    return [{"x": p.x, "y": p.y, "yaw": p.yaw} for p in g.poses]


def decode_sonar_geometry(value: Any) -> SonarGeometry:
    return SonarGeometry(tuple(Pose2d(_num(p["x"]), _num(p["y"]), _num(p["yaw"]))
                               for p in value))


SPEC = InterfaceSpec(
    name="sonar", code=5, data=SonarData, protocol=Sonar,
    codec=json_codec(encode_sonar, decode_sonar),
    schema=json_schema(
        "pshal.SonarData", "sonar: one range per transducer (m), base64 of little-endian "
        "float32; t = timestamp (s)",
        {"t": NUMBER, "ranges": B64}, ("t", "ranges")),
    requests=(RequestSpec("geometry", encode_sonar_geometry, decode_sonar_geometry),),
)
