"""drivers.p2os.kinematics: odometry in SI from SIPs (wraps, heading, velocity, stall) and
Player's velocity command mapping (p2os.md §3.7, §3.9)."""

from __future__ import annotations

import math
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from pshal.drivers.p2os import protocol as p
from pshal.drivers.p2os.kinematics import (
    Odometry,
    battery_v,
    sonar_ranges_mm,
    speed_turn,
    vel2_wheels,
    velocity,
)
from pshal.drivers.p2os.params import lookup
from pshal.hal.geometry import Pose2d

P2DX = lookup("Pioneer", "p2dx")
MM = P2DX.dist_conv / 1000.0


def sip(x: int = 0, y: int = 0, th: int = 0, **kw: Any) -> p.Sip:
    return p.Sip(xpos=x, ypos=y, thpos=th, **kw)


def test_worked_sip_heading_is_90_degrees() -> None:
    pose, _, _ = Odometry(P2DX).update(sip(1000, 500, 1024))
    assert pose.yaw == pytest.approx(1.5708, abs=1e-4)


def test_worked_sip_position_is_absolute_as_aria_reports_it() -> None:
    # Player would report 0 for a first SIP; we keep the robot's own origin (840 mm).
    pose, _, _ = Odometry(P2DX).update(sip(1000, 500, 1024))
    assert (pose.x, pose.y) == pytest.approx((0.840, 0.420))


def test_worked_sip_velocity_is_0_110_m_s_and_0_056_rad_s() -> None:
    v = velocity(sip(lvel=100, rvel=120), P2DX)
    assert (v.vx, v.vy, v.va) == pytest.approx((0.110, 0.0, 0.0560))


def test_worked_sip_battery_is_12_1_volts() -> None:
    assert battery_v(sip(battery=121)) == pytest.approx(12.1)


def test_worked_sip_sonars_are_268_and_536_mm() -> None:
    ranges = sonar_ranges_mm(sip(sonars=((0, 1000), (3, 2000))), P2DX)
    assert ranges == pytest.approx({0: 268.0, 3: 536.0})


def test_stall_comes_from_either_wheel_bit() -> None:
    odo = Odometry(P2DX)
    stalls = [odo.update(sip(stall_lo=lo, stall_hi=hi))[2]
              for lo, hi in ((0, 0), (1, 0), (0, 1), (0xFE, 0xFE))]
    assert stalls == [False, True, True, False]


def test_x_accumulates_forward_across_the_15_bit_wrap() -> None:
    odo = Odometry(P2DX)
    odo.update(sip(x=32700))
    pose, _, _ = odo.update(sip(x=100))
    assert pose.x == pytest.approx((32700 - 32768 + 68 + 100) * MM)


def test_y_accumulates_backward_across_the_15_bit_wrap() -> None:
    odo = Odometry(P2DX)
    odo.update(sip(y=50))
    pose, _, _ = odo.update(sip(y=32718))
    assert pose.y == pytest.approx(50 * MM - 100 * MM)


def test_only_the_15_low_bits_of_xpos_count() -> None:
    odo = Odometry(P2DX)
    odo.update(sip(x=10))
    pose, _, _ = odo.update(sip(x=0x8000 | 20))
    assert pose.x == pytest.approx(20 * MM)


def test_heading_continues_across_its_4096_wrap() -> None:
    odo = Odometry(P2DX)
    odo.update(sip(th=4090))
    pose, _, _ = odo.update(sip(th=10))
    assert pose.yaw == pytest.approx(10 * P2DX.angle_conv, abs=1e-9)


@given(st.lists(st.integers(-16000, 16000), min_size=1, max_size=40))
def test_odometry_follows_any_walk_whose_steps_are_under_half_the_wrap(steps: list[int]) -> None:
    odo = Odometry(P2DX)
    true_x = 0
    odo.update(sip(x=0))
    for step in steps:
        true_x += step
        pose, _, _ = odo.update(sip(x=true_x % 32768))
    assert pose.x == pytest.approx(true_x * MM)


def test_rebase_continues_the_pose_across_a_robot_restart() -> None:
    odo = Odometry(P2DX)
    odo.update(sip(x=1000))
    odo.rebase()
    odo.update(sip(x=0))      # the robot came back with its odometry reset
    pose, _, _ = odo.update(sip(x=10))
    assert pose.x == pytest.approx(1010 * MM)


def test_seto_on_the_robot_reads_as_a_return_to_zero() -> None:
    odo = Odometry(P2DX)
    odo.update(sip(x=1000, y=-200 % 32768, th=300))
    pose, _, _ = odo.update(sip(0, 0, 0))
    assert (pose.x, pose.y, pose.yaw) == pytest.approx((0.0, 0.0, 0.0))


def test_set_pose_makes_the_current_pose_read_as_given() -> None:
    odo = Odometry(P2DX)
    odo.update(sip(x=1000, th=512))
    odo.set_pose(Pose2d(1.0, 2.0, 0.5))
    pose = odo.pose()
    assert (pose.x, pose.y, pose.yaw) == pytest.approx((1.0, 2.0, 0.5))


def test_motion_after_set_pose_is_rotated_into_the_new_frame() -> None:
    odo = Odometry(P2DX)
    odo.update(sip())
    odo.set_pose(Pose2d(0.0, 0.0, math.pi / 2))
    pose, _, _ = odo.update(sip(x=1000))  # 0.84 m along the robot's old x axis
    assert (pose.x, pose.y) == pytest.approx((0.0, 0.84))


# -- commands --------------------------------------------------------------------------------


def test_speed_turn_rounds_to_mm_s_and_whole_degrees_as_player() -> None:
    assert speed_turn(0.2, 0.1, max_speed_m_s=0.5, max_turn_rad_s=2.0) == (200, 6)


def test_speed_turn_clamps_to_the_configured_limits() -> None:
    assert speed_turn(-3.0, 9.0, max_speed_m_s=0.5, max_turn_rad_s=math.radians(100)) == (
        -500, 100)


def test_vel2_worked_example_gives_right_10_left_9() -> None:
    assert vel2_wheels(200, 6, P2DX, max_speed_mm_s=500) == (10, 9)


def test_player_mapping_example_vx_0_2_va_0_1_gives_the_worked_vel2_packet() -> None:
    speed, turn = speed_turn(0.2, 0.1, max_speed_m_s=0.5, max_turn_rad_s=math.radians(100))
    right, left = vel2_wheels(speed, turn, P2DX, max_speed_mm_s=500)
    assert p.vel2(right, left) == bytes.fromhex("FAFB06203B0A092A44")


def test_vel2_scales_both_wheels_when_one_exceeds_max_speed() -> None:
    # rot = 1.745/0.0056 = 311.7; L = 188, R = 812 → scaled by 500/812 → R = 500, L = 116
    assert vel2_wheels(500, 100, P2DX, max_speed_mm_s=500) == (25, 5)


def test_vel2_clamps_each_wheel_to_126_units() -> None:
    assert vel2_wheels(-5000, 0, P2DX, max_speed_mm_s=10_000) == (-126, -126)


def test_vel2_truncates_toward_zero() -> None:
    assert vel2_wheels(-39, 0, P2DX, max_speed_mm_s=500) == (-1, -1)
