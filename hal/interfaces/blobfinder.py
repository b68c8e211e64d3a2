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

def _blob_row(b: Blob) -> list[Any]:
    return [b.id, b.color, b.area, b.x, b.y, b.left, b.right, b.top, b.bottom, b.range]


def encode_blobfinder(s: BlobfinderData) -> dict[str, Any]:
    return {"t": s.timestamp, "width": s.width, "height": s.height,
            "blobs": [_blob_row(b) for b in s.blobs]}


def decode_blobfinder(d: Mapping[str, Any]) -> BlobfinderData:
    blobs = tuple(Blob(int(r[0]), int(r[1]), int(r[2]), int(r[3]), int(r[4]), int(r[5]),
                       int(r[6]), int(r[7]), int(r[8]), _num(r[9])) for r in d["blobs"])
    return BlobfinderData(_num(d["t"]), int(d["width"]), int(d["height"]), blobs)


SPEC = InterfaceSpec(
    name="blobfinder", code=7, data=BlobfinderData, protocol=Blobfinder,
    codec=json_codec(encode_blobfinder, decode_blobfinder),
    schema=json_schema(
        "pshal.BlobfinderData", "blobfinder: image size (px) and blobs "
        "[id, color 0xRRGGBB, area, x, y, left, right, top, bottom, range m]",
        {"t": NUM, "width": INT, "height": INT,
         "blobs": {"type": "array", "items": {"type": "array", "minItems": 10, "maxItems": 10}}},
        ("t", "width", "height", "blobs")),
)
