"""bumper (Player interface 14): contact switches around a robot, such as a Pioneer's bumper
rings (5 front, 5 rear on a 2DX).

Data: one bit per bumper, ``True`` while it is pressed (``player_bumper_data_t``), in bumper
order: front bumpers then rear, as P2OS reports them. Geometry: each bumper's pose on the
robot (x, y in m, yaw in rad, robot frame), its length (m) and, for a curved bumper, its radius
of curvature (m, 0 for straight; ``player_bumper_define_t``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

from pshal.hal.geometry import Pose2d
from pshal.hal.interfaces.codec import BOOL, NUMBER, json_codec, json_schema
from pshal.hal.interfaces.codec import num as _num
from pshal.hal.interfaces.spec import Device, InterfaceSpec, RequestSpec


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
class Bumper(Device, Protocol):
    """What a controller may call on a bumper device."""

    address: str

    def latest(self) -> BumperData | None:
        """The newest sample, or ``None`` before the first one. Never blocks."""
        ...

    def geometry(self) -> BumperGeometry:
        """The bumpers' poses and sizes (``PLAYER_BUMPER_REQ_GET_GEOM``)."""
        ...


# -- in a log -------------------------------------------------------------------------------

def encode_bumper(s: BumperData) -> dict[str, Any]:
    return {"t": s.timestamp, "bumpers": [bool(b) for b in s.bumpers]}


def decode_bumper(d: Mapping[str, Any]) -> BumperData:
    return BumperData(_num(d["t"]), tuple(bool(b) for b in d["bumpers"]))


def encode_bumper_geometry(g: BumperGeometry) -> list[dict[str, float]]:
    return [{"x": b.pose.x, "y": b.pose.y, "yaw": b.pose.yaw, "length": b.length,
             "radius": b.radius} for b in g.bumpers]


def decode_bumper_geometry(value: Any) -> BumperGeometry:
    return BumperGeometry(tuple(
        BumperDefinition(Pose2d(_num(b["x"]), _num(b["y"]), _num(b["yaw"])),
                         _num(b["length"]), _num(b["radius"])) for b in value))


SPEC = InterfaceSpec(
    name="bumper", code=14, data=BumperData, protocol=Bumper,
    codec=json_codec(encode_bumper, decode_bumper),
    schema=json_schema(
        "pshal.BumperData", "bumper: one bit per bumper, true while pressed (front then "
        "rear); t = timestamp (s)",
        {"t": NUMBER, "bumpers": {"type": "array", "items": BOOL}}, ("t", "bumpers")),
    requests=(RequestSpec("geometry", encode_bumper_geometry, decode_bumper_geometry),),
)
