"""Odometry: integrate what the wheel encoders measure, with seeded error.

Each tick the body's true displacement is expressed in the robot frame at the midpoint heading
(forward, lateral, rotation; computed in :meth:`sim_backend.world.SimBackend.step`): that is
what encoders measure, so a robot pushed backwards or blocked by a wall is seen as such, unlike
Stage, which integrates the *commanded* velocity. Error, for a step that moved ``d`` metres and
turned ``θ`` radians (``OdometryConfig``)::

    d' = d · (1 + trans_bias) + N(0, trans_noise² · |d|)          along the direction of motion
    θ' = θ · (1 + rot_bias)   + N(0, rot_noise² · |θ| + drift_noise² · |d|)

Variances grow linearly with the motion (a random walk), so ``trans_noise`` is the s.d. of the
distance error after 1 m whatever the tick length, ``rot_noise`` the s.d. of the heading error
after turning 1 rad, ``drift_noise`` the heading error after 1 m of travel; a robot that does
not move accumulates no error. Stage's model is a fixed scale bias only (``odom_error``),
drawn unseeded; ours is the biases above plus the noise.

The odometric frame is the world frame: odometry starts at the robot's true start pose, so with
zero error it equals ground truth. ``set_odometry`` moves it anywhere (Player's SET_ODOM).
Randomness: one generator per robot (from the run's SeedSequence), standard normals drawn in
blocks for speed; two normals are consumed per robot per tick whether it moves or not, so the
streams never depend on the trajectory.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from pshal.sim_backend.worldfile import OdometryConfig

F64 = npt.NDArray[np.float64]

#: Normals drawn per refill, all robots together (the block covers 8192 / N ticks).
_BLOCK_VALUES = 8192


class Odometry:
    """Odometric poses of N robots: x, y (m), yaw (rad in [-π, π)) in the world frame."""

    def __init__(self, config: OdometryConfig, start: F64,
                 rngs: Sequence[np.random.Generator],
                 per_robot: Sequence[OdometryConfig] | None = None) -> None:
        """``per_robot``: each robot's own error (robots of several kinds); None: every
        robot has ``config``'s."""
        self.config = config
        self._per_robot = None if per_robot is None else list(per_robot)
        poses = np.asarray(start, dtype=np.float64).reshape(-1, 3).tolist()
        self.pose_tuples: list[tuple[float, float, float]] = [
            (x, y, _wrap(t)) for x, y, t in poses]
        """Every robot's odometric pose as plain floats: the live list, replaced every tick
        (read it, never change it; the recording frames pack it as it is)."""
        if len(rngs) != len(self.pose_tuples):
            raise ValueError(f"{len(rngs)} generators for {len(self.pose_tuples)} robots")
        self._rngs = list(rngs)
        self._noisy = any(c.trans_noise > 0 or c.rot_noise > 0 or c.drift_noise > 0
                          for c in (self._per_robot or [config]))
        if self._per_robot is not None and len(self._per_robot) != len(self.pose_tuples):
            raise ValueError(f"{len(self._per_robot)} odometry configs for "
                             f"{len(self.pose_tuples)} robots")
        self._block: list[list[list[float]]] = []
        self._block_ticks = max(4, min(256, _BLOCK_VALUES // max(len(self.pose_tuples), 1)))
        self._k = 0

    @property
    def pose(self) -> F64:
        """(N, 3) odometric poses, a copy."""
        return np.array(self.pose_tuples, dtype=np.float64).reshape(-1, 3)

    def pose_of(self, index: int) -> tuple[float, float, float]:
        return self.pose_tuples[index]

    def _normals(self) -> list[list[float]]:
        """Two standard normals per robot for this tick, from each robot's own stream."""
        if self._k >= len(self._block):
            self._block = np.stack([g.standard_normal((self._block_ticks, 2)) for g in self._rngs],
                                   axis=1).tolist()
            self._k = 0
        z = self._block[self._k]
        self._k += 1
        return z

    def update(self, motion: Sequence[tuple[float, float, float]]) -> None:
        """Integrate one tick of true robot-frame motion: (forward, lateral, rotation) per
        robot: the true displacement rotated into the robot frame at the midpoint heading."""
        if self._per_robot is not None:
            self._update_each(motion, self._per_robot)
            return
        cfg = self.config
        gain = 1.0 + cfg.trans_bias
        rgain = 1.0 + cfg.rot_bias
        tn, rn2, dn2 = cfg.trans_noise, cfg.rot_noise ** 2, cfg.drift_noise ** 2
        sin, cos, sqrt, hypot = math.sin, math.cos, math.sqrt, math.hypot
        pi, tau = math.pi, 2.0 * math.pi  # _wrap, inline
        out = []
        if self._noisy:
            for (ox, oy, ot), (f, lt, r), (zt, zr) in zip(self.pose_tuples, motion, self._normals(),
                                                          strict=True):
                if not (f or lt or r) and ox and oy and ot:
                    # Standing still: every term below is ±0, which leaves non-zero ox, oy and
                    # ot as they are (x ± 0 = x), so only the wrap is left to compute.
                    out.append((ox, oy, (ot + pi) % tau - pi))
                    continue
                g = gain
                dist = hypot(f, lt)
                if dist > 0.0:
                    # distance error sd·√d along the direction of motion
                    g += tn * zt / sqrt(dist)
                r = r * rgain + zr * sqrt(rn2 * abs(r) + dn2 * dist)
                f *= g
                lt *= g
                mid = ot + 0.5 * r
                c, s = cos(mid), sin(mid)
                out.append((ox + c * f - s * lt, oy + s * f + c * lt, (ot + r + pi) % tau - pi))
        else:
            for (ox, oy, ot), (f, lt, r) in zip(self.pose_tuples, motion, strict=True):
                if not (f or lt or r) and ox and oy and ot:
                    out.append((ox, oy, (ot + pi) % tau - pi))  # standing still, as above
                    continue
                r *= rgain
                f *= gain
                lt *= gain
                mid = ot + 0.5 * r
                c, s = cos(mid), sin(mid)
                out.append((ox + c * f - s * lt, oy + s * f + c * lt, (ot + r + pi) % tau - pi))
        self.pose_tuples = out

    def _update_each(self, motion: Sequence[tuple[float, float, float]],
                     configs: Sequence[OdometryConfig]) -> None:
        """:meth:`update` with each robot's own error: the same arithmetic, its parameters
        per robot (two normals per robot per tick consumed as ever)."""
        sin, cos, sqrt, hypot = math.sin, math.cos, math.sqrt, math.hypot
        pi, tau = math.pi, 2.0 * math.pi
        normals = self._normals() if self._noisy else [(0.0, 0.0)] * len(configs)
        out = []
        for (ox, oy, ot), (f, lt, r), (zt, zr), cfg in zip(self.pose_tuples, motion, normals,
                                                          configs, strict=True):
            if not (f or lt or r) and ox and oy and ot:
                out.append((ox, oy, (ot + pi) % tau - pi))
                continue
            g = 1.0 + cfg.trans_bias
            dist = hypot(f, lt)
            if dist > 0.0 and cfg.trans_noise > 0:
                g += cfg.trans_noise * zt / sqrt(dist)
            r = r * (1.0 + cfg.rot_bias) + zr * sqrt(
                cfg.rot_noise ** 2 * abs(r) + cfg.drift_noise ** 2 * dist)
            f *= g
            lt *= g
            mid = ot + 0.5 * r
            c, s = cos(mid), sin(mid)
            out.append((ox + c * f - s * lt, oy + s * f + c * lt, (ot + r + pi) % tau - pi))
        self.pose_tuples = out

    def set(self, index: int, x: float, y: float, yaw: float) -> None:
        """Set robot ``index``'s odometric pose (m, m, rad)."""
        self.pose_tuples[index] = (x, y, _wrap(yaw))


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi
