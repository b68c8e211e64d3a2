"""Recording frames: a backend's snapshot of every robot's newest samples, once per tick.

A backend that can describe all its robots' newest samples at once (the simulator) is a
:class:`FrameSource`: the recorder then logs one frame per tick instead of wrapping every
device's ``latest()`` (a copy per tick instead of microseconds per sample). The frame is the
backend's own block of bytes; hal never knows its layout. The writer decodes it with the
:class:`FrameCodec` the layout names (``layout["codec"]``), resolved by name like a backend
(:data:`FRAME_CODECS`, or ``module:attr``, or the ``pshal.frame_codecs`` entry-point group),
into a :class:`Frame`.

The velocity-command journal is part of the same contract: the backend keeps every
``set_cmd_vel`` as float64 quadruples (robot index, vx, va, vy) in native byte order
(:func:`journal_commands` reads them), handed over with each tick's frame.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from typing import Any, NamedTuple, Protocol, runtime_checkable

from pshal.hal.errors import LogError
from pshal.hal.registry import UnknownBackendError, _table, resolve

FRAME_INTERFACES = ("groundtruth", "position2d", "laser", "blobfinder", "fiducial")
"""The interfaces a recording frame carries (``<interface>:0`` of each robot)."""

#: Built-in frame codecs: name → ``module:attr`` (never imported here).
FRAME_CODECS: dict[str, str] = {"sim": "pshal.sim_backend.frame:CODEC"}
FRAME_CODEC_GROUP = "pshal.frame_codecs"


class Frame(NamedTuple):
    """One tick of every robot's newest samples, as plain values. ``truth``, ``odometry``:
    per robot (x, y, yaw) or None; ``velocity`` (vx, vy, va) and ``stall`` per robot;
    ``ranges``: every robot's laser ranges (count × beams float32 bytes) or None,
    ``intensity`` (count × beams uint8 bytes); ``blobs``: per robot [(id, color, area, x, y,
    left, right, top, bottom, range)] or None; ``fiducials``: per robot [(id, (6 pose
    values), (6 upose values))] or None. Every sample is stamped with ``t`` (s)."""

    seq: int
    t: float
    truth: list[tuple[float, float, float]] | None
    odometry: list[tuple[float, float, float]] | None
    velocity: list[tuple[float, float, float]]
    stall: list[bool]
    ranges: bytes | memoryview | None
    intensity: bytes | memoryview | None
    beams: int
    scan_id: int
    blobs: list[list[tuple[Any, ...]]] | None
    fiducials: list[list[tuple[Any, ...]]] | None


class FrameCodec(Protocol):
    """Turns a backend's frame bytes back into a :class:`Frame` (in the writer process)."""

    def decode(self, layout: Mapping[str, Any], data: bytes | memoryview) -> Frame: ...


OnTick = Callable[[float, "memoryview | None", bytes], None]


@runtime_checkable
class FrameSource(Protocol):
    """A backend that hands its robots' samples over as one frame per tick.

    ``recording_layout()``: what every frame's samples share (``count`` robots, ``codec``
    name, ``laser`` per robot (min_angle, max_angle, resolution, max_range) or None,
    ``blobfinder`` per robot (width, height) or None, and whatever the codec needs);
    ``recording_frame()``: this tick's frame (None before the first); ``journal_commands()``:
    keep every velocity command from now on; ``take_command_bytes()``: those given since the
    last call (:func:`journal_commands`'s format); ``record_ticks(on_tick)``: after every step
    call ``on_tick(t, frame, commands)`` (None: stop)."""

    def recording_layout(self) -> dict[str, Any]: ...

    def recording_frame(self) -> memoryview | None: ...

    def journal_commands(self) -> None: ...

    def take_command_bytes(self) -> bytes: ...

    def record_ticks(self, on_tick: OnTick | None) -> None: ...


@functools.cache
def frame_codec(name: str) -> FrameCodec:
    """The codec registered as ``name`` (or ``module:attr``), imported now."""
    table = _table(FRAME_CODECS, FRAME_CODEC_GROUP)
    target = table.get(name, name if ":" in name else None)
    if target is None:
        raise LogError(f"unknown recording frame codec {name!r}; known: "
                       f"{', '.join(sorted(table))}")
    try:
        codec: FrameCodec = resolve(target)
    except (ImportError, UnknownBackendError) as exc:
        raise LogError(f"recording frame codec {name!r}: {exc}") from None
    return codec


def journal_commands(data: bytes | memoryview) -> list[tuple[int, float, float, float]]:
    """A velocity-command journal's bytes as (robot index, vx, va, vy) tuples."""
    view = memoryview(data)
    if view.nbytes % 32:
        raise LogError(f"velocity-command journal of {view.nbytes} bytes: not a whole number "
                       "of (robot, vx, va, vy) float64 quadruples")
    flat = view.cast("B").cast("d").tolist()
    return list(zip(map(int, flat[0::4]), flat[1::4], flat[2::4], flat[3::4], strict=True))
