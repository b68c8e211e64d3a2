"""A served world stepped from this side: pshal's lockstep runner over the Player wire.

``pshal serve --lockstep`` ticks only when every PULL client with a subscription has asked
for its next frame. :class:`PlayerLockstepBackend` is the other half: a stepped backend over
a robot or fleet file whose devices are ``player`` drivers in ``mode: lockstep``; each
``step()`` asks every driver for its next frame and waits for them all, so a
:class:`~hal.runner.LockstepRunner` drives the remote world tick by tick exactly as it drives
the simulator in process: the world steps, every controller reads that tick's samples and
commands, the commands (sent before the next request, in TCP's order) act in the next tick.
Samples carry the world's time (the server stamps lockstep data with it), and so does the
backend's clock::

    backend = PlayerLockstepBackend.from_file("fleet.yaml", dt_s=0.1)
    runner = LockstepRunner(backend, controllers)
    with running(backend):
        runner.run(duration_s=600)
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from pshal.drivers.player.driver import PlayerDriver
from pshal.hal.clock import SimClock
from pshal.hal.errors import ConfigError
from pshal.hal.hardware import HardwareBackend, load_robot_file
from pshal.hal.robot import Robot


class PlayerLockstepBackend:
    """A :class:`~hal.backend.SteppedBackend` over the lockstep ``player`` drivers of a
    hardware backend (which must be built with this backend's :attr:`clock`)."""

    def __init__(self, hardware: HardwareBackend, clock: SimClock) -> None:
        self.hardware = hardware
        self._clock = clock
        self.drivers = [d for d in hardware.drivers if isinstance(d, PlayerDriver)]
        if not self.drivers or not all(d.settings.lockstep for d in self.drivers):
            raise ConfigError(str(getattr(hardware.fleet, "source", "robot file")), "devices",
                              [type(d).__name__ for d in hardware.drivers],
                              "player drivers, every one with mode: lockstep")

    @classmethod
    def from_file(cls, path: str | Path, dt_s: float = 0.1) -> PlayerLockstepBackend:
        clock = SimClock(dt_s)
        return cls(load_robot_file(path, clock), clock)

    @property
    def robots(self) -> Sequence[Robot]:
        return self.hardware.robots

    @property
    def clock(self) -> SimClock:
        return self._clock

    @property
    def dt_s(self) -> float:
        return self._clock.dt_s

    def context(self) -> dict[str, Any]:
        return {**self.hardware.context(), "dt_s": self.dt_s}

    def configure(self) -> None:
        self.hardware.configure()

    def activate(self) -> None:
        self.hardware.activate()

    def deactivate(self) -> None:
        self.hardware.deactivate()

    def close(self) -> None:
        self.hardware.close()

    def check(self) -> None:
        self.hardware.check()

    def step(self) -> None:
        """One tick of the remote world: every driver asks, then every one waits."""
        for driver in self.drivers:
            driver.request_frame()
        for driver in self.drivers:
            driver.wait_frame()
        self._clock.tick()
        self.hardware.check()
