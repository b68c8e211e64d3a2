"""The wander controller checks its options: unknown names (with "did you mean"), values of
the wrong kind or out of range; the context every controller is told is accepted."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from controller_fakes import FakeLaser, FakePosition2d

from pshal.controllers.wander import DEFAULTS, check_options, make_wander
from pshal.hal.errors import ConfigError
from pshal.hal.robot import Robot


def wander(options: dict[str, Any]) -> Any:
    robot = Robot("r0", 0, {"position2d:0": FakePosition2d(), "laser:0": FakeLaser()})
    return make_wander(robot, np.random.default_rng(0), options)


def test_no_options_gives_the_defaults() -> None:
    assert check_options({}) == DEFAULTS


def test_an_integer_is_taken_as_a_number() -> None:
    assert wander({"speed": 1}).speed == 1.0


def test_the_run_context_is_accepted_and_not_used() -> None:
    context = {"beacons": [{"name": "source", "id": 1, "x": 0.0, "y": 0.0}],
               "arena_size": (8.0, 6.0), "dt_s": 0.1}
    assert check_options(context) == DEFAULTS


def test_a_misspelt_option_suggests_the_right_one() -> None:
    with pytest.raises(ConfigError, match=r"sped: .*did you mean 'speed'\?"):
        wander({"sped": 0.2})


def test_an_unknown_option_lists_the_known_ones() -> None:
    with pytest.raises(ConfigError, match="expected one of: safe_m, speed, stop_m, turn$"):
        check_options({"colour": "red"})


@pytest.mark.parametrize("value", ["fast", True, float("nan"), None, [1, 2]])
def test_a_value_that_is_no_finite_number_is_refused(value: Any) -> None:
    with pytest.raises(ConfigError, match="speed: got .*; expected a finite number"):
        check_options({"speed": value})


@pytest.mark.parametrize(("key", "value"), [("speed", -0.1), ("turn", -1.0),
                                            ("safe_m", 0.0), ("stop_m", -0.2)])
def test_a_value_out_of_range_is_refused(key: str, value: float) -> None:
    with pytest.raises(ConfigError, match=f"wander options: {key}: got {value}"):
        check_options({key: value})


def test_the_jitter_is_one_normal_draw_per_free_step_in_order() -> None:
    """Drawn in blocks, the turn jitter is still what one ``normal(0, 0.15)`` call per step
    gives, across a block's end, so seeded runs are unchanged."""
    position = FakePosition2d()
    robot = Robot("r0", 0, {"position2d:0": position, "laser:0": FakeLaser()})
    controller = make_wander(robot, np.random.default_rng(42), {})
    steps = 300        # more than one block of draws
    for k in range(steps):
        controller.step(0.1 * k)
    reference = np.random.default_rng(42)
    expected = [(0.3, float(reference.normal(0.0, 0.15))) for _ in range(steps)]
    assert position.commands == expected


@pytest.mark.parametrize("front", [[0.5, 0.9, 0.2, 4.0], [float("nan"), 0.2, 0.3, 0.4],
                                   [0.2, 0.3, float("nan"), 0.4]])
def test_the_nearest_range_ahead_is_numpys_even_with_a_nan(front: list[float]) -> None:
    """A robot is blocked (turns, advances slowly) exactly when numpy's minimum of the beams
    ahead is below ``safe_m``; a NaN among them makes that minimum NaN: not blocked."""
    ranges = np.full(31, 8.0)
    ranges[13:18] = [8.0, *front]                    # beams within ±0.6 rad: 10…20
    laser = FakeLaser(ranges)
    position = FakePosition2d()
    controller = make_wander(Robot("r0", 0, {"position2d:0": position, "laser:0": laser}),
                             np.random.default_rng(0), {})
    controller.step(0.0)
    blocked = float(laser.sample.ranges[10:21].min()) < 0.6
    vx, _ = position.commands[-1]
    assert (vx != 0.3) == blocked
    assert blocked == (not any(np.isnan(front)))
