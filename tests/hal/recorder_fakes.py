"""A tiny deterministic stepped world with every HAL device, and a controller that uses all of
them: enough to record, replay and compare without the simulator."""

from __future__ import annotations

import math
import struct
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from pshal.hal.clock import SimClock
from pshal.hal.errors import CommandError
from pshal.hal.frames import Frame
from pshal.hal.geometry import Pose2d, Pose3d, Size2d, Velocity2d
from pshal.hal.interfaces import (
    Blob,
    BlobfinderData,
    CommsMessage,
    FiducialData,
    FiducialItem,
    GroundTruthData,
    LaserData,
    Position2dData,
    Position2dGeometry,
)
from pshal.hal.logschema import ENCODERS
from pshal.hal.robot import Robot

BEAMS = 361


@dataclass
class _State:
    pose: Pose2d
    vx: float = 0.0
    va: float = 0.0
    power: bool = True


class FakePosition2d:
    def __init__(self, world: FakeWorld, i: int) -> None:
        self.address = "position2d:0"
        self.world, self.i = world, i

    def latest(self) -> Position2dData | None:
        return self.world.pos_samples[self.i]

    def set_cmd_vel(self, vx: float, va: float, vy: float = 0.0) -> None:
        if not (math.isfinite(vx) and math.isfinite(va) and math.isfinite(vy)):
            raise CommandError(f"robot {self.i}: non-finite velocity")
        s = self.world.states[self.i]
        s.vx, s.va = max(-0.5, min(0.5, vx)), max(-1.0, min(1.0, va))

    def set_motor_power(self, on: bool) -> None:
        self.world.states[self.i].power = bool(on)

    def set_odometry(self, pose: Pose2d) -> None:
        self.world.states[self.i].pose = pose

    def geometry(self) -> Position2dGeometry:
        return Position2dGeometry(Pose2d(), Size2d(0.44, 0.38))


class FakeLaser:
    def __init__(self, world: FakeWorld, i: int) -> None:
        self.address = "laser:0"
        self.world, self.i = world, i

    def latest(self) -> LaserData | None:
        return self.world.laser_samples[self.i]

    def pose(self) -> Pose2d:
        return Pose2d(0.16, 0.0, 0.0)


class _Latest:
    def __init__(self, world: FakeWorld, i: int, address: str, table: str) -> None:
        self.address = address
        self.world, self.i, self.table = world, i, table

    def latest(self) -> Any:
        return getattr(self.world, self.table)[self.i]


class FakeComms:
    def __init__(self, world: FakeWorld, i: int) -> None:
        self.address = "comms:0"
        self.world, self.i = world, i
        self.inbox: list[CommsMessage] = []
        self._dropped = 0

    @property
    def robot_id(self) -> int:
        return self.i

    @property
    def dropped(self) -> int:
        return self._dropped

    def send(self, payload: bytes) -> None:
        self.world.outbox.append((self.i, bytes(payload)))

    def receive(self) -> tuple[CommsMessage, ...]:
        out, self.inbox = tuple(self.inbox), []
        return out


class FakeWorld:
    """``n`` robots on a plane; a laser that sees a circle of radius 5 m around the origin."""

    def __init__(self, n: int = 2, seed: int = 0, beams: int = BEAMS) -> None:
        self.n, self.beams = n, beams
        self._clock = SimClock(0.1)
        self.rng = np.random.default_rng(seed)
        self.states = [_State(Pose2d(0.5 * i, 0.3 * i, 0.1 * i)) for i in range(n)]
        self.pos_samples: list[Position2dData | None] = [None] * n
        self.laser_samples: list[LaserData | None] = [None] * n
        self.blob_samples: list[BlobfinderData | None] = [None] * n
        self.fid_samples: list[FiducialData | None] = [None] * n
        self.truth_samples: list[GroundTruthData | None] = [None] * n
        self.outbox: list[tuple[int, bytes]] = []
        self.comms = [FakeComms(self, i) for i in range(n)]
        self._robots = [Robot(f"r{i}", i, {
            "position2d:0": FakePosition2d(self, i),
            "laser:0": FakeLaser(self, i),
            "blobfinder:0": _Latest(self, i, "blobfinder:0", "blob_samples"),
            "fiducial:0": _Latest(self, i, "fiducial:0", "fid_samples"),
            "groundtruth:0": _Latest(self, i, "groundtruth:0", "truth_samples"),
            "comms:0": self.comms[i],
        }) for i in range(n)]
        self.arena_size = (10.0, 8.0)
        self.beacons = [_Beacon(7, 2.0, 1.0)]
        self.scan_id = 0
        self.steps = 0

    # Backend protocol
    @property
    def robots(self) -> list[Robot]:
        return self._robots

    @property
    def clock(self) -> SimClock:
        return self._clock

    @property
    def dt_s(self) -> float:
        return self._clock.dt_s

    def configure(self) -> None:
        self._sense()

    def activate(self) -> None:
        pass

    def deactivate(self) -> None:
        for s in self.states:
            s.vx = s.va = 0.0

    def close(self) -> None:
        pass

    def check(self) -> None:
        pass

    def step(self) -> None:
        self.steps += 1
        dt = self.dt_s
        for s in self.states:
            if s.power:
                yaw = s.pose.yaw + s.va * dt
                s.pose = Pose2d(s.pose.x + s.vx * dt * math.cos(yaw),
                                s.pose.y + s.vx * dt * math.sin(yaw), yaw)
        self._clock.tick()
        t = self._clock.now()
        for sender, payload in self.outbox:
            for c in self.comms:
                if c.i != sender:
                    c.inbox.append(CommsMessage(t, sender, self.states[sender].pose, payload))
        self.outbox = []
        self._sense()

    def _sense(self) -> None:
        t = self._clock.now()
        self.scan_id += 1
        bearings = np.linspace(-math.pi / 2, math.pi / 2, self.beams)
        for i, s in enumerate(self.states):
            p = s.pose
            self.truth_samples[i] = GroundTruthData(t, p)
            self.pos_samples[i] = Position2dData(t, Pose2d(p.x * 1.01, p.y, p.yaw),
                                                 Velocity2d(s.vx, 0.0, s.va), False)
            # distance to the circle r=5 along each beam, plus seeded noise
            a = p.yaw + bearings
            proj = p.x * np.cos(a) + p.y * np.sin(a)
            ranges = -proj + np.sqrt(proj**2 + 25.0 - (p.x**2 + p.y**2))
            ranges = ranges + self.rng.normal(0.0, 0.01, self.beams)
            intensity = (np.arange(self.beams) % 50 == 0).astype(np.uint8)
            self.laser_samples[i] = LaserData(t, -math.pi / 2, math.pi / 2,
                                              math.pi / (self.beams - 1), 8.0,
                                              ranges.astype(np.float32), intensity, self.scan_id)
            self.blob_samples[i] = BlobfinderData(t, 80, 60, (
                Blob(1, 0xFF0000, 40 + i, 30 + i, 20, 25, 35, 15, 25, 0.0),))
            self.fid_samples[i] = FiducialData(t, (
                FiducialItem.from_polar(7, 2.0 + 0.1 * math.sin(t), 0.3),
                FiducialItem(-1, Pose3d(1.0, -0.5, 0.0, 0.0, 0.0, 0.2)),))


@dataclass(frozen=True)
class _Beacon:
    id: int
    x: float
    y: float
    size: float = 0.1


class FakeWanderer:
    """Uses every device and its rng: the commands depend bit for bit on what it read."""

    def __init__(self, robot: Robot, rng: np.random.Generator, options: Mapping[str, Any]
                 ) -> None:
        self.robot, self.rng = robot, rng
        self.heard = 0
        self.decision_sink: Any = None

    def step(self, now: float) -> None:
        r = self.robot
        scan = r.laser().latest()
        pos = r.position2d().latest()
        fid = r.fiducial().latest()
        blobs = r.blobfinder().latest()
        assert scan is not None and pos is not None and fid is not None and blobs is not None
        inbox = r.comms().receive()
        self.heard += len(inbox)
        front = float(scan.ranges[scan.ranges.size // 2])
        va = (float(self.rng.normal(0.0, 0.3)) + 0.01 * len(inbox) + 1e-3 * fid.items[0].range
              + 1e-6 * now)
        vx = min(0.4, 0.1 * front) + 1e-4 * pos.pose.x + 1e-5 * blobs.blobs[0].area
        r.position2d().set_cmd_vel(vx, va)
        if round(now * 10) % 5 == 0:
            r.comms().send(f"{r.name}@{now:.1f}:{front:.6f}".encode())
        if self.decision_sink is not None:
            self.decision_sink.decision(r.name, now, behaviour="wander", front=front,
                                        q=np.array([va, vx]))


def make_fake_wanderer(robot: Robot, rng: np.random.Generator, options: Mapping[str, Any]
                       ) -> FakeWanderer:
    return FakeWanderer(robot, rng, options)


# -- recording frames, written from the packed layout's facts -------------------------------

def pack_frame(frame: Frame) -> bytes:
    """``frame`` as the simulator packs it (:mod:`sim_backend.frame`: the head "=qdqiiii",
    then motion, truth, ranges, intensity padded to 8, blob rows and ranges, fiducial rows
    and x, y): fiducial items keep only their x, y (the codec gives the layout's upose)."""
    n = len(frame.velocity)
    odometry = frame.odometry or [(0.0, 0.0, 0.0)] * n
    truth = frame.truth or [(0.0, 0.0, 0.0)] * n
    motion = [v for row in odometry for v in row] + [v for row in frame.velocity for v in row]
    motion += [float(s) for s in frame.stall]
    intensity = bytes(frame.intensity or b"")
    blobs = [(r, *row) for r, rows in enumerate(frame.blobs or []) for row in rows]
    items = [(r, item[0], item[1][0], item[1][1])
             for r, rows in enumerate(frame.fiducials or []) for item in rows]
    k = -1 if frame.blobs is None else len(blobs)
    beams = -1 if frame.ranges is None else frame.beams
    return b"".join((
        struct.pack("=qdqiiii", frame.seq, frame.t, frame.scan_id, n, beams, k,
                    -1 if frame.fiducials is None else len(items)),
        struct.pack(f"={len(motion)}d", *motion),
        struct.pack(f"={3 * n}d", *(v for row in truth for v in row)),
        bytes(frame.ranges or b""), intensity, bytes(-len(intensity) % 8),
        b"".join(struct.pack("=10q", *row[:10]) for row in blobs),
        b"".join(struct.pack("=d", row[10]) for row in blobs),
        b"".join(struct.pack("=2q", r, fid) for r, fid, _, _ in items),
        b"".join(struct.pack("=2d", x, y) for _, _, x, y in items)))


def frame_payloads(layout: Mapping[str, Any], frame: Frame
                   ) -> list[tuple[int, str, float, bytes]]:
    """The exact sample channels' messages of ``frame``: (robot index, interface, sample time,
    payload), each built as the interface's own codec encodes the sample a device would hand
    out (the reference the writer's frame sink must match)."""
    t = frame.t
    out: list[tuple[int, str, float, bytes]] = []
    for i, (x, y, yaw) in enumerate(frame.truth or []):
        out.append((i, "groundtruth", t, ENCODERS["groundtruth"](
            GroundTruthData(t, Pose2d(x, y, yaw)))))
    if frame.odometry is not None:
        for i, ((x, y, yaw), (vx, vy, va), stall) in enumerate(
                zip(frame.odometry, frame.velocity, frame.stall, strict=True)):
            out.append((i, "position2d", t, ENCODERS["position2d"](Position2dData(
                t, Pose2d(x, y, yaw), Velocity2d(vx, vy, va), bool(stall)))))
    beams = frame.beams
    if frame.ranges is not None and frame.intensity is not None and layout.get("laser"):
        ranges = np.frombuffer(frame.ranges, "<f4").reshape(-1, beams)
        intensity = np.frombuffer(frame.intensity, "u1").reshape(-1, beams)
        for i, config in enumerate(layout["laser"]):
            if config is not None:
                lo, hi, res, max_range = config
                out.append((i, "laser", t, ENCODERS["laser"](LaserData(
                    t, lo, hi, res, max_range, ranges[i], intensity[i], frame.scan_id))))
    if frame.blobs is not None and layout.get("blobfinder"):
        for i, config in enumerate(layout["blobfinder"]):
            if config is not None:
                blobs = tuple(Blob(*row) for row in frame.blobs[i])
                out.append((i, "blobfinder", t, ENCODERS["blobfinder"](
                    BlobfinderData(t, config[0], config[1], blobs))))
    for i, items in enumerate(frame.fiducials or []):
        out.append((i, "fiducial", t, ENCODERS["fiducial"](FiducialData(t, tuple(
            FiducialItem(fid, Pose3d(*pose), Pose3d(*upose)) for fid, pose, upose in items)))))
    return out
