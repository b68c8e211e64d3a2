"""Backends and their lifecycle (ros2_control's: configure → activate → deactivate → close).

A backend provides robots. ``configure`` opens ports and checks the devices answer;
``activate`` turns motors on and starts streaming; ``deactivate`` stops every motor; ``close``
releases everything. :func:`running` guarantees deactivate and close, also on an exception or
Ctrl-C, so robots stop whatever goes wrong.

A *stepped* backend (the simulator, a log replay) owns its clock and advances only when
``step`` is called: the runner drives it in lockstep. Any other backend runs on wall time.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Protocol, runtime_checkable

import structlog

from pshal.hal.clock import Clock
from pshal.hal.robot import Robot

log = structlog.get_logger(__name__)


@runtime_checkable
class Backend(Protocol):
    @property
    def robots(self) -> Sequence[Robot]:
        ...

    @property
    def clock(self) -> Clock:
        ...

    def configure(self) -> None:
        ...

    def activate(self) -> None:
        ...

    def deactivate(self) -> None:
        """Stop every motor. Must be safe to call more than once and after a failure."""
        ...

    def close(self) -> None:
        ...

    def check(self) -> None:
        """Raise the first error a background thread met since the last call (if any)."""
        ...


@runtime_checkable
class SteppedBackend(Backend, Protocol):
    @property
    def dt_s(self) -> float:
        """Length of one tick in seconds."""
        ...

    def step(self) -> None:
        """Advance one tick: move the world, then update every sensor."""
        ...


@contextmanager
def running(backend: Backend) -> Iterator[Backend]:
    """Configure and activate ``backend``; always deactivate and close it afterwards."""
    try:
        # configure inside the try: if a later driver fails to configure, the ones already
        # open are still deactivated and closed.
        backend.configure()
        backend.activate()
        yield backend
    finally:
        try:
            backend.deactivate()
        finally:
            backend.close()
