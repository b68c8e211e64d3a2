"""blobfinder (Player interface 7): colour blobs from a camera, as ACTS reports them.

Pixel coordinates: x to the right, y down, origin at the image's top-left corner. ``color`` is
0x00RRGGBB. ``range`` is in metres (0 when the tracker does not know it, as with ACTS).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

from pshal.hal.interfaces.codec import INT, NUM, json_codec, json_schema
from pshal.hal.interfaces.codec import num as _num
from pshal.hal.interfaces.spec import Device, InterfaceSpec


@dataclass(frozen=True, slots=True)
class Blob:
    """``player_blobfinder_blob_t``."""

    id: int
    color: int
    area: int
    x: int
    y: int
    left: int
    right: int
    top: int
    bottom: int
    range: float = 0.0

    @property
    def height(self) -> int:
        """Bounding-box height in pixels; a nearer robot gives a taller blob."""
        return self.bottom - self.top + 1


@dataclass(frozen=True, slots=True)
class BlobfinderData:
    """``player_blobfinder_data_t`` plus its timestamp."""

    timestamp: float
    width: int
    height: int
    blobs: tuple[Blob, ...]


@runtime_checkable
class Blobfinder(Device, Protocol):
    address: str

    def latest(self) -> BlobfinderData | None:
        ...


# -- in a log -------------------------------------------------------------------------------

BLOB_FIELDS = ("id", "color", "area", "x", "y", "left", "right", "top", "bottom", "range")
"""A blob's fields in a log, in :class:`Blob`'s order (one JSON object per blob)."""


def encode_blobfinder(s: BlobfinderData) -> dict[str, Any]:
    return {"t": s.timestamp, "width": s.width, "height": s.height,
            "blobs": [{"id": b.id, "color": b.color, "area": b.area, "x": b.x, "y": b.y,
                       "left": b.left, "right": b.right, "top": b.top, "bottom": b.bottom,
                       "range": b.range} for b in s.blobs]}


def _blob(r: Any) -> Blob:
    """A blob from its object, or (logs written before 2026-12-18) its row of ten values."""
    if isinstance(r, Mapping):
        r = [r[name] for name in BLOB_FIELDS]
    return Blob(int(r[0]), int(r[1]), int(r[2]), int(r[3]), int(r[4]), int(r[5]), int(r[6]),
                int(r[7]), int(r[8]), _num(r[9]))


def decode_blobfinder(d: Mapping[str, Any]) -> BlobfinderData:
    return BlobfinderData(_num(d["t"]), int(d["width"]), int(d["height"]),
                          tuple(_blob(r) for r in d["blobs"]))


_BLOB_SCHEMA = {"type": "object", "properties": {
    name: NUM if name == "range" else INT for name in BLOB_FIELDS},
    "required": list(BLOB_FIELDS)}


SPEC = InterfaceSpec(
    name="blobfinder", code=7, data=BlobfinderData, protocol=Blobfinder,
    codec=json_codec(encode_blobfinder, decode_blobfinder),
    schema=json_schema(
        "pshal.BlobfinderData", "blobfinder: image size (px) and blobs "
        "{id, color 0xRRGGBB, area, x, y, left, right, top, bottom (px), range m}",
        {"t": NUM, "width": INT, "height": INT, "blobs": {"type": "array", "items": _BLOB_SCHEMA}},
        ("t", "width", "height", "blobs")),
)
