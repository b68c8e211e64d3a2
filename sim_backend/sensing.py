"""Glue between the world and the sensor kernels (:mod:`sim_backend.sensors`).

Once per tick, for every robot at once: build the scene (static walls and beacons, built once,
plus every robot's box at its new pose), then run the laser, blobfinder and fiducial kernels,
and store their results in the tick's :class:`~sim_backend.devices.Frame`. The time of each part
is added to the world's ``timing``.

Laser noise is drawn here, not in the kernel, so that each robot has its own stream (the
kernel takes one generator for all robots): standard normals are drawn per robot in blocks of
ticks, and applied to beams that hit, clipped to [0, range_max] — the kernel's own rule.

**Two paths, the same readings.** With the compiled kernels (numba), a tick's sensing is one
compiled call (:func:`~sim_backend.sensors._compiled.sense_tick`, which runs ``robot_boxes``,
``laser_tick``, ``blob_tick`` and ``fiducial_tick``) on buffers allocated once: the static part
of the scene is copied once and only the robots' sides are rewritten, and the per-call checks,
conversions and small numpy operations of the public functions are skipped (the world's arrays
are known to be right). Its time is shared out to the scene, laser, blobfinder and fiducial
sections in proportion to the CPU cycles each took inside the call. Those wrappers do the
public functions' floating-point operations in the same order, so the readings are bit for bit
those of :func:`build_scene` + :func:`laser_scans` + :func:`blobfinder_scans` +
:func:`fiducial_scans` with ``kernel="numba"`` (tests/sim_backend/test_sensing.py).

The blob and fiducial kernels also tell which robots' readings changed since the last tick
(comparing the numbers bit for bit); the others keep last tick's tuples of Blob / FiducialItem
objects, which are equal and immutable, instead of new ones.

Without numba (or with the numpy kernel chosen), a tick calls those public functions, as it
always has.

**Sonar** (only for a robot type that has one): after the other sensors, every transducer's
cone of rays is cast into the same scene through :func:`~sim_backend.sensors.sonar.sonar_scans`
(on the compiled path, the scene the compiled call just wrote into its buffers), its time
added to the ``sonar`` section. A world without sonar never casts them.

**Packed records for recording.** Once ``recording`` is set (the world sets it when a recorder
asks for its recording layout), every tick also copies all robots' truth, laser readings, blobs
and fiducial items into one preallocated :class:`FrameRecord` (:mod:`sim_backend.frame`): on
the compiled path the rows as the kernel wrote them in its buffers, on the numpy path built
from the tuples (slower, the same bytes; see :func:`rows_of`). The world adds the motion block
and hands the record to the recorder, which copies it into the writer process's ring as it is.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from pshal.hal.geometry import Pose3d
from pshal.hal.interfaces.blobfinder import Blob
from pshal.hal.interfaces.fiducial import FiducialItem
from pshal.sim_backend.devices import Frame
from pshal.sim_backend.frame import packed_offsets
from pshal.sim_backend.sensors import _compiled, raycast
from pshal.sim_backend.sensors._records import slot_builder
from pshal.sim_backend.sensors.blobfinder import BlobfinderSpec, blobfinder_scans
from pshal.sim_backend.sensors.fiducial import (
    _NO_UNCERTAINTY,
    LOS_TOLERANCE_M,
    FiducialSpec,
    fiducial_scans,
)
from pshal.sim_backend.sensors.laser import LaserSpec, laser_scans, sensor_poses
from pshal.sim_backend.sensors.scene import (
    Scene,
    StaticGeometry,
    _tags,
    box_segments,
    build_scene,
)
from pshal.sim_backend.sensors.sonar import SonarSpec, nearest_echo, sonar_rays, sonar_scans
from pshal.sim_backend.worldfile import WorldSpec

F64 = npt.NDArray[np.float64]

#: Laser normals drawn per refill, all robots together (at most 64 ticks' worth).
_NOISE_VALUES = 1 << 20

_blob = slot_builder(Blob)
_item = slot_builder(FiducialItem)
_pose3 = slot_builder(Pose3d)


def rows_of(blobs: Sequence[Sequence[Blob]], fiducials: Sequence[Sequence[FiducialItem]]
            ) -> tuple[bytes, bytes, bytes, bytes]:
    """The raw rows of a :class:`FrameRecord` (blob rows, blob ranges, fiducial rows,
    fiducial x, y) for these per-robot blobs and items: the bytes the compiled kernel writes
    for the same readings. The items must be the simulator's (pose z,
    roll, pitch, yaw 0; the shared zero uncertainty)."""
    blob_rows = [(r, b.id, b.color, b.area, b.x, b.y, b.left, b.right, b.top, b.bottom)
                 for r, bs in enumerate(blobs) for b in bs]
    ranges = [b.range for bs in blobs for b in bs]
    item_rows = [(r, it.id) for r, items in enumerate(fiducials) for it in items]
    xy = [(it.pose.px, it.pose.py) for items in fiducials for it in items]
    return (np.array(blob_rows, dtype=np.int64).reshape(-1, 10).tobytes(),
            np.array(ranges, dtype=np.float64).tobytes(),
            np.array(item_rows, dtype=np.int64).reshape(-1, 2).tobytes(),
            np.array(xy, dtype=np.float64).reshape(-1, 2).tobytes())


class FrameRecord:
    """One tick's packed recording frame (:mod:`sim_backend.frame`), rewritten in place
    every tick: the compiled kernel
    (or, on the numpy path, :meth:`pack`) copies in the truth, the laser readings and the
    blob and fiducial rows (and the motion array it is given); the world packs the head and
    the motion block at offset 0 (``SimBackend.recording_frame``).
    Valid for frame :attr:`seq` until the next tick."""

    def __init__(self, n: int, beams: int, rows: int = 64) -> None:
        """Room for ``rows`` blob and fiducial rows at first (it grows as needed)."""
        self.n = n
        self.beams = beams
        self.seq = -1
        """The frame the record holds (-1: none yet)."""
        self.length = 0
        self.blobs = -1
        self.items = -1
        at = packed_offsets(n, beams, 0, 0)
        self._at = at
        self.truth_at = at.truth
        """Where the truth block starts (what the compiled kernel writes from)."""
        self._allocate(at.end + 88 * rows)

    def _allocate(self, size: int) -> None:
        n, beams, at = self.n, self.beams, self._at
        self.data = np.zeros(size, np.uint8)
        self.view = self.data.data
        """The record's bytes (format ``B``): what the recorder copies."""
        self._motion = self.data[at.motion:at.truth].view(np.float64)
        self._truth = self.data[at.truth:at.ranges].view(np.float64).reshape(n, 3)
        self._ranges = self.data[at.ranges:at.intensity].view(np.float32).reshape(n, beams)
        self._intensity = self.data[at.intensity:at.intensity + n * beams].reshape(n, beams)

    def pack(self, seq: int, motion: F64, truth: F64, ranges: npt.NDArray[np.float32],
             intensity: npt.NDArray[np.uint8], rows: Sequence[Any] | None) -> None:
        """Copy one frame's readings in. ``motion``: the motion block (float64 (7n,));
        ``rows``: blob rows, blob ranges, fiducial rows, fiducial x, y as bytes-like blocks
        (:func:`rows_of`), or None (no blob or fiducial readings)."""
        o = self._at.blob_rows
        end = o + (0 if rows is None else sum(map(len, rows)))
        if end > self.data.size:
            self._allocate(2 * end)
        self._motion[...] = motion
        self._truth[...] = truth
        self._ranges[...] = ranges
        self._intensity[...] = intensity
        if rows is None:
            self.blobs = self.items = -1
        else:
            view = self.view
            for block in rows:
                size = len(block)
                view[o:o + size] = block
                o += size
            self.blobs = len(rows[1]) // 8
            self.items = len(rows[2]) // 16
        self.seq = seq
        self.length = end


#: The kernels' blobfinder of robots that have none (``blobfinder: false``): the one
#: compiled call always runs a blobfinder, so it gets one column and a millimetre of range —
#: next to nothing to compute; no device reads what it finds (the robots have no
#: ``blobfinder:0``, a recording logs none).
NO_BLOBFINDER = BlobfinderSpec(width=1, height=1, fov=1e-3, range=1e-3, channels=(0x000001,))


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
            pan=bc.pan, channels=channels) if bc.enabled else NO_BLOBFINDER
        fc = spec.fiducial
        self.fiducial_spec = FiducialSpec(range_min=fc.range_min, range_max=fc.range_max,
                                          range_max_id=fc.range_max_id, fov=fc.fov,
                                          pose_x=fc.pose[0], pose_yaw=fc.pose[1])
        sc = m.sonar
        self.sonar_spec: SonarSpec | None = None if sc is None else SonarSpec(
            poses=sc.poses, max_range=sc.range_max, rays=sc.rays, beam=sc.beam)
        self.beacon_xy = np.array([(b.x, b.y) for b in spec.beacons],
                                  dtype=np.float64).reshape(-1, 2)
        self.beacon_ids = np.array([b.id for b in spec.beacons], dtype=np.int64)
        self.exclude = np.arange(self.n, dtype=np.int64)
        self._laser_rngs = list(laser_rngs)
        self._noise: npt.NDArray[np.float32] = np.empty((0, self.n, lc.samples), np.float32)
        self._k = 0
        self.scan_id = 0
        self._buffers: _CompiledBuffers | None = None
        #: Last tick's blobs and fiducial items per robot (compiled path: kept for robots
        #: whose readings did not change).
        self._blob_tuples: list[tuple[Blob, ...]] = [()] * self.n
        self._item_tuples: list[tuple[FiducialItem, ...]] = [()] * self.n
        #: Whether each tick also packs a :class:`FrameRecord` (module docstring).
        self.recording = False
        self.record: FrameRecord | None = None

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

    def _new_record(self, rows: int = 64) -> FrameRecord:
        self.record = FrameRecord(self.n, int(self.spec.laser.samples), rows)
        return self.record

    def pack_record(self, frame: Frame, motion: F64) -> FrameRecord:
        """Pack ``frame``'s readings and ``motion`` (its motion block, float64 (7n,)) into
        the record, the rows from its tuples (the numpy path, or a frame sensed before
        recording began)."""
        record = self.record or self._new_record()
        rows = None
        if frame.blobs is not None and frame.fiducials is not None:
            rows = rows_of(frame.blobs, frame.fiducials)
        assert frame.laser_ranges is not None and frame.laser_intensity is not None
        record.pack(frame.seq, motion, frame.truth, frame.laser_ranges, frame.laser_intensity,
                    rows)
        return record

    def sense(self, truth: F64, frame: Frame, timing: dict[str, float],
              motion: F64 | None = None) -> None:
        """Compute every sensor at ``truth`` (N, 3) and store the results in ``frame``; if
        ``recording``, pack them with ``motion`` (the record's motion block, float64 (7n,):
        the world's odometry, velocity and stall) into :attr:`record`."""
        if raycast.DEFAULT_KERNEL == "numba" and _compiled.AVAILABLE:
            self._sense_compiled(truth, frame, timing, motion)
            if self.sonar_spec is not None:
                self._sense_sonar(self._compiled_scene(), truth, frame, timing, compiled=True)
        else:
            scene = self._sense_public(truth, frame, timing, motion)
            if self.sonar_spec is not None:
                self._sense_sonar(scene, truth, frame, timing)

    def _compiled_scene(self) -> Scene:
        """The scene the last compiled call wrote into its buffers (the static part and every
        robot's box), as a :class:`Scene` over those arrays (no copy)."""
        buf = self._buffers
        assert buf is not None
        return Scene._trusted(buf.a, buf.b, buf.owner, buf.color, buf.reflect, buf.beacon)

    def _sense_sonar(self, scene: Scene, truth: F64, frame: Frame,
                     timing: dict[str, float], compiled: bool = False) -> None:
        spec = self.sonar_spec
        assert spec is not None
        t0 = time.perf_counter()
        if compiled:
            # sonar_scans with the numba kernel, less cast_rays' checks and conversions
            # (the world's rays are known finite and typed): the same kernel on the same
            # rays, so the same readings (tests/sim_backend/test_sensing.py).
            origins, angles, exclude = sonar_rays(truth, spec, self.exclude)
            dist = np.empty(angles.shape)
            seg = np.empty(angles.shape, dtype=np.int64)
            _compiled.rays(scene.a, scene.b, scene.owner, *raycast.scene_grid(scene), origins,
                           np.cos(angles), np.sin(angles), float(spec.max_range), exclude,
                           dist, seg)
            ranges = nearest_echo(dist, spec)
        else:
            ranges = sonar_scans(scene, truth, spec, self.exclude)
        ranges.setflags(write=False)
        frame.sonar_ranges = ranges
        timing["sonar"] = timing.get("sonar", 0.0) + time.perf_counter() - t0

    def _finish_laser(self, ranges: npt.NDArray[np.float32], intensity: npt.NDArray[np.uint8],
                      frame: Frame, noisy: bool = False) -> None:
        """Add the laser's range noise (unless the kernel has, ``noisy``) and publish."""
        lc = self.spec.laser
        if lc.range_noise > 0 and not noisy:
            hit = ranges < lc.range_max
            ranges = np.where(hit, np.clip(ranges + self._laser_noise(), 0.0, lc.range_max),
                              ranges).astype(np.float32)
        ranges.setflags(write=False)
        intensity.setflags(write=False)
        self.scan_id += 1
        frame.laser_ranges = ranges
        frame.laser_intensity = intensity
        frame.scan_id = self.scan_id

    def _sense_public(self, truth: F64, frame: Frame, timing: dict[str, float],
                      motion: F64 | None = None) -> Scene:
        """Through the public functions (any kernel; the only path without numba); returns
        the tick's scene."""
        perf = time.perf_counter
        m = self.spec.model
        t0 = perf()
        scene = build_scene(self.static, truth, m.length, m.width, self.side_colors,  # type: ignore[arg-type]
                            m.origin_x)
        t1 = perf()
        ranges, intensity = laser_scans(scene, truth, self.laser_spec, self.exclude)
        self._finish_laser(ranges, intensity, frame)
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
        if self.recording and motion is not None:
            self.pack_record(frame, motion)
        return scene

    def _sense_compiled(self, truth: F64, frame: Frame, timing: dict[str, float],
                        motion: F64 | None = None) -> None:
        """One compiled call on preallocated buffers (see the module docstring)."""
        buf = self._buffers
        if buf is None:
            buf = self._buffers = _CompiledBuffers(self)
        perf = time.perf_counter
        poses = truth if truth.flags.c_contiguous and truth.flags.writeable \
            else np.array(truth, dtype=np.float64, order="C")
        if buf.laser_offset:
            ls = self.laser_spec
            buf.laser_origin[:] = sensor_poses(truth, ls.pose_x, ls.pose_y, 0.0)[0]
        if buf.fiducial_offset:
            buf.fiducial_origin[:] = sensor_poses(truth, self.fiducial_spec.pose_x, 0.0, 0.0)[0]
        ranges = np.empty(buf.laser_shape, dtype=np.float32)
        intensity = np.empty(buf.laser_shape, dtype=np.uint8)
        if self.recording and buf.record is None and motion is not None:
            buf.start_recording(self._new_record(buf.blobs.shape[0] + buf.found.shape[0]))
        noise = self._laser_noise() if buf.noisy else buf.no_noise
        record = buf.record if motion is not None else None
        t0 = perf()
        _compiled.sense_tick(poses, buf.params, buf.a.shape[0] >= raycast.GRID_MIN_SEGMENTS,
                             raycast.GRID_CELL_M, *buf.tick_args, ranges, intensity,
                             *buf.tick_args_after, noise,
                             buf.no_record if record is None else record.data,
                             buf.no_motion if motion is None else motion)
        t1 = perf()
        self._finish_laser(ranges, intensity, frame, noisy=True)
        t2 = perf()
        k, changed, kf, changed_items, end = buf.counts.tolist()
        if record is not None:   # the kernel packed this tick's record
            if end < 0:
                raise RuntimeError(f"recording frame record of {record.data.size} bytes has "
                                   f"no room for {k} blobs and {kf} fiducial items")
            record.seq, record.blobs, record.items, record.length = frame.seq, k, kf, end
        # Only the robots whose blobs changed since last tick get new ones (the kernel tells,
        # comparing the numbers bit for bit); the others keep last tick's, which are equal.
        blobs = self._blob_tuples.copy()
        if changed:
            blob = _blob
            for r, s0, s1 in buf.blob_changed[:changed].tolist():
                blobs[r] = tuple([
                    blob(f[1], f[2], f[3], f[4], f[5], f[6], f[7], f[8], f[9], rng_m)
                    for f, (rng_m,) in zip(buf.blobs[s0:s1].tolist(),
                                           buf.blob_range[s0:s1].tolist(), strict=True)])
        self._blob_tuples = blobs
        frame.blobs = blobs
        t3 = perf()
        fiducials = self._item_tuples.copy()
        if changed_items:
            item, pose3, none = _item, _pose3, _NO_UNCERTAINTY
            for r, s0, s1 in buf.fid_changed[:changed_items].tolist():
                fiducials[r] = tuple([
                    item(fid, pose3(x, y, 0.0, 0.0, 0.0, 0.0), none)
                    for (_, fid), (x, y) in zip(buf.found[s0:s1].tolist(),
                                                buf.where[s0:s1].tolist(), strict=True)])
        self._item_tuples = fiducials
        frame.fiducials = fiducials
        t4 = perf()
        # The one compiled call's time, shared out in proportion to the cycles each section
        # took in it (equally if the CPU has no cycle counter), plus each section's Python.
        c0, c1, c2, c3, c4 = buf.cycles.tolist()
        call = t1 - t0
        total = c4 - c0
        if total > 0:
            scale = call / total
            timing["scene"] += (c1 - c0) * scale
            timing["laser"] += (c2 - c1) * scale + (t2 - t1)
            timing["blobfinder"] += (c3 - c2) * scale + (t3 - t2)
            timing["fiducial"] += (c4 - c3) * scale + (t4 - t3)
        else:
            timing["scene"] += call / 4
            timing["laser"] += call / 4 + (t2 - t1)
            timing["blobfinder"] += call / 4 + (t3 - t2)
            timing["fiducial"] += call / 4 + (t4 - t3)


class _CompiledBuffers:
    """What the compiled path allocates once per world: the scene's arrays (static part
    copied in, the robots' sides rewritten every tick), the kernels' inputs as writable
    C-contiguous arrays of exactly the types they were compiled for, and scratch/output buffers
    sized for every robot."""

    def __init__(self, sensing: Sensing) -> None:
        n = sensing.n
        m = sensing.spec.model
        static = sensing.static
        k = static.size
        self.static_size = k
        self.half_length = 0.5 * m.length
        self.half_width = 0.5 * m.width
        self.origin_x = float(m.origin_x)
        self.a = np.empty((k + 4 * n, 2))
        self.b = np.empty((k + 4 * n, 2))
        self.a[:k] = static.a
        self.b[:k] = static.b
        # np.array copies: writable, so numba's dispatcher takes its fast path.
        owner, color, reflect, beacon = (np.array(t) for t in _tags(
            static, n, tuple(int(c) for c in sensing.side_colors)))
        self.owner, self.color, self.reflect, self.beacon = owner, color, reflect, beacon
        self.exclude = np.array(sensing.exclude, dtype=np.int64)
        self.th0 = np.empty(n)
        self.heading = np.empty(n)

        ls = sensing.laser_spec
        self.laser_step = float(ls.resolution if ls.samples > 1 else 0.0)
        self.laser_cos, self.laser_sin = (np.array(x) for x in raycast._fan_directions(
            self.laser_step, int(ls.samples)))
        self.laser_offset = bool(ls.pose_x or ls.pose_y)
        # Scalars as floats, as the public functions pass them (an int would compile anew).
        self.laser_yaw = float(ls.pose_yaw)
        self.laser_min = float(ls.min_angle)
        self.laser_range = float(ls.max_range)
        self.laser_origin = np.empty((n, 2))
        self.laser_dist = np.empty((n, ls.samples))
        self.laser_seg = np.empty((n, ls.samples), dtype=np.int64)

        bs = sensing.blob_spec
        w = bs.width
        self.blob_step = bs.fov / w
        self.blob_half_fov = bs.fov / 2
        self.blob_half_step = self.blob_step / 2
        self.blob_cos, self.blob_sin = (np.array(x) for x in raycast._fan_directions(
            float(self.blob_step), int(w)))
        self.channels = np.asarray(bs.channels, dtype=np.uint32).copy()
        self.half_object = bs.object_height / 2
        self.pan = float(bs.pan)
        self.blob_range_m = float(bs.range)
        self.height = int(bs.height)
        self.px_per_rad = bs.height / bs.vertical_fov
        self.blob_origin = np.empty((n, 2))
        self.blob_dist = np.empty((n, w))
        self.blob_seg = np.empty((n, w), dtype=np.int64)
        self.runs = np.empty((n * w, 6), dtype=np.int64)
        self.blobs = np.empty((n * w, 10), dtype=np.int64)
        self.blob_range = np.empty((n * w, 1))
        # Last tick's blob rows and per-robot offsets (regroup), this tick's offsets and the
        # (robot, first, end) of every robot whose blobs changed.
        self.blob_start = np.zeros(n + 1, dtype=np.int64)
        self.blob_prev = np.zeros((n * w, 10), dtype=np.int64)
        self.blob_prev_range = np.zeros((n * w, 1))
        self.blob_prev_start = np.zeros(n + 1, dtype=np.int64)
        self.blob_changed = np.zeros((n, 3), dtype=np.int64)

        fs = sensing.fiducial_spec
        self.beacon_xy = np.array(sensing.beacon_xy, dtype=np.float64, order="C")
        self.beacon_ids = np.array(sensing.beacon_ids, dtype=np.int64)
        self.n_beacons = int(self.beacon_xy.shape[0])
        self.fiducial_offset = bool(fs.pose_x)
        self.fiducial_origin = np.empty((n, 2))
        self.fid_half_fov = fs.fov / 2
        self.fid_yaw = float(fs.pose_yaw)
        self.fid_min = float(fs.range_min)
        self.fid_max = float(fs.range_max)
        self.fid_max_id = float(fs.range_max_id)
        self.found = np.empty((n * self.n_beacons, 2), dtype=np.int64)
        self.where = np.empty((n * self.n_beacons, 2))
        self.fid_start = np.zeros(n + 1, dtype=np.int64)
        self.fid_prev = np.zeros((n * self.n_beacons, 2), dtype=np.int64)
        self.fid_prev_xy = np.zeros((n * self.n_beacons, 2))
        self.fid_prev_start = np.zeros(n + 1, dtype=np.int64)
        self.fid_changed = np.zeros((n, 3), dtype=np.int64)
        # sense_tick's arguments, gathered once: its scalars in one array (PARAMS' order),
        # the arrays but this tick's laser outputs in two tuples.
        values = {
            "half_length": self.half_length, "half_width": self.half_width,
            "origin_x": self.origin_x, "static_size": k, "laser_offset": self.laser_offset,
            "laser_yaw": self.laser_yaw, "laser_min": self.laser_min,
            "laser_step": self.laser_step, "laser_range": self.laser_range, "pan": self.pan,
            "blob_half_fov": self.blob_half_fov, "blob_half_step": self.blob_half_step,
            "blob_step": self.blob_step, "blob_range": self.blob_range_m,
            "height": self.height, "half_object": self.half_object,
            "px_per_rad": self.px_per_rad, "fid_enabled": bool(self.n_beacons and n),
            "fid_offset": self.fiducial_offset, "fid_yaw": self.fid_yaw,
            "fid_min": self.fid_min, "fid_max": self.fid_max, "fid_max_id": self.fid_max_id,
            "fid_half_fov": self.fid_half_fov, "los_tol": LOS_TOLERANCE_M}
        # The laser's noise is added in the kernel (drawn by the world, row by row as the
        # numpy path draws it); no packed record until recording starts.
        self.noisy = sensing.spec.laser.range_noise > 0
        self.no_noise = np.zeros((1, 1), np.float32)
        values["laser_noise"] = self.noisy
        values["record_at"] = -1
        self.record: FrameRecord | None = None
        self.no_record = np.zeros(8, np.uint8)
        self.no_motion = np.zeros(7 * n)
        self.params = np.array([float(values[name]) for name in _compiled.PARAMS])
        self.laser_shape = (n, ls.samples)
        self.counts = np.zeros(5, dtype=np.int64)
        self.cycles = np.zeros(5, dtype=np.int64)
        self.tick_args = (
            self.a, self.b, owner, reflect, color, beacon, raycast._NO_GRID[0],
            self.laser_origin, self.laser_cos, self.laser_sin, self.exclude, self.th0,
            self.laser_dist, self.laser_seg)
        self.tick_args_after = (
            self.blob_origin, self.blob_cos, self.blob_sin, self.channels, self.blob_dist,
            self.blob_seg, self.runs, self.blobs, self.blob_range, self.blob_start,
            self.blob_prev, self.blob_prev_range, self.blob_prev_start, self.blob_changed,
            self.fiducial_origin, self.heading, self.beacon_xy, self.beacon_ids, self.found,
            self.where, self.fid_start, self.fid_prev, self.fid_prev_xy, self.fid_prev_start,
            self.fid_changed, self.counts, self.cycles)

    def start_recording(self, record: FrameRecord) -> None:
        """From the next tick on, the kernel packs every tick into ``record`` (which has
        room for every blob and fiducial row these buffers can hold)."""
        self.record = record
        self.params[_compiled.PARAMS.index("record_at")] = record.truth_at
