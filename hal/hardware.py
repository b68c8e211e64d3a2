"""Real robots: a robot file names, for each interface address, the driver that provides it.

    # pioneer.yaml
    name: p1
    id: 0
    devices:
      position2d:0: {driver: p2os, port: /dev/ttyS0}
      laser:0:      {driver: sicklms200, port: /dev/ttyS1, baud: 38400}
      blobfinder:0: {driver: acts, host: localhost, port: 5001}
      fiducial:0:   {driver: laserbeacon, laser: "laser:0"}

A *driver* is a class registered in :mod:`hal.registry`, built as
``DriverClass(address, options, devices, clock)`` where ``options`` is the device's
:class:`~hal.config.ConfigNode` (errors name the file and key), ``devices`` the devices built
so far on this robot (so a fiducial finder can sit on ``laser:0``), and ``clock`` the wall
clock that stamps samples. It has the lifecycle methods of :class:`Driver` and provides one HAL
device as ``driver.device``. Drivers are configured and activated in file order and
deactivated and closed in reverse order.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import structlog

from pshal.hal import registry
from pshal.hal.clock import Clock, WallClock
from pshal.hal.config import ConfigNode, load_yaml
from pshal.hal.errors import PshalError
from pshal.hal.robot import Robot, format_address, parse_address

log = structlog.get_logger(__name__)


@runtime_checkable
class Driver(Protocol):
    address: str

    @property
    def device(self) -> Any:
        """The HAL device this driver provides (a Position2d, Laser, …)."""
        ...

    def configure(self) -> None:
        """Open the transport and check the device answers (raise DeviceTimeout naming the
        port if it does not)."""
        ...

    def activate(self) -> None:
        """Start streaming; motors may be enabled."""
        ...

    def deactivate(self) -> None:
        """Stop motors / streaming. Safe to call repeatedly and after a failure."""
        ...

    def close(self) -> None:
        ...

    def check(self) -> None:
        """Raise the first error the reader thread met since the last call."""
        ...


class HardwareBackend:
    """Robots assembled from drivers; runs on wall time (FixedRateRunner)."""

    def __init__(self, robots: Sequence[Robot], drivers: Sequence[Driver],
                 clock: Clock | None = None) -> None:
        self._robots = list(robots)
        self._drivers = list(drivers)
        self._clock = clock or WallClock()
        self._configured: list[Driver] = []

    @property
    def robots(self) -> Sequence[Robot]:
        return self._robots

    @property
    def clock(self) -> Clock:
        return self._clock

    @property
    def drivers(self) -> Sequence[Driver]:
        return self._drivers

    def configure(self) -> None:
        for driver in self._drivers:
            driver.configure()
            self._configured.append(driver)

    def activate(self) -> None:
        for driver in self._configured:
            driver.activate()

    def deactivate(self) -> None:
        errors: list[BaseException] = []
        for driver in reversed(self._configured):
            try:
                driver.deactivate()
            except Exception as exc:  # keep stopping the others, then report
                log.error("deactivate failed", driver=type(driver).__name__, error=str(exc))
                errors.append(exc)
        if errors:
            raise PshalError(f"{len(errors)} driver(s) failed to stop: {errors[0]}")

    def close(self) -> None:
        for driver in reversed(self._configured):
            try:
                driver.close()
            except Exception as exc:
                log.error("close failed", driver=type(driver).__name__, error=str(exc))
        self._configured.clear()

    def check(self) -> None:
        for driver in self._configured:
            driver.check()


ROBOT_KEYS = {"name", "id", "devices", "rate_hz"}


def build_robot(node: ConfigNode, clock: Clock, robot_id: int = 0
                ) -> tuple[Robot, list[Driver]]:
    """Build one robot and its drivers from a robot-file node."""
    node.check_keys(ROBOT_KEYS)
    name = node.string("name", "robot")
    rid = node.integer("id", robot_id, min=0)
    devices_node = node.child("devices")
    devices: dict[str, Any] = {}
    drivers: list[Driver] = []
    for address in devices_node.key_list():
        entry = devices_node.child(address)
        try:
            interface, index = parse_address(address)
        except PshalError:
            raise entry.error(address, "a device address like 'laser:0'") from None
        driver_name = entry.string("driver")
        try:
            cls = registry.load(driver_name)
        except registry.UnknownBackendError as exc:
            raise entry.error(driver_name, f"a known driver ({exc})", "driver") from None
        canonical = format_address(interface, index)
        driver = cls(canonical, entry, dict(devices), clock)
        devices[canonical] = driver.device
        drivers.append(driver)
    return Robot(name, rid, devices), drivers


def load_robot_file(path: str | Path, clock: Clock | None = None) -> HardwareBackend:
    """A :class:`HardwareBackend` for a robot file, or a fleet file (``robots: [...]``)."""
    clock = clock or WallClock()
    root = load_yaml(path)
    nodes: Sequence[ConfigNode] = root.sequence("robots") if root.has("robots") else [root]
    robots: list[Robot] = []
    drivers: list[Driver] = []
    for i, node in enumerate(nodes):
        robot, robot_drivers = build_robot(node, clock, i)
        robots.append(robot)
        drivers.extend(robot_drivers)
    return HardwareBackend(robots, drivers, clock)


def driver_options(options: ConfigNode, allowed: Mapping[str, Any]) -> None:
    """Reject unknown keys in a driver's options (``driver`` itself is always allowed)."""
    options.check_keys({"driver", *allowed})
