"""Robots hand out devices by Player address."""

import pytest

from pshal.hal.errors import ConfigError, UnknownInterfaceError
from pshal.hal.robot import Robot, parse_address


def test_parse_address_defaults_index_zero() -> None:
    assert parse_address("laser") == ("laser", 0)
    assert parse_address("fiducial:3") == ("fiducial", 3)


@pytest.mark.parametrize("bad", ["lazer:0", "laser:x", "laser:-1"])
def test_parse_address_rejects_unknown_or_malformed(bad: str) -> None:
    with pytest.raises(ConfigError):
        parse_address(bad)


def test_robot_returns_devices_by_address() -> None:
    laser, pos = object(), object()
    robot = Robot("r0", 0, {"laser": laser, "position2d:0": pos})
    assert robot.laser() is laser
    assert robot.device("laser:0") is laser
    assert robot.position2d(0) is pos
    assert robot.has("position2d") and not robot.has("blobfinder:0")


def test_unknown_interface_names_robot_and_what_it_has() -> None:
    robot = Robot("r3", 3, {"laser:0": object()})
    with pytest.raises(UnknownInterfaceError) as err:
        robot.blobfinder()
    assert "r3" in str(err.value) and "blobfinder:0" in str(err.value)
    assert "laser:0" in str(err.value)
