"""Bumpers from pymunk's contacts: a bumper is pressed while a contact lies on its segment of
the robot's outline."""

from __future__ import annotations

import math

import pytest

from pshal.hal.config import ConfigNode
from pshal.sim_backend.physics import Physics, _segments_near
from pshal.sim_backend.worldfile import BumperSegment, WorldSpec, parse_world

FRONT = slice(0, 5)
REAR = slice(5, 10)


def world(*robots: list[float], bumper: object = True, size: float = 3.0) -> WorldSpec:
    return parse_world(ConfigNode({
        "arena": {"size": [size, size]},
        "robots": [{"pose": list(p)} for p in robots],
        "pioneer2dx": {"bumper": bumper},
    }, "bumpers.yaml"))


def drive(physics: Physics, vx: list[float], ticks: int, va: list[float] | None = None) -> None:
    turn = va or [0.0] * physics.n
    for _ in range(ticks):
        yaw = [p[2] for p in physics.poses()]
        physics.step(vx, turn, yaw, turn)


def pressed(physics: Physics, spec: WorldSpec) -> list[tuple[bool, ...]]:
    return physics.bumpers_pressed(spec.model.bumper_segments())


def test_a_robot_in_free_space_presses_no_bumper() -> None:
    spec = world([0.0, 0.0, 0.0])
    physics = Physics(spec, spec.start_poses())
    drive(physics, [0.4], 10)
    assert pressed(physics, spec) == [(False,) * 10]


def test_a_robot_driven_into_a_wall_presses_its_front_bumpers_only() -> None:
    spec = world([0.0, 0.0, 0.0])
    physics = Physics(spec, spec.start_poses())
    drive(physics, [0.4], 60)       # 1.32 m to the wall at x = 1.5: held there for a while
    bits = pressed(physics, spec)[0]
    assert all(bits[FRONT])         # a flat face flat on a flat wall: the whole front ring
    assert not any(bits[REAR])


def test_a_robot_reversed_into_a_wall_presses_its_rear_bumpers_only() -> None:
    spec = world([0.0, 0.0, 0.0])
    physics = Physics(spec, spec.start_poses())
    drive(physics, [-0.4], 60)
    bits = pressed(physics, spec)[0]
    assert all(bits[REAR])
    assert not any(bits[FRONT])


def test_driving_away_from_the_wall_releases_the_bumpers() -> None:
    spec = world([0.0, 0.0, 0.0])
    physics = Physics(spec, spec.start_poses())
    drive(physics, [0.4], 60)
    drive(physics, [-0.4], 5)
    assert pressed(physics, spec) == [(False,) * 10]


def test_a_corner_on_a_wall_presses_only_the_bumper_at_that_corner() -> None:
    # Heading 30° to the left of the wall's normal, the front-right corner (the last front
    # bumper, the robot's right) meets the wall at x = 1.5 first.
    spec = world([0.0, 0.0, 30.0])
    physics = Physics(spec, spec.start_poses())
    drive(physics, [0.3], 55)        # 1.25 m to go at 0.26 m/s along x: held from ~4.8 s
    bits = pressed(physics, spec)[0]
    assert bits[FRONT] == (False, False, False, False, True)
    assert not any(bits[REAR])


def test_a_robot_pushed_from_behind_by_another_presses_its_rear_bumpers() -> None:
    # r1 drives into r0's back; r0 stands still in free space.
    spec = world([0.5, 0.0, 0.0], [-0.5, 0.0, 0.0], size=4.0)
    physics = Physics(spec, spec.start_poses())
    drive(physics, [0.0, 0.4], 20)
    r0, r1 = pressed(physics, spec)
    assert all(r0[REAR]) and not any(r0[FRONT])
    assert any(r1[FRONT]) and not any(r1[REAR])


def test_a_robot_touched_on_its_side_presses_no_bumper() -> None:
    # r1 drives into r0's left side: the contact runs the whole side, corner to corner, and
    # touches the ends of r0's outer front and rear bumpers, but pushes on neither face.
    spec = world([0.0, 0.0, 0.0], [0.0, 1.0, -90.0], size=4.0)
    physics = Physics(spec, spec.start_poses())
    drive(physics, [0.0, 0.4], 40)
    assert physics.contact_patches(0)                # they do touch
    r0, r1 = pressed(physics, spec)
    assert not any(r0)
    assert all(r1[FRONT]) and not any(r1[REAR])


def test_a_contact_normal_points_out_of_the_robot() -> None:
    spec = world([0.0, 0.0, 0.0])
    physics = Physics(spec, spec.start_poses())
    drive(physics, [0.4], 60)                         # into the wall at +x
    ((_, _, normal),) = physics.contact_patches(0)
    assert normal == pytest.approx((1.0, 0.0), abs=1e-6)


def test_bumpers_given_in_the_world_file_are_the_ones_read() -> None:
    # One bumper only, on the front right half of the face.
    spec = world([0.0, 0.0, 0.0], bumper={"bumpers": [[0.18, -0.095, 0, 0.19]]})
    physics = Physics(spec, spec.start_poses())
    drive(physics, [0.4], 60)
    assert pressed(physics, spec) == [(True,)]


def test_reading_the_contacts_changes_no_motion() -> None:
    spec = world([0.0, 0.0, 20.0])
    read, plain = Physics(spec, spec.start_poses()), Physics(spec, spec.start_poses())
    for _ in range(50):
        drive(read, [0.4], 1)
        drive(plain, [0.4], 1)
        pressed(read, spec)
    assert read.poses() == plain.poses()


@pytest.mark.parametrize(("p", "q", "near"), [
    ((0.0, -1.0), (0.0, 1.0), True),        # crosses the bumper
    ((0.5, 0.005), (0.8, 0.005), True),     # collinear, overlapping, 5 mm off
    ((0.0, 0.5), (0.0, 0.6), False),        # beside it, 0.5 m away
    ((1.005, 0.0), (1.005, 0.0), True),     # a point 5 mm past its end
])
def test_segment_nearness(p: tuple[float, float], q: tuple[float, float], near: bool) -> None:
    assert _segments_near(p, q, (-1.0, 0.0), (1.0, 0.0), 0.01) is near


def test_a_bumper_segment_runs_across_its_facing() -> None:
    left, right = BumperSegment(0.2, 0.0, 0.0, 0.1).ends()
    assert left == pytest.approx((0.2, 0.05)) and right == pytest.approx((0.2, -0.05))
    left, right = BumperSegment(-0.2, 0.0, math.pi, 0.1).ends()
    assert left == pytest.approx((-0.2, -0.05)) and right == pytest.approx((-0.2, 0.05))
