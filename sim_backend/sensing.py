"""Glue between the world and the sensor kernels (:mod:`sim_backend.sensors`).

Once per tick, for every robot at once: build the scene (static walls and beacons, built once,
plus every robot's box at its new pose), then run the laser, blobfinder and fiducial kernels,
and store their results in the tick's :class:`~sim_backend.devices.Frame`. The time of each part
is added to the world's ``timing``.

Laser noise is drawn here, not in the kernel, so that each robot has its own stream (the
kernel takes one generator for all robots): standard normals are drawn per robot in blocks of
ticks, and applied to beams that hit, clipped to [0, range_max] — the kernel's own rule.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from sim_backend.devices import Frame
from sim_backend.sensors.blobfinder import BlobfinderSpec, blobfinder_scans
from sim_backend.sensors.fiducial import FiducialSpec, fiducial_scans
from sim_backend.sensors.laser import LaserSpec, laser_scans
from sim_backend.sensors.scene import (
    StaticGeometry,
    box_segments,
    build_scene,
)
from sim_backend.worldfile import WorldSpec

F64 = npt.NDArray[np.float64]

#: Laser normals drawn per refill, all robots together (at most 64 ticks' worth).
_NOISE_VALUES = 1 << 20


def static_geometry_of(spec: WorldSpec) -> StaticGeometry:
    """Walls (reflect 0, unmarked) and one square per beacon with its own size and reflect,
    beacon index = position in ``spec.beacons``."""
    walls = spec.wall_segments()
    a = [walls[:, :2]]
    b = [walls[:, 2:]]
    reflect = [np.zeros(len(walls), np.uint8)]
    beacon = [np.full(len(walls), -1, np.int32)]
    for k, bc in enumerate(spec.beacons):
        ba, bb = box_segments(bc.x, bc.y, 0.0, bc.size, bc.size)
        a.append(ba)
        b.append(bb)
        reflect.append(np.full(4, bc.reflect, np.uint8))
        beacon.append(np.full(4, k, np.int32))
    total = sum(len(x) for x in a)
    return StaticGeometry(np.concatenate(a), np.concatenate(b), np.full(total, -1, np.int32),
                          np.zeros(total, np.uint32), np.concatenate(reflect),
                          np.concatenate(beacon))


class Sensing:
    """Every sensor of every robot, one vectorised pass per kernel."""

    def __init__(self, spec: WorldSpec, laser_rngs: Sequence[np.random.Generator]) -> None:
        self.spec = spec
        m = spec.model
        self.n = len(spec.robots)
        self.static = static_geometry_of(spec)
        self.side_colors = tuple(0 if c is None else c for c in (
            m.color_front, m.color_left, m.color_rear, m.color_right))
        lc = spec.laser
        self.laser_spec = LaserSpec(
            min_angle=-lc.fov / 2.0, max_angle=lc.fov / 2.0, samples=lc.samples,
            max_range=lc.range_max, pose_x=lc.pose[0], pose_y=lc.pose[1],
            pose_yaw=lc.pose[2], range_noise_sd=0.0)
        bc = spec.blobfinder
        channels = bc.colors
        if channels is None:
            markings = (m.color_left, m.color_right, m.color_rear, m.color_front)
            channels = tuple(dict.fromkeys(c for c in markings if c))
        self.blob_spec = BlobfinderSpec(
            width=bc.image_width, height=bc.image_height, fov=bc.fov, range=bc.range_max,
            pan=bc.pan, channels=channels)
        fc = spec.fiducial
        self.fiducial_spec = FiducialSpec(range_min=fc.range_min, range_max=fc.range_max,
                                          range_max_id=fc.range_max_id, fov=fc.fov)
        self.beacon_xy = np.array([(b.x, b.y) for b in spec.beacons],
                                  dtype=np.float64).reshape(-1, 2)
        self.beacon_ids = np.array([b.id for b in spec.beacons], dtype=np.int64)
        self.exclude = np.arange(self.n, dtype=np.int64)
        self._laser_rngs = list(laser_rngs)
        self._noise: npt.NDArray[np.float32] = np.empty((0, self.n, lc.samples), np.float32)
        self._k = 0
        self.scan_id = 0

    def _laser_noise(self) -> npt.NDArray[np.float32]:
        if self._k >= self._noise.shape[0]:
            samples, sd = self.spec.laser.samples, self.spec.laser.range_noise
            ticks = max(1, min(64, _NOISE_VALUES // max(self.n * samples, 1)))
            self._noise = np.stack(
                [(g.standard_normal((ticks, samples)) * sd).astype(np.float32)
                 for g in self._laser_rngs], axis=1)
            self._k = 0
        z = self._noise[self._k]
        self._k += 1
        return z

    def sense(self, truth: F64, frame: Frame, timing: dict[str, float]) -> None:
        """Compute every sensor at ``truth`` (N, 3) and store the results in ``frame``."""
        perf = time.perf_counter
        m = self.spec.model
        t0 = perf()
        scene = build_scene(self.static, truth, m.length, m.width, self.side_colors,  # type: ignore[arg-type]
                            m.origin_x)
        t1 = perf()
        ranges, intensity = laser_scans(scene, truth, self.laser_spec, self.exclude)
        lc = self.spec.laser
        if lc.range_noise > 0:
            hit = ranges < lc.range_max
            ranges = np.where(hit, np.clip(ranges + self._laser_noise(), 0.0, lc.range_max),
                              ranges).astype(np.float32)
        ranges.setflags(write=False)
        intensity.setflags(write=False)
        self.scan_id += 1
        frame.laser_ranges = ranges
        frame.laser_intensity = intensity
        frame.scan_id = self.scan_id
        t2 = perf()
        frame.blobs = blobfinder_scans(scene, truth, self.blob_spec, self.exclude)
        t3 = perf()
        frame.fiducials = fiducial_scans(scene, truth, self.fiducial_spec, self.exclude,
                                         self.beacon_xy, self.beacon_ids)
        t4 = perf()
        timing["scene"] += t1 - t0
        timing["laser"] += t2 - t1
        timing["blobfinder"] += t3 - t2
        timing["fiducial"] += t4 - t3
