"""The simulated robots' devices: thin views on the world's per-tick arrays.

The world computes everything for every robot in one vectorised pass per tick and publishes the
results in a :class:`Frame`: a fresh set of arrays each tick, never written afterwards. A device
holds its robot's index and wraps its row into a hal sample the first time ``latest()`` is
called in a tick, then returns that same object until the next tick — so a controller that does
not read a sensor pays nothing for its wrapping, and a sample, once handed out, never changes.
Every sample is stamped with the simulated time of the tick that produced it. Each tick's sample
is a new object; the immutable values inside it (a Pose2d, the tuple of blobs or fiducial items)
may be the very objects of an earlier sample when their numbers are bit for bit the same (a robot
standing still), which saves building them again.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
import structlog

from pshal.hal.geometry import Pose2d, Size2d, Velocity2d
from pshal.hal.interfaces.blobfinder import Blob, BlobfinderData
from pshal.hal.interfaces.bumper import BumperData, BumperDefinition, BumperGeometry
from pshal.hal.interfaces.fiducial import FiducialData, FiducialItem
from pshal.hal.interfaces.groundtruth import GroundTruthData
from pshal.hal.interfaces.laser import LaserData
from pshal.hal.interfaces.position2d import (
    Position2dData,
    Position2dGeometry,
    check_cmd_vel,
    check_motor_power,
    check_pose,
)
from pshal.hal.interfaces.power import PowerData
from pshal.hal.interfaces.sonar import SonarData, SonarGeometry
from pshal.hal.interfaces.spec import AlwaysConnected
from pshal.sim_backend.sensors._records import slot_builder
from pshal.sim_backend.worldfile import (
    BlobfinderConfig,
    BumperSegment,
    LaserConfig,
    PowerConfig,
    RobotModel,
    SonarConfig,
)

F64 = npt.NDArray[np.float64]

log = structlog.get_logger(__name__)


@dataclass(eq=False, slots=True)
class Frame:
    """What the world published after a tick (all robots). Arrays are replaced, not written,
    every tick; ``seq`` counts publications (configure publishes the first)."""

    seq: int = -1
    time_s: float = 0.0
    truth: F64 = field(default_factory=lambda: np.zeros((0, 3)))      # yaw wrapped
    velocity: list[tuple[float, float, float]] = field(default_factory=list)  # robot frame
    stall: list[bool] = field(default_factory=list)
    # Per-robot readings are read-only (N, B) arrays, or, in a world of several kinds of
    # robot (sim_backend.sensing_kinds), lists of one read-only row per robot (None: the
    # robot has no such sensor); either way row i is robot i's.
    laser_ranges: npt.NDArray[np.float32] | None = None               # (N, B)
    laser_intensity: npt.NDArray[np.uint8] | None = None              # (N, B)
    scan_id: int = 0
    blobs: list[tuple[Blob, ...]] | None = None                       # per robot
    fiducials: list[tuple[FiducialItem, ...]] | None = None           # per robot
    sonar_ranges: npt.NDArray[np.float32] | None = None               # (N, T)
    extra_lasers: list[list[Any]] | None = None
    """laser:k (k ≥ 1) as ``extra_lasers[k-1][i]`` = robot i's (ranges, intensity), or None
    for a robot without it (sim_backend.sensing_kinds)."""
    bumpers: list[tuple[bool, ...]] | None = None                     # per robot


@dataclass(eq=False)
class Commands:
    """Commanded velocities and motor power, one entry per robot (plain lists: a command
    costs a list store, the world converts once per tick)."""

    vx: list[float]
    va: list[float]
    power: list[bool]
    vy: list[float] = field(default_factory=list)
    """Sideways speeds (m/s) of omni robots (0 for the others); empty in a world without
    omni robots."""


_pose = slot_builder(Pose2d)
_velocity = slot_builder(Velocity2d)
_position_data = slot_builder(Position2dData)
_groundtruth_data = slot_builder(GroundTruthData)
_blobfinder_data = slot_builder(BlobfinderData)
_fiducial_data = slot_builder(FiducialData)
_laser_data_unchecked = slot_builder(LaserData, skip_post_init=True)


def trusted_laser_data(timestamp: float, min_angle: float, max_angle: float,
                       resolution: float, max_range: float, ranges: npt.NDArray[np.float32],
                       intensity: npt.NDArray[np.uint8], scan_id: int) -> LaserData:
    """A :class:`LaserData` around arrays that are already read-only float32/uint8 rows of
    one tick's arrays, which nothing ever writes: the same sample ``LaserData(...)`` would
    build, without its defensive copy of both arrays (the larger part of its cost). Any other
    arrays go through ``LaserData`` itself."""
    if (ranges.dtype != np.float32 or intensity.dtype != np.uint8 or ranges.flags.writeable
            or intensity.flags.writeable or intensity.size not in (0, ranges.size)):
        return LaserData(timestamp, min_angle, max_angle, resolution, max_range, ranges,
                         intensity, scan_id)
    return _laser_data_unchecked(timestamp, min_angle, max_angle, resolution, max_range,
                                 ranges, intensity, scan_id)


class _SimSampled(AlwaysConnected):
    """What every simulated device shares (hal's :class:`AlwaysConnected`): always connected
    (a simulated device never drops out), and the age of the latest sample on the simulated
    clock (``None`` before the first)."""

    _world: Any

    def _producer_now(self) -> float:
        return float(self._world.clock.now())


class SimPosition2d(_SimSampled):
    """``position2d:0``: odometric pose, achieved velocity and stall; velocity commands.

    Motors are on from the start (the position2d interface's default); after
    ``set_motor_power(False)`` the robot ignores velocities, and the first non-zero one
    commanded in that powered-off period logs a warning."""

    address = "position2d:0"

    def __init__(self, world: Any, index: int, name: str, model: RobotModel) -> None:
        self._world = world
        self._i = index
        self._name = name
        self._where = f"robot {name!r} {self.address}"
        self._model = model
        self._omni = model.drive == "omni"
        self._seq = -2
        self._sample: Position2dData | None = None
        self._pose_values: tuple[float, float, float] | None = None
        self._pose = Pose2d()
        #: motors turned off and no warning yet about a velocity sent to them
        self._warn_unpowered = False
        self._geometry = Position2dGeometry(Pose2d(model.origin_x, 0.0, 0.0),
                                            Size2d(model.length, model.width))

    def latest(self) -> Position2dData | None:
        frame: Frame = self._world.frame
        if self._seq != frame.seq:
            if frame.seq < 0:
                return None
            i = self._i
            xyz = self._world.odometry.pose_of(i)
            # A robot standing still keeps its odometric pose: the last Pose2d is reused when
            # the numbers are the same (none zero, so equal means bit for bit).
            if xyz != self._pose_values or 0.0 in xyz:
                self._pose_values = xyz
                self._pose = _pose(*xyz)
            self._sample = _position_data(frame.time_s, self._pose, _velocity(*frame.velocity[i]),
                                          frame.stall[i])
            self._seq = frame.seq
        return self._sample

    def set_cmd_vel(self, vx: float, va: float, vy: float = 0.0) -> None:
        vx, va, vy = check_cmd_vel(vx, va, vy, where=self._where)
        m = self._model
        world = self._world
        cmd: Commands = world.commands
        speed, turn = m.max_speed, m.max_turn
        cmd.vx[self._i] = float(-speed if vx < -speed else speed if vx > speed else vx)
        cmd.va[self._i] = float(-turn if va < -turn else turn if va > turn else va)
        if self._omni:
            side = m.max_speed_y
            cmd.vy[self._i] = float(-side if vy < -side else side if vy > side else vy)
        journal = world.command_journal
        if journal is not None:    # a recorder takes the commands as they were given
            journal.extend((self._i, vx, va, vy))
        if self._warn_unpowered and (vx or va):
            self._warn_unpowered = False
            log.warning("velocity commanded while the motors are off; the robot will not "
                        "move until set_motor_power(True)", robot=self._name,
                        address=self.address, vx=float(vx), va=float(va))

    def set_motor_power(self, on: bool) -> None:
        on = check_motor_power(on, where=self._where)
        power = self._world.commands.power
        if not on and power[self._i]:      # a powered-off period begins
            self._warn_unpowered = True
        elif on:
            self._warn_unpowered = False
        power[self._i] = bool(on)

    def set_odometry(self, pose: Pose2d) -> None:
        pose = check_pose(pose, where=self._where)
        self._world.odometry.set(self._i, pose.x, pose.y, pose.yaw)
        self._seq = -2  # the next latest() shows the new pose

    def reset_odometry(self) -> None:
        """``PLAYER_POSITION2D_REQ_RESET_ODOM``: the odometric pose becomes (0, 0, 0)."""
        self.set_odometry(Pose2d(0.0, 0.0, 0.0))

    def geometry(self) -> Position2dGeometry:
        return self._geometry


class SimGroundTruth(_SimSampled):
    """``groundtruth:0``: the true pose (simulation only; for tagging comms, never to
    navigate)."""

    address = "groundtruth:0"

    def __init__(self, world: Any, index: int) -> None:
        self._world = world
        self._i = index
        self._seq = -2
        self._sample: GroundTruthData | None = None

    def latest(self) -> GroundTruthData | None:
        frame: Frame = self._world.frame
        if self._seq != frame.seq:
            if frame.seq < 0:
                return None
            x, y, yaw = frame.truth[self._i].tolist()
            self._sample = _groundtruth_data(frame.time_s, _pose(x, y, yaw))
            self._seq = frame.seq
        return self._sample


class SimLaser(_SimSampled):
    """``laser:0``: a SICK LMS200-like scan every tick."""

    address = "laser:0"

    def __init__(self, world: Any, index: int, config: LaserConfig) -> None:
        self._world = world
        self._i = index
        self._seq = -2
        self._sample: LaserData | None = None
        self._min = -config.fov / 2.0
        self._max = config.fov / 2.0
        self._res = config.fov / (config.samples - 1) if config.samples > 1 else 0.0
        self._range = config.range_max
        self._pose = Pose2d(*config.pose)

    def latest(self) -> LaserData | None:
        frame: Frame = self._world.frame
        if self._seq != frame.seq:
            ranges, intensity = frame.laser_ranges, frame.laser_intensity
            if frame.seq < 0 or ranges is None or intensity is None:
                return None
            i = self._i
            # The world's scans are read-only float32 / uint8 (N, B) arrays, never written
            # (Frame's contract): trusted_laser_data's checks would always pass.
            self._sample = _laser_data_unchecked(frame.time_s, self._min, self._max, self._res,
                                                 self._range, ranges[i], intensity[i],
                                                 frame.scan_id)
            self._seq = frame.seq
        return self._sample

    def pose(self) -> Pose2d:
        return self._pose

    def scan_geometry(self) -> tuple[float, float, float, float]:
        """(min_angle, max_angle, resolution, max_range) of every scan (rad, rad, rad, m)."""
        return (self._min, self._max, self._res, self._range)


class SimExtraLaser(SimLaser):
    """``laser:k`` for k ≥ 1: a robot's further lasers, each its own pose and configuration
    (worlds of several kinds, :mod:`.sensing_kinds`)."""

    def __init__(self, world: Any, index: int, config: LaserConfig, slot: int) -> None:
        super().__init__(world, index, config)
        self.address = f"laser:{slot}"
        self._slot = slot - 1

    def latest(self) -> LaserData | None:
        frame: Frame = self._world.frame
        if self._seq != frame.seq:
            extra = frame.extra_lasers
            if frame.seq < 0 or extra is None:
                return None
            ranges, intensity = extra[self._slot][self._i]
            self._sample = _laser_data_unchecked(frame.time_s, self._min, self._max, self._res,
                                                 self._range, ranges, intensity, frame.scan_id)
            self._seq = frame.seq
        return self._sample


class SimBlobfinder(_SimSampled):
    """``blobfinder:0``: colour blobs of other robots' markings."""

    address = "blobfinder:0"

    def __init__(self, world: Any, index: int, config: BlobfinderConfig) -> None:
        self._world = world
        self._i = index
        self._seq = -2
        self._sample: BlobfinderData | None = None
        self._w = config.image_width
        self._h = config.image_height

    def image_size(self) -> tuple[int, int]:
        """(width, height) of the image, pixels."""
        return (self._w, self._h)

    def latest(self) -> BlobfinderData | None:
        frame: Frame = self._world.frame
        if self._seq != frame.seq:
            if frame.seq < 0 or frame.blobs is None:
                return None
            self._sample = _blobfinder_data(frame.time_s, self._w, self._h,
                                            frame.blobs[self._i])
            self._seq = frame.seq
        return self._sample


class SimFiducial(_SimSampled):
    """``fiducial:0``: beacons in view, in the sensor frame."""

    address = "fiducial:0"

    def __init__(self, world: Any, index: int) -> None:
        self._world = world
        self._i = index
        self._seq = -2
        self._sample: FiducialData | None = None

    def latest(self) -> FiducialData | None:
        frame: Frame = self._world.frame
        if self._seq != frame.seq:
            if frame.seq < 0 or frame.fiducials is None:
                return None
            self._sample = _fiducial_data(frame.time_s, frame.fiducials[self._i])
            self._seq = frame.seq
        return self._sample


_sonar_data = slot_builder(SonarData, skip_post_init=True)
_bumper_data = slot_builder(BumperData)
_power_data = slot_builder(PowerData)


class SimSonar(_SimSampled):
    """``sonar:0``: the ring's ranges every tick (:mod:`.sensors.sonar`)."""

    address = "sonar:0"

    def __init__(self, world: Any, index: int, config: SonarConfig) -> None:
        self._world = world
        self._i = index
        self._seq = -2
        self._sample: SonarData | None = None
        self._geometry = SonarGeometry(tuple(Pose2d(*p) for p in config.poses))

    def latest(self) -> SonarData | None:
        frame: Frame = self._world.frame
        if self._seq != frame.seq:
            ranges = frame.sonar_ranges
            if frame.seq < 0 or ranges is None:
                return None
            # A row of the world's read-only float32 (N, T) array, never written (Frame).
            self._sample = _sonar_data(frame.time_s, ranges[self._i])
            self._seq = frame.seq
        return self._sample

    def geometry(self) -> SonarGeometry:
        return self._geometry


class SimBumper(_SimSampled):
    """``bumper:0``: which bumpers a contact presses, every tick (:mod:`.physics`)."""

    address = "bumper:0"

    def __init__(self, world: Any, index: int, bumpers: tuple[BumperSegment, ...]) -> None:
        self._world = world
        self._i = index
        self._seq = -2
        self._sample: BumperData | None = None
        self._geometry = BumperGeometry(tuple(
            BumperDefinition(Pose2d(b.x, b.y, b.yaw), b.length) for b in bumpers))

    def latest(self) -> BumperData | None:
        frame: Frame = self._world.frame
        if self._seq != frame.seq:
            if frame.seq < 0 or frame.bumpers is None:
                return None
            self._sample = _bumper_data(frame.time_s, frame.bumpers[self._i])
            self._seq = frame.seq
        return self._sample

    def geometry(self) -> BumperGeometry:
        return self._geometry


class SimPower(_SimSampled):
    """``power:0``: the battery's volts, ``volts − discharge · t / 3600`` at simulated time
    ``t`` (s), never below 0; never charging; no charge percentage (P2OS reports none)."""

    address = "power:0"

    def __init__(self, world: Any, index: int, config: PowerConfig) -> None:
        self._world = world
        self._i = index
        self._seq = -2
        self._sample: PowerData | None = None
        self._volts = config.volts
        self._per_s = config.discharge / 3600.0

    def volts_at(self, t: float) -> float:
        """The battery's voltage (V) at simulated time ``t`` (s)."""
        return max(0.0, self._volts - self._per_s * t)

    def latest(self) -> PowerData | None:
        frame: Frame = self._world.frame
        if self._seq != frame.seq:
            if frame.seq < 0:
                return None
            self._sample = _power_data(frame.time_s, self.volts_at(frame.time_s), None, False)
            self._seq = frame.seq
        return self._sample


__all__ = [
    "Commands",
    "Frame",
    "SimBlobfinder",
    "SimBumper",
    "SimExtraLaser",
    "SimFiducial",
    "SimGroundTruth",
    "SimLaser",
    "SimPosition2d",
    "SimPower",
    "SimSonar",
    "trusted_laser_data",
]
