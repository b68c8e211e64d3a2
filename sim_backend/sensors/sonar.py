"""Simulated sonar ring (Stage's ``ranger`` as a sonar; Player's ``sonar`` interface).

Each transducer is a cone, approximated by ``rays`` rays spread evenly over its ``beam``
(one ray along the axis when ``rays`` is 1): transducer ``t`` of a robot at (x, y, yaw) sits at
its pose (x_t, y_t, yaw_t) on the robot and its ray ``j`` points at ``yaw + yaw_t − beam/2 +
j·beam/(rays − 1)`` (world frame). A transducer reads the nearest hit among its rays (a real
sonar hears the first echo), never its own robot's body, and ``max_range`` when nothing is hit
within it. The rays are ordinary rays of :func:`~.raycast.cast_rays` — one row per transducer
— so the compiled kernel and its numpy twin give the same readings, and walls, beacons and
other robots block sonar exactly as they block the laser.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from pshal.sim_backend.sensors.raycast import Kernel, cast_rays
from pshal.sim_backend.sensors.scene import Scene

F64 = npt.NDArray[np.float64]


@dataclass(frozen=True)
class SonarSpec:
    """A ring: ``poses`` (x, y, yaw on the robot: m, m, rad), each transducer ``rays`` rays
    over a cone of ``beam`` rad, ranges up to ``max_range`` m."""

    poses: tuple[tuple[float, float, float], ...]
    max_range: float = 5.0
    rays: int = 3
    beam: float = math.radians(15.0)

    def __post_init__(self) -> None:
        if not self.poses:
            raise ValueError("SonarSpec: no transducer poses; expected at least one")
        if not (isinstance(self.rays, int | np.integer) and self.rays >= 1):
            raise ValueError(f"SonarSpec: rays {self.rays!r}; expected an integer ≥ 1")
        if not (math.isfinite(self.max_range) and self.max_range > 0):
            raise ValueError(f"SonarSpec: max_range {self.max_range!r}; expected finite > 0 m")
        if not (math.isfinite(self.beam) and self.beam >= 0):
            raise ValueError(f"SonarSpec: beam {self.beam!r}; expected finite ≥ 0 rad")

    @property
    def count(self) -> int:
        """Number of transducers."""
        return len(self.poses)

    @property
    def ray_offsets(self) -> F64:
        """Each ray's angle from its transducer's axis (rad), ``(rays,)``."""
        if self.rays == 1:
            return np.zeros(1)
        return np.linspace(-self.beam / 2.0, self.beam / 2.0, self.rays)


def sonar_rays(robot_poses: npt.ArrayLike, spec: SonarSpec, exclude_owner: npt.ArrayLike
               ) -> tuple[F64, F64, npt.NDArray[np.int64]]:
    """The rays of every transducer of every robot: origins ``(N·T, 2)``, world angles
    ``(N·T, rays)`` and the owner each row ignores ``(N·T,)`` (robot-major: row ``i·T + t`` is
    robot ``i``'s transducer ``t``)."""
    p = np.asarray(robot_poses, dtype=np.float64).reshape(-1, 3)
    mount = np.asarray(spec.poses, dtype=np.float64).reshape(-1, 3)
    c, s = np.cos(p[:, 2:3]), np.sin(p[:, 2:3])                        # (N, 1)
    ox = p[:, 0:1] + c * mount[:, 0] - s * mount[:, 1]                 # (N, T)
    oy = p[:, 1:2] + s * mount[:, 0] + c * mount[:, 1]
    origins = np.stack([ox.ravel(), oy.ravel()], axis=1)
    axis = (p[:, 2:3] + mount[:, 2]).ravel()                            # (N·T,)
    angles = axis[:, None] + spec.ray_offsets[None, :]
    exclude = np.repeat(np.asarray(exclude_owner, dtype=np.int64), spec.count)
    return origins, angles, exclude


def sonar_scans(scene: Scene, robot_poses: npt.ArrayLike, spec: SonarSpec,
                exclude_owner: Sequence[int] | npt.ArrayLike, *, kernel: Kernel | None = None
                ) -> npt.NDArray[np.float32]:
    """One reading per transducer of every robot: ranges ``(N, T) float32`` metres.

    ``exclude_owner[i]`` is the owner robot ``i``'s sonar ignores (its own body)."""
    origins, angles, exclude = sonar_rays(robot_poses, spec, exclude_owner)
    dist, _ = cast_rays(scene, origins, angles, spec.max_range, exclude, kernel=kernel)
    # A miss is inf: the minimum over the cone clipped to max_range is Player's "no echo".
    nearest = np.minimum(dist.min(axis=1), spec.max_range)
    return nearest.astype(np.float32).reshape(-1, spec.count)
