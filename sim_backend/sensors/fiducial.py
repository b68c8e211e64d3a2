"""Simulated fiducial finder, Stage's algorithm (``model_fiducial.cc``): beacons in line of sight.

Beacon ``k`` (centre ``beacon_xy[k]``) is detected by a robot's sensor when

1. its centre lies within ``[range_min, range_max]`` of the sensor,
2. its bearing lies within ``±fov / 2`` of the sensor's heading, and
3. one ray cast from the sensor toward the centre first hits a segment of that beacon
   (``scene.beacon == k``), or hits nothing nearer than the centre (within
   :data:`LOS_TOLERANCE_M`) — so a wall or robot in between hides it.

The item's id is ``beacon_ids[k]`` when the range is below ``range_max_id``, else -1 (seen but not
identified); its pose is the centre's range and bearing in the sensor frame, orientation 0.
Items come in beacon order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from pshal.hal.geometry import Pose3d
from pshal.hal.interfaces.fiducial import FiducialItem
from pshal.sim_backend.sensors import _compiled, raycast
from pshal.sim_backend.sensors._records import slot_builder
from pshal.sim_backend.sensors.laser import sensor_poses
from pshal.sim_backend.sensors.raycast import Kernel, cast_rays
from pshal.sim_backend.sensors.scene import Scene

#: A first hit this close (m) before the beacon centre still counts as line of sight.
LOS_TOLERANCE_M = 1e-6

_NO_UNCERTAINTY = Pose3d()
_item = slot_builder(FiducialItem)
_pose = slot_builder(Pose3d)


@dataclass(frozen=True)
class FiducialSpec:
    """Detection limits (m, radians) and the sensor's mount on the robot. Stage's defaults."""

    range_min: float = 0.0
    range_max: float = 8.0
    range_max_id: float = 5.0
    fov: float = math.pi
    pose_x: float = 0.0
    pose_yaw: float = 0.0

    def __post_init__(self) -> None:
        if not (0 <= self.range_min <= self.range_max and math.isfinite(self.range_max)):
            raise ValueError(f"FiducialSpec: range [{self.range_min}, {self.range_max}] m; "
                             "expected 0 ≤ range_min ≤ range_max < inf")
        if not (0 < self.fov <= 2 * math.pi):
            raise ValueError(f"FiducialSpec: fov {self.fov!r}; expected 0 < fov ≤ 2π rad")


def fiducial_scans(
    scene: Scene,
    robot_poses: npt.ArrayLike,
    spec: FiducialSpec,
    exclude_owner: npt.ArrayLike,
    beacon_xy: npt.ArrayLike,
    beacon_ids: npt.ArrayLike,
    *,
    kernel: Kernel | None = None,
) -> list[tuple[FiducialItem, ...]]:
    """The beacons each robot's sensor detects; one tuple per robot, in beacon order."""
    origin, heading = sensor_poses(robot_poses, spec.pose_x, 0.0, spec.pose_yaw)
    n = origin.shape[0]
    xy = np.ascontiguousarray(beacon_xy, dtype=np.float64).reshape(-1, 2)
    ids = np.ascontiguousarray(beacon_ids, dtype=np.int64).reshape(-1)
    if ids.shape[0] != xy.shape[0]:
        raise ValueError(f"fiducial_scans: {xy.shape[0]} beacon positions but {ids.shape[0]} "
                         "beacon ids; expected one id per beacon")
    exclude = np.asarray(exclude_owner, dtype=np.int64)
    if exclude.shape != (n,):
        raise ValueError(f"fiducial_scans: exclude_owner has shape {exclude.shape}; "
                         f"expected ({n},)")
    if n == 0 or xy.shape[0] == 0:
        return [()] * n
    if raycast.resolve_kernel(kernel) == "numba":
        cap = n * xy.shape[0]
        found = np.empty((cap, 2), dtype=np.int64)
        where = np.empty((cap, 2))
        count = _compiled.fiducial(
            scene.a, scene.b, scene.owner, scene.beacon, *raycast.scene_grid(scene), origin,
            heading, _compiled.kernel_array(exclude), _compiled.kernel_array(xy),
            _compiled.kernel_array(ids), float(spec.range_min), float(spec.range_max),
            float(spec.range_max_id), spec.fov / 2, LOS_TOLERANCE_M, found, where)
        rows_ids = found[:count].tolist()
        positions = where[:count].tolist()
    else:
        ri, ki, ranges, bearings = _visible_numpy(scene, origin, heading, exclude, xy, spec)
        known = np.where(ranges < spec.range_max_id, ids[ki], -1)
        rows_ids = np.column_stack((ri, known)).tolist()
        positions = np.column_stack((ranges * np.cos(bearings),
                                     ranges * np.sin(bearings))).tolist()
    out: list[list[FiducialItem]] = [[] for _ in range(n)]
    # What FiducialItem.from_polar(id, range, bearing, 0) builds, with one shared (immutable)
    # zero uncertainty instead of a new one per item.
    for (r, fid), (x, y) in zip(rows_ids, positions, strict=True):
        out[r].append(_item(fid, _pose(x, y, 0.0, 0.0, 0.0, 0.0), _NO_UNCERTAINTY))
    return [tuple(items) for items in out]


def _visible_numpy(scene: Scene, origin: np.ndarray, heading: np.ndarray, exclude: np.ndarray,
                   xy: np.ndarray, spec: FiducialSpec
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Robot and beacon index, range and bearing of every detection (numpy kernel)."""
    dx = xy[None, :, 0] - origin[:, None, 0]
    dy = xy[None, :, 1] - origin[:, None, 1]
    rng_m = np.hypot(dx, dy)
    direction = np.arctan2(dy, dx)
    bearing = (direction - heading[:, None] + math.pi) % (2 * math.pi) - math.pi
    cand = (rng_m >= spec.range_min) & (rng_m <= spec.range_max)
    cand &= np.abs(bearing) <= spec.fov / 2
    ri, ki = np.nonzero(cand)
    if ri.size == 0:
        return ri, ki, rng_m[ri, ki], bearing[ri, ki]
    dist, seg = cast_rays(scene, origin[ri], direction[ri, ki][:, None], spec.range_max + 1.0,
                          exclude[ri], kernel="numpy")
    d, s = dist[:, 0], seg[:, 0]
    visible = (s < 0) | (d >= rng_m[ri, ki] - LOS_TOLERANCE_M)
    visible |= scene.beacon[np.maximum(s, 0)] == ki
    ri, ki = ri[visible], ki[visible]
    return ri, ki, rng_m[ri, ki], bearing[ri, ki]
