"""Position estimation and the movement behaviours, on synthetic samples."""

from __future__ import annotations

import math

import numpy as np
import pytest
from controller_fakes import scan

from pshal.controllers.navigation import LaserView, Mover, PoseEstimator, invert
from pshal.hal.geometry import Pose2d
from pshal.hal.interfaces.fiducial import FiducialData, FiducialItem
from pshal.hal.interfaces.laser import LaserData


def seen(beacon_id: int, range_m: float, bearing: float) -> FiducialData:
    return FiducialData(0.0, (FiducialItem.from_polar(beacon_id, range_m, bearing),))


def test_invert_composes_to_identity() -> None:
    p = Pose2d(1.0, -2.0, 0.7)
    q = p.compose(invert(p))
    assert (q.x, q.y, q.yaw) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)


def test_odometry_alone_is_the_estimate() -> None:
    est = PoseEstimator({1: (3.0, 0.0)})
    pose = est.update(Pose2d(1.0, 2.0, 0.3), None)
    assert (pose.x, pose.y, pose.yaw) == pytest.approx((1.0, 2.0, 0.3))


def test_a_beacon_fix_moves_the_position_toward_the_measurement() -> None:
    est = PoseEstimator({1: (3.0, 0.0)}, gain=1.0, yaw_gain=0.0)
    # odometry says (0, 0) facing +x; the beacon at (3, 0) is seen 2.5 m straight ahead
    pose = est.update(Pose2d(0.0, 0.0, 0.0), seen(1, 2.5, 0.0))
    assert (pose.x, pose.y) == pytest.approx((0.5, 0.0))
    # the correction persists in the odometry offset
    later = est.update(Pose2d(0.1, 0.0, 0.0), None)
    assert later.x == pytest.approx(0.6)


def test_partial_gain_moves_part_of_the_way() -> None:
    est = PoseEstimator({1: (3.0, 0.0)}, gain=0.5, yaw_gain=0.0)
    assert est.update(Pose2d(), seen(1, 2.0, 0.0)).x == pytest.approx(0.5)


def test_bearing_corrects_the_heading() -> None:
    est = PoseEstimator({1: (3.0, 0.0)}, gain=1.0, yaw_gain=1.0)
    # truly at (0, 0) heading 0.1 rad, odometry says heading 0: the beacon appears at −0.1 rad
    pose = est.update(Pose2d(), seen(1, 3.0, -0.1))
    assert pose.yaw == pytest.approx(0.1)
    assert (pose.x, pose.y) == pytest.approx((0.0, 0.0), abs=1e-9)


def test_unknown_and_too_close_beacons_are_not_used() -> None:
    est = PoseEstimator({1: (3.0, 0.0)}, gain=1.0, min_fix_m=0.6)
    for fid in (seen(7, 2.0, 0.0), seen(1, 0.4, 0.0)):
        pose = est.update(Pose2d(), fid)
        assert (pose.x, pose.y, pose.yaw) == pytest.approx((0.0, 0.0, 0.0))
    assert est.fixes == 0


def view(ranges: np.ndarray) -> LaserView:
    v = LaserView(0.27)
    v.update(scan(ranges))
    return v


def mover(**kw: object) -> Mover:
    args = dict(speed=0.3, turn=1.0, heading_gain=1.5, stop_m=0.35, slow_m=0.9,
                wall_side="right", wall_distance_m=0.55, wall_gain=2.0, wall_capture_m=1.5)
    args.update(kw)
    return Mover(**args)  # type: ignore[arg-type]


def test_front_distance_is_the_nearest_point_in_the_swept_corridor() -> None:
    r = np.full(181, 8.0)
    r[90] = 1.2                         # straight ahead
    r[130] = 0.5                        # 40° left: y = 0.5·sin 40° = 0.32, beside the corridor
    v = view(r)
    assert v.front_m == pytest.approx(1.2, abs=1e-6)


def test_direct_approach_with_a_clear_way_drives_at_cruise_speed() -> None:
    vx, va = mover().direct(Pose2d(0, 0, 0), (3.0, 0.0), view(np.full(181, 8.0)))
    assert vx == pytest.approx(0.3) and va == pytest.approx(0.0)


def test_direct_approach_turns_toward_a_target_behind() -> None:
    vx, va = mover().direct(Pose2d(0, 0, 0), (-3.0, 0.1), view(np.full(181, 8.0)))
    assert vx == pytest.approx(0.0) and va > 0.9


def test_direct_approach_steers_around_an_obstacle_ahead() -> None:
    r = np.full(181, 8.0)
    r[80:101] = 0.7                     # a robot 0.7 m ahead, ±10°
    vx, va = mover().direct(Pose2d(0, 0, 0), (3.0, 0.0), view(r))
    assert abs(va) > 0.3 and vx < 0.3


def test_boxed_in_robot_turns_in_place_and_keeps_its_turn_direction() -> None:
    r = np.full(181, 0.3)
    r[150:] = 2.0                       # clearly more room on the left
    mv = mover()
    first = mv.direct(Pose2d(0, 0, 0), (3.0, 0.0), view(r))
    second = mv.direct(Pose2d(0, 0, 0), (3.0, 0.0), view(np.full(181, 0.3)))
    assert first == (0.0, 1.0) and second == (0.0, 1.0)


def test_wall_follow_keeps_the_wall_distance_on_the_right() -> None:
    angles = np.linspace(-math.pi / 2, math.pi / 2, 181)
    # a wall parallel to the heading 0.4 m to the right: too close → turn left (va > 0)
    with np.errstate(divide="ignore"):
        r = np.where(angles < -0.05, np.minimum(0.4 / np.abs(np.sin(angles)), 8.0), 8.0)
    vx, va = mover().wall_follow(Pose2d(0, -2.6, 0), (3.0, 0.0), view(r))
    assert vx == pytest.approx(0.3) and va > 0


def test_wall_follow_without_a_wall_heads_to_the_right_of_the_target() -> None:
    _, va = mover().wall_follow(Pose2d(-2.0, 0, 0), (3.0, 0.0), view(np.full(181, 8.0)))
    assert va < 0


def test_wall_follow_near_the_target_approaches_directly() -> None:
    vx, va = mover().wall_follow(Pose2d(2.0, 0, 0), (3.0, 0.0), view(np.full(181, 8.0)))
    assert vx == pytest.approx(0.3) and va == pytest.approx(0.0)


def test_stop_holds_position_and_heading() -> None:
    assert mover().stop() == (0.0, 0.0)


def test_float32_bounds_are_the_same_test_as_the_float64_limits() -> None:
    from pshal.controllers.navigation import _round_up_f32

    rng = np.random.default_rng(3)
    limits = np.concatenate([rng.uniform(0.0, 9.0, 2000), [0.0, -np.inf, np.inf, 1e-50, 1e300]])
    up = _round_up_f32(limits)
    # ranges right at, just below and just above each limit's float32 neighbours
    with np.errstate(over="ignore"):
        near = limits.astype(np.float32)
    for r in (near, np.nextafter(near, np.float32(-np.inf)), np.nextafter(near, np.float32(9)),
              rng.uniform(0.0, 9.0, limits.size).astype(np.float32)):
        assert np.array_equal(r < limits, r < up)


def _plain_front_and_side(v: LaserView, r: np.ndarray, sign: float
                          ) -> tuple[float, float, float]:
    """Front distance, side distance and front side by the plain np.where formulas."""
    cos, sin = v._cos, v._sin
    fwd = np.nonzero(cos > 1e-9)[0]
    f = slice(fwd[0], fwd[-1] + 1)
    with np.errstate(divide="ignore"):
        xs = np.where(r[f] < 0.27 / np.abs(sin[f]), r[f] * cos[f], np.inf)
    front = float(xs.min()) if xs.min() < np.inf else 8.0
    front_side = (0.0 if xs.min() == np.inf else 1.0 if sin[f][xs.argmin()] >= 0.0 else -1.0)
    side_beams = np.nonzero(sign * sin > 1e-9)[0]
    s = slice(side_beams[0], side_beams[-1] + 1)
    c = cos[s]
    with np.errstate(divide="ignore"):
        limit = np.where(c > 1e-9, 0.8 / c, np.where(c < -1e-9, 0.2 / np.abs(c), np.inf))
    d = float(np.where(r[s] < limit, r[s] * np.abs(sin[s]), np.inf).min())
    return front, (d if d < np.inf else 8.0), front_side


def test_front_and_side_distances_equal_the_plain_formulas_in_either_order() -> None:
    rng = np.random.default_rng(4)
    for k in range(40):
        r = rng.uniform(0.1, 8.0, 181).astype(np.float32)
        r[rng.integers(0, 181, 5)] = np.nan if k % 2 else np.inf
        if k % 5 == 0:
            r[:] = 8.0                                   # nothing in the corridor
        sign = 1.0 if k % 3 else -1.0
        side_first, front_first = view(r), view(r)
        side = side_first.side_m(sign)
        front = front_first.front_m
        expected = _plain_front_and_side(front_first, r, sign)
        # one pass for both, and two passes
        assert (side_first.front_m, side, side_first.front_side) == expected
        assert (front, front_first.side_m(sign), front_first.front_side) == expected


def _plain_free_bearing(v: LaserView, r: np.ndarray, wanted: float, clear_m: float
                        ) -> float | None:
    """free_bearing by its definition: the sliding minimum over zero-padded ranges."""
    res = abs(v._bearings[1] - v._bearings[0])
    w = max(1, math.ceil(2 * math.atan2(v.half_width, clear_m) / res) | 1)
    if w >= r.size:
        return None                                  # a window wider than the scan
    pad = w // 2
    padded = np.zeros(r.size + 2 * pad)
    padded[pad:pad + r.size] = r
    ok = np.lib.stride_tricks.sliding_window_view(padded, w).min(axis=1) > clear_m
    if not ok.any():
        return None
    candidates = v._bearings[ok]
    return float(candidates[np.argmin(np.abs(candidates - wanted))])


def test_free_bearing_is_the_nearest_beam_whose_window_minimum_is_clear() -> None:
    rng = np.random.default_rng(5)
    for k in range(60):
        r = rng.uniform(0.5, 8.0, 181).astype(np.float32)
        r[rng.integers(0, 181, 12)] = rng.uniform(0.1, 1.0, 12).astype(np.float32)
        if k % 4 == 0:
            r[rng.integers(0, 181, 2)] = np.nan
        if k % 7 == 0:
            r[:] = 0.5                                       # no way through
        wanted = float(rng.uniform(-1.5, 1.5))
        # a wide scan too, where a window for a (meaningless) negative clearance fits
        for v in (view(r), LaserView(0.27)):
            if not v.ranges.size:
                v.update(scan(r, fov=1.95 * math.pi))
            for clear_m in (0.9, float(np.float32(0.1)), -0.5, -20.0):
                assert v.free_bearing(wanted, clear_m) == _plain_free_bearing(v, r, wanted,
                                                                              clear_m)


def _reference_estimates(beacons: dict[int, tuple[float, float]], sensor: Pose2d,
                         samples: list[tuple[Pose2d, FiducialData]]) -> list[tuple]:
    """The estimator's definition with every sensor-offset term written out (module doc)."""
    gain, yaw_gain, min_sq = 0.3, 0.1, 0.6 * 0.6
    off: Pose2d | None = None
    out = []
    for odom, fid in samples:
        if off is None:
            off = odom.compose(invert(odom))
        est = off.compose(odom)
        x, y, yaw = est.x, est.y, off.yaw + odom.yaw
        fixed = False
        for item in fid.items:
            px, py = item.pose.px, item.pose.py
            if item.id not in beacons or px * px + py * py < min_sq:
                continue
            wx, wy = beacons[item.id]
            c, s = math.cos(yaw), math.sin(yaw)
            sx, sy = x + c * sensor.x - s * sensor.y, y + s * sensor.x + c * sensor.y
            err = math.atan2(wy - sy, wx - sx) - (yaw + sensor.yaw) - math.atan2(py, px)
            yaw += yaw_gain * ((err + math.pi) % (2.0 * math.pi) - math.pi)
            c, s = math.cos(yaw + sensor.yaw), math.sin(yaw + sensor.yaw)
            sx, sy = wx - (c * px - s * py), wy - (s * px + c * py)
            c, s = math.cos(yaw), math.sin(yaw)
            x += gain * (sx - (c * sensor.x - s * sensor.y) - x)
            y += gain * (sy - (s * sensor.x + c * sensor.y) - y)
            fixed = True
        if fixed:
            dyaw = yaw - odom.yaw
            c, s = math.cos(dyaw), math.sin(dyaw)
            off = Pose2d(x - (c * odom.x - s * odom.y), y - (s * odom.x + c * odom.y), dyaw)
        out.append((x, y, (yaw + math.pi) % (2.0 * math.pi) - math.pi))
    return out


@pytest.mark.parametrize("sensor", [Pose2d(), Pose2d(0.1, -0.05, 0.02)])
def test_the_estimate_is_the_written_out_definition_bit_for_bit(sensor: Pose2d) -> None:
    rng = np.random.default_rng(6)
    beacons = {1: (-3.0, 0.0), 2: (3.0, 0.0)}
    samples = []
    for k in range(300):
        odom = Pose2d(*rng.uniform(-2.0, 2.0, 2), float(rng.uniform(-3.0, 3.0)))
        if k in (0, 7):
            odom = Pose2d(0.0, 0.0, 0.0)                 # exact zeros take the full terms
        items = tuple(FiducialItem.from_polar(int(i), float(rng.uniform(0.3, 6.0)),
                                              float(rng.uniform(-1.0, 1.0)))
                      for i in rng.integers(0, 4, int(rng.integers(0, 3))))
        samples.append((odom, FiducialData(0.0, items)))
    est = PoseEstimator(beacons, gain=0.3, yaw_gain=0.1, min_fix_m=0.6, sensor_pose=sensor)
    got = [est.estimate(odom, fid) for odom, fid in samples]
    assert got == _reference_estimates(beacons, sensor, samples)
    assert est.fixes > 100


def test_clear_ahead_is_front_m_at_least_the_distance_even_at_the_rounding_edge() -> None:
    from pshal.controllers.navigation import _reach_bounds

    rng = np.random.default_rng(7)
    base = view(np.full(181, 8.0))
    weight = base._front_row[0]
    outcomes = []
    for k in range(200):
        distance = float(rng.choice([0.9, 0.35, float(rng.uniform(0.05, 7.9))]))
        r = rng.uniform(0.1, 8.0, 181).astype(np.float32)
        if k % 2:
            # a clear way but for ranges right at and just below the float32 where r·cos
            # reaches the distance
            r[:] = 8.0
            edge = _reach_bounds(weight, distance)
            pick = rng.integers(84, 97, 3)                 # within ±6°: in the corridor
            r[pick] = np.where(rng.random(3) < 0.5, edge[pick],
                               np.nextafter(edge[pick], np.float32(-np.inf)))
        if k % 7 == 0:
            r[rng.integers(0, 181, 3)] = np.nan
        quick, exact = view(r), view(r)
        if k % 10 == 3:
            # a full-circle scan: backward beams lie between the first and last forward one
            quick, exact = LaserView(0.27), LaserView(0.27)
            for v in (quick, exact):
                v.update(LaserData(0.0, 0.0, 2 * math.pi, 2 * math.pi / 181, 8.0, r,
                                   np.zeros(181, np.uint8)))
        outcomes.append(quick.clear_ahead(distance))
        assert outcomes[-1] == (exact.front_m >= distance)
        assert quick.front_m == exact.front_m            # still exact when asked afterwards
    assert any(outcomes) and not all(outcomes)


def test_reach_bounds_are_the_smallest_float32_ranges_whose_product_reaches() -> None:
    from pshal.controllers.navigation import _reach_bounds

    rng = np.random.default_rng(8)
    weight = np.concatenate([rng.uniform(1e-9, 1.0, 500), [1.0, 0.5, 0.0, -0.3]])
    for distance in (0.9, 0.35, 1e-3, 7.5):
        t = _reach_bounds(weight, distance)
        for w, b in zip(weight.tolist(), t.tolist(), strict=True):
            if w <= 0.0:
                assert b == np.inf
                continue
            below = float(np.nextafter(np.float32(b), np.float32(-np.inf)))
            assert b * w >= distance > below * w
