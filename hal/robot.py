"""A robot: a name, an id, and the devices it provides by Player address.

Controllers get devices from a ``Robot`` and never know which backend provides them::

    pos = robot.position2d()        # "position2d:0"
    scan = robot.laser().latest()
    robot.device("fiducial:0")
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, cast

from pshal.hal.errors import ConfigError, UnknownInterfaceError
from pshal.hal.interfaces import (
    SPECS,
    Blobfinder,
    Bumper,
    Comms,
    Fiducial,
    GroundTruth,
    Laser,
    Position2d,
    Power,
    Sonar,
)

#: Every interface a robot may provide (``pshal.hal.interfaces.MODULES``' order); each has an
#: accessor of its name on :class:`Robot`.
INTERFACES: tuple[str, ...] = tuple(SPECS)

def parse_address(address: str, source: str = "address") -> tuple[str, int]:
    """``"laser:0"`` → ``("laser", 0)``; an address without index means index 0."""
    name, _, index = address.partition(":")
    if name not in INTERFACES:
        raise ConfigError(source, "", address, "an interface among " + ", ".join(INTERFACES))
    if not index:
        return name, 0
    if not index.isdigit():
        raise ConfigError(source, "", address, "'interface:index' with a non-negative index")
    return name, int(index)


def format_address(interface: str, index: int = 0) -> str:
    return f"{interface}:{index}"


class Robot:
    """Devices of one robot, keyed by canonical address (``"laser:0"``)."""

    def __init__(self, name: str, robot_id: int, devices: Mapping[str, Any]) -> None:
        self.name = name
        self.id = robot_id
        self._devices: dict[str, Any] = {}
        for address, device in devices.items():
            interface, index = parse_address(address, f"robot {name!r}")
            self._devices[format_address(interface, index)] = device

    @property
    def addresses(self) -> tuple[str, ...]:
        return tuple(self._devices)

    def has(self, address: str) -> bool:
        interface, index = parse_address(address)
        return format_address(interface, index) in self._devices

    def device(self, address: str) -> Any:
        interface, index = parse_address(address)
        key = format_address(interface, index)
        try:
            return self._devices[key]
        except KeyError:
            raise UnknownInterfaceError(self.name, key, self.addresses) from None


    def position2d(self, index: int = 0) -> Position2d:
        return cast(Position2d, self.device(format_address("position2d", index)))

    def laser(self, index: int = 0) -> Laser:
        return cast(Laser, self.device(format_address("laser", index)))

    def blobfinder(self, index: int = 0) -> Blobfinder:
        return cast(Blobfinder, self.device(format_address("blobfinder", index)))

    def fiducial(self, index: int = 0) -> Fiducial:
        return cast(Fiducial, self.device(format_address("fiducial", index)))

    def comms(self, index: int = 0) -> Comms:
        return cast(Comms, self.device(format_address("comms", index)))

    def groundtruth(self, index: int = 0) -> GroundTruth:
        return cast(GroundTruth, self.device(format_address("groundtruth", index)))

    def power(self, index: int = 0) -> Power:
        return cast(Power, self.device(format_address("power", index)))

    def sonar(self, index: int = 0) -> Sonar:
        return cast(Sonar, self.device(format_address("sonar", index)))

    def bumper(self, index: int = 0) -> Bumper:
        return cast(Bumper, self.device(format_address("bumper", index)))

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, id={self.id}, devices={list(self._devices)})"
