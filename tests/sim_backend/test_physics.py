"""Motion: commands, limits, walls, other robots, stall, motor power."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pshal.hal.errors import CommandError

ONE_SECOND = 10  # ticks of 100 ms


def run(backend, ticks: int) -> None:
    for _ in range(ticks):
        backend.step()


def test_free_robot_drives_the_commanded_distance(sim) -> None:
    backend = sim()
    pos = backend.robots[0].position2d()
    pos.set_cmd_vel(0.4, 0.0)
    run(backend, 2 * ONE_SECOND)
    pos.set_cmd_vel(0.0, 0.0)
    run(backend, 2)  # commands take effect one sub-step late; let the robot settle
    x, y, yaw = backend.truth_poses()[0]
    assert x == pytest.approx(0.8, abs=2e-3)
    assert y == pytest.approx(0.0, abs=1e-3) and yaw == pytest.approx(0.0, abs=1e-3)


def test_free_robot_turns_the_commanded_angle(sim) -> None:
    backend = sim()
    pos = backend.robots[0].position2d()
    pos.set_cmd_vel(0.0, math.radians(45))
    run(backend, 2 * ONE_SECOND)
    pos.set_cmd_vel(0.0, 0.0)
    run(backend, 2)
    x, y, yaw = backend.truth_poses()[0]
    assert yaw == pytest.approx(math.radians(90), abs=math.radians(0.5))
    assert math.hypot(x, y) < 2e-3  # turns on the spot about the axle


def test_driving_while_turning_follows_an_arc(sim) -> None:
    backend = sim(robots=[{"name": "r0", "pose": [0, -1, 0]}])
    pos = backend.robots[0].position2d()
    # v = 0.3 m/s, w = 0.6 rad/s: a circle of radius 0.5 m; π/2 of it takes 2.618 s.
    ticks = 26
    pos.set_cmd_vel(0.3, 0.6)
    run(backend, ticks)
    pos.set_cmd_vel(0.0, 0.0)
    run(backend, 2)
    x, y, yaw = backend.truth_poses()[0]
    angle = 0.6 * ticks * 0.1
    assert yaw == pytest.approx(angle, abs=0.01)
    assert x == pytest.approx(0.5 * math.sin(angle), abs=0.01)
    assert y == pytest.approx(-1 + 0.5 * (1 - math.cos(angle)), abs=0.01)


def test_commands_are_clamped_to_the_robot_limits(sim) -> None:
    backend = sim(pioneer2dx={"max_speed": 0.5, "max_turn": 90})
    pos = backend.robots[0].position2d()
    pos.set_cmd_vel(5.0, 0.0)
    run(backend, ONE_SECOND)
    assert pos.latest().velocity.vx == pytest.approx(0.5, rel=1e-3)
    pos.set_cmd_vel(0.0, -10.0)
    run(backend, ONE_SECOND)
    assert pos.latest().velocity.va == pytest.approx(-math.pi / 2, rel=1e-3)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_commands_raise_and_never_reach_the_physics(sim, bad: float) -> None:
    backend = sim()
    pos = backend.robots[0].position2d()
    pos.set_cmd_vel(0.2, 0.0)
    with pytest.raises(CommandError, match="r0"):
        pos.set_cmd_vel(bad, 0.0)
    with pytest.raises(CommandError):
        pos.set_cmd_vel(0.0, bad)
    with pytest.raises(CommandError):
        pos.set_cmd_vel(0.0, 0.0, bad)
    run(backend, ONE_SECOND)
    # the last valid command is still in force, and every pose is finite
    assert pos.latest().velocity.vx == pytest.approx(0.2, rel=1e-3)
    assert all(math.isfinite(v) for v in backend.truth_poses().ravel())


def test_non_numeric_command_raises(sim) -> None:
    pos = sim().robots[0].position2d()
    with pytest.raises(CommandError):
        pos.set_cmd_vel("fast", 0.0)  # type: ignore[arg-type]
    with pytest.raises(CommandError):
        pos.set_cmd_vel(True, 0.0)
    with pytest.raises(CommandError):
        pos.set_cmd_vel(0.1, None)  # type: ignore[arg-type]


def test_robot_driven_into_a_wall_stops_at_it(sim) -> None:
    # arena 6 × 4: wall at x = 3; the footprint's front is 0.18 m ahead of the axle
    backend = sim(robots=[{"name": "r0", "pose": [2.0, 0, 0]}])
    backend.robots[0].position2d().set_cmd_vel(0.5, 0.0)
    run(backend, 5 * ONE_SECOND)
    front = backend.truth_poses()[0, 0] + 0.18
    assert 3.0 - 0.01 < front < 3.0 + 0.005


def test_robot_driven_into_a_wall_stalls(sim) -> None:
    backend = sim(robots=[{"name": "r0", "pose": [2.0, 0, 0]}])
    pos = backend.robots[0].position2d()
    pos.set_cmd_vel(0.5, 0.0)
    stalls = []
    for _ in range(4 * ONE_SECOND):
        backend.step()
        stalls.append(pos.latest().stall)
    # 0.82 m to go at 0.5 m/s: free for the first 16 ticks, stalled from the 18th on
    assert not any(stalls[:16])
    assert all(stalls[18:])


def test_free_robot_never_stalls_starting_stopping_or_reversing(sim) -> None:
    backend = sim()
    pos = backend.robots[0].position2d()
    stalls = []
    for vx, va in [(0.5, 0.0), (-0.5, 0.0), (0.0, 1.5), (0.3, -1.0), (0.0, 0.0)]:
        pos.set_cmd_vel(vx, va)
        for _ in range(5):
            backend.step()
            stalls.append(pos.latest().stall)
    assert not any(stalls)


def test_robot_commanded_to_stand_still_does_not_stall_against_a_wall(sim) -> None:
    backend = sim(robots=[{"name": "r0", "pose": [2.0, 0, 0]}])
    pos = backend.robots[0].position2d()
    pos.set_cmd_vel(0.5, 0.0)
    run(backend, 3 * ONE_SECOND)
    pos.set_cmd_vel(0.0, 0.0)
    run(backend, 2)
    assert pos.latest().stall is False


def test_robots_driven_head_on_stop_at_each_other(sim) -> None:
    robots = [{"name": "a", "pose": [-1.0, 0, 0]}, {"name": "b", "pose": [1.0, 0, 180]}]
    backend = sim(robots=robots)
    for r in backend.robots:
        r.position2d().set_cmd_vel(0.5, 0.0)
    gaps = []
    for _ in range(4 * ONE_SECOND):
        backend.step()
        poses = backend.truth_poses()
        gaps.append(poses[1, 0] - poses[0, 0])
    # fronts touch when the axles are 0.36 m apart; a few cm of transient overlap at most
    assert min(gaps) > 0.36 - 0.03
    assert gaps[-1] == pytest.approx(0.36, abs=0.005)
    assert all(r.position2d().latest().stall for r in backend.robots)


def test_a_moving_robot_pushes_a_standing_one(sim) -> None:
    robots = [{"name": "a", "pose": [-1.0, 0, 0]}, {"name": "b", "pose": [0.0, 0, 0]}]
    backend = sim(robots=robots)
    backend.robots[0].position2d().set_cmd_vel(0.3, 0.0)
    run(backend, 6 * ONE_SECOND)
    assert backend.truth_poses()[1, 0] > 0.3


def test_motor_power_off_means_no_motion(sim) -> None:
    backend = sim()
    pos = backend.robots[0].position2d()
    pos.set_motor_power(False)
    pos.set_cmd_vel(0.5, 1.0)
    run(backend, ONE_SECOND)
    assert backend.truth_poses()[0].tolist() == [0.0, 0.0, 0.0]
    assert pos.latest().stall is False


def test_motor_power_back_on_obeys_the_standing_command(sim) -> None:
    backend = sim()
    pos = backend.robots[0].position2d()
    pos.set_motor_power(False)
    pos.set_cmd_vel(0.5, 0.0)
    run(backend, 3)
    pos.set_motor_power(True)
    run(backend, ONE_SECOND)
    assert backend.truth_poses()[0, 0] > 0.4


def test_reported_velocity_is_the_achieved_one(sim) -> None:
    backend = sim(robots=[{"name": "r0", "pose": [2.0, 0, 0]}])
    pos = backend.robots[0].position2d()
    pos.set_cmd_vel(0.5, 0.0)
    run(backend, 3)
    assert pos.latest().velocity.vx == pytest.approx(0.5, rel=1e-3)
    run(backend, 3 * ONE_SECOND)  # against the wall now
    assert abs(pos.latest().velocity.vx) < 0.01


def test_direct_chipmunk_path_matches_the_public_api_bit_for_bit(world_node) -> None:
    from pshal.sim_backend.physics import FAST_PATH_AVAILABLE, Physics
    from pshal.sim_backend.worldfile import parse_world

    if not FAST_PATH_AVAILABLE:
        pytest.skip("this pymunk build exposes no cffi library")
    robots = [{"name": "a", "pose": [-1.0, 0, 0]}, {"name": "b", "pose": [1.0, 0.1, 180]},
              {"name": "c", "pose": [2.4, 1.4, 45]}]
    spec = parse_world(world_node(robots=robots))
    worlds = [Physics(spec, spec.start_poses(), fast=fast) for fast in (True, False)]
    assert worlds[0]._fast and not worlds[1]._fast
    trails = []
    for physics in worlds:
        trail, va_prev = [], [0.0] * 3
        for k in range(40):
            vx = [0.5, 0.4, 0.3 * math.cos(k / 5)]
            va = [0.0, 0.2, 1.0]
            physics.step(vx, va, [p[2] for p in physics.poses()], va_prev)
            va_prev = va
            trail.append(physics.poses())
        trails.append(trail)
    assert trails[0] == trails[1]


def test_random_driving_never_leaves_the_arena_or_overlaps_robots() -> None:
    from pshal.sim_backend.world import SimBackend
    from pshal.sim_backend.worldfile import footprint

    backend = SimBackend.from_file(None, seed=0)
    rng = np.random.default_rng(11)
    model = backend.spec.model
    for k in range(1500):
        if k % 15 == 0:  # a new random command every 1.5 s, often full speed into things
            commands = rng.uniform([-0.5, -1.6], [0.5, 1.6], size=(5, 2))
        for r, (vx, va) in zip(backend.robots, commands, strict=True):
            r.position2d().set_cmd_vel(float(vx), float(va))
        backend.step()
        if k % 10 == 0:
            poses = backend.truth_poses()
            corners = np.array([footprint(model, *p) for p in poses])
            # corners swung into a wall while turning may sink in briefly, never far
            assert np.all(np.abs(corners[..., 0]) < 4.0 + 0.03)
            assert np.all(np.abs(corners[..., 1]) < 3.0 + 0.03)
            gaps = np.hypot(*(poses[:, None, :2] - poses[None, :, :2]).transpose(2, 0, 1))
            assert np.all(gaps[np.triu_indices(5, 1)] > 0.38 - 0.05)  # never deeply inside


def test_beacons_are_obstacles(sim) -> None:
    beacons = [{"name": "post", "id": 1, "pose": [1.0, 0.0], "size": 0.2}]
    backend = sim(beacons=beacons)
    backend.robots[0].position2d().set_cmd_vel(0.5, 0.0)
    run(backend, 3 * ONE_SECOND)
    front = backend.truth_poses()[0, 0] + 0.18
    assert 0.9 - 0.01 < front < 0.9 + 0.005  # the post's near face is at x = 0.9
    assert backend.robots[0].position2d().latest().stall


def test_extra_walls_are_obstacles(sim) -> None:
    backend = sim(walls=[[[1.0, -1.0], [1.0, 1.0]]])
    backend.robots[0].position2d().set_cmd_vel(0.5, 0.0)
    run(backend, 3 * ONE_SECOND)
    assert backend.truth_poses()[0, 0] + 0.18 < 1.005
