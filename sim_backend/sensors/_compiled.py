"""Compiled (numba) loops behind :mod:`sim_backend.sensors.raycast` and the fiducial sensor.

The numpy kernels in ``raycast.py`` are exact but pay numpy's per-call overhead many times per
tick and test every ray against every nearby segment. These loops do the same arithmetic with
the same edge-case rules, in one pass, and for a fan of evenly spaced rays (laser, blobfinder)
visit only the rays inside the angle each segment subtends, so their cost grows with the number
of rays times the few segments each ray crosses, not rays × segments.

Imported only when numba is installed; :data:`AVAILABLE` says whether it is. Functions are
compiled on first use and cached on disk (``cache=True``).
"""

from __future__ import annotations

import importlib
import math
from typing import Any

import numpy as np

numba: Any
try:
    numba = importlib.import_module("numba")
except ImportError:  # pragma: no cover - exercised only without numba
    numba = None

AVAILABLE = numba is not None

#: Same rules as the numpy kernels (see ``raycast.py``).
T_EPSILON_M = 1e-9
U_TOLERANCE = 1e-9
#: Widening (radians) of the angle a segment subtends before picking the rays to test: the exact
#: test then decides, so a ray through a shared corner is never dropped by rounding.
ANGLE_SLACK = 1e-9
#: |w × e| ≤ this × |e| (m) means the ray origin lies on the segment's line: edge-on, no hit.
COLLINEAR_M = 1e-12


def _jit(fn: Any) -> Any:
    if numba is None:  # pragma: no cover
        return fn
    return numba.njit(cache=True, nogil=True, error_model="numpy")(fn)


@_jit
def _culled(s: int, a: Any, b: Any, owner: Any, x: float, y: float,
            reach: float, exclude: int) -> bool:
    if exclude >= 0 and owner[s] == exclude:
        return True
    if min(a[s, 0], b[s, 0]) > x + reach or max(a[s, 0], b[s, 0]) < x - reach:
        return True
    return min(a[s, 1], b[s, 1]) > y + reach or max(a[s, 1], b[s, 1]) < y - reach


@_jit
def fan(a: Any, b: Any, owner: Any, ox: Any, oy: Any, th0: Any,
        rel_cos: Any, rel_sin: Any, step: float, max_range: float, exclude: Any,
        dist: Any, seg: Any) -> None:
    """Rays ``i`` of row ``r`` from ``(ox[r], oy[r])`` at ``th0[r] + i * step`` (``rel_cos[i]``,
    ``rel_sin[i]`` = cos, sin of ``i * step``; ``step > 0`` or a single ray). Fills ``dist``
    (inf) and ``seg`` (-1) in place."""
    rows = ox.shape[0]
    beams = rel_cos.shape[0]
    nseg = a.shape[0]
    two_pi = 2.0 * math.pi
    inv_step = 1.0 / step if step > 0.0 else 1.0
    turns = int((beams - 1) * step / two_pi) if step > 0.0 else 0
    for r in range(rows):
        for i in range(beams):
            dist[r, i] = np.inf
            seg[r, i] = -1
        x = ox[r]
        y = oy[r]
        c0 = math.cos(th0[r])
        s0 = math.sin(th0[r])
        ex_r = exclude[r]
        for s in range(nseg):
            if _culled(s, a, b, owner, x, y, max_range, ex_r):
                continue
            # Segment end points in the fan's frame (ray 0 along +x).
            px = a[s, 0] - x
            py = a[s, 1] - y
            qx = b[s, 0] - x
            qy = b[s, 1] - y
            wax = c0 * px + s0 * py
            way = c0 * py - s0 * px
            wbx = c0 * qx + s0 * qy
            wby = c0 * qy - s0 * qx
            ex = wbx - wax
            ey = wby - way
            wxe = wax * ey - way * ex
            elen = math.sqrt(ex * ex + ey * ey)
            if elen == 0.0 or abs(wxe) <= COLLINEAR_M * elen or abs(wxe) > max_range * elen:
                continue
            fa = math.atan2(way, wax)
            fb = math.atan2(wby, wbx)
            d = fb - fa
            if d >= math.pi:
                d -= two_pi
            elif d < -math.pi:
                d += two_pi
            lo = fa if d >= 0.0 else fb
            lo = (lo - ANGLE_SLACK) % two_pi
            hi = lo + abs(d) + 2.0 * ANGLE_SLACK
            # Rays i with i * step ≡ [lo, hi] (mod 2π): the window itself, the window one turn
            # earlier (it may straddle 0), and later turns if the fan spans more than 2π.
            for m in range(-1, turns + 1):
                base = lo + m * two_pi
                i0 = max(0, math.ceil(base * inv_step))
                i1 = min(beams - 1, math.floor((base + hi - lo) * inv_step))
                for i in range(i0, i1 + 1):
                    ci = rel_cos[i]
                    si = rel_sin[i]
                    den = ci * ey - si * ex
                    if den == 0.0:
                        continue
                    t = wxe / den
                    if t <= T_EPSILON_M or t > max_range or t >= dist[r, i]:
                        continue
                    u = (wax * si - way * ci) / den
                    if u < -U_TOLERANCE or u > 1.0 + U_TOLERANCE:
                        continue
                    dist[r, i] = t
                    seg[r, i] = s


@_jit
def rays(a: Any, b: Any, owner: Any, ox: Any, oy: Any, cos_t: Any,
         sin_t: Any, max_range: float, exclude: Any, dist: Any, seg: Any) -> None:
    """Any rays: row ``r`` from ``(ox[r], oy[r])`` with directions ``(cos_t[r, j], sin_t[r, j])``.
    Fills ``dist`` (inf) and ``seg`` (-1) in place."""
    rows = ox.shape[0]
    beams = cos_t.shape[1]
    nseg = a.shape[0]
    for r in range(rows):
        for j in range(beams):
            dist[r, j] = np.inf
            seg[r, j] = -1
        x = ox[r]
        y = oy[r]
        ex_r = exclude[r]
        for s in range(nseg):
            if _culled(s, a, b, owner, x, y, max_range, ex_r):
                continue
            wx = a[s, 0] - x
            wy = a[s, 1] - y
            ex = b[s, 0] - a[s, 0]
            ey = b[s, 1] - a[s, 1]
            wxe = wx * ey - wy * ex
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
def fiducial(a: Any, b: Any, owner: Any, beacon: Any, ox: Any, oy: Any,
             heading: Any, exclude: Any, kx: Any, ky: Any, range_min: float, range_max: float,
             half_fov: float, los_tol: float, seen: Any, rng_out: Any, bearing_out: Any) -> None:
    """Beacon ``k`` seen by row ``r``: range, fov and line of sight (see ``fiducial.py``).
    Fills ``seen (R, K)``, ``rng_out`` and ``bearing_out`` in place."""
    rows = ox.shape[0]
    nb = kx.shape[0]
    nseg = a.shape[0]
    two_pi = 2.0 * math.pi
    for r in range(rows):
        x = ox[r]
        y = oy[r]
        ex_r = exclude[r]
        for k in range(nb):
            seen[r, k] = False
            dx = kx[k] - x
            dy = ky[k] - y
            rr = math.hypot(dx, dy)
            rng_out[r, k] = rr
            bearing = (math.atan2(dy, dx) - heading[r] + math.pi) % two_pi - math.pi
            bearing_out[r, k] = bearing
            if rr < range_min or rr > range_max or abs(bearing) > half_fov:
                continue
            if rr == 0.0:
                seen[r, k] = True
                continue
            c = dx / rr
            sn = dy / rr
            best = np.inf
            best_s = -1
            reach = rr + 1.0
            for s in range(nseg):
                if _culled(s, a, b, owner, x, y, reach, ex_r):
                    continue
                wx = a[s, 0] - x
                wy = a[s, 1] - y
                ex = b[s, 0] - a[s, 0]
                ey = b[s, 1] - a[s, 1]
                den = c * ey - sn * ex
                if den == 0.0:
                    continue
                t = (wx * ey - wy * ex) / den
                if t <= T_EPSILON_M or t >= best:
                    continue
                u = (wx * sn - wy * c) / den
                if u < -U_TOLERANCE or u > 1.0 + U_TOLERANCE:
                    continue
                best = t
                best_s = s
            seen[r, k] = best_s < 0 or beacon[best_s] == k or best >= rr - los_tol


def warm_up() -> None:
    """Compile (or load from the cache) every kernel on a tiny problem, with the argument types
    the sensors pass (read-only scene arrays)."""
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
    fan(a, b, i4, f8, f8, f8, f8 + 1, f8.copy(), 0.1, 1.0, i8, d, s)
    rays(a, b, i4, f8, f8, d + 1, d.copy(), 1.0, i8, d, s)
    fiducial(a, b, i4, i4, f8, f8, f8, i8, f8 + 1, f8.copy(), 0.0, 5.0, 1.0, 1e-6,
             np.zeros((1, 1), dtype=np.bool_), d, d.copy())
