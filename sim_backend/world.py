"""The simulator backend: a world file brought to life (a :class:`hal.SteppedBackend`).

    backend = SimBackend.from_file(None, seed=1)      # the paper's arena, five Pioneers
    with hal.running(backend):
        r0 = backend.robots[0]
        r0.position2d().set_cmd_vel(0.3, 0.0)
        for _ in range(10):
            backend.step()                             # 100 ms of simulated time
        print(r0.position2d().latest().pose, r0.laser().latest().ranges.min())

One ``step()`` advances the simulated clock by ``interval_sim`` (100 ms by default):

1. comms: messages sent since the last step are delivered by distance (:mod:`.comms`);
2. physics: the clamped commands drive the control bodies, pymunk runs ``physics_substeps``
   sub-steps (:mod:`.physics`); achieved motion, stall and odometry are computed for every robot
   at once (:mod:`.odometry`);
3. the clock ticks;
4. sensors: one scene of segments is built from the static geometry and the new poses, then the
   laser, blobfinder and fiducial kernels run for every robot in one vectorised pass each;
5. the results are published as a new :class:`~.devices.Frame`; devices wrap their row lazily.

``timing`` accumulates the wall seconds spent in each section ("physics", "scene", "laser",
"blobfinder", "fiducial", "comms", and "sonar" and "bumper" in a world whose robots have
them).

**Opt-in devices.** A robot type with ``sonar``, ``bumper`` or ``power`` in its world file
section gives every robot ``sonar:0`` (the ring cast into the tick's scene, step 4),
``bumper:0`` (pymunk's contacts after the physics, :meth:`.physics.Physics.bumpers_pressed`)
or ``power:0`` (volts from the simulated time); a world without them computes nothing more.
They are not in the packed recording frame (:meth:`recording_frame` keeps its layout, so
logs recorded before them still replay): a recording logs them through the recorder's
per-device wrappers, a sample each time a controller reads one.

**Frames.** ``position2d:0`` reports odometry in the world frame, starting at the robot's true
start pose (zero odometry error ⇒ odometry = ground truth); ``groundtruth:0`` and
:meth:`SimBackend.truth_poses` give the true pose (the wheel axle; the footprint's centre is
``origin_x`` ahead of it, -4 cm on a Pioneer). The arena is centred on the origin.

**Attributes** for tools that need the world's details: ``spec`` (the validated
:class:`~.worldfile.WorldSpec`), ``sensing`` (the kernels' specs: ``laser_spec``, ``blob_spec``,
``fiducial_spec``), ``seed``.

**Stall.** A robot stalls in a tick when it is commanded to move (|vx| ≥ 1 mm/s or
|va| ≥ 0.001 rad/s, motors on) and, along a commanded axis, its motion in the tick fell short of
the expected motion by more than ``(1 − stall_ratio)`` of the commanded motion (stall_ratio
0.5 by default: it lost more than half): ``sign(v)·(expected − achieved) > (1 − ratio)·|v|·dt``
for translation (forward displacement in its own frame) and likewise for rotation. Expected
motion accounts for the physics' one-sub-step command lag (``(lag·previous + (1 − lag)·current
command)·dt``, see :mod:`.physics`), so starting, stopping and reversing never stall, being
pushed backwards does, and a robot driven into a wall stalls from the first tick it is held
there.

**Lifecycle.** ``configure`` computes the first samples (time 0), so controllers see data before
the first step; ``activate`` clears commands and lets them drive; ``deactivate`` zeroes every
command and velocity (robots stop dead) and further commands are ignored until the next
``activate``; ``close`` releases the world, after which ``step`` raises. ``step`` on a backend
never configured configures and activates it first, so a script may simply step. Motor power
is on from the start (as in Stage); ``set_motor_power(False)`` makes a robot ignore commands.

**Seeds.** The run seed is the ``seed`` argument, else the world file's ``seed``, else 0. Every
random stream comes from ``SeedSequence([SEED_SALT, seed])`` spawned once per robot, each robot's
child spawned again per stream (odometry, laser) — so a robot's noise does not depend on how
many robots there are, and is independent of the controllers' generators
(:func:`hal.robot_rngs` uses ``SeedSequence(seed)``).
"""

from __future__ import annotations

import math
import operator
import struct
import time
from array import array
from collections.abc import Callable
from itertools import chain
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import structlog

from pshal.hal.clock import SimClock
from pshal.hal.config import ConfigNode
from pshal.hal.errors import CommandError, DeviceError
from pshal.hal.frames import journal_commands
from pshal.hal.geometry import Pose2d, normalize_angle
from pshal.hal.robot import Robot
from pshal.sim_backend.comms import CommsHub, SimComms
from pshal.sim_backend.devices import (
    Commands,
    Frame,
    SimBlobfinder,
    SimBumper,
    SimExtraLaser,
    SimFiducial,
    SimGroundTruth,
    SimLaser,
    SimPosition2d,
    SimPower,
    SimSonar,
)
from pshal.sim_backend.frame import FRAME_VERSION, PACKED_HEAD
from pshal.sim_backend.odometry import Odometry
from pshal.sim_backend.physics import Physics
from pshal.sim_backend.sensing import Sensing
from pshal.sim_backend.sensing_kinds import KindsSensing
from pshal.sim_backend.sensors.fiducial import _NO_UNCERTAINTY as NO_UNCERTAINTY
from pshal.sim_backend.worldfile import (
    Beacon,
    BumperSegment,
    WorldSpec,
    parse_world,
    world_node,
)

log = structlog.get_logger(__name__)

F64 = npt.NDArray[np.float64]

#: Mixed into the run seed so the simulator's streams never coincide with the controllers'.
SEED_SALT = 0x51_3B_AC_E5

#: Commands below these magnitudes count as "not moving" for stall detection.
STALL_MIN_SPEED = 1e-3     # m/s
STALL_MIN_TURN = 1e-3      # rad/s

# The simulator's fiducial items share one zero uncertainty: its row (recording layout).
_NO_UNCERTAINTY_ROW: tuple[float, ...] = operator.attrgetter(
    "px", "py", "pz", "proll", "ppitch", "pyaw")(NO_UNCERTAINTY)

TIMING_SECTIONS = ("physics", "scene", "laser", "blobfinder", "fiducial", "comms")


class SimWorld:
    """A simulated world of robots (implements :class:`hal.backend.SteppedBackend`); a
    :class:`SimBackend` also hands a recorder its packed frames. :meth:`from_file` and
    :meth:`from_config` give a :class:`SimBackend` for a world of one kind of robot and a
    plain :class:`SimWorld` for one of several kinds (``robot_types``: its robots' readings
    differ in shape, so a recorder logs each device through its wrappers)."""

    def __init__(self, spec: WorldSpec, *, seed: int | None = None) -> None:
        self.spec = spec
        self.seed = int(seed if seed is not None else (spec.seed or 0))
        n = len(spec.robots)
        self._n = n
        self._clock = SimClock(spec.dt_s)
        self.timing: dict[str, float] = dict.fromkeys(TIMING_SECTIONS, 0.0)
        m = spec.model
        kinds = [spec.kind_of(i) for i in range(n)]
        if any(k.model.sonar is not None for k in kinds):
            self.timing["sonar"] = 0.0
        self._bumpers = m.bumper_segments()
        """The robot type's bumpers (() without: contacts are then never read)."""
        self._kind_bumpers: list[tuple[BumperSegment, ...]] | None = None
        """With robots of several kinds: each robot's own bumpers (None: one kind)."""
        if spec.mixed:
            self._kind_bumpers = [k.model.bumper_segments() for k in kinds]
            if not any(self._kind_bumpers):
                self._kind_bumpers = None
            self._bumpers = ()
        if self._bumpers or self._kind_bumpers:
            self.timing["bumper"] = 0.0
        self._slack = [(1.0 - k.model.stall_ratio) for k in kinds]
        """Each robot's share of the commanded motion it may lose before it stalls."""

        root = np.random.SeedSequence([SEED_SALT, self.seed])
        streams = [child.spawn(2) for child in root.spawn(n)]
        odo_rngs = [np.random.default_rng(s[0]) for s in streams]
        laser_rngs = [np.random.default_rng(s[1]) for s in streams]

        start = spec.start_poses()
        self.physics: Physics | None = Physics(spec, start)
        self._truth_raw = self.physics.poses()  # continuous yaw, not wrapped
        own = [k.odometry for k in kinds]
        self.odometry = Odometry(spec.odometry, start, odo_rngs, None if all(
            o is None for o in own) else [spec.odometry if o is None else o for o in own])
        self._omni = any(k.model.drive == "omni" for k in kinds)
        """Whether some robot drives sideways too (its commands' vy reach the physics)."""
        self.commands = Commands([0.0] * n, [0.0] * n, [True] * n,
                                 [0.0] * n if self._omni else [])
        self._wrapped = [v for x, y, t in self._truth_raw for v in (x, y, normalize_angle(t))]
        self.frame = Frame(truth=np.array(self._wrapped).reshape(-1, 3))
        self.sensing: Any = (KindsSensing(spec, laser_rngs) if spec.mixed
                             else Sensing(spec, laser_rngs))
        self.comms = CommsHub(spec.comms, n, self._current_truth, self._clock.now)

        self._robots: list[Robot] = []
        for i, placement in enumerate(spec.robots):
            kind = kinds[i]
            m = kind.model
            devices: dict[str, Any] = {
                "position2d:0": SimPosition2d(self, i, placement.name, m),
                "laser:0": SimLaser(self, i, kind.laser),
            }
            for k, extra in enumerate(kind.extra_lasers, start=1):
                devices[f"laser:{k}"] = SimExtraLaser(self, i, extra, k)
            if kind.blobfinder.enabled:     # blobfinder: false, a Stage robot without one
                devices["blobfinder:0"] = SimBlobfinder(self, i, kind.blobfinder)
            devices["fiducial:0"] = SimFiducial(self, i)
            devices["comms:0"] = SimComms(self.comms, i)
            devices["groundtruth:0"] = SimGroundTruth(self, i)
            # Opt-in on the robot type (worldfile.RobotModel): absent from a world without.
            if m.sonar is not None:
                devices["sonar:0"] = SimSonar(self, i, m.sonar)
            if m.bumper is not None:
                devices["bumper:0"] = SimBumper(self, i, m.bumper_segments())
            if m.power is not None:
                devices["power:0"] = SimPower(self, i, m.power)
            self._robots.append(Robot(placement.name, i, devices))
        self._velocity: list[tuple[float, float, float]] = [(0.0, 0.0, 0.0)] * n
        self._stall: list[bool] = [False] * n
        self._applied: tuple[list[float], list[float]] = ([0.0] * n, [0.0] * n)
        self.command_journal: array[float] | None = None
        """Every velocity command as given, in order, once a recorder asked
        (:meth:`journal_commands`): flat float64 quadruples robot index, vx, va, vy (one
        C call per command, no Python objects kept); None before."""
        self._on_tick: Callable[[float, memoryview | None, bytes], None] | None = None
        """Called after every step (see :meth:`record_ticks`); None: nobody asked."""
        # The array the sensing copies into a record's motion block (its values do not
        # matter: recording_frame packs the head and the motion block over it in one call).
        self._motion = np.zeros(7 * n)
        self._head_motion = struct.Struct(PACKED_HEAD.format + f"{7 * n}d")
        self._state = "unconfigured"

    # -- construction ---------------------------------------------------------------------
    @classmethod
    def from_file(cls, path: str | Path | None = None, *, seed: int | None = None
                  ) -> SimWorld:
        """Load a world file (``None``: the built-in default world, the paper's arena): pshal's
        YAML or a Stage ``.world`` (:mod:`sim_backend.stage`)."""
        return cls.from_config(world_node(path, seed=seed or 0), seed=seed)

    @classmethod
    def from_config(cls, node: ConfigNode, *, seed: int | None = None) -> SimWorld:
        """Build from a parsed world file (e.g. :func:`sim_backend.bench.generated_world`)."""
        return cls.from_spec(parse_world(node), seed=seed)

    @staticmethod
    def from_spec(spec: WorldSpec, *, seed: int | None = None) -> SimWorld:
        """A :class:`SimBackend` for a world of one kind of robot, a :class:`SimWorld` for
        one of several kinds."""
        return SimWorld(spec, seed=seed) if spec.mixed else SimBackend(spec, seed=seed)

    # -- Backend protocol -------------------------------------------------------------------
    @property
    def robots(self) -> list[Robot]:
        return self._robots

    @property
    def clock(self) -> SimClock:
        return self._clock

    @property
    def dt_s(self) -> float:
        return self._clock.dt_s

    @property
    def beacons(self) -> list[Beacon]:
        return list(self.spec.beacons)

    @property
    def arena_size(self) -> tuple[float, float]:
        """(x length, y width) in metres; the arena is centred on the origin."""
        return self.spec.arena_size

    def configure(self) -> None:
        self._require_open()
        if self._state == "unconfigured":
            self._sense_and_publish()
            self._state = "inactive"
            log.debug("sim configured", world=self.spec.name, robots=self._n, seed=self.seed)

    def activate(self) -> None:
        self.configure()
        self._zero_commands()
        self._state = "active"

    def deactivate(self) -> None:
        if self._state == "closed":
            return
        self._zero_commands()
        if self.physics is not None:
            self.physics.stop()
        self._applied = ([0.0] * self._n, [0.0] * self._n)
        if self._state == "active":
            self._state = "inactive"

    def close(self) -> None:
        if self._state == "closed":
            return
        self.deactivate()
        self.comms.clear()
        self.physics = None
        self._state = "closed"

    def check(self) -> None:
        """The simulator has no background threads; nothing can have failed silently."""

    @property
    def active(self) -> bool:
        return self._state == "active"

    # -- stepping ---------------------------------------------------------------------------
    def step(self) -> None:
        self._require_open()
        if self._state == "unconfigured":
            self.activate()
        perf = time.perf_counter
        timing = self.timing
        t0 = perf()
        self.comms.deliver()
        t1 = perf()
        timing["comms"] += t1 - t0
        self._move()
        self._clock.tick()
        timing["physics"] += perf() - t1
        self._sense_and_publish()
        on_tick = self._on_tick
        if on_tick is not None:
            self._tick_recorded(on_tick)

    def truth_poses(self) -> F64:
        """(N, 3) true poses x, y (m), yaw (rad in [-π, π)), a copy."""
        return np.array(self.frame.truth)

    def box_poses(self) -> F64:
        """(B, 3) poses of the world's boxes x, y (m), yaw (rad), in file order."""
        physics = self.physics
        if physics is None:
            return np.array([(b.x, b.y, b.yaw) for b in self.spec.boxes]).reshape(-1, 3)
        return np.array(physics.box_poses()).reshape(-1, 3)

    def place(self, name: str, pose: Pose2d) -> None:
        """Put robot ``name`` at ``pose`` (world frame, the axle) at once, at rest: its body
        and control body move there with zero velocity, and the world publishes a new frame
        (same time) whose ground truth and sensors see it there. Odometry is the robot's own
        estimate and is not reset (the jump is not motion it measured). A pose outside the
        arena, not finite, or where the robot would overlap a wall, a beacon, a box or
        another robot is refused (:class:`CommandError`, one line) and nothing moves."""
        self._require_open()
        index = next((i for i, r in enumerate(self._robots) if r.name == name), None)
        if index is None:
            raise CommandError(f"place: no robot named {name!r}")
        x, y, yaw = float(pose.x), float(pose.y), float(pose.yaw)
        if not all(math.isfinite(v) for v in (x, y, yaw)):
            raise CommandError(f"place {name}: pose ({x}, {y}, {yaw}) is not finite")
        half_x, half_y = self.spec.arena_size[0] / 2.0, self.spec.arena_size[1] / 2.0
        if not (-half_x < x < half_x and -half_y < y < half_y):
            raise CommandError(f"place {name}: ({x:.3f}, {y:.3f}) is outside the arena")
        physics = self.physics
        assert physics is not None
        body, control = physics.bodies[index], physics.controls[index]
        was = (body.position, body.angle)
        body.position, body.angle = (x, y), yaw
        physics.space.reindex_shapes_for_body(body)
        hits = [h for shape in body.shapes for h in physics.space.shape_query(shape)
                if h.shape is not None and h.shape.body is not body]
        if hits:
            body.position, body.angle = was
            physics.space.reindex_shapes_for_body(body)
            other = hits[0].shape.body if hits[0].shape is not None else None
            what = "another robot" if other in physics.bodies else "an obstacle"
            raise CommandError(f"place {name}: ({x:.3f}, {y:.3f}) overlaps {what}")
        control.position, control.angle = (x, y), yaw
        for b in (body, control):
            b.velocity, b.angular_velocity = (0.0, 0.0), 0.0
        raw = list(self._truth_raw)
        raw[index] = (x, y, yaw)
        self._truth_raw = raw
        self._wrapped[3 * index:3 * index + 3] = [x, y, normalize_angle(yaw)]
        velocity = list(self._velocity)
        velocity[index] = (0.0, 0.0, 0.0)
        self._velocity = velocity
        stall = list(self._stall)
        stall[index] = False
        self._stall = stall
        self._sense_and_publish()

    # -- internals --------------------------------------------------------------------------
    def _tick_recorded(self, on_tick: Callable[[float, memoryview | None, bytes], None]
                       ) -> None:
        """Hand a recorder the step just made (:meth:`SimBackend.record_ticks`; a world of
        several kinds has no frame and is never asked)."""
        on_tick(self._clock.now(), None, b"")

    def _require_open(self) -> None:
        if self._state == "closed":
            raise DeviceError(f"simulated world {self.spec.name!r} is closed")

    def _zero_commands(self) -> None:
        cmd = self.commands
        for i in range(self._n):
            cmd.vx[i] = 0.0
            cmd.va[i] = 0.0
        for i in range(len(cmd.vy)):
            cmd.vy[i] = 0.0

    def _current_truth(self) -> F64:
        return self.frame.truth

    def _move(self) -> None:
        physics = self.physics
        assert physics is not None
        n = self._n
        if self._state == "active":
            cmd = self.commands
            if all(cmd.power):  # the usual case: the commands as they are, copied
                vx, va = cmd.vx[:], cmd.va[:]
            else:
                vx = [v if p else 0.0 for v, p in zip(cmd.vx, cmd.power, strict=True)]
                va = [w if p else 0.0 for w, p in zip(cmd.va, cmd.power, strict=True)]
        else:
            vx = va = [0.0] * n
        vy: list[float] | None = None
        if self._omni:
            on = self._state == "active"
            vy = [v if p and on else 0.0 for v, p in zip(self.commands.vy, self.commands.power,
                                                         strict=True)]
        before = self._truth_raw
        previous_vx, previous_va = self._applied
        physics.step(vx, va, [t for _, _, t in before], previous_va, vy)
        after = physics.poses()
        self._truth_raw = after
        self._applied = (vx, va)

        # One pass per robot: motion in the robot frame (what the encoders see), stall,
        # velocity and the wrapped pose. Plain floats: at a handful of robots numpy's per-call
        # cost would dominate; at hundreds this loop is still a small share of the tick.
        dt = self.spec.dt_s
        inv = 1.0 / dt
        slacks = self._slack
        lag = physics.lag_fraction
        keep = 1.0 - lag
        sin, cos, pi, tau = math.sin, math.cos, math.pi, 2.0 * math.pi
        motion: list[tuple[float, float, float]] = []
        velocity: list[tuple[float, float, float]] = []
        stall: list[bool] = []
        wrapped: list[float] = []  # flat x, y, yaw: numpy converts a flat list fastest
        for (x0, y0, t0), (x1, y1, t1), v, w, pv, pw, share in zip(
                before, after, vx, va, previous_vx, previous_va, slacks, strict=True):
            slack = share * dt
            r = t1 - t0
            mid = t0 + 0.5 * r
            c, s = cos(mid), sin(mid)
            dx, dy = x1 - x0, y1 - y0
            f = c * dx + s * dy
            lt = c * dy - s * dx
            motion.append((f, lt, r))
            velocity.append((f * inv, lt * inv, r * inv))
            stalled = False
            if v >= STALL_MIN_SPEED or v <= -STALL_MIN_SPEED:
                short = (lag * pv + keep * v) * dt - f       # shortfall, signed like v
                stalled = (short if v > 0 else -short) > slack * abs(v)
            if not stalled and (w >= STALL_MIN_TURN or w <= -STALL_MIN_TURN):
                short = (lag * pw + keep * w) * dt - r
                stalled = (short if w > 0 else -short) > slack * abs(w)
            stall.append(stalled)
            wrapped.extend((x1, y1, (t1 + pi) % tau - pi))
        self.odometry.update(motion)
        self._stall = stall
        self._velocity = velocity
        self._wrapped = wrapped

    def _sense_and_publish(self) -> None:
        # Recording: the kernel packs this tick's record; its motion block and head are
        # packed by recording_frame (the kernel's copy of the motion array is overwritten).
        motion = self._motion if self.sensing.recording else None
        truth = np.array(self._wrapped).reshape(-1, 3)
        # Positional: seq, time_s, truth, velocity, stall.
        frame = Frame(self.frame.seq + 1, self._clock.now(), truth, self._velocity, self._stall)
        # Writable while the sensors read it (the compiled kernels take writable arrays
        # without a copy), read-only before anyone else sees it.
        if self.spec.boxes and self.physics is not None:
            self.sensing.box_poses = self.physics.box_poses()
        self.sensing.sense(truth, frame, self.timing, motion)
        if self._bumpers and self.physics is not None:
            t0 = time.perf_counter()
            frame.bumpers = self.physics.bumpers_pressed(self._bumpers)
            self.timing["bumper"] += time.perf_counter() - t0
        elif self._kind_bumpers is not None and self.physics is not None:
            t0 = time.perf_counter()
            frame.bumpers = self.physics.bumpers_pressed_each(self._kind_bumpers)
            self.timing["bumper"] += time.perf_counter() - t0
        truth.setflags(write=False)
        self.frame = frame


class SimBackend(SimWorld):
    """A simulated world of one kind of robot that also hands a recorder each tick's readings
    as one packed frame (:class:`hal.frames.FrameSource`, the frame of
    :mod:`sim_backend.frame`)."""

    def __init__(self, spec: WorldSpec, *, seed: int | None = None) -> None:
        if spec.mixed:
            raise ValueError(f"world {spec.name!r} has robots of several kinds, which have no "
                             "packed frame: build it with SimWorld.from_spec")
        super().__init__(spec, seed=seed)

    # -- recording (hal.frames.FrameSource; the frame: sim_backend.frame) ------------------
    def recording_layout(self) -> dict[str, Any]:
        """What every recording frame's samples share: each robot's laser and camera, the
        frame layout (``version`` 3: packed frames, see :meth:`recording_frame`) and the
        fiducial items' shared uncertainty. From now on each tick packs its record."""
        lasers, cameras = [], []
        for robot in self._robots:
            lasers.append(robot.device("laser:0").scan_geometry())
            cameras.append(robot.device("blobfinder:0").image_size()
                           if robot.has("blobfinder:0") else None)
        self.sensing.recording = True
        return {"count": self._n, "laser": lasers, "blobfinder": cameras,
                "codec": "sim", "version": FRAME_VERSION, "fiducial_upose": _NO_UNCERTAINTY_ROW}

    def recording_frame(self) -> memoryview | None:
        """All robots' newest samples as one packed frame (:mod:`sim_backend.frame`): what
        each device's ``latest()`` returns this
        tick, for a fraction of the cost of wrapping them. A view of the sensing's
        :class:`~sim_backend.sensing.FrameRecord`, valid until the next step (copy it to keep
        it). None before the first frame. Its motion block is the world's as it stands: ask
        right after the step (a recorder does)."""
        f = self.frame
        if f.seq < 0:
            return None
        record = self.sensing.record
        if record is None or record.seq != f.seq:     # sensed before recording began
            record = self.sensing.pack_record(f, self._motion)
        # The head and the motion block (odometry x, y, yaw of every robot, then velocity
        # vx, vy, va, then stall) in one pack: it costs no call more than the head.
        from_iterable = chain.from_iterable
        self._head_motion.pack_into(
            record.view, 0, f.seq, f.time_s, f.scan_id, self._n, record.beams,
            record.blobs, record.items, *from_iterable(self.odometry.pose_tuples),
            *from_iterable(self._velocity), *self._stall)
        return record.view[:record.length]

    def journal_commands(self) -> None:
        """From now on keep every ``set_cmd_vel`` as given, for :meth:`take_commands` (what a
        recorder logs instead of wrapping each robot's ``set_cmd_vel``)."""
        if self.command_journal is None:
            self.command_journal = array("d")

    def record_ticks(self, on_tick: Callable[[float, memoryview | None, bytes], None] | None
                     ) -> None:
        """After every step from now on, call ``on_tick(t, frame, commands)`` with the step's
        time, its :meth:`recording_frame` and the velocity commands given before it
        (:meth:`take_command_bytes`): what a recorder does after each step, here without
        a wrapper around the step (a recorded step costs as few calls as it can; None: no
        more). Call :meth:`recording_layout` and :meth:`journal_commands` first."""
        self._on_tick = on_tick

    def take_command_bytes(self) -> bytes:
        """The velocity commands given since the last call, as the journal holds them:
        float64 quadruples robot index, vx, va, vy in native byte order (see
        :func:`hal.frames.journal_commands`); empty unless :meth:`journal_commands` was
        called."""
        journal = self.command_journal
        if not journal:
            return b""
        data = journal.tobytes()
        del journal[:]
        return data

    def take_commands(self) -> list[tuple[int, float, float, float]]:
        """The velocity commands given since the last call (robot index, vx, va, vy), in
        order; empty unless :meth:`journal_commands` was called."""
        return journal_commands(self.take_command_bytes())

    def _tick_recorded(self, on_tick: Callable[[float, memoryview | None, bytes], None]
                       ) -> None:
        on_tick(self._clock.now(), self.recording_frame(), self.take_command_bytes())
