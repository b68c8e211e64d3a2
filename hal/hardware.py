"""Real robots: HAL devices provided by drivers, as a robot or fleet file says.

The file format — robots, fleets, ``devices``, ``provides``, ``pose``, ``seed``, ``options``,
``rate_hz``, ``arena`` and the sections later commands use — is :mod:`hal.robotfile`'s (the
user's guide: ``docs/robot-files.md``). This module builds what a loaded file describes::

    backend = load_robot_file("drivers/robots/pioneer2dx.yaml")   # no port opened yet
    with running(backend):                                         # configure, activate, …
        ...

**The arena** (``size`` ``[x_length, y_width]`` in metres, centred on the origin; ``beacons``
``{name, id, x, y}``) is what the controllers know in advance: :meth:`HardwareBackend.context`
hands it to them as their ``beacons`` and ``arena_size`` options. **A robot's** ``pose`` is
where it stands when the run starts: :meth:`HardwareBackend.configure` sets its
``position2d:0`` odometry to it after every driver is configured, so odometry reads arena
coordinates as in the simulator; without one the odometry starts where the driver starts it.

**A driver** is a class in :mod:`hal.registry`'s driver table, named by an entry's
``driver:``. It has the lifecycle of :class:`Driver` and is built in one of two ways:

- ``DriverClass(addresses, options, devices, clock)`` when it declares ``PROVIDES``, the
  interfaces it can provide (first its primary one, e.g. ``("position2d", "sonar", "bumper",
  "power")``): ``addresses`` the entry's key then its ``provides``, in that order; it exposes
  ``devices``, a mapping from each of those addresses to its HAL device. An address of an
  interface not in ``PROVIDES`` is a :class:`~hal.errors.ConfigError` before it is built.
- ``DriverClass(address, options, devices, clock)`` otherwise (the contract before
  ``provides``): one address, one device as ``driver.device``; ``provides`` is refused.

``options`` is the entry's :class:`~hal.config.ConfigNode` (errors name the file and key;
:func:`driver_options` checks its keys, ``driver`` and ``provides`` always allowed),
``devices`` the devices built so far on this robot (so a fiducial finder can sit on
``laser:0``), ``clock`` the wall clock that stamps samples. Drivers are configured and
activated in file order and deactivated and closed in reverse order; ``activate`` turns a
base's motors on (the default the position2d interface documents), ``deactivate`` stops them.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import structlog

from pshal.hal import registry
from pshal.hal.clock import Clock, WallClock
from pshal.hal.config import ConfigNode
from pshal.hal.errors import ConfigError, PshalError
from pshal.hal.geometry import Pose2d
from pshal.hal.robot import Robot, format_address, parse_address
from pshal.hal.robotfile import (
    ROBOT_KEYS,
    Arena,
    ArenaBeacon,
    DeviceEntry,
    Fleet,
    load_fleet,
    parse_arena,
    parse_robot,
)

__all__ = ["Arena", "ArenaBeacon", "Driver", "HardwareBackend", "build_devices", "build_fleet",
           "build_robot", "driver_options", "load_robot_file", "parse_arena"]

log = structlog.get_logger(__name__)


@runtime_checkable
class Driver(Protocol):
    """A driver's lifecycle (either constructor contract: see the module docstring)."""

    def configure(self) -> None:
        """Open the transport and check the device answers (raise DeviceTimeout naming the
        port if it does not)."""
        ...

    def activate(self) -> None:
        """Start streaming; a base turns its motors on."""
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
                 clock: Clock | None = None, arena: Arena | None = None,
                 start_poses: Sequence[Pose2d | None] = (), *, fleet: Fleet | None = None,
                 owners: Sequence[Mapping[str, Driver]] = ()) -> None:
        self._fleet = fleet
        self._owners = [dict(o) for o in owners]
        self._robots = list(robots)
        self._drivers = list(drivers)
        self._clock = clock or WallClock()
        self._arena = arena or Arena()
        self._start_poses = list(start_poses) or [None] * len(self._robots)
        if len(self._start_poses) != len(self._robots):
            raise ValueError("start_poses: one per robot (None: where its odometry starts)")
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

    @property
    def arena(self) -> Arena:
        return self._arena

    @property
    def fleet(self) -> Fleet | None:
        """The loaded file the robots came from (None: built without one)."""
        return self._fleet

    def driver_of(self, robot: Robot, address: str) -> Driver:
        """The driver providing ``robot``'s device at ``address``."""
        device = robot.device(address)
        for i, r in enumerate(self._robots):
            if r is robot and i < len(self._owners):
                interface, index = parse_address(address)
                return self._owners[i][format_address(interface, index)]
        for driver in self._drivers:
            provided = getattr(driver, "devices", None) or {"": getattr(driver, "device", None)}
            if any(d is device for d in provided.values()):
                return driver
        raise PshalError(f"no driver of this backend provides {robot.name}'s {address}")

    def context(self) -> dict[str, Any]:
        """What the controllers may know in advance, from the file's ``arena``: ``beacons``
        and ``arena_size`` (``{}`` when the file has no arena). Merge it under the user's
        options: ``{**backend.context(), **options}``."""
        return self._arena.context()

    @property
    def start_poses(self) -> Sequence[Pose2d | None]:
        """Each robot's ``pose`` from the file (None: none given), in robot order."""
        return self._start_poses

    def configure(self) -> None:
        """Configure every driver in file order, then set each robot's odometry to its
        start pose (if the file gives one)."""
        for driver in self._drivers:
            driver.configure()
            self._configured.append(driver)
        for robot, pose in zip(self._robots, self._start_poses, strict=True):
            if pose is not None:
                robot.position2d().set_odometry(pose)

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


def _driver_error(entry: DeviceEntry, exc: registry.UnknownDriverError) -> ConfigError:
    drivers = ", ".join(exc.known)
    if exc.backend:
        expected = (f"a driver ({drivers}); {entry.driver!r} is a backend, a whole simulated "
                    "or replayed world: run it with pshal run WORLD or pshal replay, not as "
                    "a device of a robot file")
    else:
        close = difflib.get_close_matches(entry.driver, exc.known, n=1)
        expected = f"a known driver: {drivers}" + (f" (did you mean {close[0]!r}?)"
                                                   if close else "")
    return entry.options.error(entry.driver, expected, "driver")


def build_devices(entries: Sequence[DeviceEntry], clock: Clock
                  ) -> tuple[dict[str, Any], list[Driver], dict[str, Driver]]:
    """Build each entry's driver in file order: the devices by address, the drivers, and
    which driver provides each address."""
    devices: dict[str, Any] = {}
    drivers: list[Driver] = []
    owner: dict[str, Driver] = {}
    for entry in entries:
        try:
            cls = registry.load_driver(entry.driver)
        except registry.UnknownDriverError as exc:
            raise _driver_error(entry, exc) from None
        provides: Sequence[str] | None = getattr(cls, "PROVIDES", None)
        if provides is None:
            if len(entry.addresses) > 1:
                raise entry.options.error(list(entry.addresses[1:]), f"no provides: driver "
                                          f"{entry.driver!r} provides only the address it "
                                          "is listed under", "provides")
            driver = cls(entry.address, entry.options, dict(devices), clock)
            given: dict[str, Any] = {entry.address: driver.device}
        else:
            for i, address in enumerate(entry.addresses):
                if address.partition(":")[0] not in provides:
                    where = entry.options if i == 0 else entry.options.sequence(
                        "provides")[i - 1]
                    raise where.error(address, f"an address of an interface driver "
                                      f"{entry.driver!r} provides: {', '.join(provides)}")
            driver = cls(tuple(entry.addresses), entry.options, dict(devices), clock)
            given = {}
            for address, device in driver.devices.items():
                interface, index = parse_address(address)
                given[format_address(interface, index)] = device
            if set(given) != set(entry.addresses):
                raise PshalError(f"driver {entry.driver!r} ({cls.__module__}."
                                 f"{cls.__qualname__}) was asked for "
                                 f"{', '.join(entry.addresses)} and provides "
                                 f"{', '.join(given) or 'nothing'}: a bug in the driver")
        devices.update(given)
        drivers.append(driver)
        owner.update(dict.fromkeys(given, driver))
    return devices, drivers, owner


def build_robot(node: ConfigNode, clock: Clock, robot_id: int = 0,
                allowed: set[str] | frozenset[str] = ROBOT_KEYS) -> tuple[Robot, list[Driver]]:
    """Build one robot and its drivers from a robot-file node (keys: ``allowed``)."""
    node.check_keys(allowed)
    spec = parse_robot(node, Arena(), robot_id, "robot")
    devices, drivers, _ = build_devices(spec.devices, clock)
    return Robot(spec.name, spec.id, devices), drivers


def build_fleet(fleet: Fleet, clock: Clock | None = None) -> HardwareBackend:
    """A :class:`HardwareBackend` with every robot of ``fleet`` and its drivers (built, not
    configured: no port is opened)."""
    clock = clock or WallClock()
    robots: list[Robot] = []
    drivers: list[Driver] = []
    owners: list[dict[str, Driver]] = []
    for spec in fleet.robots:
        devices, robot_drivers, owner = build_devices(spec.devices, clock)
        robots.append(Robot(spec.name, spec.id, devices))
        drivers.extend(robot_drivers)
        owners.append(owner)
    return HardwareBackend(robots, drivers, clock, fleet.arena,
                           [spec.pose for spec in fleet.robots], fleet=fleet, owners=owners)


def load_robot_file(path: str | Path, clock: Clock | None = None) -> HardwareBackend:
    """A :class:`HardwareBackend` for a robot file, or a fleet file (``robots: [...]``)."""
    return build_fleet(load_fleet(path), clock)


def driver_options(options: ConfigNode, allowed: Mapping[str, Any] | Iterable[str]) -> None:
    """Reject unknown keys in a driver's options (``driver`` and ``provides`` are always
    allowed: the robot file's, read by :mod:`hal.hardware`)."""
    options.check_keys({"driver", "provides", *allowed})
