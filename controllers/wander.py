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
from typing import Any, TypeAlias

import numpy as np

from pshal.hal.config import ConfigNode
from pshal.hal.controller import CONTEXT_KEYS
from pshal.hal.robot import Robot

SOURCE = "wander options"
#: Jitter draws taken from the robot's stream at a time: the same numbers, in the same order,
#: as one ``normal(0, 0.15)`` call per step (numpy's Generator fills an array by the same
#: per-value draws), for a fifth of the per-call cost.
JITTER_BLOCK = 256
#: A beam selection: a slice when the beams are contiguous (the usual scan), else indices.
Beams: TypeAlias = "slice | np.ndarray"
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
        self._mask_cache: tuple[Beams, Beams, Beams] = (slice(0, 0), slice(0, 0), slice(0, 0))
        self._front_size = 0
        self._jitter: list[float] = []

    def _masks(self, n: int, min_angle: float, resolution: float
               ) -> tuple[Beams, Beams, Beams]:
        """Beams ahead, left and right; recomputed only if the scan geometry changes."""
        key = (n, min_angle, resolution)
        if key != self._mask_key:
            bearings = min_angle + np.arange(n) * resolution
            front = np.flatnonzero(np.abs(bearings) < 0.6)
            self._mask_cache = (_beams(front), _beams(np.flatnonzero(bearings > 0)),
                                _beams(np.flatnonzero(bearings < 0)))
            self._front_size = front.size
            self._mask_key = key
        return self._mask_cache

    def _nearest(self, ranges: np.ndarray, front: Beams) -> float:
        """The smallest range ahead, as ``float(ranges[front].min())`` gives it (NaN if any
        is NaN), from plain floats: a numpy reduction of a dozen values costs more."""
        values = ranges[front].tolist()
        nearest: float = min(values)
        total = sum(values)
        if total != total:     # a NaN among them (or inf - inf): numpy's answer
            return float(ranges[front].min())
        return nearest

    def step(self, now: float) -> None:
        if not self._powered:
            self.position.set_motor_power(True)
            self._powered = True
        scan = self.laser.latest()
        if scan is None:
            self.position.set_cmd_vel(0.0, 0.0)
            return
        ranges = scan.ranges
        masks = self._masks(ranges.size, scan.min_angle, scan.resolution)
        front, left, right = masks
        nearest_front = (self._nearest(ranges, front) if self._front_size
                         else float(scan.max_range))
        if nearest_front < self.safe_m:
            if self._escape_sign == 0.0:
                left_mean = float(ranges[left].mean()) if ranges[left].size else 0.0
                right_mean = float(ranges[right].mean()) if ranges[right].size else 0.0
                self._escape_sign = 1.0 if left_mean >= right_mean else -1.0
            vx = 0.0 if nearest_front < self.stop_m else self.speed * 0.3
            self.position.set_cmd_vel(vx, self._escape_sign * self.turn)
            return
        self._escape_sign = 0.0
        # A little seeded jitter so robots do not all trace the same line.
        jitter = self._jitter
        if not jitter:
            # Reversed, so that pop() hands them out in the order they were drawn.
            jitter.extend(reversed(self.rng.normal(0.0, 0.15, JITTER_BLOCK).tolist()))
        self.position.set_cmd_vel(self.speed, jitter.pop())


def _beams(indices: np.ndarray) -> Beams:
    """``indices`` (ascending) as a slice if they are contiguous, else as they are."""
    if indices.size == 0:
        return slice(0, 0)
    first, last = int(indices[0]), int(indices[-1])
    return slice(first, last + 1) if last - first + 1 == indices.size else indices


def make_wander(robot: Robot, rng: np.random.Generator, options: Mapping[str, Any]) -> Wander:
    return Wander(robot, rng, options)
