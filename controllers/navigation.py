"""Low-level capabilities under the abstract behaviours: position estimation and
laser-based obstacle avoidance, and the three movement behaviours built on them.

* :class:`PoseEstimator` — odometry from ``position2d``, corrected whenever the fiducial
  sensor identifies a beacon whose world position is known in advance (from the controller's
  options, as a lab knows where it put its beacons — never from the simulator). The estimate
  is ``offset ∘ odometry``; a fix moves the position a share ``gain`` of the way to where the
  beacon's range and bearing put the robot, and the heading a share ``yaw_gain`` toward what
  the bearing says.
* :class:`LaserView` — one scan's obstacle summary: clear distance in the corridor the robot
  sweeps ahead, lateral distance to a wall on either side, and (only when blocked) the free
  direction nearest a wanted bearing.
* :class:`Mover` — stop, wall-follow and direct approach as ``(vx, va)`` commands.

Frames: world frame for poses (x, y m; yaw rad); sensor frames as in :mod:`hal.interfaces`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt

from pshal.hal.geometry import Pose2d
from pshal.hal.interfaces.fiducial import FiducialData
from pshal.hal.interfaces.laser import LaserData

F64 = npt.NDArray[np.float64]

_INF = math.inf
_PI = math.pi
_TWO_PI = 2.0 * math.pi
_SIXTY_DEG = math.radians(60.0)
_F32 = np.dtype(np.float32)
_cos, _sin, _atan2 = math.cos, math.sin, math.atan2
_count_nonzero = np.count_nonzero     # cheaper than ndarray.any() (a Python-level wrapper)


def invert(p: Pose2d) -> Pose2d:
    """The pose ``q`` with ``p.compose(q)`` = identity."""
    c, s = math.cos(p.yaw), math.sin(p.yaw)
    return Pose2d(-(c * p.x + s * p.y), s * p.x - c * p.y, -p.yaw)


class PoseEstimator:
    """World pose from odometry plus beacon fixes (see the module docstring)."""

    def __init__(self, beacons: Mapping[int, tuple[float, float]], *, gain: float = 0.3,
                 yaw_gain: float = 0.1, min_fix_m: float = 0.6,
                 sensor_pose: Pose2d | None = None, initial: Pose2d | None = None) -> None:
        self.beacons = dict(beacons)
        self.gain = gain
        self.yaw_gain = yaw_gain
        self._min_fix_m = min_fix_m
        self._min_sq = min_fix_m * min_fix_m
        self._sensor = sensor = sensor_pose or Pose2d()
        self._at_origin = sensor.x == 0.0 and sensor.y == 0.0 and sensor.yaw == 0.0
        self._initial = initial
        # The offset (x, y, yaw) as plain floats with its cos and sin (changes only on a fix);
        # None until the first odometry reading.
        self._off: tuple[float, float, float, float, float] | None = None
        self._xyyaw = (0.0, 0.0, 0.0)
        self._pose: Pose2d | None = None
        self.fixes = 0

    @property
    def min_fix_m(self) -> float:
        """Beacons closer than this give no fix (their bearing is too sensitive)."""
        return self._min_fix_m

    @property
    def sensor(self) -> Pose2d:
        """Where the fiducial sensor sits on the robot (robot frame; fixed at construction)."""
        return self._sensor

    @property
    def pose(self) -> Pose2d:
        """The latest estimate (built on first use after each update)."""
        if self._pose is None:
            self._pose = Pose2d(*self._xyyaw)
        return self._pose

    def update(self, odom: Pose2d, fiducial: FiducialData | None) -> Pose2d:
        self.estimate(odom, fiducial)
        return self.pose

    def estimate(self, odom: Pose2d, fiducial: FiducialData | None
                 ) -> tuple[float, float, float]:
        """:meth:`update` as plain floats ``(x, y, yaw)``, yaw in [-π, π) (the same values),
        without building a Pose2d: this runs every tick for every robot."""
        if self._off is None:
            # The first odometry reading defines where we are (or the given start pose).
            start = self._initial if self._initial is not None else odom
            o = start.compose(invert(odom))
            self._off = (o.x, o.y, o.yaw, math.cos(o.yaw), math.sin(o.yaw))
        ox, oy, oyaw, c, s = self._off
        odx, ody, odyaw = odom.x, odom.y, odom.yaw
        x = ox + c * odx - s * ody
        y = oy + s * odx + c * ody
        yaw = oyaw + odyaw
        items = fiducial.items if fiducial is not None else ()
        fixed = False
        for item in items:
            # A fix from every known beacon far enough away.
            where = self.beacons.get(item.id)
            if where is None:
                continue
            pose = item.pose
            px, py = pose.px, pose.py
            if px * px + py * py < self._min_sq:
                continue
            wx, wy = where
            # Heading: the bearing we expect from the estimated position vs the one measured.
            # With the sensor at the robot's origin (the usual case) its offset terms are
            # additions of ±0.0, which change nothing unless the other operand is itself zero:
            # the short forms below skip them (and a cos/sin pair that is then the same as
            # another) while x, y, yaw and sx, sy are non-zero; otherwise the full terms.
            if self._at_origin and x != 0.0 and y != 0.0 and yaw != 0.0:
                expected = _atan2(wy - y, wx - x) - yaw
            else:
                sx0, sy0, syaw0 = self.sensor.x, self.sensor.y, self.sensor.yaw
                c, s = _cos(yaw), _sin(yaw)
                sx, sy = x + c * sx0 - s * sy0, y + s * sx0 + c * sy0
                expected = _atan2(wy - sy, wx - sx) - (yaw + syaw0)
            err = expected - _atan2(py, px)
            yaw += self.yaw_gain * ((err + _PI) % _TWO_PI - _PI)    # normalize_angle(err)
            fixed = True
            # Position: where this range and bearing put the sensor, given the heading.
            if self._at_origin and yaw != 0.0:
                c, s = _cos(yaw), _sin(yaw)       # = cos, sin of yaw + syaw0
                sx = wx - (c * px - s * py)
                sy = wy - (s * px + c * py)
                if sx != 0.0 and sy != 0.0:
                    x += self.gain * (sx - x)
                    y += self.gain * (sy - y)
                    continue
                sx0, sy0 = self.sensor.x, self.sensor.y
            else:
                sx0, sy0, syaw0 = self.sensor.x, self.sensor.y, self.sensor.yaw
                c, s = _cos(yaw + syaw0), _sin(yaw + syaw0)
                sx = wx - (c * px - s * py)
                sy = wy - (s * px + c * py)
                c, s = _cos(yaw), _sin(yaw)
            x += self.gain * (sx - (c * sx0 - s * sy0) - x)
            y += self.gain * (sy - (s * sx0 + c * sy0) - y)
        if fixed:
            self.fixes += 1
            # new offset = estimate ∘ odometry⁻¹
            dyaw = yaw - odyaw
            c, s = _cos(dyaw), _sin(dyaw)
            self._off = (x - (c * odx - s * ody), y - (s * odx + c * ody), dyaw, c, s)
        # normalize_angle, inline (the same expression)
        out = self._xyyaw = (x, y, (yaw + _PI) % _TWO_PI - _PI)
        self._pose = None
        return out


def _round_up_f32(limit: F64) -> npt.NDArray[np.float32]:
    """The smallest float32 >= each limit, so that for float32 ranges ``r < limit`` and
    ``r < _round_up_f32(limit)`` are the same test (any float32 below that bound is below the
    limit) — compared without converting the ranges to float64 first."""
    with np.errstate(over="ignore", invalid="ignore"):
        up = limit.astype(np.float32)
        low = up.astype(np.float64) < limit
    out: npt.NDArray[np.float32] = np.where(low, np.nextafter(up, np.float32(np.inf)), up)
    return out


def _reach_bounds(weight: F64, distance: float) -> npt.NDArray[np.float32]:
    """Per beam, the smallest float32 ``t`` whose product with the beam's weight (> 0) is
    at least ``distance`` (> 0), as numpy computes it (float64 product): a float32 range
    ``r`` has ``r * weight < distance`` iff ``r < t``, the product being monotone in ``r``.
    Beams with weight <= 0 get +inf (every range passes; callers bound them otherwise)."""
    positive = weight > 0.0
    w = np.where(positive, weight, 1.0)
    with np.errstate(over="ignore", divide="ignore"):
        t = (distance / w).astype(np.float32)          # within a few float32 steps
    down, up = np.float32(-np.inf), np.float32(np.inf)
    # Step down while the float32 below still reaches the distance, then up until t does.
    for _ in range(1000):
        below = np.nextafter(t, down)
        step = below.astype(np.float64) * w >= distance
        if not step.any():
            break
        t = np.where(step, below, t)
    else:
        raise AssertionError("reach bounds did not converge")   # pragma: no cover
    for _ in range(1000):
        short = ~(t.astype(np.float64) * w >= distance)
        if not short.any():
            break
        t = np.where(short, np.nextafter(t, up), t)
    else:
        raise AssertionError("reach bounds did not converge")   # pragma: no cover
    out: npt.NDArray[np.float32] = np.where(positive, t, up)
    return out


class _MaskedMinimum:
    """For each row ``j`` of per-beam ``weight`` and ``limit`` arrays: the minimum over the
    beams with ``r[i] < limit[j, i]`` of ``r[i] * weight[j, i]`` (inf: no such beam), and the
    first beam that gives it. A beam outside a row's set has limit −inf.

    Buffers are kept between scans, and the ranges stay float32 until the product, so a scan
    costs three numpy calls for all rows and an argmin per row (on a 1-D row view, cheaper
    than an axis reduction); one row is kept 1-D throughout."""

    def __init__(self, weight: F64, limit: F64) -> None:
        if weight.shape[0] == 1:
            weight, limit = weight[0], limit[0]
        self.weight = weight
        self.limit = limit
        self.limit32 = _round_up_f32(limit)
        self.mask = np.empty(weight.shape, dtype=bool)
        self.values: F64 = np.empty(weight.shape)
        self.rows: list[F64] = [self.values] if self.values.ndim == 1 else list(self.values)

    def __call__(self, r: npt.NDArray[np.floating[Any]]) -> list[F64]:
        """Each row's products (inf where a beam fails the test), for :func:`_first_min`."""
        values = self.values
        np.less(r, self.limit32 if r.dtype == _F32 else self.limit, out=self.mask)
        values.fill(_INF)
        # where a beam fails the test its value stays inf, as np.where(test, r·w, inf)
        np.multiply(r, self.weight, out=values, where=self.mask)
        return self.rows


def _first_min(row: F64) -> tuple[float, int]:
    """The minimum of a row and the first beam that has it."""
    k = int(row.argmin())
    return row.item(k), k


class LaserView:
    """Obstacle summary of the latest scan; per-beam geometry cached per scan geometry.

    Cheap on purpose (a few small numpy calls per tick): the corridor test for beam ``i`` is
    ``r < half_width / |sin bᵢ|`` on the forward beams, precomputed; the front distance is
    computed when first asked for after an update (together with a side distance when that is
    asked for first: one pass for both); Cartesian points only when a behaviour asks for
    them."""

    def __init__(self, half_width_m: float, max_range: float = 8.0) -> None:
        self.half_width = half_width_m
        self._geometry: tuple[int, float, float] | None = None
        self._cos: F64 = np.zeros(0)
        self._sin: F64 = np.zeros(0)
        self._bearings: F64 = np.zeros(0)
        self._beam_side: list[float] = []
        # the front's per-beam weight (cos) and limit (the corridor test), and their minimum
        self._front_row: tuple[F64, F64] = (np.zeros(0), np.zeros(0))
        self._front_min: _MaskedMinimum | None = None
        self._xy: tuple[F64, F64] | None = None
        # per (sign, ahead, behind): the side alone, and the front with the side
        self._side_cache: dict[tuple[float, float, float],
                               tuple[_MaskedMinimum, _MaskedMinimum]] = {}
        # free_bearing's window per clear distance (see _window)
        self._window_cache: dict[float, tuple[int, int, npt.NDArray[np.int64],
                                              npt.NDArray[np.bool_]] | None] = {}
        self.ranges: npt.NDArray[np.floating[Any]] = np.zeros(0)
        self.max_range = max_range
        # clear_ahead's per-distance float32 bound (corridor and product tests in one) and mask
        self._clear_cache: dict[float, npt.NDArray[np.float32]] = {}
        self._clear_mask = np.zeros(0, dtype=bool)
        self._clear_fast = False
        self._front_pending = False
        self._front_m = max_range
        self._front_side = 0.0

    def _prepare(self, scan: LaserData) -> None:
        b = scan.bearings
        self._bearings = b
        self._cos = np.cos(b)
        self._sin = np.sin(b)
        fwd = np.nonzero(self._cos > 1e-9)[0]
        part = slice(int(fwd[0]), int(fwd[-1]) + 1) if fwd.size else slice(0, 0)
        self._front_row = np.zeros(b.size), np.full(b.size, -np.inf)
        self._front_row[0][part] = self._cos[part]
        with np.errstate(divide="ignore"):
            self._front_row[1][part] = self.half_width / np.abs(self._sin[part])
        self._front_min = _MaskedMinimum(self._front_row[0][None, :],
                                         self._front_row[1][None, :])
        # clear_ahead's bounds assume every beam of the front's set points forward (cos > 0);
        # a scan wider than a half circle can put backward beams between the forward ones.
        self._clear_fast = bool(np.all(self._cos[part] > 0.0))
        self._beam_side = [1.0 if v >= 0.0 else -1.0 for v in self._sin.tolist()]
        self._geometry = (scan.ranges.size, scan.min_angle, scan.resolution)
        self._side_cache = {}
        self._window_cache = {}
        self._clear_cache = {}
        self._clear_mask = np.zeros(b.size, dtype=bool)

    def update(self, scan: LaserData) -> None:
        if (scan.ranges.size, scan.min_angle, scan.resolution) != self._geometry:
            self._prepare(scan)
        self.ranges = scan.ranges
        self.max_range = float(scan.max_range)
        self._xy = None
        self._front_pending = True

    @property
    def front_m(self) -> float:
        """Clear distance ahead in the corridor the robot sweeps (m; max range if none)."""
        if self._front_pending:
            self._compute_front()
        return self._front_m

    @property
    def front_side(self) -> float:
        """Side of the nearest obstacle in the corridor: +1 left, −1 right, 0 none."""
        if self._front_pending:
            self._compute_front()
        return self._front_side

    def clear_ahead(self, distance_m: float) -> bool:
        """``front_m >= distance_m``, without computing ``front_m`` when the way is clear.

        A corridor beam is nearer than ``distance_m`` iff its float32 range is below both
        its corridor bound and the bound where its forward distance reaches ``distance_m``
        (:func:`_reach_bounds`): one comparison, then ``any``."""
        if not self._front_pending:
            return self._front_m >= distance_m
        r = self.ranges
        # Exactly the test only for float32 ranges, forward beams and a distance the max range
        # reaches (front_m is the max range when no beam is in the corridor).
        if (not self._clear_fast or r.dtype is not _F32
                or not 0.0 < distance_m <= self.max_range):
            return self.front_m >= distance_m
        bound = self._clear_cache.get(distance_m)
        if bound is None:
            found = self._front_min
            assert found is not None
            weight = self._front_row[0]
            bound = np.minimum(found.limit32, _reach_bounds(weight, distance_m))
            bound[~(weight > 0.0)] = -np.inf           # beams outside the corridor's set
            self._clear_cache[distance_m] = bound
        return not _count_nonzero(np.less(r, bound, out=self._clear_mask))

    def _compute_front(self) -> None:
        found = self._front_min
        assert found is not None
        (row,) = found(self.ranges)
        self._set_front(*_first_min(row))

    def _set_front(self, front: float, k: int) -> None:
        # A beam inside the corridor has a finite forward distance, so an infinite minimum
        # means no beam is inside (the first minimum is the same one either way).
        self._front_pending = False
        if front < _INF:
            self._front_m = front
            self._front_side = self._beam_side[k]
        else:
            self._front_m = self.max_range
            self._front_side = 0.0

    @property
    def x(self) -> F64:
        return self._points()[0]

    @property
    def y(self) -> F64:
        return self._points()[1]

    def _points(self) -> tuple[F64, F64]:
        if self._xy is None:
            r = self.ranges.astype(np.float64)
            self._xy = (r * self._cos, r * self._sin)
        return self._xy

    def room(self) -> tuple[float, float]:
        """Mean range over the left and the right half of the scan (m)."""
        r, b = self.ranges, self._bearings
        left, right = r[b > 0.0], r[b < 0.0]
        return (float(left.mean()) if left.size else 0.0,
                float(right.mean()) if right.size else 0.0)

    def side_m(self, sign: float, ahead_m: float = 0.8, behind_m: float = 0.2) -> float:
        """Lateral distance to the nearest point beside the robot on the left (``sign`` +1)
        or right (−1), within ``behind_m`` behind to ``ahead_m`` ahead."""
        key = (sign, ahead_m, behind_m)
        cached = self._side_cache.get(key)
        if cached is None:
            cached = self._side_geometry(sign, ahead_m, behind_m)
            self._side_cache[key] = cached
        alone, with_front = cached
        if self._front_pending:
            # The front is still to be computed for this scan: both in one pass.
            front_row, row = with_front(self.ranges)
            self._set_front(*_first_min(front_row))
        else:
            (row,) = alone(self.ranges)
        # the minimum (no NaN among the products: argmin's value is min's)
        d = row.item(int(row.argmin()))
        # not NaN: a NaN range fails the test
        return d if d < _INF else self.max_range

    def _side_geometry(self, sign: float, ahead_m: float, behind_m: float
                       ) -> tuple[_MaskedMinimum, _MaskedMinimum]:
        # Beams on that side; a point r·(cos b, sin b) is within [−behind, ahead] along x
        # iff r < ahead/cos b (cos b > 0) or r < behind/|cos b| (cos b < 0).
        n = self._sin.size
        lateral, limit = np.zeros(n), np.full(n, -np.inf)
        on_side = np.nonzero(sign * self._sin > 1e-9)[0]
        if on_side.size:
            part = slice(int(on_side[0]), int(on_side[-1]) + 1)
            cos = self._cos[part]
            lateral[part] = np.abs(self._sin[part])
            with np.errstate(divide="ignore"):
                limit[part] = np.where(cos > 1e-9, ahead_m / cos,
                                       np.where(cos < -1e-9, behind_m / np.abs(cos), np.inf))
        front_w, front_l = self._front_row
        return (_MaskedMinimum(lateral[None, :], limit[None, :]),
                _MaskedMinimum(np.stack([front_w, lateral]), np.stack([front_l, limit])))

    def free_bearing(self, wanted: float, clear_m: float) -> float | None:
        """The beam bearing nearest ``wanted`` along which a robot-wide corridor is clear for
        ``clear_m``; ``None`` if there is none. Computed only when the way ahead is blocked.

        A beam's corridor is the window of beams around it (:meth:`_window`); beyond the
        scan's ends count as range 0, so a window reaching past an end is not clear."""
        r = self.ranges
        if r.size == 0:
            return None
        if clear_m in self._window_cache and r.size == self._bearings.size:
            window = self._window_cache[clear_m]
        else:
            window = self._window(r.size, clear_m)
            if r.size == self._bearings.size:
                self._window_cache[clear_m] = window
        if window is None:
            return None
        pad, w, counts, ok = window
        if clear_m < 0.0:
            # Ranges beyond the ends (0) would count as clear: the sliding minimum itself.
            padded = np.zeros(r.size + 2 * pad)
            padded[pad:pad + r.size] = r
            ok = np.lib.stride_tricks.sliding_window_view(padded, w).min(axis=1) > clear_m
        else:
            # The window's minimum exceeds clear_m iff each of its w ranges does: count the
            # clear beams in each window (a running sum), compared in float64 as the minimum
            # was. ok's first and last pad entries stay False (windows past the ends).
            clear = np.greater(r, np.float64(clear_m))
            clear.cumsum(out=counts[1:])
            np.equal(counts[w:] - counts[:counts.size - w], w, out=ok[pad:r.size - pad])
        if not _count_nonzero(ok):
            return None
        candidates = self._bearings[ok]
        return float(candidates[np.argmin(np.abs(candidates - wanted))])

    def _window(self, n: int, clear_m: float
                ) -> tuple[int, int, npt.NDArray[np.int64], npt.NDArray[np.bool_]] | None:
        """A robot-wide window of ``w`` beams for ``clear_m``: (pad = w // 2, w, a running-sum
        buffer of n + 1, the n per-beam results); None when it spans the whole scan."""
        res = abs(self._bearings[1] - self._bearings[0]) if n > 1 else 1.0
        half = math.atan2(self.half_width, clear_m)
        w = max(1, math.ceil(2 * half / max(res, 1e-9)) | 1)
        if w >= n:
            return None
        return w // 2, w, np.zeros(n + 1, dtype=np.int64), np.zeros(n, dtype=bool)


class Mover:
    """The three abstract movement behaviours as velocity commands (m/s, rad/s)."""

    def __init__(self, *, speed: float, turn: float, heading_gain: float, stop_m: float,
                 slow_m: float, wall_side: str, wall_distance_m: float, wall_gain: float,
                 wall_capture_m: float, arena_center: tuple[float, float] = (0.0, 0.0)) -> None:
        self.speed = speed
        self.turn = turn
        self.heading_gain = heading_gain
        self.stop_m = stop_m
        self.slow_m = slow_m
        self.wall_side = wall_side
        self.wall_distance = wall_distance_m
        self.wall_gain = wall_gain
        self.wall_capture = wall_capture_m
        self.center = arena_center
        self._escape = 0.0   # held turn direction while boxed in, so the robot does not dither

    def stop(self) -> tuple[float, float]:
        """Hold position and heading."""
        return 0.0, 0.0

    def direct(self, pose: Pose2d, target: tuple[float, float], laser: LaserView
               ) -> tuple[float, float]:
        """Servo straight toward ``target``, around obstacles."""
        return self.direct_at(pose.x, pose.y, pose.yaw, target[0], target[1], laser)

    def wall_follow(self, pose: Pose2d, target: tuple[float, float], laser: LaserView
                    ) -> tuple[float, float]:
        """Follow the arena boundary on the configured side toward ``target``; seek the wall
        when none is beside the robot, approach the target directly once close to it."""
        return self.wall_follow_at(pose.x, pose.y, pose.yaw, target[0], target[1], laser)

    # The same two behaviours on plain floats (the pose x, y, yaw and the target tx, ty), as
    # the controller calls them every tick; pose.bearing_to and normalize_angle are written
    # out (the same expressions).
    def direct_at(self, x: float, y: float, yaw: float, tx: float, ty: float,
                  laser: LaserView) -> tuple[float, float]:
        return self._steer((math.atan2(ty - y, tx - x) - yaw + _PI) % _TWO_PI - _PI, laser)

    def wall_follow_at(self, x: float, y: float, yaw: float, tx: float, ty: float,
                       laser: LaserView) -> tuple[float, float]:
        bearing = (math.atan2(ty - y, tx - x) - yaw + _PI) % _TWO_PI - _PI
        if math.hypot(tx - x, ty - y) < self.wall_capture:
            return self._steer(bearing, laser)
        sign = self._side_sign(x, y, tx, ty)       # −1: wall on the right
        side = laser.side_m(sign)
        front = laser.front_m
        if front < self.slow_m:
            # A corner or an obstacle ahead: turn away from the wall side.
            vx = self.speed * _ramp(front, self.stop_m, self.slow_m)
            return vx, -sign * self.turn
        # Follow a wall beside us only while that progresses toward the target.
        if side < self.wall_distance + 0.8 and math.cos(bearing) > -0.2:
            err = self.wall_distance - side           # > 0: too close to the wall
            return self.speed, _clip(-sign * self.wall_gain * err, self.turn)
        # No wall beside us: head for the wall on our side, across the target line.
        return self._steer((bearing + sign * _SIXTY_DEG + _PI) % _TWO_PI - _PI, laser)

    def _side_sign(self, x: float, y: float, tx: float, ty: float) -> float:
        wall_side = self.wall_side
        if wall_side == "right":
            return -1.0
        if wall_side == "left":
            return 1.0
        # nearest: the side of the travel direction on which the robot already is.
        dx, dy = tx - x, ty - y
        ox, oy = x - self.center[0], y - self.center[1]
        return 1.0 if dx * oy - dy * ox > 0.0 else -1.0

    def _steer(self, bearing: float, laser: LaserView) -> tuple[float, float]:
        if laser.clear_ahead(self.slow_m):              # front_m >= slow_m
            self._escape = 0.0
            # _clip and max(0.0, cos) written out: the same comparisons, the same values
            turn = self.turn
            va = self.heading_gain * bearing
            va = va if va > -turn else -turn
            c = math.cos(bearing)
            return self.speed * (c if c > 0.0 else 0.0) ** 2, (va if va < turn else turn)
        front = laser.front_m
        if front > self.stop_m and self._escape == 0.0:
            free = laser.free_bearing(bearing, self.slow_m)
            if free is not None:
                if abs(free) < 0.2:
                    # The corridor is blocked although the beams ahead pass: veer away from
                    # the nearest obstacle instead of creeping into it.
                    free = -0.4 * (laser.front_side or 1.0)
                va = _clip(self.heading_gain * free, self.turn)
                vx = (self.speed * _ramp(front, self.stop_m, self.slow_m)
                      * max(0.0, math.cos(free)))
                return vx, va
        # Boxed in: turn on the spot, in one held direction, until the corridor clears.
        if self._escape == 0.0:
            left, right = laser.room()
            # keep right (turn clockwise) unless the left is clearly roomier
            self._escape = 1.0 if left > right + 0.3 else -1.0
        if front > self.stop_m + 0.15:
            self._escape = 0.0
        return 0.0, (self._escape or -1.0) * self.turn


def _ramp(d: float, lo: float, hi: float) -> float:
    return min(1.0, max(0.0, (d - lo) / (hi - lo)))


def _clip(v: float, limit: float) -> float:
    return min(limit, max(-limit, v))
