"""Compiled (numba) loops behind :mod:`sim_backend.sensors.raycast` and the fiducial sensor.

The numpy kernels in ``raycast.py`` are exact but pay numpy's per-call overhead many times per
tick and test every ray against every nearby segment. These loops do the same arithmetic with
the same edge-case rules, in one pass, and for a fan of evenly spaced rays (laser, blobfinder)
visit only the rays inside the angle each segment subtends, so their cost grows with the number
of rays times the few segments each ray crosses, not rays × segments.

In a large world each ray origin looks up its candidate segments in a uniform grid
(:func:`build_grid`, built once per scene) instead of scanning every segment.

Imported only when numba is installed; :data:`AVAILABLE` says whether it is. Functions are
compiled on first use and cached on disk (``cache=True``); :func:`warm_up` does that up front.
"""

from __future__ import annotations

import importlib
import math
from typing import Any

import numpy as np

from pshal.sim_backend.frame import block_offsets

numba: Any
try:
    numba = importlib.import_module("numba")
    cgutils: Any = importlib.import_module("numba.core.cgutils")
    llvm_ir: Any = importlib.import_module("llvmlite.ir")
    intrinsic: Any = importlib.import_module("numba.extending").intrinsic
except ImportError:  # pragma: no cover - exercised only without numba
    numba = None

    def intrinsic(fn: Any) -> Any:
        return fn

AVAILABLE = numba is not None

#: Same rules as the numpy kernels (see ``raycast.py``).
T_EPSILON_M = 1e-9
U_TOLERANCE = 1e-9
#: Widening (radians) of the angle a segment subtends before picking the rays to test. It
#: exceeds the error of :func:`fast_atan2` (≤ 0.0016 rad); the exact test then decides, so the
#: approximation only costs the odd extra ray tested, never a missed one (nor a ray through a
#: shared corner dropped by rounding).
ANGLE_SLACK = 0.005
#: A segment subtending more than π minus this is nearly "around" the origin (the origin lies
#: almost on it); its window is then taken from exact atan2, as the approximate one could pick
#: the wrong side.
NEAR_PI = 0.05
#: |w × e| ≤ this × |e| (m) means the ray origin lies on the segment's line: edge-on, no hit.
COLLINEAR_M = 1e-12
#: Margin (m) by which both end points must lie beyond a fan's edge line to skip a segment.
WEDGE_M = 1e-9


def kernel_array(x: np.ndarray) -> np.ndarray:
    """``x`` as the kernels are typed for: C-contiguous and writable (a read-only or strided
    argument would make numba compile another specialisation on the spot)."""
    if x.flags.c_contiguous and x.flags.writeable:
        return x
    return np.array(x, order="C")


def _jit(fn: Any) -> Any:
    if numba is None:  # pragma: no cover
        return fn
    return numba.njit(cache=True, nogil=True, error_model="numpy")(fn)


@_jit
def fast_atan2(y: float, x: float) -> float:
    """atan2 within 0.0016 rad, several times cheaper than libm's: the octant's atan(z),
    0 ≤ z ≤ 1, as π/4 z - z (z - 1)(0.2447 + 0.0663 z) (Rajan, Wang, Inkol & Joyal 2006)."""
    ax = abs(x)
    ay = abs(y)
    if ax >= ay:
        if ax == 0.0:
            return 0.0
        z = ay / ax
        angle = 0.7853981633974483 * z - z * (z - 1.0) * (0.2447 + 0.0663 * z)
    else:
        z = ax / ay
        angle = 1.5707963267948966 - (
            0.7853981633974483 * z - z * (z - 1.0) * (0.2447 + 0.0663 * z))
    if x < 0.0:
        angle = math.pi - angle
    return -angle if y < 0.0 else angle


@_jit
def build_grid(a: Any, b: Any, min_cell: float, cells_per_segment: float
               ) -> tuple[Any, Any, float, float, float, int, int]:
    """A uniform grid over the segments' bounding box, cells of side ``min_cell`` or more (so
    that there are at most about ``cells_per_segment`` cells per segment): cell ``(i, j)``
    (``i`` along x) lists, in ``items[start[j * nx + i]:start[j * nx + i + 1]]``, every segment
    whose bounding box overlaps it. Returns ``start, items, x0, y0, 1 / cell, nx, ny``."""
    nseg = a.shape[0]
    x0 = np.inf
    y0 = np.inf
    x1 = -np.inf
    y1 = -np.inf
    for s in range(nseg):
        x0 = min(x0, a[s, 0], b[s, 0])
        x1 = max(x1, a[s, 0], b[s, 0])
        y0 = min(y0, a[s, 1], b[s, 1])
        y1 = max(y1, a[s, 1], b[s, 1])
    cell = max(min_cell, math.sqrt((x1 - x0) * (y1 - y0) / (cells_per_segment * nseg)))
    nx = int((x1 - x0) / cell) + 1
    ny = int((y1 - y0) / cell) + 1
    inv_cell = 1.0 / cell
    counts = np.zeros(nx * ny + 1, dtype=np.int64)
    for s in range(nseg):
        i0, i1, j0, j1 = _cell_range(min(a[s, 0], b[s, 0]), max(a[s, 0], b[s, 0]),
                                     min(a[s, 1], b[s, 1]), max(a[s, 1], b[s, 1]),
                                     x0, y0, inv_cell, nx, ny)
        for j in range(j0, j1 + 1):
            for i in range(i0, i1 + 1):
                counts[j * nx + i + 1] += 1
    start = np.cumsum(counts)
    items = np.empty(start[-1], dtype=np.int64)
    fill = start[:-1].copy()
    for s in range(nseg):
        i0, i1, j0, j1 = _cell_range(min(a[s, 0], b[s, 0]), max(a[s, 0], b[s, 0]),
                                     min(a[s, 1], b[s, 1]), max(a[s, 1], b[s, 1]),
                                     x0, y0, inv_cell, nx, ny)
        for j in range(j0, j1 + 1):
            for i in range(i0, i1 + 1):
                items[fill[j * nx + i]] = s
                fill[j * nx + i] += 1
    return start, items, x0, y0, inv_cell, nx, ny


@_jit
def _cell_range(xmin: float, xmax: float, ymin: float, ymax: float, x0: float, y0: float,
                inv_cell: float, nx: int, ny: int) -> tuple[int, int, int, int]:
    i0 = min(max(math.floor((xmin - x0) * inv_cell), 0), nx - 1)
    i1 = min(max(math.floor((xmax - x0) * inv_cell), 0), nx - 1)
    j0 = min(max(math.floor((ymin - y0) * inv_cell), 0), ny - 1)
    j1 = min(max(math.floor((ymax - y0) * inv_cell), 0), ny - 1)
    return i0, i1, j0, j1


@_jit
def gather(a: Any, b: Any, owner: Any, exclude: int, xmin: float, xmax: float, ymin: float,
           ymax: float, gstart: Any, gitems: Any, gx0: float, gy0: float, inv_cell: float,
           nx: int, ny: int, stamp: Any, query: int, out: Any) -> int:
    """Indices of the segments not owned by ``exclude`` (-1: none excluded) whose bounding box
    overlaps ``[xmin, xmax] × [ymin, ymax]``, into ``out``; returns how many. Without a grid
    (``nx == 0``) every segment is checked; with one, only those listed in the cells the box
    covers, each once (``stamp[s] == query`` marks those already taken). The box test is
    written out in both loops on purpose: a jitted helper for it measured ~10% slower at 500
    robots."""
    n = 0
    if nx == 0:
        for s in range(a.shape[0]):
            if exclude >= 0 and owner[s] == exclude:
                continue
            if (a[s, 0] > xmax and b[s, 0] > xmax) or (a[s, 0] < xmin and b[s, 0] < xmin):
                continue
            if (a[s, 1] > ymax and b[s, 1] > ymax) or (a[s, 1] < ymin and b[s, 1] < ymin):
                continue
            out[n] = s
            n += 1
        return n
    i0, i1, j0, j1 = _cell_range(xmin, xmax, ymin, ymax, gx0, gy0, inv_cell, nx, ny)
    for j in range(j0, j1 + 1):
        for i in range(i0, i1 + 1):
            cell = j * nx + i
            for q in range(gstart[cell], gstart[cell + 1]):
                s = gitems[q]
                if stamp[s] == query:
                    continue
                stamp[s] = query
                if exclude >= 0 and owner[s] == exclude:
                    continue
                if (a[s, 0] > xmax and b[s, 0] > xmax) or (a[s, 0] < xmin and b[s, 0] < xmin):
                    continue
                if (a[s, 1] > ymax and b[s, 1] > ymax) or (a[s, 1] < ymin and b[s, 1] < ymin):
                    continue
                out[n] = s
                n += 1
    return n


@_jit
def _sector_box(x: float, y: float, start: float, span: float, reach: float
                ) -> tuple[float, float, float, float]:
    """Bounding box of the fan's sector: apex (x, y), radius ``reach``, angles ``start`` to
    ``start + span`` (widened by the angle slack); the whole square once the span nears 2π."""
    if span >= 2.0 * math.pi - 4.0 * ANGLE_SLACK:
        return x - reach, x + reach, y - reach, y + reach
    lo = start - ANGLE_SLACK
    hi = lo + span + 2.0 * ANGLE_SLACK
    x0 = x + reach * math.cos(lo)
    y0 = y + reach * math.sin(lo)
    x1 = x + reach * math.cos(hi)
    y1 = y + reach * math.sin(hi)
    xmin = min(x, x0, x1)
    xmax = max(x, x0, x1)
    ymin = min(y, y0, y1)
    ymax = max(y, y0, y1)
    # The arc also reaches each axis direction k·π/2 that lies within the sector.
    for k in range(4):
        rel = (k * 0.5 * math.pi - lo) % (2.0 * math.pi)
        if rel <= hi - lo:
            if k == 0:
                xmax = x + reach
            elif k == 1:
                ymax = y + reach
            elif k == 2:
                xmin = x - reach
            else:
                ymin = y - reach
    margin = 1e-9 * (1.0 + reach)
    return xmin - margin, xmax + margin, ymin - margin, ymax + margin


@_jit
def fan(a: Any, b: Any, owner: Any, gstart: Any, gitems: Any, gx0: float, gy0: float,
        inv_cell: float, nx: int, ny: int, origin: Any, th0: Any, rel_cos: Any,
        rel_sin: Any, step: float, max_range: float, exclude: Any, dist: Any, seg: Any) -> None:
    """Rays ``i`` of row ``r`` from ``origin[r]`` at ``th0[r] + i * step`` (``rel_cos[i]``,
    ``rel_sin[i]`` = cos, sin of ``i * step``; ``step > 0`` or a single ray). Fills ``dist``
    (inf) and ``seg`` (-1) in place. ``gstart … ny`` is the grid (``nx = 0``: none)."""
    rows = origin.shape[0]
    beams = rel_cos.shape[0]
    nseg = a.shape[0]
    two_pi = 2.0 * math.pi
    inv_step = 1.0 / step if step > 0.0 else 1.0
    turns = int((beams - 1) * step / two_pi) if step > 0.0 else 0
    # A fan of at most π lies in the half-plane left of its first ray and in the one right of
    # its last ray: a segment wholly beyond either line is skipped before any atan2.
    span_all = (beams - 1) * step
    wedge = span_all <= math.pi
    end_c = math.cos(span_all)
    end_s = math.sin(span_all)
    stamp = np.full(nseg, -1, dtype=np.int64)
    cand = np.empty(nseg, dtype=np.int64)
    for r in range(rows):
        for i in range(beams):
            dist[r, i] = np.inf
            seg[r, i] = -1
        x = origin[r, 0]
        y = origin[r, 1]
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(th0[r])):
            raise ValueError("cast_fan: origins and start angles must be finite")
        c0 = math.cos(th0[r])
        s0 = math.sin(th0[r])
        xmin, xmax, ymin, ymax = _sector_box(x, y, th0[r], span_all, max_range)
        ncand = gather(a, b, owner, exclude[r], xmin, xmax, ymin, ymax, gstart, gitems, gx0,
                       gy0, inv_cell, nx, ny, stamp, r, cand)
        for q in range(ncand):
            s = cand[q]
            # Segment end points in the fan's frame (ray 0 along +x).
            px = a[s, 0] - x
            py = a[s, 1] - y
            qx = b[s, 0] - x
            qy = b[s, 1] - y
            wax = c0 * px + s0 * py
            way = c0 * py - s0 * px
            wbx = c0 * qx + s0 * qy
            wby = c0 * qy - s0 * qx
            if wedge and ((way < -WEDGE_M and wby < -WEDGE_M) or (
                    end_c * way - end_s * wax > WEDGE_M
                    and end_c * wby - end_s * wbx > WEDGE_M)):
                continue
            ex = wbx - wax
            ey = wby - way
            wxe = wax * ey - way * ex
            if wxe > 0.0 and owner[s] >= 0:
                continue  # the far side of a robot's box: hidden behind its near sides
            elen = math.sqrt(ex * ex + ey * ey)
            if elen == 0.0 or abs(wxe) <= COLLINEAR_M * elen or abs(wxe) > max_range * elen:
                continue
            fa = fast_atan2(way, wax)
            fb = fast_atan2(wby, wbx)
            d = fb - fa
            if d >= math.pi:
                d -= two_pi
            elif d < -math.pi:
                d += two_pi
            if abs(d) > math.pi - NEAR_PI:
                fa = math.atan2(way, wax)
                fb = math.atan2(wby, wbx)
                d = fb - fa
                if d >= math.pi:
                    d -= two_pi
                elif d < -math.pi:
                    d += two_pi
            lo = (fa if d >= 0.0 else fb) - ANGLE_SLACK
            if lo < 0.0:
                lo += two_pi
            span = abs(d) + 2.0 * ANGLE_SLACK
            # With the signs flipped so that W = |w × e| > 0, a ray hits in front (t > 0) iff
            # D = ±(d × e) > 0, and then t = W / D and u = N / D: every test below is a
            # multiplication, and the one division is left for the hits that win.
            if wxe < 0.0:
                ex, ey, wax, way, wxe = -ex, -ey, -wax, -way, -wxe
            lo_u = -U_TOLERANCE
            hi_u = 1.0 + U_TOLERANCE
            # Rays i with i * step ≡ [lo, lo + span] (mod 2π): the window itself, the window one
            # turn earlier (it may straddle 0), and later turns if the fan spans more than 2π.
            for m in range(-1, turns + 1):
                base = lo + m * two_pi
                i0 = max(0, math.ceil(base * inv_step))
                i1 = min(beams - 1, math.floor((base + span) * inv_step))
                for i in range(i0, i1 + 1):
                    ci = rel_cos[i]
                    si = rel_sin[i]
                    den = ci * ey - si * ex
                    if den <= 0.0:
                        continue
                    nu = wax * si - way * ci
                    if nu < lo_u * den or nu > hi_u * den:
                        continue
                    if wxe >= dist[r, i] * den or wxe > max_range * den:
                        continue
                    t = wxe / den
                    if t <= T_EPSILON_M:
                        continue
                    dist[r, i] = t
                    seg[r, i] = s


@_jit
def rays(a: Any, b: Any, owner: Any, gstart: Any, gitems: Any, gx0: float, gy0: float,
         inv_cell: float, nx: int, ny: int, origin: Any, cos_t: Any, sin_t: Any,
         max_range: float, exclude: Any, dist: Any, seg: Any) -> None:
    """Any rays: row ``r`` from ``origin[r]`` with directions ``(cos_t[r, j], sin_t[r, j])``.
    Fills ``dist`` (inf) and ``seg`` (-1) in place."""
    rows = origin.shape[0]
    beams = cos_t.shape[1]
    nseg = a.shape[0]
    stamp = np.full(nseg, -1, dtype=np.int64)
    cand = np.empty(nseg, dtype=np.int64)
    for r in range(rows):
        for j in range(beams):
            dist[r, j] = np.inf
            seg[r, j] = -1
        x = origin[r, 0]
        y = origin[r, 1]
        ncand = gather(a, b, owner, exclude[r], x - max_range, x + max_range, y - max_range,
                       y + max_range, gstart, gitems, gx0, gy0, inv_cell, nx, ny, stamp, r, cand)
        for q in range(ncand):
            s = cand[q]
            wx = a[s, 0] - x
            wy = a[s, 1] - y
            ex = b[s, 0] - a[s, 0]
            ey = b[s, 1] - a[s, 1]
            wxe = wx * ey - wy * ex
            if wxe > 0.0 and owner[s] >= 0:
                continue  # the far side of a robot's box: hidden behind its near sides
            for j in range(beams):
                c = cos_t[r, j]
                sn = sin_t[r, j]
                den = c * ey - sn * ex
                if den == 0.0:
                    continue
                t = wxe / den
                if t <= T_EPSILON_M or t > max_range or t >= dist[r, j]:
                    continue
                u = (wx * sn - wy * c) / den
                if u < -U_TOLERANCE or u > 1.0 + U_TOLERANCE:
                    continue
                dist[r, j] = t
                seg[r, j] = s


@_jit
def fiducial(a: Any, b: Any, owner: Any, beacon: Any, gstart: Any, gitems: Any, gx0: float,
             gy0: float, inv_cell: float, nx: int, ny: int, origin: Any, heading: Any,
             exclude: Any, kxy: Any, kid: Any, range_min: float, range_max: float,
             range_max_id: float, half_fov: float, los_tol: float, out_int: Any, out_xy: Any
             ) -> int:
    """Beacons seen by each row: range, fov and line of sight (see ``fiducial.py``). Writes one
    entry per detection, ``out_int[n] = (row, reported id)`` and ``out_xy[n]`` its position in
    the sensor frame, rows in order and beacons in order within a row; returns how many."""
    rows = origin.shape[0]
    nb = kxy.shape[0]
    nseg = a.shape[0]
    two_pi = 2.0 * math.pi
    stamp = np.full(nseg, -1, dtype=np.int64)
    cand = np.empty(nseg, dtype=np.int64)
    far2 = (range_max * (1.0 + 1e-9) + 1e-9) ** 2
    query = 0
    n = 0
    for r in range(rows):
        x = origin[r, 0]
        y = origin[r, 1]
        for k in range(nb):
            bx = kxy[k, 0]
            by = kxy[k, 1]
            dx = bx - x
            dy = by - y
            if dx * dx + dy * dy > far2:
                continue  # clearly out of range: skip the hypot and atan2
            rr = math.hypot(dx, dy)
            bearing = (math.atan2(dy, dx) - heading[r] + math.pi) % two_pi - math.pi
            if not (range_min <= rr <= range_max and abs(bearing) <= half_fov):
                continue
            visible = True
            if rr > 0.0:
                c = dx / rr
                sn = dy / rr
                best = np.inf
                best_s = -1
                # Only hits before the beacon's centre matter: segments overlapping the box
                # spanned by the ray from the sensor to the centre.
                ncand = gather(a, b, owner, exclude[r], min(x, bx) - los_tol,
                               max(x, bx) + los_tol, min(y, by) - los_tol,
                               max(y, by) + los_tol, gstart, gitems, gx0, gy0, inv_cell,
                               nx, ny, stamp, query, cand)
                query += 1
                for q in range(ncand):
                    s = cand[q]
                    wx = a[s, 0] - x
                    wy = a[s, 1] - y
                    ex = b[s, 0] - a[s, 0]
                    ey = b[s, 1] - a[s, 1]
                    wxe = wx * ey - wy * ex
                    if wxe > 0.0 and owner[s] >= 0:
                        continue  # the far side of a robot's box
                    den = c * ey - sn * ex
                    if den == 0.0:
                        continue
                    t = wxe / den
                    if t <= T_EPSILON_M or t >= best:
                        continue
                    u = (wx * sn - wy * c) / den
                    if u < -U_TOLERANCE or u > 1.0 + U_TOLERANCE:
                        continue
                    best = t
                    best_s = s
                visible = best_s < 0 or beacon[best_s] == k or best >= rr - los_tol
            if visible:
                out_int[n, 0] = r
                out_int[n, 1] = kid[k] if rr < range_max_id else -1
                out_xy[n, 0] = rr * math.cos(bearing)
                out_xy[n, 1] = rr * math.sin(bearing)
                n += 1
    return n


@_jit
def blob_runs(seg: Any, dist: Any, color: Any, channels: Any, height: int, half_object: float,
              px_per_rad: float, out: Any, out_range: Any) -> int:
    """Runs of one non-zero colour along each row of a right-to-left fan (``seg``, ``dist`` as
    :func:`fan` fills them; image column ``c`` is fan ray ``W - 1 - c``). A run's id is its
    colour's index in ``channels`` (runs of other colours are dropped; an empty ``channels``
    keeps every colour with id 0). Writes ``out[n] = (row, id, colour, left, right, top)`` and
    ``out_range[n]`` (mean hit distance) per run and returns how many; ``top`` is
    ``floor(height / 2 - atan(half_object / range) * px_per_rad + 1/2)`` clamped to
    ``[0, (height - 1) // 2]``."""
    rows, width = seg.shape
    lowest_top = (height - 1) // 2
    n = 0
    for r in range(rows):
        c = 0
        while c < width:
            s = seg[r, width - 1 - c]
            col = color[s] if s >= 0 else 0
            if col == 0:
                c += 1
                continue
            end = c
            total = dist[r, width - 1 - c]
            while end + 1 < width:
                s2 = seg[r, width - 2 - end]
                if s2 < 0 or color[s2] != col:
                    break
                end += 1
                total += dist[r, width - 1 - end]
            cid = 0 if channels.shape[0] == 0 else -1
            for k in range(channels.shape[0]):
                if channels[k] == col:
                    cid = k
                    break
            if cid >= 0:
                rng_m = total / (end - c + 1)
                top = math.floor(0.5 * height - math.atan(half_object / rng_m) * px_per_rad
                                 + 0.5)
                out[n, 0] = r
                out[n, 1] = cid
                out[n, 2] = col
                out[n, 3] = c
                out[n, 4] = end
                out[n, 5] = min(max(top, 0), lowest_top)
                out_range[n] = rng_m
                n += 1
            c = end + 1
    return n


@_jit
def laser_readings(dist: Any, seg: Any, reflect: Any, max_range: float, ranges: Any,
                   intensity: Any) -> None:
    """Player's laser readings from a fan: ``ranges`` (float32) = distance clipped to
    ``max_range`` (a miss reads ``max_range``), ``intensity`` = ``reflect`` of the segment hit,
    0 for a miss."""
    rows, beams = dist.shape
    for r in range(rows):
        for i in range(beams):
            s = seg[r, i]
            ranges[r, i] = min(dist[r, i], max_range)
            intensity[r, i] = reflect[s] if s >= 0 else 0


@_jit
def boxes(poses: Any, half_length: float, half_width: float, origin_x: float, a: Any, b: Any,
          offset: int) -> None:
    """The sides of each robot's box (as ``scene.robot_segments``) into ``a[offset:]``,
    ``b[offset:]``."""
    cx = (half_length + origin_x, half_length + origin_x, origin_x - half_length,
          origin_x - half_length)
    cy = (-half_width, half_width, half_width, -half_width)
    for r in range(poses.shape[0]):
        c = math.cos(poses[r, 2])
        s = math.sin(poses[r, 2])
        x = poses[r, 0]
        y = poses[r, 1]
        base = offset + 4 * r
        for k in range(4):
            px = x + c * cx[k] - s * cy[k]
            py = y + s * cx[k] + c * cy[k]
            a[base + k, 0] = px
            a[base + k, 1] = py
            b[base + (k + 3) % 4, 0] = px
            b[base + (k + 3) % 4, 1] = py



# -- One sensor of every robot per call: the world's per-tick path (sim_backend.sensing) -------
# Each wrapper does, in one compiled call, what the public functions (build_scene, laser_scans,
# blobfinder_scans, fiducial_scans) do through several numpy and compiled calls, with the very
# same floating-point operations in the same order (so the same readings, bit for bit), into
# buffers the caller allocates once.


@_jit
def regroup(ints: Any, floats: Any, k: int, start: Any, prev_ints: Any, prev_floats: Any,
            prev_start: Any, changed: Any) -> int:
    """Which robots' results differ from last call's. ``ints[:k]`` / ``floats[:k]`` are this
    tick's result rows, robot ``ints[q, 0]`` ascending; ``prev_*`` last tick's (kept here).
    Fills ``start`` (robot ``r``'s rows are ``start[r]:start[r + 1]``) and, per robot whose rows
    are not bit for bit last tick's (count, every int, every float with its sign), one row
    ``changed[m] = (r, first, end)``; returns how many. Then stores this tick's rows as last."""
    robots = start.shape[0] - 1
    for r in range(robots + 1):
        start[r] = 0
    for q in range(k):
        start[ints[q, 0] + 1] += 1
    for r in range(robots):
        start[r + 1] += start[r]
    width_i = ints.shape[1]
    width_f = floats.shape[1]
    m = 0
    for r in range(robots):
        s0 = start[r]
        p0 = prev_start[r]
        count = start[r + 1] - s0
        same = count == prev_start[r + 1] - p0
        q = 0
        while same and q < count:
            for c in range(width_i):
                if ints[s0 + q, c] != prev_ints[p0 + q, c]:
                    same = False
            for c in range(width_f):
                x = floats[s0 + q, c]
                y = prev_floats[p0 + q, c]
                if not (x == y and (x != 0.0 or math.copysign(1.0, x) == math.copysign(1.0, y))):
                    same = False
            q += 1
        if not same:
            changed[m, 0] = r
            changed[m, 1] = s0
            changed[m, 2] = s0 + count
            m += 1
    for q in range(k):
        for c in range(width_i):
            prev_ints[q, c] = ints[q, c]
        for c in range(width_f):
            prev_floats[q, c] = floats[q, c]
    for r in range(robots + 1):
        prev_start[r] = start[r]
    return m


@_jit
def robot_boxes(poses: Any, half_length: float, half_width: float, origin_x: float, a: Any,
                b: Any, offset: int) -> None:
    """:func:`boxes` after ``build_scene``'s check that every pose is finite."""
    for r in range(poses.shape[0]):
        if not (math.isfinite(poses[r, 0]) and math.isfinite(poses[r, 1])
                and math.isfinite(poses[r, 2])):
            raise ValueError("build_scene: poses must be finite")
    boxes(poses, half_length, half_width, origin_x, a, b, offset)


@_jit
def laser_tick(a: Any, b: Any, owner: Any, reflect: Any, gstart: Any, gitems: Any, gx0: float,
               gy0: float, inv_cell: float, nx: int, ny: int, poses: Any, origin: Any,
               offset_origin: bool, pose_yaw: float, min_angle: float, rel_cos: Any,
               rel_sin: Any, step: float, max_range: float, exclude: Any, th0: Any, dist: Any,
               seg: Any, ranges: Any, intensity: Any) -> None:
    """``laser_scans`` without noise: beam 0 of row ``r`` at ``(yaw + pose_yaw) + min_angle``
    from ``origin[r]`` (the robot's x, y unless ``offset_origin``: then ``origin`` holds the
    sensor positions already), then :func:`fan` and :func:`laser_readings`. ``th0``, ``dist``
    and ``seg`` are scratch."""
    for r in range(poses.shape[0]):
        if not offset_origin:
            origin[r, 0] = poses[r, 0]
            origin[r, 1] = poses[r, 1]
        th0[r] = poses[r, 2] + pose_yaw + min_angle
    fan(a, b, owner, gstart, gitems, gx0, gy0, inv_cell, nx, ny, origin, th0, rel_cos, rel_sin,
        step, max_range, exclude, dist, seg)
    laser_readings(dist, seg, reflect, max_range, ranges, intensity)


@_jit
def blob_tick(a: Any, b: Any, owner: Any, color: Any, gstart: Any, gitems: Any, gx0: float,
              gy0: float, inv_cell: float, nx: int, ny: int, poses: Any, origin: Any,
              pan: float, half_fov: float, half_step: float, rel_cos: Any, rel_sin: Any,
              step: float, max_range: float, exclude: Any, channels: Any, height: int,
              half_object: float, px_per_rad: float, th0: Any, dist: Any, seg: Any, runs: Any,
              out: Any, out_range: Any, start: Any, prev_out: Any, prev_range: Any,
              prev_start: Any, changed: Any) -> tuple[int, int]:
    """``blobfinder_scans``' numbers: column rays from the robot's x, y starting at
    ``((yaw + pan) - half_fov) + half_step``, :func:`fan`, :func:`blob_runs`; then per blob
    ``out[n] = (row, id, colour, area, x, y, left, right, top, bottom)`` and
    ``out_range[n, 0]``, as ``blobfinder_scans`` derives them; then :func:`regroup` (``start``,
    ``prev_*``, ``changed``). Returns how many blobs and how many robots' blobs changed.
    ``origin``, ``th0``, ``dist``, ``seg`` and ``runs`` are scratch."""
    for r in range(poses.shape[0]):
        origin[r, 0] = poses[r, 0]
        origin[r, 1] = poses[r, 1]
        th0[r] = poses[r, 2] + pan - half_fov + half_step
    fan(a, b, owner, gstart, gitems, gx0, gy0, inv_cell, nx, ny, origin, th0, rel_cos, rel_sin,
        step, max_range, exclude, dist, seg)
    k = blob_runs(seg, dist, color, channels, height, half_object, px_per_rad, runs,
                  out_range[:, 0])
    last_row = height - 1
    for n in range(k):
        c0 = runs[n, 3]
        c1 = runs[n, 4]
        t = runs[n, 5]
        bottom = last_row - t
        out[n, 0] = runs[n, 0]
        out[n, 1] = runs[n, 1]
        out[n, 2] = runs[n, 2]
        out[n, 3] = (c1 - c0 + 1) * (bottom - t + 1)
        out[n, 4] = (c0 + c1) // 2
        out[n, 5] = (t + bottom) // 2
        out[n, 6] = c0
        out[n, 7] = c1
        out[n, 8] = t
        out[n, 9] = bottom
    return k, regroup(out, out_range, k, start, prev_out, prev_range, prev_start, changed)


@_jit
def fiducial_tick(a: Any, b: Any, owner: Any, beacon: Any, gstart: Any, gitems: Any,
                  gx0: float, gy0: float, inv_cell: float, nx: int, ny: int, poses: Any,
                  origin: Any, offset_origin: bool, pose_yaw: float, heading: Any,
                  exclude: Any, kxy: Any, kid: Any, range_min: float, range_max: float,
                  range_max_id: float, half_fov: float, los_tol: float, out_int: Any,
                  out_xy: Any, start: Any, prev_int: Any, prev_xy: Any, prev_start: Any,
                  changed: Any) -> tuple[int, int]:
    """``fiducial_scans``' numbers: sensors at the robot's x, y (unless ``offset_origin``:
    ``origin`` holds them already) heading ``yaw + pose_yaw``, then :func:`fiducial` and
    :func:`regroup` (``start``, ``prev_*``, ``changed``). Returns how many items and how many
    robots' items changed. ``heading`` is scratch."""
    for r in range(poses.shape[0]):
        if not offset_origin:
            origin[r, 0] = poses[r, 0]
            origin[r, 1] = poses[r, 1]
        heading[r] = poses[r, 2] + pose_yaw
    k = fiducial(a, b, owner, beacon, gstart, gitems, gx0, gy0, inv_cell, nx, ny, origin,
                 heading, exclude, kxy, kid, range_min, range_max, range_max_id, half_fov,
                 los_tol, out_int, out_xy)
    return k, regroup(out_int, out_xy, k, start, prev_int, prev_xy, prev_start, changed)


def _cycles_typer(typingctx: Any) -> Any:
    """The CPU's cycle counter (``llvm.readcyclecounter``; 0 where there is none)."""
    sig = numba.types.uint64()

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        fnty = llvm_ir.FunctionType(llvm_ir.IntType(64), [])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.readcyclecounter")
        return builder.call(fn, [])

    return sig, codegen


_cycles: Any = intrinsic(_cycles_typer)


#: Layout of :func:`sense_tick`'s ``params`` (every scalar the four sections take, as float64:
#: the same values; the integers among them are small and exact).
PARAMS = ("half_length", "half_width", "origin_x", "static_size", "laser_offset", "laser_yaw",
          "laser_min", "laser_step", "laser_range", "pan", "blob_half_fov", "blob_half_step",
          "blob_step", "blob_range", "height", "half_object", "px_per_rad", "fid_enabled",
          "fid_offset", "fid_yaw", "fid_min", "fid_max", "fid_max_id", "fid_half_fov",
          "los_tol", "laser_noise", "record_at")


@_jit
def laser_noise(ranges: Any, z: Any, max_range: Any) -> None:
    """What the world's numpy noise does, in place and in float32: each beam that hit
    (``ranges < max_range``) gets ``z`` added, clipped to [0, max_range]."""
    zero = np.float32(0.0)
    for r in range(ranges.shape[0]):
        for i in range(ranges.shape[1]):
            v = ranges[r, i]
            if v < max_range:
                v = v + z[r, i]
                ranges[r, i] = min(max(v, zero), max_range)


_block_offsets = _jit(block_offsets)


@_jit
def pack_record(record: Any, motion: Any, poses: Any, ranges: Any, intensity: Any,
                blobs: Any, blob_range: Any, k: int, found: Any, where: Any, kf: int) -> int:
    """Copy one tick's readings into a packed recording frame at the offsets of
    :func:`sim_backend.frame.block_offsets`: the ``motion`` block (float64 (7n,)), truth,
    laser ranges and intensity (padded to 8 bytes), ``k`` blob rows and ranges
    (``blob_range`` (k, 1)), ``kf`` fiducial rows and x, y; the head is left to the world.
    Returns the frame's end, or -1 (and writes nothing) if ``record`` has no room for it.
    """
    n, beams = ranges.shape
    m = n * beams
    (motion_at, at, ranges_at, intensity_at, rows_at, range_at, ids_at, xy_at,
     end) = _block_offsets(n, beams, k, kf)
    if end > record.size:
        return -1
    moved = record[motion_at:at].view(np.float64)
    for i in range(motion.size):
        moved[i] = motion[i]
    truth = record[at:ranges_at].view(np.float64)
    for r in range(n):
        truth[3 * r] = poses[r, 0]
        truth[3 * r + 1] = poses[r, 1]
        truth[3 * r + 2] = poses[r, 2]
    out_ranges = record[ranges_at:intensity_at].view(np.float32)
    out_intensity = record[intensity_at:intensity_at + m]
    for r in range(n):
        for i in range(beams):
            out_ranges[r * beams + i] = ranges[r, i]
            out_intensity[r * beams + i] = intensity[r, i]
    rows = record[rows_at:range_at].view(np.int64)
    for j in range(k):
        for c in range(10):
            rows[10 * j + c] = blobs[j, c]
    rng = record[range_at:ids_at].view(np.float64)
    for j in range(k):
        rng[j] = blob_range[j, 0]
    ids = record[ids_at:xy_at].view(np.int64)
    for j in range(kf):
        ids[2 * j] = found[j, 0]
        ids[2 * j + 1] = found[j, 1]
    xy = record[xy_at:end].view(np.float64)
    for j in range(kf):
        xy[2 * j] = where[j, 0]
        xy[2 * j + 1] = where[j, 1]
    return end


@_jit
def sense_tick(poses: Any, params: Any, use_grid: bool, grid_cell: float, a: Any, b: Any,
               owner: Any, reflect: Any, color: Any, beacon: Any, no_grid: Any,
               laser_origin: Any, laser_cos: Any, laser_sin: Any, exclude: Any, th0: Any,
               laser_dist: Any, laser_seg: Any, ranges: Any, intensity: Any, blob_origin: Any,
               blob_cos: Any, blob_sin: Any, channels: Any, blob_dist: Any, blob_seg: Any,
               runs: Any, blobs: Any, blob_range: Any, blob_start: Any, blob_prev: Any,
               blob_prev_range: Any, blob_prev_start: Any, blob_changed: Any,
               fid_origin: Any, heading: Any, kxy: Any, kid: Any, found: Any, where: Any,
               fid_start: Any, fid_prev: Any, fid_prev_xy: Any, fid_prev_start: Any,
               fid_changed: Any, counts: Any, cycles: Any, noise: Any, record: Any,
               motion: Any) -> None:
    """A whole tick of sensing in one call (one dispatch instead of four: at five robots the
    calls' argument handling cost as much as a sensor): :func:`robot_boxes`, the grid in large
    scenes (``use_grid``), :func:`laser_tick` (and :func:`laser_noise` with ``noise`` if
    ``laser_noise``), :func:`blob_tick`, :func:`fiducial_tick`, and, if ``record_at`` is not
    negative, :func:`pack_record` of ``motion`` and the readings into ``record``; the scalars
    from ``params`` (:data:`PARAMS`). ``counts`` gets (blobs, robots whose blobs changed,
    fiducial items, robots whose items changed, the record's end); ``cycles`` the cycle
    counter before, between and after the four sections (the noise counts as laser, the
    record as fiducial), so that the caller can share the call's time out."""
    cycles[0] = _cycles()
    robot_boxes(poses, params[0], params[1], params[2], a, b, int(params[3]))
    if use_grid:
        gstart, gitems, gx0, gy0, inv_cell, nx, ny = build_grid(a, b, grid_cell, 4.0)
    else:
        gstart = no_grid
        gitems = no_grid
        gx0 = 0.0
        gy0 = 0.0
        inv_cell = 1.0
        nx = 0
        ny = 0
    cycles[1] = _cycles()
    laser_tick(a, b, owner, reflect, gstart, gitems, gx0, gy0, inv_cell, nx, ny, poses,
               laser_origin, params[4] != 0.0, params[5], params[6], laser_cos, laser_sin,
               params[7], params[8], exclude, th0, laser_dist, laser_seg, ranges, intensity)
    if params[25] != 0.0:
        laser_noise(ranges, noise, np.float32(params[8]))
    cycles[2] = _cycles()
    k, m = blob_tick(a, b, owner, color, gstart, gitems, gx0, gy0, inv_cell, nx, ny, poses,
                     blob_origin, params[9], params[10], params[11], blob_cos, blob_sin,
                     params[12], params[13], exclude, channels, int(params[14]), params[15],
                     params[16], th0, blob_dist, blob_seg, runs, blobs, blob_range, blob_start,
                     blob_prev, blob_prev_range, blob_prev_start, blob_changed)
    counts[0] = k
    counts[1] = m
    cycles[3] = _cycles()
    counts[2] = 0
    counts[3] = 0
    if params[17] != 0.0:
        kf, mf = fiducial_tick(a, b, owner, beacon, gstart, gitems, gx0, gy0, inv_cell, nx, ny,
                               poses, fid_origin, params[18] != 0.0, params[19], heading,
                               exclude, kxy, kid, params[20], params[21], params[22],
                               params[23], params[24], found, where, fid_start, fid_prev,
                               fid_prev_xy, fid_prev_start, fid_changed)
        counts[2] = kf
        counts[3] = mf
    if params[26] >= 0.0:
        counts[4] = pack_record(record, motion, poses, ranges, intensity, blobs, blob_range,
                                k, found, where, counts[2])
    cycles[4] = _cycles()

def warm_up() -> None:
    """Compile (or load from the on-disk cache) every kernel, on a tiny problem with exactly the
    argument types the sensors pass, so that the first tick of a world is not the one paying for
    it: some 10 s the first time on a machine, well under 1 s after that. Does nothing without
    numba."""
    if not AVAILABLE:
        return
    def ro(x: np.ndarray) -> np.ndarray:
        x.setflags(write=False)
        return x

    a = ro(np.zeros((1, 2)))
    b = ro(np.ones((1, 2)))
    i4 = ro(np.full(1, -1, dtype=np.int32))
    f8 = np.zeros(1)
    i8 = np.full(1, -1, dtype=np.int64)
    d = np.zeros((1, 1))
    s = np.zeros((1, 1), dtype=np.int64)
    for grid in (build_grid(a, b, 1.0, 4.0), (i8, i8, 0.0, 0.0, 1.0, 0, 0)):
        xy = np.zeros((1, 2))
        fan(a, b, i4, *grid, xy, f8, ro(f8 + 1), ro(f8.copy()), 0.1, 1.0, i8, d, s)
        rays(a, b, i4, *grid, xy, d + 1, d.copy(), 1.0, i8, d, s)
        fiducial(a, b, i4, i4, *grid, xy, f8, i8, xy + 1, i8.copy(), 0.0, 5.0, 4.0, 1.0, 1e-6,
                 np.zeros((1, 2), np.int64), xy.copy())
    u4 = ro(np.zeros(1, dtype=np.uint32))
    blob_runs(s, d, u4, u4, 60, 0.15, 1.0, np.zeros((1, 6), np.int64), f8.copy())
    boxes(np.zeros((1, 3)), 0.2, 0.2, 0.0, np.zeros((4, 2)), np.zeros((4, 2)), 0)
    laser_readings(d, s, ro(np.zeros(1, dtype=np.uint8)), 1.0, np.zeros((1, 1), np.float32),
                   np.zeros((1, 1), np.uint8))
    # The world's per-tick wrappers (sim_backend.sensing) take writable arrays throughout.
    aw, bw = np.zeros((4, 2)), np.ones((4, 2))
    i4w, u4w, u1w = np.full(4, -1, np.int32), np.zeros(4, np.uint32), np.zeros(4, np.uint8)
    poses = np.zeros((1, 3))
    robot_boxes(poses, 0.2, 0.2, 0.0, aw, bw, 0)
    for grid in (build_grid(aw, bw, 1.0, 4.0), (i8, i8, 0.0, 0.0, 1.0, 0, 0)):
        xy = np.zeros((1, 2))
        # The sonar's rays into the world's scene buffers (sensing._sense_sonar).
        rays(aw, bw, i4w, *grid, xy, d + 1, d.copy(), 1.0, i8, d.copy(), s.copy())
        laser_tick(aw, bw, i4w, u1w, *grid, poses, xy, False, 0.0, -1.0, f8 + 1, f8.copy(),
                   0.1, 1.0, i8, f8.copy(), d.copy(), s.copy(), np.zeros((1, 1), np.float32),
                   np.zeros((1, 1), np.uint8))
        starts = (np.zeros(2, np.int64), np.zeros(2, np.int64), np.zeros((1, 3), np.int64))
        blob_tick(aw, bw, i4w, u4w, *grid, poses, xy, 0.0, 0.5, 0.05, f8 + 1, f8.copy(), 0.1,
                  1.0, i8, np.ones(1, np.uint32), 60, 0.15, 1.0, f8.copy(), d.copy(), s.copy(),
                  np.zeros((1, 6), np.int64), np.zeros((1, 10), np.int64), d.copy(), starts[0],
                  np.zeros((1, 10), np.int64), d.copy(), starts[1], starts[2])
        fiducial_tick(aw, bw, i4w, i4w, *grid, poses, xy, False, 0.0, f8.copy(), i8, xy + 1,
                      i8.copy(), 0.0, 5.0, 4.0, 1.0, 1e-6, np.zeros((1, 2), np.int64),
                      xy.copy(), starts[0], np.zeros((1, 2), np.int64), xy.copy(), starts[1],
                      starts[2])
    params = np.zeros(len(PARAMS))
    params[0:4] = (0.2, 0.2, 0.0, 4.0)
    params[PARAMS.index("height")] = 60.0
    params[PARAMS.index("fid_enabled")] = 1.0
    params[PARAMS.index("laser_noise")] = 1.0
    params[PARAMS.index("record_at")] = 64.0
    for use_grid in (False, True):
        aw[:] = 0.0
        bw[:] = 1.0
        z2, z1, i2 = np.zeros((1, 2)), np.zeros(1), np.zeros((1, 2), np.int64)
        sense_tick(np.zeros((1, 3)), params, use_grid, 1.0, np.zeros((8, 2)), np.ones((8, 2)),
                   np.full(8, -1, np.int32), np.zeros(8, np.uint8), np.zeros(8, np.uint32),
                   np.full(8, -1, np.int32), i8.copy(), z2.copy(), f8 + 1, f8.copy(),
                   i8.copy(), z1.copy(), d.copy(), s.copy(), np.zeros((1, 1), np.float32),
                   np.zeros((1, 1), np.uint8), z2.copy(), f8 + 1, f8.copy(),
                   np.ones(1, np.uint32), d.copy(), s.copy(), np.zeros((1, 6), np.int64),
                   np.zeros((1, 10), np.int64), d.copy(), np.zeros(2, np.int64),
                   np.zeros((1, 10), np.int64), d.copy(), np.zeros(2, np.int64),
                   np.zeros((1, 3), np.int64), z2.copy(), z1.copy(), z2 + 1, i8.copy(),
                   i2.copy(), z2.copy(), np.zeros(2, np.int64), i2.copy(), z2.copy(),
                   np.zeros(2, np.int64), np.zeros((1, 3), np.int64), np.zeros(5, np.int64),
                   np.zeros(5, np.int64), np.zeros((1, 1), np.float32), np.zeros(512, np.uint8),
                   np.zeros(7))
