"""pshal's hardware abstraction: interface data types, device protocols, robots, backends,
clocks, the runner and config loading. Imports nothing of the other pshal packages."""

from pshal.hal.backend import Backend, SteppedBackend, running
from pshal.hal.clock import Clock, SimClock, WallClock
from pshal.hal.controller import Controller, ControllerFactory, robot_rngs
from pshal.hal.errors import (
    CommandError,
    ConfigError,
    ControllerError,
    DeviceError,
    DeviceTimeout,
    DisconnectedError,
    LogError,
    PshalError,
    UnknownInterfaceError,
)
from pshal.hal.geometry import Pose2d, Pose3d, Size2d, Velocity2d, normalize_angle
from pshal.hal.robot import Robot
from pshal.hal.runner import FixedRateRunner, LockstepRunner

__version__ = "0.1.0"

__all__ = [
    "Backend",
    "Clock",
    "CommandError",
    "ConfigError",
    "Controller",
    "ControllerError",
    "ControllerFactory",
    "DeviceError",
    "DeviceTimeout",
    "DisconnectedError",
    "FixedRateRunner",
    "LockstepRunner",
    "LogError",
    "Pose2d",
    "Pose3d",
    "PshalError",
    "Robot",
    "SimClock",
    "Size2d",
    "SteppedBackend",
    "UnknownInterfaceError",
    "Velocity2d",
    "WallClock",
    "normalize_angle",
    "robot_rngs",
    "running",
]
