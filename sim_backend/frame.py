"""The simulator's packed recording frame: one tick of every robot's readings as one block.

The simulator hands a recorder each tick's readings as the block its compiled sensing kernel
filled (:class:`~sim_backend.sensing.FrameRecord`); the recorder copies it into its writer's
ring as it is, and the writer decodes it with :data:`CODEC`, which it finds by the name the
simulator's ``recording_layout()`` gives (``"codec": "sim"``, see
:data:`hal.frames.FRAME_CODECS`). hal never names this layout.

A packed frame is, in native byte order (the writer runs on the recording machine):
:data:`PACKED_HEAD`, then the blocks of :func:`block_offsets`, each starting on 8 bytes.
Its fiducial items have the pose (x, y, 0, 0, 0, 0) and the uncertainty
``layout["fiducial_upose"]``.
"""

from __future__ import annotations

import functools
import struct
from collections.abc import Mapping
from typing import Any, NamedTuple

from pshal.hal.errors import LogError
from pshal.hal.frames import Frame

FRAME_VERSION = 3
"""The packed frame's layout version (``layout["version"]``)."""

PACKED_HEAD = struct.Struct("=qdqiiii")
"""A packed frame's head: seq, time s, scan id, robots n, laser beams b (-1: no laser
readings), blobs k and fiducial items j (-1: no blob or fiducial readings)."""


def block_offsets(n: int, beams: int, k: int, j: int) -> tuple[int, int, int, int, int, int,
                                                                int, int, int]:
    """Where each block of a packed frame of ``n`` robots, ``beams`` laser beams, ``k`` blobs
    and ``j`` fiducial items (negative counts: no such block) starts, in bytes, and its end:
    motion (float64 (7n,): every robot's odometry x, y, yaw, then every velocity vx, vy, va,
    then every stall 0/1), truth (float64 (n, 3)), laser ranges (float32 (n, b)), intensity
    (uint8 (n, b), padded to 8), blob rows (int64 (k, 10): robot, id, color, area, x, y,
    left, right, top, bottom, robot ascending), blob ranges (float64 (k,)), fiducial rows
    (int64 (j, 2): robot, id), fiducial x, y (float64 (j, 2)).

    The one table of the layout: the compiled kernel calls it too (plain integer arithmetic,
    so numba compiles it as it is)."""
    motion = 40                                  # PACKED_HEAD.size
    truth = motion + 56 * n
    ranges = truth + 24 * n
    m = n * max(beams, 0)
    intensity = ranges + 4 * m
    blob_rows = intensity + ((m + 7) & ~7)
    blob_ranges = blob_rows + 80 * max(k, 0)
    fiducial_rows = blob_ranges + 8 * max(k, 0)
    fiducial_xy = fiducial_rows + 16 * max(j, 0)
    return (motion, truth, ranges, intensity, blob_rows, blob_ranges, fiducial_rows,
            fiducial_xy, fiducial_xy + 16 * max(j, 0))


assert block_offsets(0, 0, 0, 0)[0] == PACKED_HEAD.size


class PackedOffsets(NamedTuple):
    """:func:`block_offsets` by name."""

    motion: int
    truth: int
    ranges: int
    intensity: int
    blob_rows: int
    blob_ranges: int
    fiducial_rows: int
    fiducial_xy: int
    end: int


@functools.lru_cache(maxsize=256)
def packed_offsets(n: int, beams: int, k: int, j: int) -> PackedOffsets:
    """:func:`block_offsets` as a named tuple (cached: the writer asks once per frame)."""
    return PackedOffsets(*block_offsets(n, beams, k, j))


class PackedFrameCodec:
    """Decodes the simulator's packed frames for the writer (a :class:`hal.frames.FrameCodec`)."""

    def decode(self, layout: Mapping[str, Any], data: bytes | memoryview) -> Frame:
        """The frame of the block ``data``; a :class:`LogError` for a layout of another
        version or a block whose size does not match its head."""
        if layout.get("version") != FRAME_VERSION:
            raise LogError(f"recording frame layout version {layout.get('version')!r}; "
                           f"expected {FRAME_VERSION}")
        view = memoryview(data)
        if view.nbytes < PACKED_HEAD.size:
            raise LogError(f"packed recording frame of {view.nbytes} bytes: shorter than its "
                           "head")
        seq, t, scan_id, n, beams, k, j = PACKED_HEAD.unpack_from(view, 0)
        at = packed_offsets(n, beams, k, j)
        if n != int(layout["count"]) or view.nbytes != at.end:
            raise LogError(f"packed recording frame {seq}: {view.nbytes} bytes for {n} robots, "
                           f"{beams} beams, {k} blobs, {j} fiducial items (expected {at.end} "
                           f"bytes and {layout['count']} robots)")
        # memoryview casts, not numpy: a few C calls per block (the writer decodes every
        # frame); the motion block and the truth after it in one.
        v: list[Any] = view[at.motion:at.ranges].cast("d").tolist()
        m = 7 * n
        odometry = list(zip(v[0:3 * n:3], v[1:3 * n:3], v[2:3 * n:3], strict=True))
        velocity = list(zip(v[3 * n:6 * n:3], v[3 * n + 1:6 * n:3], v[3 * n + 2:6 * n:3],
                            strict=True))
        stall = [s != 0.0 for s in v[6 * n:m]]
        truth = list(zip(v[m::3], v[m + 1::3], v[m + 2::3], strict=True))
        ranges = intensity = None
        if beams >= 0:            # views of the frame's bytes, not copies
            ranges = view[at.ranges:at.intensity]
            intensity = view[at.intensity:at.intensity + n * beams]
        blobs: list[list[tuple[Any, ...]]] | None = None
        fiducials: list[list[tuple[Any, ...]]] | None = None
        if k >= 0:
            blobs = [[] for _ in range(n)]
            flat = view[at.blob_rows:at.blob_ranges].cast("q").tolist()
            for i, rng in enumerate(view[at.blob_ranges:at.fiducial_rows].cast("d").tolist()):
                row = flat[10 * i:10 * i + 10]
                blobs[row[0]].append((*row[1:], rng))
            upose = tuple(layout["fiducial_upose"])
            fiducials = [[] for _ in range(n)]
            ids = view[at.fiducial_rows:at.fiducial_xy].cast("q").tolist()
            xy = view[at.fiducial_xy:at.end].cast("d").tolist()
            for r, fid, x, y in zip(ids[0::2], ids[1::2], xy[0::2], xy[1::2], strict=True):
                fiducials[r].append((fid, (x, y, 0.0, 0.0, 0.0, 0.0), upose))
        return Frame(seq, t, truth, odometry, velocity, stall, ranges, intensity,
                     max(beams, 0), scan_id, blobs, fiducials)


CODEC = PackedFrameCodec()
"""What ``"codec": "sim"`` names (:data:`hal.frames.FRAME_CODECS`)."""
