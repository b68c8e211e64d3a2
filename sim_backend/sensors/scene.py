"""The world as the sensors see it: line segments at one instant, in the world frame.

Every sensor kernel works on a :class:`Scene`: walls, beacons and the four sides of every robot as
segments ``a[i] → b[i]`` (metres), each tagged with who owns it (so a robot never sees its own
body), the colour a blobfinder sees on it, the intensity a laser reports on it and the beacon it
belongs to. The static part (walls, beacons) is a :class:`StaticGeometry` built once; the robots'
boxes are added every tick by :func:`build_scene`, which does no Python work per robot.

Example::

    walls = polyline_segments([[0, 0], [10, 0], [10, 10], [0, 10]], closed=True)
    static = static_geometry(walls, beacon_xy=[[5.0, 5.0]], beacon_size=0.2, beacon_reflect=1)
    scene = build_scene(static, poses, 0.5, 0.4, DEFAULT_SIDE_COLORS)
"""

from __future__ import annotations

import weakref
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from pshal.sim_backend.sensors import _compiled

#: Side indices of a robot's box, in the order :func:`robot_segments` emits them.
FRONT = 0
LEFT = 1
REAR = 2
RIGHT = 3

#: The markings the world paints on every robot: front unmarked, left red, rear yellow,
#: right green (0x00RRGGBB), indexed by FRONT, LEFT, REAR, RIGHT.
DEFAULT_SIDE_COLORS: tuple[int, int, int, int] = (0x000000, 0xFF0000, 0xFFFF00, 0x00FF00)

F64 = npt.NDArray[np.float64]
I32 = npt.NDArray[np.int32]


def _frozen(value: npt.ArrayLike, dtype: npt.DTypeLike, name: str, where: str) -> np.ndarray:
    """``value`` as a read-only array of ``dtype``, never aliasing a caller's writable buffer."""
    try:
        array = np.asarray(value, dtype=dtype)
    except (TypeError, ValueError, OverflowError) as exc:
        raise ValueError(f"{where}: field {name!r} is not convertible to {np.dtype(dtype)}: "
                         f"{exc}") from exc
    if not array.flags.c_contiguous or (array.flags.writeable and not array.flags.owndata):
        array = np.ascontiguousarray(array).copy()
    array.setflags(write=False)
    return array


def _check_fields(obj: _SegmentFields, where: str) -> None:
    object.__setattr__(obj, "a", _frozen(obj.a, np.float64, "a", where))
    object.__setattr__(obj, "b", _frozen(obj.b, np.float64, "b", where))
    count = obj.a.shape[0] if obj.a.ndim == 2 else -1
    for name in ("a", "b"):
        array = getattr(obj, name)
        if array.shape != (count, 2) or array.ndim != 2:
            raise ValueError(f"{where}: field {name!r} has shape {array.shape}; expected (S, 2) "
                             f"with S = {max(count, 0)} segments")
    for name, dtype in (("owner", np.int32), ("color", np.uint32), ("reflect", np.uint8),
                        ("beacon", np.int32)):
        array = _frozen(getattr(obj, name), dtype, name, where)
        if array.shape != (count,):
            raise ValueError(f"{where}: field {name!r} has shape {array.shape}; expected "
                             f"({count},), one value per segment")
        object.__setattr__(obj, name, array)
    if not np.all(np.isfinite(obj.a)) or not np.all(np.isfinite(obj.b)):
        raise ValueError(f"{where}: segment end points must be finite")


@dataclass(frozen=True, eq=False)
class _SegmentFields:
    a: F64
    b: F64
    owner: I32
    color: npt.NDArray[np.uint32]
    reflect: npt.NDArray[np.uint8]
    beacon: I32
    #: Derived data the kernels compute once per scene (e.g. its segment grid); private.
    _cache: dict[str, object] = field(default_factory=dict, init=False, repr=False,
                                      compare=False)

    @property
    def size(self) -> int:
        """Number of segments."""
        return int(self.a.shape[0])


@dataclass(frozen=True, eq=False)
class StaticGeometry(_SegmentFields):
    """Walls and beacons, built once per world. Same fields as :class:`Scene`.

    ``owner`` is -1 for every static segment (robots own none of them).
    """

    def __post_init__(self) -> None:
        _check_fields(self, "StaticGeometry")

    @classmethod
    def empty(cls) -> StaticGeometry:
        return cls(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0, np.int32),
                   np.zeros(0, np.uint32), np.zeros(0, np.uint8), np.zeros(0, np.int32))


@dataclass(frozen=True, eq=False)
class Scene(_SegmentFields):
    """All segments at one instant (world frame, metres), read-only arrays.

    * ``a``, ``b`` — ``(S, 2) float64`` start and end points;
    * ``owner`` — ``(S,) int32`` index of the robot owning the segment, -1 for walls/beacons;
    * ``color`` — ``(S,) uint32`` 0x00RRGGBB marking for the blobfinder, 0 = unmarked;
    * ``reflect`` — ``(S,) uint8`` laser intensity reported on a hit, 0 = ordinary surface;
    * ``beacon`` — ``(S,) int32`` index of the beacon the segment belongs to, -1 otherwise.

    Segments owned by a robot must be the sides of its closed box running counter-clockwise
    (as :func:`build_scene` makes them): the ray kernels treat them as one-sided, seen only from
    outside the box. Walls and beacons are seen from both sides.
    """

    def __post_init__(self) -> None:
        _check_fields(self, "Scene")

    @classmethod
    def _trusted(cls, a: F64, b: F64, owner: I32, color: npt.NDArray[np.uint32],
                 reflect: npt.NDArray[np.uint8], beacon: I32) -> Scene:
        """A scene from arrays already checked, typed and read-only (``build_scene``'s path)."""
        scene = object.__new__(cls)
        for name, value in (("a", a), ("b", b), ("owner", owner), ("color", color),
                            ("reflect", reflect), ("beacon", beacon), ("_cache", {})):
            object.__setattr__(scene, name, value)
        return scene


def _as_poses(poses: npt.ArrayLike, where: str) -> F64:
    array = np.asarray(poses, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"{where}: poses have shape {array.shape}; expected (N, 3) [x, y, yaw]")
    return array


def robot_segments(
    poses: npt.ArrayLike, length: float, width: float, origin_x: float = 0.0
) -> tuple[F64, F64, I32, npt.NDArray[np.int8]]:
    """The four sides of every robot's box.

    Each robot is a ``length × width`` rectangle (along x × along y of the robot frame) centred at
    its pose shifted by ``origin_x`` along its heading. Sides come per robot in the order FRONT,
    LEFT, REAR, RIGHT (left is +y in the robot frame), each running counter-clockwise round the
    box. Returns ``a (4N, 2)``, ``b (4N, 2)``, ``owner (4N,)`` (the robot's index) and
    ``side (4N,)``.
    """
    p = _as_poses(poses, "robot_segments")
    if not (length > 0 and width > 0):
        raise ValueError(f"robot_segments: robot size {length} × {width} m; expected both > 0")
    n = p.shape[0]
    hl, hw = 0.5 * length, 0.5 * width
    # Corners front-right, front-left, rear-left, rear-right (robot frame): side k runs from
    # corner k to corner k+1, which gives FRONT, LEFT, REAR, RIGHT.
    cx = np.array([hl, hl, -hl, -hl]) + origin_x
    cy = np.array([-hw, hw, hw, -hw])
    c = np.cos(p[:, 2])[:, None]
    s = np.sin(p[:, 2])[:, None]
    corners = np.empty((n, 5, 2))
    corners[:, :4, 0] = p[:, 0:1] + c * cx - s * cy
    corners[:, :4, 1] = p[:, 1:2] + s * cx + c * cy
    corners[:, 4] = corners[:, 0]
    a = corners[:, :4].reshape(4 * n, 2)
    b = corners[:, 1:].reshape(4 * n, 2)
    owner = np.repeat(np.arange(n, dtype=np.int32), 4)
    side = np.tile(np.array([FRONT, LEFT, REAR, RIGHT], dtype=np.int8), n)
    return a, b, owner, side


def build_scene(
    static: StaticGeometry,
    poses: npt.ArrayLike,
    length: float,
    width: float,
    side_colors: tuple[int, int, int, int] = DEFAULT_SIDE_COLORS,
    origin_x: float = 0.0,
) -> Scene:
    """The scene at one instant: ``static`` followed by the boxes of the robots at ``poses``.

    Robot ``i`` owns segments ``static.size + 4 i … + 4 i + 3`` (FRONT, LEFT, REAR, RIGHT), coloured
    by ``side_colors`` (indexed by side), with reflect 0 and beacon -1. Called every tick, so it
    only concatenates arrays.
    """
    if len(side_colors) != 4:
        raise ValueError(f"build_scene: side_colors has {len(side_colors)} entries; expected 4 "
                         "(front, left, rear, right)")
    p = _as_poses(poses, "build_scene")
    if not np.isfinite(p).all():
        raise ValueError("build_scene: poses must be finite")
    if not (length > 0 and width > 0):
        raise ValueError(f"build_scene: robot size {length} × {width} m; expected both > 0")
    n = p.shape[0]
    k = static.size
    a = np.empty((k + 4 * n, 2))
    b = np.empty((k + 4 * n, 2))
    a[:k] = static.a
    b[:k] = static.b
    if _compiled.AVAILABLE:
        _compiled.boxes(_compiled.kernel_array(p), 0.5 * length, 0.5 * width, float(origin_x),
                        a, b, k)
    else:
        a[k:], b[k:], _owner, _side = robot_segments(p, length, width, origin_x)
    a.setflags(write=False)
    b.setflags(write=False)
    owner, color, reflect, beacon = _tags(static, n, tuple(int(c) for c in side_colors))
    return Scene._trusted(a, b, owner, color, reflect, beacon)


#: Per static geometry and (robot count, side colours): the owner, color, reflect and beacon
#: arrays of the whole scene. They do not depend on the poses, and read-only arrays can be
#: shared by every tick's scene.
_TAG_CACHE: weakref.WeakKeyDictionary[StaticGeometry, dict[tuple[int, tuple[int, ...]],
                                                             tuple[np.ndarray, ...]]]
_TAG_CACHE = weakref.WeakKeyDictionary()


def _tags(static: StaticGeometry, n: int, side_colors: tuple[int, ...]) -> tuple[np.ndarray, ...]:
    per_static = _TAG_CACHE.setdefault(static, {})
    key = (n, side_colors)
    tags = per_static.get(key)
    if tags is None:
        if len(per_static) > 16:
            per_static.clear()
        tags = (
            np.concatenate((static.owner, np.repeat(np.arange(n, dtype=np.int32), 4))),
            np.concatenate((static.color, np.tile(np.asarray(side_colors, np.uint32), n))),
            np.concatenate((static.reflect, np.zeros(4 * n, dtype=np.uint8))),
            np.concatenate((static.beacon, np.full(4 * n, -1, dtype=np.int32))),
        )
        for t in tags:
            t.setflags(write=False)
        per_static[key] = tags
    return tags


def box_segments(cx: float, cy: float, yaw: float, length: float, width: float
                 ) -> tuple[F64, F64]:
    """The four sides of a ``length × width`` box centred at (cx, cy) with heading ``yaw``.

    Same side order as a robot (FRONT, LEFT, REAR, RIGHT). Returns ``a (4, 2)``, ``b (4, 2)``.
    """
    a, b, _owner, _side = robot_segments([[cx, cy, yaw]], length, width)
    return a, b


def polyline_segments(points: npt.ArrayLike, closed: bool) -> tuple[F64, F64]:
    """Segments joining consecutive ``points (P, 2)``; also the last to the first if ``closed``."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 2:
        raise ValueError(f"polyline_segments: points have shape {p.shape}; expected (P, 2), P ≥ 2")
    if closed:
        return p.copy(), np.roll(p, -1, axis=0)
    return p[:-1].copy(), p[1:].copy()


def static_geometry(
    walls: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
    beacon_xy: npt.ArrayLike | None = None,
    beacon_size: float = 0.1,
    beacon_reflect: int = 1,
    wall_color: int = 0,
    beacon_color: int = 0,
) -> StaticGeometry:
    """Walls ``(a (W, 2), b (W, 2))`` plus one axis-aligned square box per beacon centre.

    Beacon ``k`` (``beacon_xy[k]``) becomes 4 segments of a ``beacon_size`` square with
    ``reflect = beacon_reflect`` and ``beacon = k``; walls get reflect 0 and beacon -1.
    """
    parts_a: list[np.ndarray] = []
    parts_b: list[np.ndarray] = []
    reflect: list[np.ndarray] = []
    beacon: list[np.ndarray] = []
    color: list[np.ndarray] = []
    if walls is not None:
        wa = np.asarray(walls[0], dtype=np.float64).reshape(-1, 2)
        wb = np.asarray(walls[1], dtype=np.float64).reshape(-1, 2)
        if wa.shape != wb.shape:
            raise ValueError(f"static_geometry: wall starts {wa.shape} and ends {wb.shape} differ")
        parts_a.append(wa)
        parts_b.append(wb)
        reflect.append(np.zeros(len(wa), np.uint8))
        beacon.append(np.full(len(wa), -1, np.int32))
        color.append(np.full(len(wa), wall_color, np.uint32))
    if beacon_xy is not None:
        xy = np.asarray(beacon_xy, dtype=np.float64).reshape(-1, 2)
        if not 0 <= beacon_reflect <= 255:
            raise ValueError(f"static_geometry: beacon_reflect {beacon_reflect}; expected 0…255")
        for k, (x, y) in enumerate(xy):
            ba, bb = box_segments(float(x), float(y), 0.0, beacon_size, beacon_size)
            parts_a.append(ba)
            parts_b.append(bb)
            reflect.append(np.full(4, beacon_reflect, np.uint8))
            beacon.append(np.full(4, k, np.int32))
            color.append(np.full(4, beacon_color, np.uint32))
    if not parts_a:
        return StaticGeometry.empty()
    total = sum(len(p) for p in parts_a)
    return StaticGeometry(
        np.concatenate(parts_a), np.concatenate(parts_b), np.full(total, -1, np.int32),
        np.concatenate(color), np.concatenate(reflect), np.concatenate(beacon),
    )


def concatenate_static(parts: Sequence[StaticGeometry]) -> StaticGeometry:
    """Several static geometries as one (beacon indices are kept as given)."""
    if not parts:
        return StaticGeometry.empty()
    return StaticGeometry(*(np.concatenate([getattr(p, f) for p in parts])
                            for f in ("a", "b", "owner", "color", "reflect", "beacon")))
