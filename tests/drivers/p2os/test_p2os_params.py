"""drivers.p2os.params: the p2dx/p2de tables of p2os.md §3.8, looked up from SYNC2 strings."""

from __future__ import annotations

import math

import pytest

from pshal.drivers.p2os.params import ROBOT_PARAMS, UnknownRobotError, by_type, lookup


def test_p2dx_conversion_factors_are_those_of_p2os_md() -> None:
    prm = lookup("Pioneer", "p2dx")
    assert (prm.angle_conv, prm.dist_conv, prm.vel_conv, prm.range_conv, prm.diff_conv,
            prm.vel2_divisor) == (0.001534, 0.84, 1.0, 0.268, 0.0056, 20)


def test_p2de_differs_from_p2dx_in_its_distance_factor() -> None:
    assert (lookup("Pioneer", "p2de").dist_conv, lookup("Pioneer", "p2dx").dist_conv) == (
        0.969, 0.84)


def test_lookup_ignores_case_as_player_does() -> None:
    assert lookup("PIONEER", "P2DX") is ROBOT_PARAMS["p2dx"]


def test_angle_factor_is_2pi_over_4096() -> None:
    assert lookup("Pioneer", "p2dx").angle_conv == pytest.approx(2 * math.pi / 4096, abs=1e-6)


def test_p2dx_has_sixteen_sonars_with_the_first_pointing_left() -> None:
    poses = lookup("Pioneer", "p2dx").sonar_poses
    assert (len(poses), poses[0].x_mm, poses[0].y_mm, poses[0].theta_deg) == (16, 69, 136, 90)


def test_unknown_subclass_is_refused_naming_it_and_the_override_option() -> None:
    with pytest.raises(UnknownRobotError, match=r"'p3dx'.*robot_type"):
        lookup("Pioneer", "p3dx")


def test_known_subclass_with_another_class_is_refused() -> None:
    with pytest.raises(UnknownRobotError, match="'AmigoBot'"):
        lookup("AmigoBot", "p2dx")


def test_by_type_rejects_an_unknown_type() -> None:
    with pytest.raises(UnknownRobotError, match="unknown robot_type 'p9'"):
        by_type("p9")
