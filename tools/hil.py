"""Hardware in the loop: the real drivers drive simulated Pioneers through fake devices.

For each chosen simulated robot a :class:`~drivers.p2os.fake.FakeP2osRobot` (on a pty) moves
that robot's simulated ``position2d`` and reports its odometry, a
:class:`~drivers.sicklms200.fake.FakeSickLms200` (on a pty) streams its simulated laser and a
:class:`~drivers.acts.fake.FakeActsServer` (TCP, 127.0.0.1, an ephemeral port) serves its
simulated blobfinder. A fleet file made from the lab's robot file
(``drivers/robots/pioneer2dx.yaml``) points the real ``p2os``, ``sicklms200``, ``acts`` and
``laserbeacon`` drivers at those fakes and gives the world's arena (size, beacons) and each
robot's start ``pose``, so that the drivers' odometry, the beacons and what the controllers
know are in the world's frame, as on the simulator; :func:`hal.hardware.load_robot_file` builds a
:class:`~hal.hardware.HardwareBackend` from it, and the controllers run on that backend with the
:class:`~hal.runner.FixedRateRunner` while a thread steps the world at real time. So

    simulator → fake device → bytes → driver → HAL → controller → driver → bytes → fake → simulator

is the only path between a controller and its simulated robot::

    result = run_hil(controller="wander", duration_s=20.0, robots=2)
    print(result.paths[-1], result.traffic[0].sips)

**Threads.** The world steps in its own thread, the fakes read samples and set commands from
theirs. One lock guards the world: a step holds it, and every call a fake makes on a simulated
device takes it, so a fake never sees a world half-way through a tick (samples themselves are
immutable once published).

**Time.** The world steps every ``dt_s`` of wall time (100 ms in the default world), the
controllers run at ``rate_hz`` (10 Hz) on wall time, the fake P2OS sends a SIP every 100 ms and
the fake LMS200 streams at ``sick_rate_hz`` (5 Hz: what 361 ranges at 38400 baud allow). If the
stepping thread falls behind it catches up at most :data:`MAX_CATCH_UP` ticks at once and drops
the rest (counted in ``HilResult.late_ticks``): a world never runs faster than real time.

**Robots that are not chosen** stay in the world as parked obstacles (motors on, no commands).

**Serving.** :meth:`HilRig.serve` only steps the world behind the fakes, for drivers in another
process: save :attr:`HilRig.robot_file` and run ``pshal run --robot FILE`` against it.

**Stopping.** Whatever happens — the duration ends, a controller or driver raises, Ctrl-C —
the drivers are deactivated (motors off, zero velocity) and closed, then the stepping thread
and the fakes stop and the world is closed (which zeroes every command).
"""

from __future__ import annotations

import contextlib
import copy
import functools
import math
import tempfile
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, TypeVar, cast

import numpy as np
import numpy.typing as npt
import structlog
import yaml

from pshal.drivers.acts.fake import FakeActsServer
from pshal.drivers.acts.protocol import CHANNELS as ACTS_CHANNELS
from pshal.drivers.p2os.fake import FakeP2osRobot
from pshal.drivers.sicklms200.fake import FakeSickLms200
from pshal.hal.config import load_yaml
from pshal.hal.controller import Controller, ControllerFactory
from pshal.hal.errors import ConfigError, PshalError
from pshal.hal.hardware import HardwareBackend, load_robot_file
from pshal.hal.robot import Robot
from pshal.hal.runner import FixedRateRunner, LockstepRunner
from pshal.sim_backend.world import SimBackend, SimWorld
from pshal.tools import session

log = structlog.get_logger(__name__)

F64 = npt.NDArray[np.float64]

#: The lab's robot file; the fleet file of a HIL run is made from it.
PIONEER2DX = Path(str(resources.files("pshal.drivers") / "robots" / "pioneer2dx.yaml"))

#: Ticks the stepping thread may run back to back to catch up with wall time.
MAX_CATCH_UP = 3

#: A name from :data:`controllers.registry.CONTROLLERS`, or a factory
#: ``factory(robot, rng, options) -> Controller``.
ControllerSpec = str | ControllerFactory

#: Called in the stepping thread after every tick, with the world lock held.
SimStepHook = Callable[[SimWorld], None]

T = TypeVar("T")


# -- the world, shared between threads ----------------------------------------------------------

class _Locked:
    """A simulated device whose every call holds the world lock (for a fake's thread), whatever
    its interface: ``latest``, its commands and requests and anything else it has pass
    through under the lock; attributes that are not methods are read as they are."""

    def __init__(self, device: Any, lock: threading.Lock) -> None:
        self._device = device
        self._lock = lock
        self.address: str = device.address

    @property
    def connected(self) -> bool:
        return bool(self._device.connected)

    def age_s(self) -> float | None:
        with self._lock:
            age: float | None = self._device.age_s()
            return age

    def latest(self) -> Any:
        with self._lock:
            return self._device.latest()

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__") or name in ("_device", "_lock"):
            raise AttributeError(name)
        attr = getattr(self._device, name)
        if not callable(attr):
            return attr
        lock = self._lock

        @functools.wraps(attr)
        def locked(*args: Any, **kwargs: Any) -> Any:
            with lock:
                return attr(*args, **kwargs)

        return locked

    def __repr__(self) -> str:
        return f"Locked({self._device!r})"


def locked(device: T, lock: threading.Lock) -> T:
    """``device`` behind the world lock (see :class:`_Locked`), typed as the device."""
    return cast(T, _Locked(device, lock))


class _Stepper:
    """Steps the world every ``period_s`` of wall time in a thread; records the true poses of
    the chosen robots after every tick."""

    def __init__(self, sim: SimWorld, lock: threading.Lock, indices: Sequence[int],
                 on_step: SimStepHook | None) -> None:
        self.sim = sim
        self.lock = lock
        self.indices = list(indices)
        self.on_step = on_step
        self.period_s = sim.dt_s
        self.late_ticks = 0
        self.times_s: list[float] = [sim.clock.now()]
        self.poses: list[F64] = [sim.truth_poses()[self.indices]]
        self._stop = threading.Event()
        self._error: BaseException | None = None
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name="hil-world", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None

    def check(self) -> None:
        """Raise the error the stepping thread stopped on, if any."""
        if self._error is not None:
            raise PshalError(f"the simulated world stopped: {self._error!r}") from self._error

    @property
    def ticks(self) -> int:
        return len(self.times_s) - 1

    def _run(self) -> None:
        next_t = time.monotonic() + self.period_s
        try:
            while not self._stop.wait(max(0.0, next_t - time.monotonic())):
                behind = int((time.monotonic() - next_t) // self.period_s)
                if behind >= MAX_CATCH_UP:  # do not run faster than real time for long
                    self.late_ticks += behind - MAX_CATCH_UP + 1
                    next_t += (behind - MAX_CATCH_UP + 1) * self.period_s
                with self.lock:
                    self.sim.step()
                    self.times_s.append(self.sim.clock.now())
                    self.poses.append(self.sim.truth_poses()[self.indices])
                    if self.on_step is not None:
                        self.on_step(self.sim)
                next_t += self.period_s
        except BaseException as exc:  # reaches the run loop through check()
            log.error("hil world thread failed", error=repr(exc))
            self._error = exc


# -- results --------------------------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class HilEndpoints:
    """Where one robot's fakes listen (what the generated robot file points the drivers at)."""

    robot: str
    p2os: str
    sicklms200: str
    acts: str


@dataclass(frozen=True, slots=True)
class DeviceTraffic:
    """What went over one robot's links during the run, counted by the drivers and fakes."""

    robot: str
    sips: int                 # SIPs the p2os driver decoded
    scans: int                # scans the sicklms200 driver decoded
    blob_frames: int          # packets the acts driver received
    watchdog_stops: int       # times the p2os driver stopped a robot whose controller was quiet
    robot_watchdog_trips: int  # times the (fake) robot's own 2 s watchdog stopped it
    link_errors: int          # bad checksums, CRC errors, bad packets, disconnects (all drivers)


@dataclass(frozen=True, slots=True, eq=False)
class RunPaths:
    """True poses of the chosen robots after every tick of one run (row 0: before it)."""

    robots: tuple[str, ...]
    times_s: F64     # (T,) simulated time of each row
    paths: F64       # (T, N, 3): x, y (m), yaw (rad)

    @property
    def final_poses(self) -> F64:
        return np.array(self.paths[-1])

    def distance_m(self) -> F64:
        """Distance each robot travelled, m."""
        steps = np.diff(self.paths[:, :, :2], axis=0)
        return np.asarray(np.hypot(steps[..., 0], steps[..., 1]).sum(axis=0), np.float64)


@dataclass(frozen=True, slots=True, eq=False)
class HilResult(RunPaths):
    """A HIL run: the paths, the endpoints, the traffic and the timing."""

    endpoints: tuple[HilEndpoints, ...] = ()
    traffic: tuple[DeviceTraffic, ...] = ()
    robot_file: str = ""      # the generated fleet file, as YAML
    controller_ticks: int = 0
    overruns: int = 0         # controller ticks that ended after their deadline
    late_ticks: int = 0       # world ticks dropped because the stepping thread fell behind
    wall_s: float = 0.0


# -- the rig ---------------------------------------------------------------------------------

def choose_robots(sim: SimWorld, robots: int | Sequence[str]) -> list[int]:
    """Indices of the chosen robots: the first ``robots`` of the world, or those named."""
    names = [r.name for r in sim.robots]
    if isinstance(robots, str):
        robots = [robots]
    if isinstance(robots, int):
        if isinstance(robots, bool) or not 1 <= robots <= len(names):
            raise ConfigError("--robots", "", robots,
                              f"between 1 and {len(names)} (the robots in world "
                              f"{sim.spec.name!r})")
        return list(range(robots))
    chosen: list[int] = []
    for name in robots:
        if name not in names or names.index(name) in chosen:
            raise ConfigError("--robots", "", name,
                              f"a robot of world {sim.spec.name!r}, once: {', '.join(names)}")
        chosen.append(names.index(name))
    if not chosen:
        raise ConfigError("--robots", "", [], "at least one robot")
    return chosen


#: The largest image side the acts driver takes, pixels (ACTS 1.2's coordinates: 12 bits).
ACTS_MAX_IMAGE = 4096


def check_world_fits_the_devices(sim: SimWorld) -> None:
    """A :class:`ConfigError` naming the world file when its camera is more than the ACTS
    link carries (checked here: the drivers would name only the generated fleet file)."""
    spec = sim.spec
    image = [spec.blobfinder.image_width, spec.blobfinder.image_height]
    if max(image) > ACTS_MAX_IMAGE:
        raise ConfigError(spec.source, "blobfinder.image", image,
                          f"at most {ACTS_MAX_IMAGE} pixels a side for pshal hil (what ACTS "
                          "reports)")
    colors = sim.sensing.blob_spec.channels
    if len(colors) > ACTS_CHANNELS:
        raise ConfigError(spec.source, "blobfinder.colors", f"{len(colors)} colours",
                          f"at most {ACTS_CHANNELS} for pshal hil (ACTS's channels)")


class HilRig:
    """The world, the fakes and the hardware backend of a HIL run, as a context manager.

    ``__enter__`` builds the world (configured and active), starts the fakes, writes the fleet
    file and loads it into :attr:`backend` — nothing is configured yet, so :attr:`endpoints`
    can be shown first. :meth:`run` configures and activates the drivers, starts stepping
    the world and runs the controllers; ``__exit__`` stops and closes everything.
    """

    def __init__(self, world: str | Path | None = None, seed: int = 0,
                 robots: int | Sequence[str] = 1, *, template: str | Path = PIONEER2DX,
                 sick_rate_hz: float = 5.0, on_sim_step: SimStepHook | None = None,
                 bus: Mapping[str, Any] | None = None) -> None:
        self.world = world
        #: The generated fleet file's ``bus`` section (None: none; ``pshal hil --bus``).
        self.bus = dict(bus) if bus is not None else None
        self.robot_file_path: Path | None = None
        self.seed = seed
        self.robots_wanted = robots
        self.template = Path(template)
        self.sick_rate_hz = sick_rate_hz
        self.on_sim_step = on_sim_step
        self.lock = threading.Lock()
        self._stack = contextlib.ExitStack()
        self.sim: SimWorld | None = None
        self.backend: HardwareBackend | None = None
        self.recording: Any = None
        """The recording backend around :attr:`backend` (see :meth:`record`), or None."""
        self.indices: list[int] = []
        self.endpoints: tuple[HilEndpoints, ...] = ()
        self.robot_file = ""
        self.p2os_fakes: list[FakeP2osRobot] = []
        self.sick_fakes: list[FakeSickLms200] = []
        self.acts_fakes: list[FakeActsServer] = []
        self._stepper: _Stepper | None = None

    # -- building ---------------------------------------------------------------------------
    def __enter__(self) -> HilRig:
        try:
            self._build()
        except BaseException:
            self._stack.close()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self._stack.close()

    def _build(self) -> None:
        stack = self._stack
        sim = SimBackend.from_file(self.world, seed=self.seed)
        stack.callback(sim.close)
        sim.activate()
        self.sim = sim
        self.indices = choose_robots(sim, self.robots_wanted)
        check_world_fits_the_devices(sim)
        template = load_yaml(self.template)
        fleet: list[dict[str, Any]] = []
        endpoints: list[HilEndpoints] = []
        for index in self.indices:
            robot = sim.robots[index]
            p2os = FakeP2osRobot(name=robot.name, subclass="p2dx", baud=9600,
                                 body=locked(robot.position2d(), self.lock))
            p2os_path = p2os.pty()
            sick = FakeSickLms200(rate_hz=self.sick_rate_hz, baud=9600,
                                  source=locked(robot.laser(), self.lock))
            channels = list(sim.sensing.blob_spec.channels)
            version = str(template.child("devices").child("blobfinder:0").get("version", "1.2"))
            acts = FakeActsServer(version=version, width=sim.spec.blobfinder.image_width,
                                  height=sim.spec.blobfinder.image_height, colors=channels,
                                  source=locked(robot.blobfinder(), self.lock))
            for fake in (p2os, sick, acts):
                fake.start()
                stack.callback(fake.stop)
            self.p2os_fakes.append(p2os)
            self.sick_fakes.append(sick)
            self.acts_fakes.append(acts)
            endpoints.append(HilEndpoints(robot.name, p2os_path, sick.url,
                                          f"127.0.0.1:{acts.port}"))
            fleet.append(self._robot_entry(template.value, index, p2os_path, sick.url,
                                           acts.port, channels))
        self.endpoints = tuple(endpoints)
        directory = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="pshal-hil-")))
        path = directory / "hil-fleet.yaml"
        self.robot_file = (f"# pshal hil: {len(fleet)} simulated robot(s) behind fake devices, "
                           f"from {self.template.name}\n"
                           + yaml.safe_dump({"arena": self._arena(), "robots": fleet,
                                             **({"bus": self.bus} if self.bus else {})},
                                            sort_keys=False))
        path.write_text(self.robot_file, encoding="utf-8")
        self.robot_file_path = path
        self.backend = load_robot_file(path)
        log.info("hil rig ready", robots=[e.robot for e in self.endpoints])

    def _robot_entry(self, template: Mapping[str, Any], index: int, p2os_port: str,
                     sick_port: str, acts_port: int, channels: Sequence[int]
                     ) -> dict[str, Any]:
        """The lab's robot file, pointed at this robot's fakes and told about the world."""
        assert self.sim is not None
        spec, robot = self.sim.spec, self.sim.robots[index]
        entry: dict[str, Any] = copy.deepcopy(dict(template))
        entry["name"], entry["id"] = robot.name, index
        # The arena is the fleet's (the world's, in fleet_file), not the lab template's.
        entry.pop("arena", None)
        # Where the robot stands, as its simulated odometry reads: the p2os driver sets its
        # odometry to it at configure, so the drivers' poses, the beacons below and the
        # fleet's arena are all in the world's frame, as on the simulator.
        sample = robot.position2d().latest()
        if sample is not None:
            entry["pose"] = [float(sample.pose.x), float(sample.pose.y),
                             math.degrees(sample.pose.yaw)]
        entry["devices"] = devices = entry.pop("devices")  # after the pose, as people write it
        base = devices["position2d:0"]
        base.update(port=p2os_port, max_speed=spec.model.max_speed,
                    max_turn=spec.model.max_turn)
        laser = devices["laser:0"]
        lx, ly, lyaw = spec.laser.pose
        laser.update(port=sick_port, settle_s=0.1,  # a pty needs no time after a baud change
                     pose=[lx, ly, math.degrees(lyaw)])
        devices["blobfinder:0"].update(
            host="127.0.0.1", port=acts_port, width=spec.blobfinder.image_width,
            height=spec.blobfinder.image_height, channels=[int(c) for c in channels])
        if "fiducial:0" in devices:
            # The world's beacons may share a width: identify them by where they are, in the
            # odometry's frame (the world's, from the pose above).
            beacons = [{"id": b.id, "x": float(b.x), "y": float(b.y)} for b in spec.beacons]
            devices["fiducial:0"].update(pose="position2d:0", beacons=beacons)
        return entry

    def _arena(self) -> dict[str, Any]:
        """The fleet file's arena: the world's size and beacons, which the controllers of
        ``pshal run --robot`` on it then know as they would on the simulator."""
        assert self.sim is not None
        context = session.sim_context(self.sim)
        return {"size": [float(v) for v in context["arena_size"]],
                "beacons": [dict(b) for b in context["beacons"]]}

    # -- running ----------------------------------------------------------------------------
    def build_controllers(self, controller: ControllerSpec,
                          options: Mapping[str, Any] | None = None) -> list[Controller]:
        """One controller per HIL robot; named controllers get what the simulator would tell
        them about the world (beacons, arena size) under their own options."""
        assert self.sim is not None and self.backend is not None
        robots = (self.recording or self.backend).robots
        self._options = {**session.sim_context(self.sim), **(options or {})}
        return _controllers(robots, controller, self.seed, self._options, self.indices)

    def record(self, path: str | Path, controller: str, options: Mapping[str, Any],
               overwrite: bool = False) -> Any:
        """Record the run (before :meth:`build_controllers`) to ``path`` as ``pshal run
        --robot --record`` records real robots: Unix-epoch stamps, the fleet file and the
        options attached, each robot's options and stream for the replay. Returns the
        recorder (for the controllers' decisions)."""
        assert self.sim is not None and self.backend is not None
        every = {**session.sim_context(self.sim), **options}
        n = len(self.backend.robots)
        self.recording, recorder = session.start_recording(self.backend, path, {
            "command": "hil", "world": str(self.world or "default"), "seed": self.seed,
            "controller": controller, "controllers": session.controller_specs(
                self.backend.robots, self.seed, [every] * n, [None] * n, self.indices),
        }, overwrite=overwrite, wall_time=True, attachments={
            "hil-fleet.yaml": self.robot_file.encode(),
            **session.run_attachments(world=None if self.world is None else str(self.world),
                                      options=every)})
        return recorder

    def run(self, controllers: Sequence[Controller], duration_s: float,
            rate_hz: float = 10.0, observers: Sequence[Any] = ()) -> HilResult:
        """Configure and activate the drivers, step the world at real time and run the
        controllers for ``duration_s`` of wall time (``observers``: the runner's, see
        :class:`hal.runner.RunObserver`). The drivers are deactivated and closed (and a
        recording finished) before this returns or raises."""
        assert self.sim is not None and self.backend is not None
        if self._stepper is not None:
            raise PshalError("a HIL rig runs once: its drivers are closed after the run")
        backend = self.recording or self.backend
        stepper = _Stepper(self.sim, self.lock, self.indices, self.on_sim_step)
        self._stepper = stepper
        runner = FixedRateRunner(backend, controllers, rate_hz=rate_hz,
                                 on_tick=lambda _now: stepper.check(), observers=observers)
        wall0 = time.monotonic()
        with contextlib.ExitStack() as stack:
            stack.callback(stepper.stop)
            stack.callback(backend.close)
            stack.callback(backend.deactivate)   # motors off before the world stops
            stepper.start()
            backend.configure()
            backend.activate()
            ticks = runner.run(duration_s=duration_s)
            traffic = self._traffic()
        wall = time.monotonic() - wall0
        stepper.check()
        return HilResult(
            robots=tuple(e.robot for e in self.endpoints),
            times_s=np.array(stepper.times_s),
            paths=np.array(stepper.poses).reshape(-1, len(self.indices), 3),
            endpoints=self.endpoints,
            traffic=traffic,
            robot_file=self.robot_file,
            controller_ticks=ticks,
            overruns=runner.overruns,
            late_ticks=stepper.late_ticks,
            wall_s=wall,
        )

    def serve(self, duration_s: float | None = None,
              stop: threading.Event | None = None) -> RunPaths:
        """Step the world at real time behind the fakes without driving anything here, until
        ``duration_s`` passes, ``stop`` is set or Ctrl-C: for drivers in another process,
        e.g. ``pshal run --robot FILE`` on :attr:`robot_file` saved to FILE."""
        assert self.sim is not None
        if self._stepper is not None:
            raise PshalError("a HIL rig runs once")
        stepper = _Stepper(self.sim, self.lock, self.indices, self.on_sim_step)
        self._stepper = stepper
        stop = stop or threading.Event()
        deadline = None if duration_s is None else time.monotonic() + duration_s
        stepper.start()
        try:
            while not stop.wait(0.2 if deadline is None
                                else max(0.0, min(0.2, deadline - time.monotonic()))):
                stepper.check()
                if deadline is not None and time.monotonic() >= deadline:
                    break
        finally:
            stepper.stop()
        return RunPaths(tuple(e.robot for e in self.endpoints), np.array(stepper.times_s),
                        np.array(stepper.poses).reshape(-1, len(self.indices), 3))

    def _traffic(self) -> tuple[DeviceTraffic, ...]:
        assert self.backend is not None
        out = []
        for i, (robot, endpoint) in enumerate(zip(self.backend.robots, self.endpoints,
                                                  strict=True)):
            p2os = self._driver_of(robot, "position2d:0").counters
            sick = self._driver_of(robot, "laser:0").counters
            acts = self._driver_of(robot, "blobfinder:0").counters
            errors = (p2os.bad_checksums + p2os.truncated + p2os.bad_sips + p2os.disconnects
                      + sick.crc_errors + sick.bad_scans + sick.disconnects
                      + acts.protocol_errors + acts.disconnects)
            out.append(DeviceTraffic(endpoint.robot, p2os.sips, sick.scans, acts.frames,
                                     p2os.watchdog_stops, self.p2os_fakes[i].watchdog_trips,
                                     errors))
        return tuple(out)


    def _driver_of(self, robot: Robot, address: str) -> Any:
        assert self.backend is not None
        return self.backend.driver_of(robot, address)


def _controllers(robots: Sequence[Robot], controller: ControllerSpec, seed: int,
                 options: Mapping[str, Any], ids: Sequence[int]) -> list[Controller]:
    """One controller per robot, each robot's random stream from the run seed and its id, its
    index in the world (:func:`session.controller_rngs`): the stream it draws in a simulation
    of the whole world, under HIL, directly, and in ``pshal run --robot`` on the rig's fleet
    file alike."""
    if isinstance(controller, str):
        return session.build_controllers(robots, controller, seed, options, ids=ids)
    rngs = session.controller_rngs(seed, len(robots), ids=ids)
    return [controller(robot, rng, dict(options)) for robot, rng in zip(robots, rngs,
                                                                          strict=True)]


def run_hil(world: str | Path | None = None, seed: int = 0, controller: ControllerSpec = "wander",
            duration_s: float = 30.0, robots: int | Sequence[str] = 1, *,
            options: Mapping[str, Any] | None = None, rate_hz: float = 10.0,
            sick_rate_hz: float = 5.0, on_sim_step: SimStepHook | None = None) -> HilResult:
    """Run ``controller`` on the chosen simulated robots through the fake devices and the real
    drivers for ``duration_s`` of wall time (see the module docstring)."""
    with HilRig(world, seed, robots, sick_rate_hz=sick_rate_hz, on_sim_step=on_sim_step) as rig:
        controllers = rig.build_controllers(controller, options)
        return rig.run(controllers, duration_s, rate_hz)


# -- the reference: the same controllers directly on the simulator ------------------------------

class _Parked:
    """The controller of a robot that is not chosen: never commands."""

    def step(self, now: float) -> None:
        pass


def run_direct(world: str | Path | None = None, seed: int = 0,
               controller: ControllerSpec = "wander", duration_s: float = 30.0,
               robots: int | Sequence[str] = 1, *,
               options: Mapping[str, Any] | None = None) -> RunPaths:
    """The same run without the devices: the controllers of the chosen robots step directly
    on the simulator in lockstep (the others parked, as in :func:`run_hil`)."""
    sim = SimBackend.from_file(world, seed=seed)
    try:
        indices = choose_robots(sim, robots)
        chosen = [sim.robots[i] for i in indices]
        built = dict(zip(indices, _controllers(chosen, controller, seed,
                                               {**session.sim_context(sim), **(options or {})},
                                               indices), strict=True))
        controllers = [built.get(i, _Parked()) for i in range(len(sim.robots))]
        sim.activate()
        times = [sim.clock.now()]
        poses = [sim.truth_poses()[indices]]

        def record(now: float) -> bool:
            times.append(now)
            poses.append(sim.truth_poses()[indices])
            return False

        LockstepRunner(sim, controllers, on_tick=record).run(duration_s=duration_s)
        return RunPaths(tuple(sim.robots[i].name for i in indices), np.array(times),
                        np.array(poses).reshape(-1, len(indices), 3))
    finally:
        sim.close()


__all__ = [
    "PIONEER2DX",
    "DeviceTraffic",
    "HilEndpoints",
    "HilResult",
    "HilRig",
    "RunPaths",
    "choose_robots",
    "run_direct",
    "run_hil",
]
