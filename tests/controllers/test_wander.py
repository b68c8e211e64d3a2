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
