"""Simulated colour blobfinder, Stage's algorithm (``model_blobfinder.cc``) adapted to segments.

Per robot, ``width`` rays are cast across the horizontal field of view (turned by ``pan``), one
per pixel column through the column's centre. Column 0 is the image's LEFT edge, i.e. the most
counter-clockwise ray, as a camera image reads left to right. Each column takes the colour of the
first segment its ray hits, so walls and nearer robots occlude farther markings; unmarked
surfaces (colour 0) and colours outside ``channels`` are no blob. A run of neighbouring columns of
one colour is one blob:

* ``left``/``right`` — its first and last column; ``x`` the middle column;
* ``range`` — the mean hit distance over the run (m);
* ``top``/``bottom`` — synthesised like Stage: the marking of height ``object_height`` at that
  range spans the vertical half-angle ``atan((object_height / 2) / range)``, mapped linearly onto
  the image rows with the vertical field of view ``vfov`` and centred on the middle row; so a
  nearer robot gives a taller blob;
* ``area = (right - left + 1) * (bottom - top + 1)``; ``id`` the colour's index in ``channels``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from pshal.hal.interfaces.blobfinder import Blob
from pshal.sim_backend.sensors import _compiled, raycast
from pshal.sim_backend.sensors._records import slot_builder
from pshal.sim_backend.sensors.laser import sensor_poses
from pshal.sim_backend.sensors.raycast import Kernel, cast_fan
from pshal.sim_backend.sensors.scene import Scene

_blob = slot_builder(Blob)


@dataclass(frozen=True)
class BlobfinderSpec:
    """Camera geometry. Defaults are Stage's (80 × 60 image, 60° fov, 12 m); the channels are the
    markings the world paints on robots: red (left), green (right), yellow (rear).

    ``vfov`` (radians) defaults to ``fov * height / width`` (square pixels). An empty
    ``channels`` reports every non-zero colour, with id 0.
    """

    width: int = 80
    height: int = 60
    fov: float = math.pi / 3
    range: float = 12.0
    pan: float = 0.0
    object_height: float = 0.3
    vfov: float | None = None
    channels: tuple[int, ...] = (0xFF0000, 0x00FF00, 0xFFFF00)

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            value = getattr(self, name)
            if not (isinstance(value, int | np.integer) and value >= 1):
                raise ValueError(f"BlobfinderSpec: {name} {value!r}; expected an integer ≥ 1 "
                                 "(pixels)")
        if not (0 < self.fov < 2 * math.pi):
            raise ValueError(f"BlobfinderSpec: fov {self.fov!r}; expected 0 < fov < 2π rad")
        if not (math.isfinite(self.range) and self.range > 0):
            raise ValueError(f"BlobfinderSpec: range {self.range!r}; expected finite > 0 m")
        if not self.object_height > 0:
            raise ValueError(f"BlobfinderSpec: object_height {self.object_height!r}; "
                             "expected > 0 m")
        if self.vfov is not None and not (0 < self.vfov < math.pi):
            raise ValueError(f"BlobfinderSpec: vfov {self.vfov!r}; expected 0 < vfov < π rad")
        for c in self.channels:
            if not (0 < c <= 0xFFFFFF):
                raise ValueError(f"BlobfinderSpec: channel colour {c!r}; expected 0x000001 … "
                                 "0xFFFFFF")

    @property
    def vertical_fov(self) -> float:
        """The vertical field of view in radians."""
        return self.vfov if self.vfov is not None else self.fov * self.height / self.width

    @property
    def column_angles(self) -> npt.NDArray[np.float64]:
        """Ray angle of each pixel column in the camera frame, column 0 leftmost (CCW-most)."""
        step = self.fov / self.width
        return self.fov / 2 - (np.arange(self.width, dtype=np.float64) + 0.5) * step


def _channel_ids(colors: np.ndarray, channels: tuple[int, ...]) -> np.ndarray:
    """Channel index of each colour, -1 for colours not reported (and for 0)."""
    ids = np.full(colors.shape, -1, dtype=np.int64)
    if not channels:
        ids[colors != 0] = 0
        return ids
    for k, c in enumerate(channels):
        ids[(colors == c) & (ids < 0)] = k
    return ids


def blobfinder_scans(
    scene: Scene,
    robot_poses: npt.ArrayLike,
    spec: BlobfinderSpec,
    exclude_owner: npt.ArrayLike,
    *,
    kernel: Kernel | None = None,
) -> list[tuple[Blob, ...]]:
    """The blobs each robot's camera sees, left to right; one tuple per robot."""
    origin, heading = sensor_poses(robot_poses, 0.0, 0.0, spec.pan)
    n, w = origin.shape[0], spec.width
    # Cast right to left (increasing angle) through the column centres; image column c is
    # fan ray w - 1 - c, so that column 0 is the leftmost.
    step = spec.fov / w
    dist, seg = cast_fan(scene, origin, heading - spec.fov / 2 + step / 2, step, w, spec.range,
                         exclude_owner, kernel=kernel)
    geometry = (spec.height, spec.object_height / 2, spec.height / spec.vertical_fov)
    if raycast.resolve_kernel(kernel) == "numba":
        runs, ranges = _runs_compiled(seg, dist, scene.color, spec.channels, *geometry)
    else:
        runs, ranges = _runs_numpy(seg, dist, scene.color, spec.channels, *geometry)
    if not runs:
        return [()] * n
    out: list[list[Blob]] = [[] for _ in range(n)]
    last_row = spec.height - 1
    for (r, cid, color, c0, c1, t), rng_m in zip(runs, ranges, strict=True):
        b = last_row - t
        out[r].append(_blob(cid, color, (c1 - c0 + 1) * (b - t + 1), (c0 + c1) // 2,
                            (t + b) // 2, c0, c1, t, b, rng_m))
    return [tuple(blobs) for blobs in out]


@functools.lru_cache(maxsize=32)
def _channel_array(channels: tuple[int, ...]) -> np.ndarray:
    array = np.asarray(channels, dtype=np.uint32)
    array.setflags(write=False)
    return array


def _runs_compiled(seg: np.ndarray, dist: np.ndarray, color: np.ndarray,
                   channels: tuple[int, ...], height: int, half_object: float,
                   px_per_rad: float) -> tuple[list[list[int]], list[float]]:
    runs = np.empty((seg.size, 6), dtype=np.int64)
    ranges = np.empty(seg.size)
    k = _compiled.blob_runs(seg, dist, color, _channel_array(channels), height, half_object,
                            px_per_rad, runs, ranges)
    return runs[:k].tolist(), ranges[:k].tolist()


def _runs_numpy(seg: np.ndarray, dist: np.ndarray, color: np.ndarray,
                channels: tuple[int, ...], height: int, half_object: float,
                px_per_rad: float) -> tuple[list[list[int]], list[float]]:
    """``(row, id, colour, left, right, top)`` and mean range of every reported run, as
    :func:`sim_backend.sensors._compiled.blob_runs` computes them."""
    w = seg.shape[1]
    dist = dist[:, ::-1]
    colors = np.append(color, np.uint32(0))[seg[:, ::-1]]
    ids = _channel_ids(colors, channels)
    # A run starts where the colour differs from the left neighbour and ends where it differs
    # from the right one; flattened row-major, starts and ends pair up in order.
    seen = ids >= 0
    change = colors[:, 1:] != colors[:, :-1]
    starts = seen.copy()
    starts[:, 1:] &= change
    ends = seen.copy()
    ends[:, :-1] &= change
    rs, cs = np.nonzero(starts)
    ce = np.nonzero(ends)[1]
    flat_d = np.where(seen, dist, 0.0).reshape(-1)
    csum = np.concatenate(([0.0], np.cumsum(flat_d)))
    mean_range = (csum[rs * w + ce + 1] - csum[rs * w + cs]) / (ce - cs + 1)
    top = np.floor(0.5 * height - np.arctan(half_object / mean_range) * px_per_rad + 0.5)
    top = np.clip(top, 0, (height - 1) // 2).astype(np.int64)
    runs = np.column_stack((rs, ids[rs, cs], colors[rs, cs], cs, ce, top)).astype(np.int64)
    return runs.tolist(), mean_range.tolist()
