"""blobfinder (Player interface 7): colour blobs from a camera, as ACTS reports them.

Pixel coordinates: x to the right, y down, origin at the image's top-left corner. ``color`` is
0x00RRGGBB. ``range`` is in metres (0 when the tracker does not know it, as with ACTS).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable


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
class Blobfinder(Protocol):
    address: str

    def latest(self) -> BlobfinderData | None:
        ...
