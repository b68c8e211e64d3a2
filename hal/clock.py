"""Clocks. ``now()`` is in seconds.

A simulated clock advances only when the world steps, so a simulated hour takes as long as the
computer needs. Hardware uses wall time (monotonic, so NTP steps cannot run time backwards).
"""

from __future__ import annotations

import time
from typing import Protocol


class Clock(Protocol):
    def now(self) -> float:
        """Current time in seconds."""
        ...


class SimClock:
    """A clock moved only by :meth:`tick`: ``now() = start_s + ticks * dt_s``.

    Time is computed from the tick count rather than accumulated, so a long run does not drift
    by rounding and two runs agree bit for bit.
    """

    def __init__(self, dt_s: float = 0.1, start_s: float = 0.0) -> None:
        if not dt_s > 0:
            raise ValueError(f"tick length must be positive; got {dt_s!r} s")
        self.dt_s = float(dt_s)
        self.start_s = float(start_s)
        self.ticks = 0

    def now(self) -> float:
        return self.start_s + self.ticks * self.dt_s

    def tick(self) -> float:
        """Advance one tick; return the new time."""
        self.ticks += 1
        return self.now()


class WallClock:
    """Monotonic wall time in seconds since this clock was made."""

    def __init__(self) -> None:
        self._t0 = time.monotonic()

    def now(self) -> float:
        return time.monotonic() - self._t0

    def sleep_until(self, t_s: float) -> None:
        delay = t_s - self.now()
        if delay > 0:
            time.sleep(delay)
