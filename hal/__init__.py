"""pshal's hardware abstraction: interface data types, device protocols, robots, backends,
clocks, the runner and config loading. Imports nothing of the other pshal packages.

Names below are imported when first used, so ``import pshal.hal.errors`` (which the command
line needs at once) does not load numpy.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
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

_LAZY = {
    "Backend": "pshal.hal.backend",
    "Clock": "pshal.hal.clock",
    "CommandError": "pshal.hal.errors",
    "ConfigError": "pshal.hal.errors",
    "Controller": "pshal.hal.controller",
    "ControllerError": "pshal.hal.errors",
    "ControllerFactory": "pshal.hal.controller",
    "DeviceError": "pshal.hal.errors",
    "DeviceTimeout": "pshal.hal.errors",
    "DisconnectedError": "pshal.hal.errors",
    "FixedRateRunner": "pshal.hal.runner",
    "LockstepRunner": "pshal.hal.runner",
    "LogError": "pshal.hal.errors",
    "Pose2d": "pshal.hal.geometry",
    "Pose3d": "pshal.hal.geometry",
    "PshalError": "pshal.hal.errors",
    "Robot": "pshal.hal.robot",
    "SimClock": "pshal.hal.clock",
    "Size2d": "pshal.hal.geometry",
    "SteppedBackend": "pshal.hal.backend",
    "UnknownInterfaceError": "pshal.hal.errors",
    "Velocity2d": "pshal.hal.geometry",
    "WallClock": "pshal.hal.clock",
    "normalize_angle": "pshal.hal.geometry",
    "robot_rngs": "pshal.hal.controller",
    "running": "pshal.hal.backend",
}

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


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'pshal.hal' has no attribute {name!r}")
