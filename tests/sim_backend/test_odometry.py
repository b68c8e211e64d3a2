"""Odometry: integrates the true wheel motion, with error that grows as configured."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pshal.hal.geometry import Pose2d
from pshal.sim_backend.odometry import Odometry
from pshal.sim_backend.worldfile import OdometryConfig

RUNS = 400  # independent robots (streams) per statistical test


def rngs(seed: int, n: int = RUNS) -> list[np.random.Generator]:
    return [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(n)]


def drive(config: OdometryConfig, motion: tuple[float, float, float], steps: int,
          seed: int = 0, runs: int = RUNS) -> np.ndarray:
    """Final odometric poses of ``runs`` robots starting at the origin, each moving ``motion``
    (forward, lateral, rotation per step) ``steps`` times."""
    odo = Odometry(config, np.zeros((runs, 3)), rngs(seed, runs))
    for _ in range(steps):
        odo.update([motion] * runs)
    return odo.pose


def distance_mse(trans_noise: float, metres: float) -> float:
    step = 0.1
    poses = drive(OdometryConfig(trans_noise, 0.0, 0.0), (step, 0.0, 0.0), round(metres / step))
    return float(np.mean((poses[:, 0] - metres) ** 2))


def test_distance_error_variance_is_trans_noise_squared_per_metre() -> None:
    mse = distance_mse(0.02, 4.0)
    assert mse == pytest.approx(0.02 ** 2 * 4.0, rel=0.2)


def test_distance_error_grows_linearly_with_distance() -> None:
    assert distance_mse(0.02, 8.0) / distance_mse(0.02, 2.0) == pytest.approx(4.0, rel=0.3)


def test_distance_error_scales_with_the_configured_sd() -> None:
    assert distance_mse(0.04, 4.0) / distance_mse(0.01, 4.0) == pytest.approx(16.0, rel=0.3)


def test_distance_error_does_not_depend_on_the_step_length() -> None:
    coarse = drive(OdometryConfig(0.02, 0.0, 0.0), (0.2, 0.0, 0.0), 20)
    fine = drive(OdometryConfig(0.02, 0.0, 0.0), (0.02, 0.0, 0.0), 200)
    ratio = np.mean((coarse[:, 0] - 4.0) ** 2) / np.mean((fine[:, 0] - 4.0) ** 2)
    assert ratio == pytest.approx(1.0, rel=0.3)


def test_heading_error_variance_is_rot_noise_squared_per_radian() -> None:
    turn = 0.1
    steps = 40  # 4 rad
    poses = drive(OdometryConfig(0.0, 0.03, 0.0), (0.0, 0.0, turn), steps)
    err = (poses[:, 2] - (turn * steps - 2 * math.pi) + math.pi) % (2 * math.pi) - math.pi
    assert float(np.mean(err ** 2)) == pytest.approx(0.03 ** 2 * 4.0, rel=0.2)


def test_drift_noise_turns_straight_travel_into_heading_error() -> None:
    poses = drive(OdometryConfig(0.0, 0.0, 0.05), (0.1, 0.0, 0.0), 40)  # 4 m
    assert float(np.mean(poses[:, 2] ** 2)) == pytest.approx(0.05 ** 2 * 4.0, rel=0.2)


def test_standing_still_accumulates_no_error() -> None:
    poses = drive(OdometryConfig(0.05, 0.05, 0.05), (0.0, 0.0, 0.0), 20, runs=10)
    assert np.all(poses == 0.0)


def test_scale_bias_reads_long_by_the_configured_fraction() -> None:
    poses = drive(OdometryConfig(0.0, 0.0, 0.0, trans_bias=0.05, rot_bias=-0.1),
                  (0.05, 0.0, 0.0), 40, runs=2)
    assert poses[:, 0] == pytest.approx(2.0 * 1.05)
    turned = drive(OdometryConfig(0.0, 0.0, 0.0, rot_bias=-0.1), (0.0, 0.0, 0.05), 20, runs=2)
    assert turned[:, 2] == pytest.approx(0.9)


def test_same_seed_gives_identical_odometry() -> None:
    cfg = OdometryConfig(0.02, 0.02, 0.01)
    a = drive(cfg, (0.05, 0.0, 0.02), 50, seed=3, runs=10)
    b = drive(cfg, (0.05, 0.0, 0.02), 50, seed=3, runs=10)
    assert np.array_equal(a, b)


def test_different_seeds_give_different_odometry() -> None:
    cfg = OdometryConfig(0.02, 0.02, 0.01)
    a = drive(cfg, (0.05, 0.0, 0.02), 50, seed=3, runs=10)
    b = drive(cfg, (0.05, 0.0, 0.02), 50, seed=4, runs=10)
    assert not np.allclose(a, b)


def test_zero_noise_odometry_equals_ground_truth_through_a_run(sim) -> None:
    robots = [{"name": "r0", "pose": [1.5, 0.5, 30]}, {"name": "r1", "pose": [-1.0, -1.0, -90]}]
    backend = sim(robots=robots)
    script = [(0.5, 0.3), (0.5, -1.2), (-0.3, 0.0), (0.0, 1.5), (0.5, 0.0)]
    for k in range(60):  # r0 meets the wall on the way
        for i, r in enumerate(backend.robots):
            r.position2d().set_cmd_vel(*script[(k // 12 + i) % len(script)])
        backend.step()
    truth = backend.truth_poses()
    for i, r in enumerate(backend.robots):
        pose = r.position2d().latest().pose
        assert [pose.x, pose.y] == pytest.approx(truth[i, :2].tolist(), abs=1e-9)
        assert math.remainder(pose.yaw - truth[i, 2], 2 * math.pi) == pytest.approx(0, abs=1e-9)


def test_odometry_starts_at_the_true_start_pose(sim) -> None:
    backend = sim(robots=[{"name": "r0", "pose": [1.0, -0.5, 90]}])
    pose = backend.robots[0].position2d().latest().pose
    assert (pose.x, pose.y, pose.yaw) == pytest.approx((1.0, -0.5, math.pi / 2))


def test_set_odometry_resets_and_integration_continues_from_there(sim) -> None:
    backend = sim()
    pos = backend.robots[0].position2d()
    pos.set_cmd_vel(0.5, 0.0)
    for _ in range(5):
        backend.step()
    pos.set_odometry(Pose2d(10.0, 2.0, math.pi / 2))
    assert pos.latest().pose == Pose2d(10.0, 2.0, math.pi / 2)
    before = backend.truth_poses()[0, 0]
    for _ in range(4):
        backend.step()
    moved = backend.truth_poses()[0, 0] - before
    pose = pos.latest().pose
    assert pose.x == pytest.approx(10.0, abs=1e-9)  # robot drives along +x = odometric +y
    assert pose.y == pytest.approx(2.0 + moved, abs=1e-9)


def test_odometry_noise_from_the_world_file_makes_odometry_drift(sim) -> None:
    backend = sim(odometry={"trans_noise": 0.05, "rot_noise": 0.05})
    pos = backend.robots[0].position2d()
    pos.set_cmd_vel(0.3, 0.4)
    for _ in range(30):
        backend.step()
    truth = backend.truth_poses()[0]
    pose = pos.latest().pose
    assert math.hypot(pose.x - truth[0], pose.y - truth[1]) > 1e-4


def reference_update(config: OdometryConfig, poses: list[tuple[float, float, float]],
                     motion: list[tuple[float, float, float]],
                     normals: list[list[float]] | None) -> list[tuple[float, float, float]]:
    """The module docstring's formulas, every robot through all of them."""
    out = []
    for i, ((ox, oy, ot), (f, lt, r)) in enumerate(zip(poses, motion, strict=True)):
        g = 1.0 + config.trans_bias
        if normals is not None:
            zt, zr = normals[i]
            dist = math.hypot(f, lt)
            if dist > 0.0:
                g += config.trans_noise * zt / math.sqrt(dist)
            r = r * (1.0 + config.rot_bias) + zr * math.sqrt(
                config.rot_noise ** 2 * abs(r) + config.drift_noise ** 2 * dist)
        else:
            r *= 1.0 + config.rot_bias
        f *= g
        lt *= g
        mid = ot + 0.5 * r
        c, s = math.cos(mid), math.sin(mid)
        out.append((ox + c * f - s * lt, oy + s * f + c * lt,
                    (ot + r + math.pi) % (2.0 * math.pi) - math.pi))
    return out


@pytest.mark.parametrize("config", [OdometryConfig(0.01, 0.02, 0.005, 0.01, -0.02),
                                    OdometryConfig(0.0, 0.0, 0.0, 0.03, 0.0)])
def test_standing_still_and_moving_robots_follow_the_formulas_bit_for_bit(
        config: OdometryConfig) -> None:
    # Robots standing still take a short cut; it must give the very same numbers, signed
    # zeros included, also at poses with a zero coordinate.
    rng = np.random.default_rng(4)
    n = 8
    start = np.column_stack((rng.uniform(-3, 3, n), rng.uniform(-2, 2, n),
                             rng.uniform(-3, 3, n)))
    start[1] = (0.0, 1.0, 0.5)
    start[2] = (1.0, -0.0, 0.0)
    odo = Odometry(config, start, rngs(5, n))
    reference = [tuple(p) for p in odo.pose.tolist()]
    for tick in range(200):
        motion = [(0.0, 0.0, 0.0) if (i + tick) % 3 else
                  (float(rng.normal(0, 0.05)), float(rng.normal(0, 0.005)),
                   float(rng.normal(0, 0.1))) for i in range(n)]
        motion[3] = (-0.0, 0.0, -0.0)
        normals = odo._normals() if odo._noisy else None
        if normals is not None:
            odo._k -= 1  # update() draws the same normals again
        reference = reference_update(config, reference, motion, normals)
        odo.update(motion)
        got = [odo.pose_of(i) for i in range(n)]
        assert [tuple(map(float.hex, p)) for p in got] == \
            [tuple(map(float.hex, p)) for p in reference]
