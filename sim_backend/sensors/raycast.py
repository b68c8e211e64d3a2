"""Rays against segments: the one geometric kernel under every sensor.

A ray from ``o`` with direction ``d = (cos θ, sin θ)`` meets the segment ``a + u (b - a)``,
``0 ≤ u ≤ 1``, at distance ``t = (w × e) / (d × e)`` with ``w = a - o``, ``e = b - a`` and
``u = (w × d) / (d × e)`` (``×`` the 2-D cross product). All rays of all robots are intersected
with the candidate segments of their robot in one array pass.

Edge cases, decided once here:

* A segment parallel to a ray (``d × e = 0``) is never hit, also when collinear with it: a
  zero-width edge seen exactly edge-on. The division then gives ±inf or NaN, which the range
  tests reject (no NaN escapes).
* A ray that *starts* on a segment does not hit that segment (``t`` must exceed
  :data:`T_EPSILON_M`): a sensor sitting on a surface sees away from it, as in every ray tracer's
  self-intersection rule. Segments of zero length are never hit.
* Hits exactly at a segment's end point count (``u`` may overshoot ``[0, 1]`` by
  :data:`U_TOLERANCE`), so a ray through the shared corner of two sides of a closed box never
  slips through it.
* Hits beyond ``max_range`` are misses: ``dist = inf``, ``seg = -1``.
* Segments owned by a robot are the sides of its closed counter-clockwise box (as
  :func:`~sim_backend.sensors.scene.build_scene` makes them) and are one-sided: a side is seen
  only from outside the box. For a ray from outside this changes nothing (the far sides are
  always behind the near ones) and halves the work; a sensor that ends up inside another robot's
  box (robots pressed into each other) sees out of it rather than reading ~0 on every ray.

Segments are culled per ray origin by their bounding box against the square of side
``2 max_range`` round the origin before any ray is tested (through a uniform grid in large
scenes, :func:`scene_grid`), which is what keeps 500 robots in a large world affordable.
:func:`cast_fan`, for evenly spaced rays (laser, blobfinder), goes further: each segment is
intersected only with the rays inside the angle it subtends, so the work is about one test per
ray and segment it crosses, not rays × segments.

Two implementations give the same answers: compiled loops (:mod:`._compiled`, numba) when numba
is installed, which is the default, and plain numpy otherwise (same algorithms, 10–50× slower).
``kernel="numpy"`` or ``"numba"`` picks one explicitly (tests compare them; the benchmark times
both). Ties (a ray through the exact corner two segments share) go to either segment.
"""

from __future__ import annotations

import functools
import math
from typing import Literal

import numpy as np
import numpy.typing as npt

from pshal.sim_backend.sensors import _compiled
from pshal.sim_backend.sensors.scene import Scene

Kernel = Literal["numba", "numpy"]

#: The kernel used when none is asked for: numba's if it is installed.
DEFAULT_KERNEL: Kernel = "numba" if _compiled.AVAILABLE else "numpy"

#: A hit closer than this (metres) to the ray's origin is ignored (self-intersection rule).
T_EPSILON_M = _compiled.T_EPSILON_M
#: Allowed overshoot of the segment parameter ``u`` beyond [0, 1] (closes corners).
U_TOLERANCE = _compiled.U_TOLERANCE
#: Upper bound of elements per intermediate (rows × candidates × beams) array.
CHUNK_ELEMENTS = 1 << 17
#: Scenes with at least this many segments get a uniform grid for the compiled kernels' culling.
GRID_MIN_SEGMENTS = 256
#: Grid cell side (m); larger when needed to keep the cell count near 4 per segment.
GRID_CELL_M = 2.0

Grid = tuple[np.ndarray, np.ndarray, float, float, float, int, int]
_NO_GRID_ITEMS = np.zeros(1, dtype=np.int64)
_NO_GRID: Grid = (_NO_GRID_ITEMS, _NO_GRID_ITEMS, 0.0, 0.0, 1.0, 0, 0)


def scene_grid(scene: Scene) -> Grid:
    """The compiled kernels' grid over ``scene``'s segments (cell start offsets, segment
    indices, origin x, y, 1 / cell side, cells along x, y), built on first use and kept with the
    scene; "no grid" (0 cells) for small scenes, where scanning every segment is cheaper."""
    cached = scene._cache.get("grid")
    if cached is not None:
        return cached  # type: ignore[return-value]
    grid = _NO_GRID
    if scene.size >= GRID_MIN_SEGMENTS:
        grid = _compiled.build_grid(scene.a, scene.b, GRID_CELL_M, 4.0)
    scene._cache["grid"] = grid
    return grid


def _validate(origins: npt.ArrayLike, angles: npt.ArrayLike, max_range: float,
              exclude_owner: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    o = np.asarray(origins, dtype=np.float64)
    th = np.asarray(angles, dtype=np.float64)
    ex = np.asarray(exclude_owner, dtype=np.int64)
    if th.ndim != 2:
        raise ValueError(f"cast_rays: angles have shape {th.shape}; expected (R, B)")
    r = th.shape[0]
    if o.shape != (r, 2):
        raise ValueError(f"cast_rays: origins have shape {o.shape}; expected ({r}, 2), one per "
                         "row of angles")
    if ex.shape != (r,):
        raise ValueError(f"cast_rays: exclude_owner has shape {ex.shape}; expected ({r},)")
    if not (np.isfinite(max_range) and max_range > 0):
        raise ValueError(f"cast_rays: max_range {max_range!r}; expected a finite value > 0 m")
    if not (np.all(np.isfinite(o)) and np.all(np.isfinite(th))):
        raise ValueError("cast_rays: origins and angles must be finite")
    return o, th, ex


def candidate_segments(scene: Scene, origins: np.ndarray, max_range: float,
                       exclude_owner: np.ndarray) -> np.ndarray:
    """``(R, S)`` bool: segments whose bounding box comes within ``max_range`` (per axis) of each
    origin and that the origin's robot does not own."""
    lo = np.minimum(scene.a, scene.b)
    hi = np.maximum(scene.a, scene.b)
    ox = origins[:, 0:1]
    oy = origins[:, 1:2]
    cand = (lo[:, 0] <= ox + max_range) & (hi[:, 0] >= ox - max_range)
    cand &= (lo[:, 1] <= oy + max_range) & (hi[:, 1] >= oy - max_range)
    # exclude_owner -1 means "exclude nothing", not "exclude the walls" (whose owner is -1).
    excluded = np.where(exclude_owner < 0, np.iinfo(np.int64).min, exclude_owner)
    cand &= scene.owner[None, :] != excluded[:, None]
    return cand


def resolve_kernel(kernel: Kernel | None) -> Kernel:
    """The kernel to use: ``kernel``, or :data:`DEFAULT_KERNEL` when ``None``."""
    if kernel is None:
        return DEFAULT_KERNEL
    if kernel == "numba" and not _compiled.AVAILABLE:
        raise ValueError("kernel 'numba' asked for, but numba is not installed "
                         "(pip install numba, or use kernel='numpy')")
    if kernel not in ("numba", "numpy"):
        raise ValueError(f"kernel {kernel!r}; expected 'numba' or 'numpy'")
    return kernel


def cast_rays(
    scene: Scene,
    origins: npt.ArrayLike,
    angles: npt.ArrayLike,
    max_range: float,
    exclude_owner: npt.ArrayLike,
    *,
    kernel: Kernel | None = None,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]:
    """Nearest hit of every ray: ``dist (R, B)`` metres and ``seg (R, B)`` segment index.

    Row ``r`` holds ``B`` rays from ``origins[r]`` at world-frame ``angles[r]`` (radians, CCW from
    +x). Segments with ``scene.owner == exclude_owner[r]`` are invisible to row ``r`` (pass -1 to
    exclude nothing). No hit within ``max_range`` → ``dist = inf``, ``seg = -1``.
    """
    o, th, ex = _validate(origins, angles, max_range, exclude_owner)
    rows, beams = th.shape
    if resolve_kernel(kernel) == "numba":
        dist = np.empty((rows, beams))
        seg = np.empty((rows, beams), dtype=np.int64)
        _compiled.rays(scene.a, scene.b, scene.owner, *scene_grid(scene),
                       _compiled.kernel_array(o), np.cos(th), np.sin(th), float(max_range),
                       _compiled.kernel_array(ex), dist, seg)
        return dist, seg
    return _cast_rays_numpy(scene, o, th, float(max_range), ex)


@functools.lru_cache(maxsize=64)
def _fan_directions(step: float, count: int) -> tuple[np.ndarray, np.ndarray]:
    """cos, sin of ``i * step`` for ``i < count`` (read-only, cached per fan shape)."""
    rel = np.arange(count, dtype=np.float64) * step
    c, s = np.cos(rel), np.sin(rel)
    c.setflags(write=False)
    s.setflags(write=False)
    return c, s


def cast_fan(
    scene: Scene,
    origins: npt.ArrayLike,
    start: npt.ArrayLike,
    step: float,
    count: int,
    max_range: float,
    exclude_owner: npt.ArrayLike,
    *,
    kernel: Kernel | None = None,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]:
    """:func:`cast_rays` for evenly spaced rays: ray ``i`` of row ``r`` points at
    ``start[r] + i * step`` (world frame, ``step > 0`` rad, ``i < count``).

    The compiled kernel tests each ray only against the segments whose subtended angle contains
    it, which is what makes the laser and the blobfinder cheap.
    """
    if not (isinstance(count, int | np.integer) and count >= 1):
        raise ValueError(f"cast_fan: count {count!r}; expected an integer ≥ 1")
    if not (step > 0 or (count == 1 and step == 0)):
        raise ValueError(f"cast_fan: step {step!r}; expected > 0 rad")
    th0 = np.asarray(start, dtype=np.float64)
    if th0.ndim != 1:
        raise ValueError(f"cast_fan: start has shape {th0.shape}; expected (R,)")
    o = np.asarray(origins, dtype=np.float64)
    ex = np.asarray(exclude_owner, dtype=np.int64)
    rows = th0.shape[0]

    if o.shape != (rows, 2) or ex.shape != (rows,):
        raise ValueError(f"cast_fan: origins {o.shape} / exclude_owner {ex.shape}; expected "
                         f"({rows}, 2) / ({rows},), one per start angle")
    if not (math.isfinite(max_range) and max_range > 0):
        raise ValueError(f"cast_fan: max_range {max_range!r}; expected a finite value > 0 m")
    if resolve_kernel(kernel) == "numpy":
        if not (np.isfinite(o).all() and np.isfinite(th0).all()):
            raise ValueError("cast_fan: origins and start angles must be finite")
        return _cast_fan_numpy(scene, o, th0, float(step), int(count), float(max_range), ex)
    # The compiled kernel itself rejects non-finite origins and angles (cheaper than here).
    cos_i, sin_i = _fan_directions(float(step), int(count))
    dist = np.empty((rows, count))
    seg = np.empty((rows, count), dtype=np.int64)
    _compiled.fan(scene.a, scene.b, scene.owner, *scene_grid(scene),
                  _compiled.kernel_array(o), _compiled.kernel_array(th0), cos_i, sin_i,
                  float(step), float(max_range), _compiled.kernel_array(ex), dist, seg)
    return dist, seg


def _cast_fan_numpy(scene: Scene, o: np.ndarray, th0: np.ndarray, step: float, count: int,
                    max_range: float, ex: np.ndarray
                    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]:
    """The fan in numpy: every (origin, candidate segment) pair gives the window of rays inside
    the angle the segment subtends; only those (ray, segment) pairs are intersected, and the
    nearest hit per ray is kept with a scatter-minimum."""
    rows = th0.shape[0]
    dist = np.full(rows * count, np.inf)
    seg = np.full(rows * count, -1, dtype=np.int64)
    pr, ps = np.nonzero(candidate_segments(scene, o, max_range, ex))
    w_a = scene.a[ps] - o[pr]
    w_b = scene.b[ps] - o[pr]
    e = w_b - w_a
    wxe = w_a[:, 0] * e[:, 1] - w_a[:, 1] * e[:, 0]
    elen = np.hypot(e[:, 0], e[:, 1])
    keep = (np.abs(wxe) > _compiled.COLLINEAR_M * elen) & (np.abs(wxe) <= max_range * elen)
    keep &= ~((wxe > 0) & (scene.owner[ps] >= 0))  # far sides of robots' boxes
    pr, ps, w_a, w_b, e, wxe = pr[keep], ps[keep], w_a[keep], w_b[keep], e[keep], wxe[keep]
    two_pi = 2 * math.pi
    fa = np.arctan2(w_a[:, 1], w_a[:, 0]) - th0[pr]
    fb = np.arctan2(w_b[:, 1], w_b[:, 0]) - th0[pr]
    d = (fb - fa + math.pi) % two_pi - math.pi
    slack = 1e-9
    lo = (np.where(d >= 0, fa, fb) - slack) % two_pi
    span = np.abs(d) + 2 * slack
    # Rays i with i * step ≡ [lo, lo + span] (mod 2π), one window per turn of the fan.
    turns = int((count - 1) * step / two_pi) if step > 0 else 0
    inv = 1.0 / step if step > 0 else 1.0
    first, length = [], []
    for m in range(-1, turns + 1):
        base = lo + m * two_pi
        i0 = np.maximum(np.ceil(base * inv), 0)
        i1 = np.minimum(np.floor((base + span) * inv), count - 1)
        first.append(i0.astype(np.int64))
        length.append(np.maximum(i1 - i0 + 1, 0).astype(np.int64))
    pair = np.tile(np.arange(pr.size), turns + 2)
    starts = np.concatenate(first)
    counts = np.concatenate(length)
    total = int(counts.sum())
    if total == 0:
        return dist.reshape(rows, count), seg.reshape(rows, count)
    ray = np.arange(total) - np.repeat(np.cumsum(counts) - counts - starts, counts)
    elem = np.repeat(pair, counts)
    rr = pr[elem]
    angle = th0[rr] + ray * step
    c, sn = np.cos(angle), np.sin(angle)
    ex_, ey_ = e[elem, 0], e[elem, 1]
    wx, wy = w_a[elem, 0], w_a[elem, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        den = c * ey_ - sn * ex_
        t = wxe[elem] / den
        u = (wx * sn - wy * c) / den
    ok = (t > T_EPSILON_M) & (t <= max_range) & (u >= -U_TOLERANCE) & (u <= 1 + U_TOLERANCE)
    flat = rr * count + ray
    t = np.where(ok, t, np.inf)
    np.minimum.at(dist, flat, t)
    win = ok & (t == dist[flat])
    seg[flat[win]] = ps[elem[win]]
    return dist.reshape(rows, count), seg.reshape(rows, count)


def _cast_rays_numpy(scene: Scene, o: np.ndarray, th: np.ndarray, max_range: float,
                     ex: np.ndarray) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]:
    rows, beams = th.shape
    dist = np.full((rows, beams), np.inf)
    seg = np.full((rows, beams), -1, dtype=np.int64)
    if rows == 0 or beams == 0 or scene.size == 0:
        return dist, seg
    cand = candidate_segments(scene, o, max_range, ex)
    pr, ps = np.nonzero(cand)
    if pr.size == 0:
        return dist, seg
    # Pad each row's candidate list to the longest one; padding slots get zero-length segments
    # at the origin (w = e = 0), which give t = NaN and are rejected like any miss.
    counts = np.bincount(pr, minlength=rows)
    width = int(counts.max())
    slot = np.arange(pr.size) - (np.cumsum(counts) - counts)[pr]
    idx = np.zeros((rows, width), dtype=np.int64)
    idx[pr, slot] = ps
    e = np.zeros((rows, width, 2))
    e[pr, slot] = scene.b[ps] - scene.a[ps]
    w = np.zeros((rows, width, 2))
    w[pr, slot] = scene.a[ps] - o[pr]
    # The far sides of robots' boxes are hidden behind their near sides: drop them (as the
    # compiled kernels do), which also makes a sensor inside another robot's box see out of it.
    back = (w[..., 0] * e[..., 1] - w[..., 1] * e[..., 0] > 0) & (scene.owner[idx] >= 0)
    e[back] = 0.0
    w[back] = 0.0
    cos_t = np.cos(th)
    sin_t = np.sin(th)
    step = max(1, CHUNK_ELEMENTS // (width * beams))
    with np.errstate(divide="ignore", invalid="ignore"):
        for r0 in range(0, rows, step):
            sl = slice(r0, r0 + step)
            ex_, ey_ = e[sl, :, 0:1], e[sl, :, 1:2]
            wx, wy = w[sl, :, 0:1], w[sl, :, 1:2]
            c = cos_t[sl, None, :]
            s = sin_t[sl, None, :]
            denom = c * ey_ - s * ex_
            t = (wx * ey_ - wy * ex_) / denom
            u = (wx * s - wy * c) / denom
            ok = (t > T_EPSILON_M) & (t <= max_range) & (u >= -U_TOLERANCE)
            ok &= u <= 1.0 + U_TOLERANCE
            t = np.where(ok, t, np.inf)
            best = np.argmin(t, axis=1)
            d = np.take_along_axis(t, best[:, None, :], axis=1)[:, 0, :]
            hit = np.isfinite(d)
            dist[sl] = d
            seg[sl] = np.where(hit, np.take_along_axis(idx[sl], best, axis=1), -1)
    return dist, seg
