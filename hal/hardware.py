"""Real robots: a robot file names, for each interface address, the driver that provides it.

    # pioneer.yaml
    name: p1
    id: 0
    devices:
      position2d:0: {driver: p2os, port: /dev/ttyS0}
      laser:0:      {driver: sicklms200, port: /dev/ttyS1, baud: 38400}
      blobfinder:0: {driver: acts, host: localhost, port: 5001}
      fiducial:0:   {driver: laserbeacon, laser: "laser:0"}
    pose: [-2.0, -1.5, 0]       # where it starts in the arena: x, y (m), yaw (deg); optional
    arena:                      # what the controllers know in advance (optional)
      size: [8, 6]              # m, x length × y width, centred on the origin
      beacons:
        - {name: source, id: 1, x: -3.4, y: 0.0}
        - {name: sink,   id: 2, x: 3.4,  y: 0.0}

A fleet file lists robots and shares one arena::

    arena: {size: [8, 6], beacons: [...]}
    robots:
      - {name: p1, pose: [-2.0, -1.5, 0], devices: {...}}
      - {name: p2, pose: [-1.0, 1.5, 0], devices: {...}}

**The arena** is what a lab knows about the place its robots run in, as the simulator tells
its controllers about a simulated world: ``size`` is ``[x_length, y_width]`` in metres with the
arena centred on the origin (as in a world file), ``beacons`` the fixed posts a controller
navigates by, each ``{name, id, x, y}`` — a unique name (the transport task looks for
``source`` and ``sink``), the id the fiducial sensor reports for it, and its position in
metres. Every key is optional and checked (a beacon outside ``size`` is an error).
:meth:`HardwareBackend.context` hands it to the controllers as their ``beacons`` and
``arena_size`` options; a file without ``arena`` gives them nothing.

**A robot's** ``pose`` is where it stands in the arena when the run starts, ``[x, y, yaw_deg]``
(m, m, degrees, as a world file places robots). :meth:`HardwareBackend.configure` sets the
robot's ``position2d:0`` odometry to it, so odometry reports arena coordinates, as it does in
the simulator, and the beacons' positions mean the same to every robot of a fleet. Without
``pose`` odometry starts at (0, 0, 0) wherever the robot stands (the P2OS driver zeroes it):
then the beacons' positions are in that robot's own start frame.

A *driver* is a class registered in :mod:`hal.registry`, built as
``DriverClass(address, options, devices, clock)`` where ``options`` is the device's
:class:`~hal.config.ConfigNode` (errors name the file and key), ``devices`` the devices built
so far on this robot (so a fiducial finder can sit on ``laser:0``), and ``clock`` the wall
clock that stamps samples. It has the lifecycle methods of :class:`Driver` and provides one HAL
device as ``driver.device``. Drivers are configured and activated in file order and
deactivated and closed in reverse order. ``activate`` turns a base's motors on (the default
the position2d interface documents); ``deactivate`` stops them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import structlog

from pshal.hal import registry
from pshal.hal.clock import Clock, WallClock
from pshal.hal.config import ConfigNode, load_yaml
from pshal.hal.errors import PshalError
from pshal.hal.geometry import Pose2d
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


@dataclass(frozen=True, slots=True)
class ArenaBeacon:
    """A fixed post the controllers know: name, fiducial id, position (m)."""

    name: str
    id: int
    x: float
    y: float


@dataclass(frozen=True, slots=True)
class Arena:
    """A robot file's ``arena``: its size (m, centred on the origin) and known beacons."""

    size: tuple[float, float] | None = None
    beacons: tuple[ArenaBeacon, ...] = ()

    def context(self) -> dict[str, Any]:
        """The controller options this arena gives: ``beacons`` (a list of ``{name, id, x,
        y}``, as the simulator gives them) and ``arena_size``, each only when the file has it."""
        out: dict[str, Any] = {}
        if self.beacons:
            out["beacons"] = [{"name": b.name, "id": b.id, "x": b.x, "y": b.y}
                              for b in self.beacons]
        if self.size is not None:
            out["arena_size"] = self.size
        return out


class HardwareBackend:
    """Robots assembled from drivers; runs on wall time (FixedRateRunner)."""

    def __init__(self, robots: Sequence[Robot], drivers: Sequence[Driver],
                 clock: Clock | None = None, arena: Arena | None = None,
                 start_poses: Sequence[Pose2d | None] = ()) -> None:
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


ROBOT_KEYS = {"name", "id", "devices", "rate_hz"}
ARENA_KEYS = {"size", "beacons"}
BEACON_KEYS = {"name", "id", "x", "y"}


def parse_arena(node: ConfigNode) -> Arena:
    """An ``arena`` section (see the module docstring); errors name the file and key."""
    node.check_keys(ARENA_KEYS)
    size: tuple[float, float] | None = None
    if node.has("size"):
        length, width = node.vector("size", 2, positive=True,
                                    what="[x_length, y_width] in metres")
        size = (length, width)
    beacons: list[ArenaBeacon] = []
    for entry in node.sequence("beacons", []):
        entry.check_keys(BEACON_KEYS)
        beacon = ArenaBeacon(entry.string("name"), entry.integer("id", min=0),
                             entry.number("x"), entry.number("y"))
        for other in beacons:
            if other.name == beacon.name:
                raise entry.error(beacon.name, "a name no other beacon has", "name")
            if other.id == beacon.id:
                raise entry.error(beacon.id, f"an id no other beacon has ({other.name!r} "
                                  f"has {other.id})", "id")
        if size is not None:
            for key, value, extent in (("x", beacon.x, size[0]), ("y", beacon.y, size[1])):
                if abs(value) > extent / 2.0:
                    raise entry.error(value, f"a position inside the {size[0]:g} × "
                                      f"{size[1]:g} m arena (|{key}| <= {extent / 2.0:g}, "
                                      "centred on the origin)", key)
        beacons.append(beacon)
    return Arena(size, tuple(beacons))


def start_pose(node: ConfigNode, robot: Robot, arena: Arena) -> Pose2d | None:
    """A robot node's ``pose`` (``[x, y, yaw_deg]``, in the arena), or None without one."""
    if not node.has("pose"):
        return None
    x, y, yaw_deg = node.vector("pose", 3, what="[x, y, yaw_deg]: where the robot starts "
                                "in the arena (m, m, degrees)")
    where = node.child("pose")
    if not robot.has("position2d:0"):
        raise where.error(where.value, "a pose only for a robot with position2d:0 (the pose "
                          "sets its odometry)")
    if arena.size is not None and (abs(x) > arena.size[0] / 2.0
                                   or abs(y) > arena.size[1] / 2.0):
        raise where.error(where.value, f"a place inside the {arena.size[0]:g} × "
                          f"{arena.size[1]:g} m arena (centred on the origin)")
    return Pose2d(x, y, math.radians(yaw_deg))


def build_robot(node: ConfigNode, clock: Clock, robot_id: int = 0,
                allowed: set[str] = ROBOT_KEYS) -> tuple[Robot, list[Driver]]:
    """Build one robot and its drivers from a robot-file node (keys: ``allowed``)."""
    node.check_keys(allowed)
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
    if root.has("robots"):  # a fleet: its robots share the one arena
        root.check_keys({"robots", "arena"})
        nodes, allowed = root.sequence("robots"), ROBOT_KEYS | {"pose"}
    else:
        nodes, allowed = [root], ROBOT_KEYS | {"pose", "arena"}
    arena = parse_arena(root.child("arena", {}))
    robots: list[Robot] = []
    drivers: list[Driver] = []
    poses: list[Pose2d | None] = []
    for i, node in enumerate(nodes):
        robot, robot_drivers = build_robot(node, clock, i, allowed)
        poses.append(start_pose(node, robot, arena))
        robots.append(robot)
        drivers.extend(robot_drivers)
    return HardwareBackend(robots, drivers, clock, arena, poses)


def driver_options(options: ConfigNode, allowed: Mapping[str, Any]) -> None:
    """Reject unknown keys in a driver's options (``driver`` itself is always allowed)."""
    options.check_keys({"driver", *allowed})
