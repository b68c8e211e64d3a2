"""Simulated scanning laser (Stage's ``ranger`` as a laser; Player's ``laser`` interface).

Beam ``i`` of a robot points at ``yaw + pose_yaw + min_angle + i * resolution`` (world frame)
from the sensor's position ``pose_x, pose_y`` on the robot. A beam reports the distance to the
first segment it hits (never the robot's own body) and that segment's ``reflect`` value as its
intensity. A beam that hits nothing within ``max_range`` reports ``max_range`` and intensity 0,
as Player does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from pshal.sim_backend.sensors import _compiled, raycast
from pshal.sim_backend.sensors.raycast import Kernel, cast_fan
from pshal.sim_backend.sensors.scene import Scene


@dataclass(frozen=True)
class LaserSpec:
    """Scan geometry (sensor frame, radians, metres). Defaults: a SICK LMS200, 180° in 361 beams
    of 0.5°, 8 m. ``range_noise_sd`` is the standard deviation (m) of Gaussian noise added to
    hits only."""

    min_angle: float = -math.pi / 2
    max_angle: float = math.pi / 2
    samples: int = 361
    max_range: float = 8.0
    pose_x: float = 0.0
    pose_y: float = 0.0
    pose_yaw: float = 0.0
    range_noise_sd: float = 0.0

    def __post_init__(self) -> None:
        if not (isinstance(self.samples, int | np.integer) and self.samples >= 1):
            raise ValueError(f"LaserSpec: samples {self.samples!r}; expected an integer ≥ 1")
        if not self.max_angle >= self.min_angle:
            raise ValueError(f"LaserSpec: max_angle {self.max_angle} < min_angle "
                             f"{self.min_angle}; expected min_angle ≤ max_angle (radians)")
        if self.samples == 1 and self.max_angle != self.min_angle:
            raise ValueError("LaserSpec: one sample needs min_angle == max_angle")
        if not (math.isfinite(self.max_range) and self.max_range > 0):
            raise ValueError(f"LaserSpec: max_range {self.max_range!r}; expected finite > 0 m")
        if not self.range_noise_sd >= 0:
            raise ValueError(f"LaserSpec: range_noise_sd {self.range_noise_sd!r}; expected ≥ 0 m")

    @property
    def resolution(self) -> float:
        """Angle between neighbouring beams, radians."""
        if self.samples == 1:
            return 0.0
        return (self.max_angle - self.min_angle) / (self.samples - 1)

    @property
    def bearings(self) -> npt.NDArray[np.float64]:
        """Beam angles in the sensor frame (``min_angle + i * resolution``)."""
        return self.min_angle + np.arange(self.samples, dtype=np.float64) * self.resolution


def sensor_poses(robot_poses: npt.ArrayLike, pose_x: float, pose_y: float, pose_yaw: float
                 ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """World position ``(N, 2)`` and heading ``(N,)`` of a sensor mounted at
    ``(pose_x, pose_y, pose_yaw)`` on each robot at ``robot_poses (N, 3)``."""
    p = np.asarray(robot_poses, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"robot_poses have shape {p.shape}; expected (N, 3) [x, y, yaw]")
    yaw = p[:, 2]
    origin = p[:, :2].copy()
    if pose_x or pose_y:
        c, s = np.cos(yaw), np.sin(yaw)
        origin[:, 0] += c * pose_x - s * pose_y
        origin[:, 1] += s * pose_x + c * pose_y
    return origin, yaw + pose_yaw


def laser_scans(
    scene: Scene,
    robot_poses: npt.ArrayLike,
    spec: LaserSpec,
    exclude_owner: npt.ArrayLike,
    rng: np.random.Generator | None = None,
    *,
    kernel: Kernel | None = None,
) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.uint8]]:
    """One scan per robot: ``ranges (N, samples) float32`` metres and ``intensity (N, samples)
    uint8``.

    ``exclude_owner[i]`` is the owner index robot ``i``'s laser ignores (its own body). Noise is
    added only when ``spec.range_noise_sd > 0`` and ``rng`` is given, only to beams that hit, and
    is clipped to ``[0, max_range]``; one normal draw per beam of every robot is consumed
    whether it hits or not, so the random stream does not depend on the geometry.
    """
    origin, heading = sensor_poses(robot_poses, spec.pose_x, spec.pose_y, spec.pose_yaw)
    step = spec.resolution if spec.samples > 1 else 0.0
    dist, seg = cast_fan(scene, origin, heading + spec.min_angle, step, spec.samples,
                         spec.max_range, exclude_owner, kernel=kernel)
    if spec.range_noise_sd > 0 and rng is not None:
        ranges = np.minimum(dist, spec.max_range)
        noise = rng.normal(0.0, spec.range_noise_sd, size=ranges.shape)
        ranges = np.where(seg >= 0, np.clip(ranges + noise, 0.0, spec.max_range), ranges)
    elif raycast.resolve_kernel(kernel) == "numba":
        ranges32 = np.empty(dist.shape, dtype=np.float32)
        intensity = np.empty(dist.shape, dtype=np.uint8)
        _compiled.laser_readings(dist, seg, scene.reflect, float(spec.max_range), ranges32,
                                 intensity)
        return ranges32, intensity
    else:
        # A miss is inf, so clipping to max_range also gives Player's "no hit → max_range".
        ranges = np.minimum(dist, spec.max_range)
    # seg = -1 picks the appended 0: no hit, no intensity.
    intensity = np.append(scene.reflect, np.uint8(0))[seg]
    return ranges.astype(np.float32), intensity
