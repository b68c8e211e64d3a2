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

**Start-up and shutdown run robot by robot in parallel** (a thread per robot; within a robot
the file order holds, since a driver may sit on another's device). A robot whose start fails is
reported (an error log naming the robot, the device and the error) and left out — its state
``not_started``, never stepped — while the others run; a robot whose ``faults`` say
``required: true`` makes the whole start fail, and so does a start where no robot started (the
first error). A Ctrl-C during start-up stops what had started: a driver still configuring when
it came is stopped by its own thread once it is done.

**The fault policy** (each robot's ``faults``, :class:`~hal.robotfile.FaultPolicy`): on every
:meth:`HardwareBackend.check` a robot any of whose devices is faulty — its driver's ``check()``
raised a :class:`~hal.errors.DisconnectedError` or :class:`~hal.errors.DeviceTimeout`, a
device reads ``connected`` False, or (with the policy's ``stall_s``, or the backend's for every
robot) its latest sample is older than that —
is **held**: :meth:`HardwareBackend.robots_to_step` leaves its controller out, and its base is
sent a zero velocity at once and on every check while held, if the base's own link is up (with
the base's link down nothing reaches the robot: its firmware watchdog stops it). The controller
sees why through its devices' ``connected`` and ``age_s()``. Once every device is back the
robot resumes (``resume: auto``), or with ``resume: operator`` its motors are turned off and it
stays held until :meth:`HardwareBackend.resume`. A driver that gives up reconnecting (its
``check()`` raises :class:`~hal.errors.GaveUpError`, after ``max_reconnects`` failed tries) has
its robot **given up**: stopped, reported, never stepped again, while the others go on; when
every robot that started is given up the run ends with a :class:`~hal.errors.PshalError`.
Any other error from a driver's ``check()`` (a bug in its reader thread) still ends the run.
:meth:`HardwareBackend.health` reports each robot's state, held periods, reconnects and time
held.
"""

from __future__ import annotations

import difflib
import threading
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import structlog

from pshal.hal import registry
from pshal.hal.clock import Clock, WallClock
from pshal.hal.config import ConfigNode
from pshal.hal.errors import (
    ConfigError,
    DeviceTimeout,
    DisconnectedError,
    GaveUpError,
    PshalError,
)
from pshal.hal.geometry import Pose2d
from pshal.hal.robot import Robot, format_address, parse_address
from pshal.hal.robotfile import (
    ROBOT_KEYS,
    Arena,
    ArenaBeacon,
    DeviceEntry,
    FaultPolicy,
    Fleet,
    load_fleet,
    parse_arena,
    parse_robot,
)

__all__ = ["Arena", "ArenaBeacon", "Driver", "HardwareBackend", "RobotHealth", "build_devices",
           "build_fleet", "build_robot", "driver_options", "load_robot_file", "parse_arena"]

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


#: A robot's health states (:attr:`RobotHealth.state`).
RUNNING, HELD, GIVEN_UP, NOT_STARTED = "running", "held", "given_up", "not_started"


@dataclass(frozen=True, slots=True)
class RobotHealth:
    """One robot's health: ``state`` (``running``, ``held``, ``given_up``, ``not_started``),
    ``faults`` (held periods so far), ``reconnects`` (its drivers' reconnects, summed),
    ``held_s`` (time held, the current period included) and the latest fault's message."""

    name: str
    state: str
    faults: int
    reconnects: int
    held_s: float
    last_error: str | None


class _Health:
    """The mutable state behind a :class:`RobotHealth` (the runner's thread only)."""

    def __init__(self) -> None:
        self.state = NOT_STARTED
        self.faults = 0
        self.held_s = 0.0
        self.held_since: float | None = None
        self.last_error: str | None = None
        self.awaiting_operator = False
        self.resume_requested = False


def _reconnects(driver: Driver) -> int:
    counts = getattr(driver, "counts", None)
    if callable(counts):
        return int(counts().get("reconnects", 0))
    return int(getattr(driver, "reconnects", 0) or 0)


class HardwareBackend:
    """Robots assembled from drivers; runs on wall time (FixedRateRunner). Start-up and
    shutdown run per robot in parallel; faults follow each robot's policy (module docstring).
    ``stall_s``: for every robot, a device whose latest sample is older than this is a fault
    (None: each robot's ``faults.stall_s``, if any)."""

    def __init__(self, robots: Sequence[Robot], drivers: Sequence[Driver],
                 clock: Clock | None = None, arena: Arena | None = None,
                 start_poses: Sequence[Pose2d | None] = (), *, fleet: Fleet | None = None,
                 owners: Sequence[Mapping[str, Driver]] = (),
                 policies: Sequence[FaultPolicy | None] = (),
                 stall_s: float | None = None) -> None:
        self._fleet = fleet
        self._owners = [dict(o) for o in owners]
        self._robots = list(robots)
        self._drivers = list(drivers)
        self._clock = clock or WallClock()
        self._arena = arena or Arena()
        self._start_poses = list(start_poses) or [None] * len(self._robots)
        if len(self._start_poses) != len(self._robots):
            raise ValueError("start_poses: one per robot (None: where its odometry starts)")
        if not policies and fleet is not None and len(fleet.robots) == len(self._robots):
            policies = [spec.faults for spec in fleet.robots]
        self._policies = [p or FaultPolicy() for p in policies] or [FaultPolicy()] * len(
            self._robots)
        if len(self._policies) != len(self._robots):
            raise ValueError("policies: one per robot (None: the default policy)")
        self.stall_s = stall_s
        self._robot_drivers = self._split_drivers()
        for policy, robot_drivers in zip(self._policies, self._robot_drivers, strict=True):
            if policy.max_reconnects is not None:
                for driver in robot_drivers:   # the link base gives up after this many
                    if hasattr(driver, "max_reconnects"):
                        driver.max_reconnects = policy.max_reconnects
        self._started: list[list[Driver]] = [[] for _ in self._robots]
        self._health = [_Health() for _ in self._robots]
        self._logs = [log.bind(robot=robot.name) for robot in self._robots]
        self._lock = threading.Lock()
        self._cancelled = False   # a start interrupted: late drivers stop themselves

    def _split_drivers(self) -> list[list[Driver]]:
        """Each robot's drivers, in file order."""
        if len(self._owners) == len(self._robots):
            return [[d for d in self._drivers if any(d is o for o in owner.values())]
                    for owner in self._owners]
        out: list[list[Driver]] = [[] for _ in self._robots]
        for driver in self._drivers:
            provided = getattr(driver, "devices", None) or {"": getattr(driver, "device", None)}
            for i, robot in enumerate(self._robots):
                devices = [robot.device(a) for a in robot.addresses]
                if any(any(p is d for d in devices) for p in provided.values()):
                    out[i].append(driver)
                    break
            else:   # a driver of no robot's device: the first robot's
                if out:
                    out[0].append(driver)
        return out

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

    @property
    def policies(self) -> Sequence[FaultPolicy]:
        """Each robot's fault policy, in robot order."""
        return tuple(self._policies)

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

    # -- start-up and shutdown, a thread per robot ----------------------------------------
    def _per_robot(self, indices: Sequence[int], work: Callable[[int], None]
                   ) -> dict[int, BaseException]:
        """Run ``work(i)`` for every robot index at once; the errors by robot."""
        errors: dict[int, BaseException] = {}

        def run(i: int) -> None:
            try:
                work(i)
            except BaseException as exc:  # handed to the caller, robot by robot
                errors[i] = exc

        threads = [threading.Thread(target=run, args=(i,), daemon=True,
                                    name=f"pshal start {self._robots[i].name}")
                   for i in indices]
        for thread in threads:
            thread.start()
        try:
            for thread in threads:
                thread.join()
        except BaseException:   # Ctrl-C: what is still starting stops itself when done
            with self._lock:
                self._cancelled = True
            raise
        return errors

    def _start_drivers(self, i: int, step: str) -> None:
        """Configure (or activate) robot ``i``'s drivers in file order."""
        drivers = self._robot_drivers[i] if step == "configure" else list(self._started[i])
        for driver in drivers:
            if self._cancelled:
                return
            try:
                getattr(driver, step)()
            except BaseException as exc:
                exc.add_note(f"robot {self._robots[i].name!r}: {step} of "
                             f"{_driver_name(driver)}")
                if step == "configure":   # it may have opened something: close it
                    self._stop_driver(i, driver)
                raise
            if step == "configure":
                with self._lock:
                    late = self._cancelled
                    if not late:
                        self._started[i].append(driver)
                if late:
                    self._stop_driver(i, driver)
                    return

    def _stop_driver(self, i: int, driver: Driver) -> None:
        for step in ("deactivate", "close"):
            try:
                getattr(driver, step)()
            except Exception as exc:
                self._logs[i].error(f"{step} failed", driver=_driver_name(driver),
                                    error=str(exc))

    def _start(self, step: str) -> None:
        indices = [i for i, h in enumerate(self._health)
                   if step == "configure" or h.state != NOT_STARTED]
        if step == "configure":
            with self._lock:
                self._cancelled = False
        errors = self._per_robot(indices, lambda i: self._start_drivers(i, step))
        for i in indices:
            if i not in errors:
                continue
            exc = errors[i]
            if not isinstance(exc, Exception):
                raise exc     # KeyboardInterrupt or SystemExit in a start thread
            notes = getattr(exc, "__notes__", [])
            self._logs[i].error("robot failed to start", step=step,
                                device=notes[-1] if notes else None, error=str(exc))
        for i in sorted(errors):
            if self._policies[i].required:
                notes = getattr(errors[i], "__notes__", [])
                where = notes[-1] if notes else f"robot {self._robots[i].name!r}"
                raise PshalError(f"{where} failed (the robot is required: faults: "
                                 f"{{required: true}}): {errors[i]}") from errors[i]
        started = [i for i in indices if i not in errors]
        if not started:
            raise errors[min(errors)]   # no robot started: the first error
        for i in errors:   # left out: stop what it opened
            self._shutdown_robot(i, "deactivate", [])
            self._shutdown_robot(i, "close", [])
            self._health[i].state = NOT_STARTED
        for i in started:
            self._health[i].state = RUNNING

    def configure(self) -> None:
        """Configure every robot's drivers at once (file order within a robot), then set each
        robot's odometry to its start pose (if the file gives one). A robot that fails is
        left out, unless it is required or none started (then this raises)."""
        self._start("configure")
        for i, (robot, pose) in enumerate(zip(self._robots, self._start_poses, strict=True)):
            if pose is not None and self._health[i].state == RUNNING:
                robot.position2d().set_odometry(pose)

    def activate(self) -> None:
        """Activate every started robot's drivers at once (the same rules as configure)."""
        self._start("activate")

    def _shutdown_robot(self, i: int, step: str, errors: list[BaseException]) -> None:
        for driver in reversed(self._started[i]):
            try:
                getattr(driver, step)()
            except Exception as exc:  # keep stopping the others, then report
                self._logs[i].error(f"{step} failed", driver=_driver_name(driver),
                                    error=str(exc))
                errors.append(exc)
        if step == "close":
            self._started[i].clear()

    def deactivate(self) -> None:
        """Stop every robot at once; a failure never keeps another robot from stopping."""
        errors: list[BaseException] = []
        indices = [i for i, started in enumerate(self._started) if started]
        crashed = self._per_robot(indices, lambda i: self._shutdown_robot(i, "deactivate",
                                                                          errors))
        errors.extend(crashed.values())
        if errors:
            raise PshalError(f"{len(errors)} driver(s) failed to stop: {errors[0]}")

    def close(self) -> None:
        errors: list[BaseException] = []
        indices = [i for i, started in enumerate(self._started) if started]
        self._per_robot(indices, lambda i: self._shutdown_robot(i, "close", errors))

    # -- the fault policy -----------------------------------------------------------------
    def _faults(self, i: int) -> tuple[list[str], list[str], str | None]:
        """Robot ``i``'s faults now: the errors its drivers' checks raised, the devices down
        or stalled, and a give-up's message if a driver gave up."""
        raised: list[str] = []
        seen: list[str] = []
        gave_up: str | None = None
        for driver in self._started[i]:
            try:
                driver.check()
            except GaveUpError as exc:
                gave_up = gave_up or str(exc)
            except (DisconnectedError, DeviceTimeout) as exc:
                raised.append(str(exc))
        robot = self._robots[i]
        stall_s = self.stall_s if self.stall_s is not None else self._policies[i].stall_s
        for address in robot.addresses:
            device = robot.device(address)
            if not getattr(device, "connected", True):
                seen.append(f"{address} disconnected")
            elif stall_s is not None and callable(getattr(device, "age_s", None)):
                age = device.age_s()
                if age is not None and age > stall_s:
                    seen.append(f"{address} stalled: no sample for {age:.2f} s")
        return raised, seen, gave_up

    def _stop_base(self, i: int) -> None:
        """A zero velocity to robot ``i``'s base, if it has one and its link is up."""
        robot = self._robots[i]
        if not robot.has("position2d:0"):
            return
        base = robot.position2d()
        if not getattr(base, "connected", True):
            return    # nothing reaches it: its firmware watchdog stops it
        try:
            base.set_cmd_vel(0.0, 0.0)
        except PshalError as exc:   # the link went down in between
            self._logs[i].warning("could not stop the base", error=str(exc))

    def _end_hold(self, health: _Health, now: float) -> None:
        if health.held_since is not None:
            health.held_s += now - health.held_since
            health.held_since = None

    def check(self) -> None:
        """Apply the fault policy to every robot that started (see the module docstring);
        raise when every one of them is given up, or a driver's check raised a bug."""
        now = self._clock.now()
        for i, health in enumerate(self._health):
            if health.state in (NOT_STARTED, GIVEN_UP):
                continue
            raised, seen, gave_up = self._faults(i)
            faults = raised + seen
            log_i = self._logs[i]
            if gave_up is not None:
                self._stop_base(i)
                self._end_hold(health, now)
                if health.state == RUNNING:
                    health.faults += 1
                health.state, health.last_error = GIVEN_UP, gave_up
                log_i.error("robot given up", error=gave_up)
                continue
            if faults:
                if raised or health.state == RUNNING:   # the driver's own words first
                    health.last_error = faults[0]
                health.resume_requested = False
                if health.state == RUNNING:
                    health.state, health.held_since = HELD, now
                    health.faults += 1
                    health.awaiting_operator = False
                    log_i.warning("robot held", error=faults[0])
                self._stop_base(i)
                continue
            if health.state != HELD:
                continue
            if self._policies[i].resume == "operator" and not health.resume_requested:
                if not health.awaiting_operator:
                    health.awaiting_operator = True
                    self._motor_power(i, False)
                    log_i.warning("devices back; motors off until the operator resumes")
                self._stop_base(i)
                continue
            if health.awaiting_operator:
                self._motor_power(i, True)
            health.state = RUNNING
            health.awaiting_operator = health.resume_requested = False
            self._end_hold(health, now)
            log_i.info("robot resumed")
        started = [h for h in self._health if h.state != NOT_STARTED]
        if started and all(h.state == GIVEN_UP for h in started):
            names = ", ".join(r.name for r, h in zip(self._robots, self._health, strict=True)
                              if h.state == GIVEN_UP)
            raise PshalError(f"every robot given up ({names}): "
                             f"{started[-1].last_error}")

    def _motor_power(self, i: int, on: bool) -> None:
        robot = self._robots[i]
        if robot.has("position2d:0"):
            try:
                robot.position2d().set_motor_power(on)
            except PshalError as exc:
                self._logs[i].warning("could not switch the motors", on=on, error=str(exc))

    def resume(self, robot_name: str) -> None:
        """The operator resumes a held robot (``resume: operator``): at the next
        :meth:`check` with every device back its motors go on and it is stepped again."""
        for robot, health in zip(self._robots, self._health, strict=True):
            if robot.name == robot_name:
                if health.state != HELD:
                    raise PshalError(f"robot {robot_name!r} is {health.state}, not held: "
                                     "nothing to resume")
                health.resume_requested = True
                return
        raise PshalError(f"no robot {robot_name!r}; the robots: "
                         + ", ".join(r.name for r in self._robots))

    def robots_to_step(self) -> tuple[bool, ...]:
        """Per robot, whether its controller is stepped this tick (running only)."""
        return tuple(h.state == RUNNING for h in self._health)

    def health(self) -> tuple[RobotHealth, ...]:
        now = self._clock.now()
        return tuple(
            RobotHealth(robot.name, h.state, h.faults,
                        sum(_reconnects(d) for d in self._robot_drivers[i]),
                        h.held_s + (now - h.held_since if h.held_since is not None else 0.0),
                        h.last_error)
            for i, (robot, h) in enumerate(zip(self._robots, self._health, strict=True)))


def _driver_name(driver: Driver) -> str:
    address = getattr(driver, "address", None)
    name = getattr(driver, "NAME", None) or type(driver).__name__
    return f"{name} {address}" if address else name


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
