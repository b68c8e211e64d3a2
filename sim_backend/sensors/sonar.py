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

import functools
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
        return self._mounts[3].copy()

    @functools.cached_property
    def _mounts(self) -> tuple[F64, F64, F64, F64]:
        """The transducers' x, y, yaw on the robot ``(T,)`` each and the rays' offsets
        ``(rays,)``, built once per spec (they are the same every tick)."""
        mount = np.asarray(self.poses, dtype=np.float64).reshape(-1, 3)
        offsets = (np.zeros(1) if self.rays == 1
                   else np.linspace(-self.beam / 2.0, self.beam / 2.0, self.rays))
        return (mount[:, 0].copy(), mount[:, 1].copy(), mount[:, 2].copy(), offsets)


def sonar_rays(robot_poses: npt.ArrayLike, spec: SonarSpec, exclude_owner: npt.ArrayLike
               ) -> tuple[F64, F64, npt.NDArray[np.int64]]:
    """The rays of every transducer of every robot: origins ``(N·T, 2)``, world angles
    ``(N·T, rays)`` and the owner each row ignores ``(N·T,)`` (robot-major: row ``i·T + t`` is
    robot ``i``'s transducer ``t``)."""
    p = np.asarray(robot_poses, dtype=np.float64).reshape(-1, 3)
    mx, my, myaw, offsets = spec._mounts
    yaw = p[:, 2:3]                                                     # (N, 1)
    c, s = np.cos(yaw), np.sin(yaw)
    origins = np.empty((p.shape[0] * mx.size, 2))
    origins[:, 0] = (p[:, 0:1] + c * mx - s * my).ravel()              # (N, T) robot-major
    origins[:, 1] = (p[:, 1:2] + s * mx + c * my).ravel()
    angles = (yaw + myaw).reshape(-1, 1) + offsets
    exclude = np.repeat(np.asarray(exclude_owner, dtype=np.int64), mx.size)
    return origins, angles, exclude


def nearest_echo(dist: F64, spec: SonarSpec) -> npt.NDArray[np.float32]:
    """Each transducer's reading from its rays' distances ``dist (N·T, rays)`` (inf: no hit):
    the nearest, ``max_range`` without any (Player's "no echo"), as ``(N, T) float32``."""
    nearest = np.minimum(dist.min(axis=1), spec.max_range)
    return nearest.astype(np.float32).reshape(-1, spec.count)


def sonar_scans(scene: Scene, robot_poses: npt.ArrayLike, spec: SonarSpec,
                exclude_owner: Sequence[int] | npt.ArrayLike, *, kernel: Kernel | None = None
                ) -> npt.NDArray[np.float32]:
    """One reading per transducer of every robot: ranges ``(N, T) float32`` metres.

    ``exclude_owner[i]`` is the owner robot ``i``'s sonar ignores (its own body)."""
    origins, angles, exclude = sonar_rays(robot_poses, spec, exclude_owner)
    dist, _ = cast_rays(scene, origins, angles, spec.max_range, exclude, kernel=kernel)
    return nearest_echo(dist, spec)
