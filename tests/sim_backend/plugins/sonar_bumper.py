"""A test controller that drives by sonar, bumpers and battery only (never the laser), so a
recording of it replays only if those three devices are recorded and replayed.

Drive ahead; when the front sonars (3 and 4) read under ``stop_m`` turn left until clear; when
a front bumper is pressed back off for a tick; when the battery reads under ``low_volts``
stop. Run from this folder as ``--controller sonar_bumper:make``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from pshal.hal.config import ConfigNode
from pshal.hal.controller import CONTEXT_KEYS
from pshal.hal.robot import Robot


class SonarBumper:
    summary_legend: ClassVar[dict[str, str]] = {
        "turns": "ticks spent turning away from a sonar echo",
        "bumps": "ticks a front bumper was pressed",
        "volts": "the battery's last reading, V"}

    def __init__(self, robot: Robot, rng: np.random.Generator,
                 options: Mapping[str, Any]) -> None:
        node = ConfigNode({k: v for k, v in options.items() if k not in CONTEXT_KEYS},
                          "sonar_bumper options")
        node.check_keys({"stop_m", "low_volts"})
        self.stop_m = node.number("stop_m", 0.6, positive=True)
        self.low_volts = node.number("low_volts", 11.0, positive=True)
        self.position = robot.position2d()
        self.sonar = robot.device("sonar:0")
        self.bumper = robot.device("bumper:0")
        self.power = robot.device("power:0")
        self.turns = self.bumps = 0
        self.volts = float("nan")

    def step(self, now: float) -> None:
        sonar, bumper, power = self.sonar.latest(), self.bumper.latest(), self.power.latest()
        if sonar is None or bumper is None or power is None:
            self.position.set_cmd_vel(0.0, 0.0)
            return
        self.volts = power.volts
        if power.volts < self.low_volts:
            self.position.set_cmd_vel(0.0, 0.0)
        elif any(bumper.bumpers[:5]):
            self.bumps += 1
            self.position.set_cmd_vel(-0.2, 0.0)
        elif float(np.min(sonar.ranges[3:5])) < self.stop_m:
            self.turns += 1
            self.position.set_cmd_vel(0.0, 0.8)
        else:
            self.position.set_cmd_vel(0.4, 0.0)

    def summary(self) -> dict[str, Any]:
        return {"turns": self.turns, "bumps": self.bumps, "volts": round(self.volts, 4)}


def make(robot: Robot, rng: np.random.Generator, options: Mapping[str, Any]) -> SonarBumper:
    return SonarBumper(robot, rng, options)
