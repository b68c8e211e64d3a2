"""Laser wander with obstacle avoidance: drive forward, turn away from the nearest obstacle.

Options (all optional): ``speed`` m/s (0.3), ``turn`` rad/s (0.8), ``safe_m`` (0.6) distance
at which the robot starts turning away, ``stop_m`` (0.35) distance at which it stops advancing.
The turn direction while blocked is held until the way is clear, so the robot does not dither.
An unknown option or a bad value raises :class:`hal.errors.ConfigError`
(``wander options: speed: got 'fast'; expected a finite number``); the context every
controller is given (:data:`hal.controller.CONTEXT_KEYS`) is accepted and not used.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from pshal.hal.config import ConfigNode
from pshal.hal.controller import CONTEXT_KEYS
from pshal.hal.robot import Robot

SOURCE = "wander options"
#: The user's options and their defaults.
DEFAULTS: dict[str, float] = {"speed": 0.3, "turn": 0.8, "safe_m": 0.6, "stop_m": 0.35}


def check_options(options: Mapping[str, Any]) -> dict[str, float]:
    """The wander's options from ``options`` (defaults filled in), or a ConfigError naming the
    option, its value and what was expected (with "did you mean" for a misspelt name)."""
    node = ConfigNode({k: v for k, v in options.items() if k not in CONTEXT_KEYS}, SOURCE)
    node.check_keys(DEFAULTS)
    return {
        "speed": node.number("speed", DEFAULTS["speed"], min=0.0),
        "turn": node.number("turn", DEFAULTS["turn"], min=0.0),
        "safe_m": node.number("safe_m", DEFAULTS["safe_m"], positive=True),
        "stop_m": node.number("stop_m", DEFAULTS["stop_m"], min=0.0),
    }


class Wander:
    def __init__(self, robot: Robot, rng: np.random.Generator, options: Mapping[str, Any]
                 ) -> None:
        checked = check_options(options)
        self.position = robot.position2d()
        self.laser = robot.laser()
        self.rng = rng
        self.speed = checked["speed"]
        self.turn = checked["turn"]
        self.safe_m = checked["safe_m"]
        self.stop_m = checked["stop_m"]
        self._escape_sign = 0.0
        self._powered = False
        self._mask_key: tuple[int, float, float] | None = None
        self._mask_cache: tuple[np.ndarray, np.ndarray, np.ndarray] = (
            np.empty(0, int), np.empty(0, int), np.empty(0, int))

    def _masks(self, n: int, min_angle: float, resolution: float
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Beam slices ahead, left and right; recomputed only if the scan geometry changes."""
        key = (n, min_angle, resolution)
        if key != self._mask_key:
            bearings = min_angle + np.arange(n) * resolution
            self._mask_cache = (np.flatnonzero(np.abs(bearings) < 0.6),
                                np.flatnonzero(bearings > 0), np.flatnonzero(bearings < 0))
            self._mask_key = key
        return self._mask_cache

    def step(self, now: float) -> None:
        if not self._powered:
            self.position.set_motor_power(True)
            self._powered = True
        scan = self.laser.latest()
        if scan is None:
            self.position.set_cmd_vel(0.0, 0.0)
            return
        ranges = scan.ranges
        masks = self._masks(scan.ranges.size, scan.min_angle, scan.resolution)
        front, left, right = masks
        nearest_front = float(ranges[front].min()) if front.size else float(scan.max_range)
        if nearest_front < self.safe_m:
            if self._escape_sign == 0.0:
                left_mean = float(ranges[left].mean()) if left.size else 0.0
                right_mean = float(ranges[right].mean()) if right.size else 0.0
                self._escape_sign = 1.0 if left_mean >= right_mean else -1.0
            vx = 0.0 if nearest_front < self.stop_m else self.speed * 0.3
            self.position.set_cmd_vel(vx, self._escape_sign * self.turn)
            return
        self._escape_sign = 0.0
        # A little seeded jitter so robots do not all trace the same line.
        va = float(self.rng.normal(0.0, 0.15))
        self.position.set_cmd_vel(self.speed, va)


def make_wander(robot: Robot, rng: np.random.Generator, options: Mapping[str, Any]) -> Wander:
    return Wander(robot, rng, options)
