"""Sensing for a world whose robots are of different kinds (``robot_types``, or a Stage world
with several kinds of robot): each robot its own body size, colours and sensors.

Once per tick, as :class:`~sim_backend.sensing.Sensing` does for a world of one kind: the
scene is the static geometry plus every robot's own box (its kind's length, width and
``origin_x``, its sides in its kind's colours); then, kind by kind, the robots of that kind are
sensed together through the public kernels (a robot with its own ``color`` shows it on every
side) (:func:`~.sensors.laser.laser_scans`,
:func:`~.sensors.blobfinder.blobfinder_scans`, :func:`~.sensors.fiducial.fiducial_scans`,
:func:`~.sensors.sonar.sonar_scans`, numba where available) with that kind's specs, and every
robot sees every other robot's body. The frame's per-robot readings are then lists with one
entry per robot (a robot's laser has its own number of beams); a robot whose kind has no sonar
has no ``sonar:0`` and None in ``sonar_ranges``.

A world of one kind never comes here: its compiled path (:mod:`.sensing`) is unchanged. This
path has no packed recording frame: a recording of such a world logs each device through the
recorder's per-device wrappers.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from pshal.sim_backend.devices import Frame
from pshal.sim_backend.sensing import static_geometry_of
from pshal.sim_backend.sensors.blobfinder import BlobfinderSpec, blobfinder_scans
from pshal.sim_backend.sensors.fiducial import FiducialSpec, fiducial_scans
from pshal.sim_backend.sensors.laser import LaserSpec, laser_scans
from pshal.sim_backend.sensors.scene import Scene
from pshal.sim_backend.sensors.sonar import SonarSpec, sonar_scans
from pshal.sim_backend.worldfile import LaserConfig, RobotKind, WorldSpec

F64 = npt.NDArray[np.float64]


def side_colors(kind: RobotKind) -> tuple[int, int, int, int]:
    """A kind's markings in scene side order (front, left, rear, right; 0 unmarked)."""
    m = kind.model
    return tuple(0 if c is None else c  # type: ignore[return-value]
                 for c in (m.color_front, m.color_left, m.color_rear, m.color_right))


def kind_specs(kind: RobotKind) -> tuple[LaserSpec, BlobfinderSpec | None, FiducialSpec,
                                         SonarSpec | None]:
    """The kernels' specs of one kind's sensors (as :class:`~.sensing.Sensing` builds them;
    None: the kind has no blobfinder, or no sonar)."""
    m, bc, fc = kind.model, kind.blobfinder, kind.fiducial
    laser = _laser_spec(kind.laser)
    channels = bc.colors
    if channels is None:
        markings = (m.color_left, m.color_right, m.color_rear, m.color_front)
        channels = tuple(dict.fromkeys(c for c in markings if c))
    blob = BlobfinderSpec(width=bc.image_width, height=bc.image_height, fov=bc.fov,
                          range=bc.range_max, pan=bc.pan, channels=channels) \
        if bc.enabled else None
    fid = FiducialSpec(range_min=fc.range_min, range_max=fc.range_max,
                       range_max_id=fc.range_max_id, fov=fc.fov, pose_x=fc.pose[0],
                       pose_yaw=fc.pose[1])
    sc = m.sonar
    sonar = None if sc is None else SonarSpec(poses=sc.poses, max_range=sc.range_max,
                                              rays=sc.rays, beam=sc.beam)
    return laser, blob, fid, sonar


def _laser_spec(lc: LaserConfig) -> LaserSpec:
    return LaserSpec(min_angle=-lc.fov / 2.0, max_angle=lc.fov / 2.0, samples=lc.samples,
                     max_range=lc.range_max, pose_x=lc.pose[0], pose_y=lc.pose[1],
                     pose_yaw=lc.pose[2], range_noise_sd=0.0)


class KindsSensing:
    """Every sensor of every robot of a world of several kinds, one pass per kind."""

    def __init__(self, spec: WorldSpec, laser_rngs: Sequence[np.random.Generator]) -> None:
        self.spec = spec
        n = self.n = len(spec.robots)
        self.static = static_geometry_of(spec)
        kinds = [spec.kind_of(i) for i in range(n)]
        self._half_length = np.array([0.5 * k.model.length for k in kinds])
        self._half_width = np.array([0.5 * k.model.width for k in kinds])
        self._origin_x = np.array([k.model.origin_x for k in kinds])
        st = self.static
        colors = np.array([side_colors(k) if r.color is None else (r.color,) * 4
                           for k, r in zip(kinds, spec.robots, strict=True)],
                          dtype=np.uint32).reshape(-1)
        boxes = spec.boxes
        nb = len(boxes)
        self._box_size = np.array([(b.length, b.width) for b in boxes]).reshape(-1, 2)
        self.box_poses: list[tuple[float, float, float]] = [(b.x, b.y, b.yaw) for b in boxes]
        """Where the boxes are now (x, y m, heading rad); the world sets it every tick."""
        box_colors = np.repeat(np.array([b.color for b in boxes], dtype=np.uint32), 4)
        # Static segments, the robots' sides (robot i's from static.size + 4 i), then the
        # boxes' sides (two-sided, owned by no robot, like walls).
        self._owner = np.concatenate((st.owner, np.repeat(np.arange(n, dtype=np.int32), 4),
                                      np.full(4 * nb, -1, np.int32)))
        self._color = np.concatenate((st.color, colors, box_colors))
        self._reflect = np.concatenate((st.reflect, np.zeros(4 * (n + nb), np.uint8)))
        self._beacon = np.concatenate((st.beacon, np.full(4 * (n + nb), -1, np.int32)))
        for t in (self._owner, self._color, self._reflect, self._beacon):
            t.setflags(write=False)
        #: (kind index, its robots' indices, its laser, blobfinder, fiducial, sonar specs,
        #: its laser's range noise s.d.) for every kind some robot is of, in kind order.
        self.groups: list[tuple[int, npt.NDArray[np.int64], LaserSpec,
                                BlobfinderSpec | None, FiducialSpec, SonarSpec | None,
                                float]] = []
        used = sorted({r.kind for r in spec.robots})
        self._extra: dict[int, list[tuple[LaserSpec, float]]] = {}
        """Per kind, its further lasers' specs and range noise (laser:1, …)."""
        for k in used:
            idx = np.array([i for i, r in enumerate(spec.robots) if r.kind == k],
                           dtype=np.int64)
            kind = spec.kinds[k]
            self.groups.append((k, idx, *kind_specs(kind), kind.laser.range_noise))
            self._extra[k] = [(_laser_spec(c), c.range_noise) for c in kind.extra_lasers]
        self._extra_count = max((len(spec.kinds[k].extra_lasers) for k in used), default=0)
        first = kind_specs(kinds[0])
        self.laser_spec, self.blob_spec, self.fiducial_spec, self.sonar_spec = first
        self.beacon_xy = np.array([(b.x, b.y) for b in spec.beacons],
                                  dtype=np.float64).reshape(-1, 2)
        self.beacon_ids = np.array([b.id for b in spec.beacons], dtype=np.int64)
        self._laser_rngs = list(laser_rngs)
        self.scan_id = 0
        self.recording = False
        self.record: Any = None

    def scene(self, truth: F64) -> Scene:
        """The static geometry, every robot's own box at ``truth`` (N, 3) and the boxes at
        :attr:`box_poses`."""
        n = self.n
        hl, hw, ox = self._half_length, self._half_width, self._origin_x
        # Corners front-right, front-left, rear-left, rear-right, as robot_segments orders
        # them, so side k runs from corner k to k+1 (FRONT, LEFT, REAR, RIGHT).
        cx = np.stack([hl, hl, -hl, -hl], axis=1) + ox[:, None]
        cy = np.stack([-hw, hw, hw, -hw], axis=1)
        c = np.cos(truth[:, 2])[:, None]
        s = np.sin(truth[:, 2])[:, None]
        corners = np.empty((n, 5, 2))
        corners[:, :4, 0] = truth[:, 0:1] + c * cx - s * cy
        corners[:, :4, 1] = truth[:, 1:2] + s * cx + c * cy
        corners[:, 4] = corners[:, 0]
        parts_a = [self.static.a, corners[:, :4].reshape(4 * n, 2)]
        parts_b = [self.static.b, corners[:, 1:].reshape(4 * n, 2)]
        if self.box_poses:
            p = np.array(self.box_poses)
            h = self._box_size / 2.0
            bx = np.stack([h[:, 0], h[:, 0], -h[:, 0], -h[:, 0]], axis=1)
            by = np.stack([-h[:, 1], h[:, 1], h[:, 1], -h[:, 1]], axis=1)
            bc = np.cos(p[:, 2])[:, None]
            bs = np.sin(p[:, 2])[:, None]
            box = np.empty((p.shape[0], 5, 2))
            box[:, :4, 0] = p[:, 0:1] + bc * bx - bs * by
            box[:, :4, 1] = p[:, 1:2] + bs * bx + bc * by
            box[:, 4] = box[:, 0]
            parts_a.append(box[:, :4].reshape(-1, 2))
            parts_b.append(box[:, 1:].reshape(-1, 2))
        a = np.concatenate(parts_a)
        b = np.concatenate(parts_b)
        a.setflags(write=False)
        b.setflags(write=False)
        return Scene._trusted(a, b, self._owner, self._color, self._reflect, self._beacon)

    def _scans(self, scene: Scene, poses: F64, spec: LaserSpec, idx: npt.NDArray[np.int64],
               noise: float) -> list[tuple[Any, Any]]:
        """One laser's read-only (ranges, intensity) for each robot of ``idx``, with its range
        noise (s.d. m) drawn from each robot's own stream."""
        r, inten = laser_scans(scene, poses, spec, idx)
        out = []
        for row, i in enumerate(idx.tolist()):
            rr = r[row]
            if noise > 0:
                hit = rr < spec.max_range
                z = self._laser_rngs[i].standard_normal(rr.shape[0]) * noise
                rr = np.where(hit, np.clip(rr + z, 0.0, spec.max_range), rr).astype(np.float32)
            else:
                rr = rr.copy()
            rr.setflags(write=False)
            ii = inten[row].copy()
            ii.setflags(write=False)
            out.append((rr, ii))
        return out

    def sense(self, truth: F64, frame: Frame, timing: dict[str, float],
              motion: F64 | None = None) -> None:
        """Every robot's sensors at ``truth`` (N, 3), stored in ``frame`` as per-robot lists
        (``motion`` is not used: this path packs no recording frame)."""
        perf = time.perf_counter
        n = self.n
        t0 = perf()
        scene = self.scene(truth)
        t1 = perf()
        ranges: list[Any] = [None] * n
        intensity: list[Any] = [None] * n
        blobs: list[Any] = [()] * n
        items: list[Any] = [()] * n
        sonar: list[Any] = [None] * n
        lap = {"laser": 0.0, "blobfinder": 0.0, "fiducial": 0.0, "sonar": 0.0}
        extra: list[list[Any]] = [[None] * n for _ in range(self._extra_count)]
        for k, idx, ls, bs, fs, ss, noise in self.groups:
            poses = truth[idx]
            s0 = perf()
            for i, (rr, ii) in zip(idx.tolist(), self._scans(scene, poses, ls, idx, noise),
                                   strict=True):
                ranges[i], intensity[i] = rr, ii
            for slot, (spec_k, noise_k) in enumerate(self._extra.get(k, [])):
                for i, scan in zip(idx.tolist(), self._scans(scene, poses, spec_k, idx,
                                                             noise_k), strict=True):
                    extra[slot][i] = scan
            s1 = perf()
            if bs is not None:
                for i, bl in zip(idx.tolist(), blobfinder_scans(scene, poses, bs, idx),
                                 strict=True):
                    blobs[i] = bl
            s2 = perf()
            for i, it in zip(idx.tolist(), fiducial_scans(scene, poses, fs, idx,
                                                          self.beacon_xy, self.beacon_ids),
                             strict=True):
                items[i] = it
            s3 = perf()
            if ss is not None:
                rings = sonar_scans(scene, poses, ss, idx)
                for row, i in enumerate(idx.tolist()):
                    ring = rings[row].copy()
                    ring.setflags(write=False)
                    sonar[i] = ring
            s4 = perf()
            lap["laser"] += s1 - s0
            lap["blobfinder"] += s2 - s1
            lap["fiducial"] += s3 - s2
            lap["sonar"] += s4 - s3
        self.scan_id += 1
        # Lists of per-robot rows where a world of one kind has (N, B) arrays: the devices
        # index both alike (Frame's comment).
        frame.laser_ranges = ranges  # type: ignore[assignment]
        frame.laser_intensity = intensity  # type: ignore[assignment]
        frame.scan_id = self.scan_id
        frame.blobs = blobs
        frame.fiducials = items
        if any(s is not None for s in sonar):
            frame.sonar_ranges = sonar  # type: ignore[assignment]
        if extra:
            frame.extra_lasers = extra
        timing["scene"] += t1 - t0
        for key, value in lap.items():
            timing[key] = timing.get(key, 0.0) + value
