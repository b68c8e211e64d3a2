"""fiducial (Player interface 10): identified landmarks (here: reflective beacons).

Each item's pose is in the sensor frame: ``pose.px, pose.py`` in metres, ``pose.pyaw`` the
landmark's orientation in radians. ``id`` is -1 when the landmark was seen but not identified.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

from pshal.hal.geometry import Pose3d
from pshal.hal.interfaces.codec import INT, NUM, json_codec, json_schema
from pshal.hal.interfaces.codec import num as _num
from pshal.hal.interfaces.spec import Device, InterfaceSpec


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
class Fiducial(Device, Protocol):
    address: str

    def latest(self) -> FiducialData | None:
        ...


# -- in a log -------------------------------------------------------------------------------

def _pose3(p: Pose3d) -> list[float]:
    return [p.px, p.py, p.pz, p.proll, p.ppitch, p.pyaw]


def _unpose3(v: list[Any]) -> Pose3d:
    return Pose3d(*(_num(x) for x in v))


def encode_fiducial(s: FiducialData) -> dict[str, Any]:
    return {"t": s.timestamp, "items": [
        {"id": it.id, "pose": _pose3(it.pose), "upose": _pose3(it.upose)} for it in s.items]}


def decode_fiducial(d: Mapping[str, Any]) -> FiducialData:
    items = tuple(FiducialItem(int(it["id"]), _unpose3(it["pose"]), _unpose3(it["upose"]))
                  for it in d["items"])
    return FiducialData(_num(d["t"]), items)


_POSE = {"type": "array", "items": NUM, "minItems": 6, "maxItems": 6,
         "description": "px, py, pz (m), roll, pitch, yaw (rad)"}

SPEC = InterfaceSpec(
    name="fiducial", code=10, data=FiducialData, protocol=Fiducial,
    codec=json_codec(encode_fiducial, decode_fiducial),
    schema=json_schema(
        "pshal.FiducialData", "fiducial: items with id and pose in the sensor frame",
        {"t": NUM, "items": {"type": "array", "items": {
            "type": "object", "properties": {"id": INT, "pose": _POSE, "upose": _POSE},
            "required": ["id", "pose", "upose"]}}},
        ("t", "items")),
)
