"""Cautious: drive straight ahead; when anything is closer than ``stop_m`` ahead, stop and turn
on the spot (left or right, chosen at random) until the way is clear.

Options: ``speed`` m/s (0.3), ``turn`` rad/s (0.8), ``stop_m`` m (0.5).

    pshal run --controller mypkg.mine:make --duration 60 --set stop_m=0.7
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from pshal.hal.config import ConfigNode
from pshal.hal.controller import CONTEXT_KEYS
from pshal.hal.robot import Robot


class Cautious:
    #: What each entry of summary() means; pshal run prints it under its table.
    summary_legend: ClassVar[dict[str, str]] = {
        "stops": "times something came closer than stop_m ahead"}

    def __init__(self, robot: Robot, rng: np.random.Generator,
                 options: Mapping[str, Any]) -> None:
        # Check the options: an unknown name or a bad value is a one-line error that names
        # the option (with "did you mean" for a typo). The keys every controller is told in
        # advance (beacons, arena_size, dt_s) are not ours to check.
        node = ConfigNode({k: v for k, v in options.items() if k not in CONTEXT_KEYS},
                          "mine options")
        node.check_keys({"speed", "turn", "stop_m"})
        self.speed = node.number("speed", 0.3, min=0.0)       # m/s
        self.turn = node.number("turn", 0.8, min=0.0)         # rad/s
        self.stop_m = node.number("stop_m", 0.5, positive=True)
        self.position = robot.position2d()      # "position2d:0"
        self.laser = robot.laser()              # "laser:0"
        self.rng = rng                          # this robot's own stream, from the run seed
        self.turn_sign = 0.0                    # 0: driving; ±1: turning away
        self.stops = 0

    def step(self, now: float) -> None:
        scan = self.laser.latest()              # never blocks; None before the first scan
        if scan is None:
            self.position.set_cmd_vel(0.0, 0.0)
            return
        ahead = scan.ranges[np.abs(scan.bearings) < 0.3]
        blocked = ahead.size > 0 and float(ahead.min()) < self.stop_m
        if not blocked:
            self.turn_sign = 0.0
            self.position.set_cmd_vel(self.speed, 0.0)       # (vx m/s, va rad/s)
            return
        if self.turn_sign == 0.0:               # just blocked: pick a side, count it
            self.turn_sign = float(self.rng.choice([-1.0, 1.0]))
            self.stops += 1
        self.position.set_cmd_vel(0.0, self.turn_sign * self.turn)

    def summary(self) -> dict[str, Any]:
        return {"stops": self.stops}


def make(robot: Robot, rng: np.random.Generator, options: Mapping[str, Any]) -> Cautious:
    """The factory pshal calls once per robot: ``factory(robot, rng, options)``."""
    return Cautious(robot, rng, options)
