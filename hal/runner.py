"""The run loop. Controllers own no loop; the runner does.

* :class:`LockstepRunner` — simulation and replay: step the backend one tick, then step every
  controller in robot order. Deterministic for a seed.
* :class:`FixedRateRunner` — hardware: step the controllers at a fixed rate against wall time
  while drivers update samples from their own reader threads.

If a controller raises, every robot is stopped (backend ``deactivate``) and a
:class:`~hal.errors.ControllerError` names the robot and the time.

**Observers.** A :class:`RunObserver` is told of every tick: :meth:`~RunObserver.tick` once
the backend has stepped (lockstep) or been checked (fixed rate), with the time the controllers
are stepped at and which of them are (a fault policy may hold some, see
:class:`StepsSomeRobots`); :meth:`~RunObserver.tick_done` once they all have: a tick boundary,
where a recording marks nothing half-done and a signal may stop the run. A runner takes them
as ``observers``, and also those a backend brings (:class:`Observed`: a recording backend)::

    runner = FixedRateRunner(backend, controllers, observers=[my_observer])
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import structlog

from pshal.hal.backend import Backend, SteppedBackend
from pshal.hal.clock import WallClock
from pshal.hal.controller import Controller
from pshal.hal.errors import ControllerError, PshalError
from pshal.hal.robot import Robot

log = structlog.get_logger(__name__)

#: Called after every tick with the time in seconds; return ``True`` to stop the run.
TickHook = Callable[[float], bool | None]


class RunObserver(Protocol):
    """Told of every tick of a run (see the module docstring)."""

    def tick(self, now: float, stepped: Sequence[bool] | None) -> None:
        """The backend has stepped or been checked; the controllers are about to be stepped
        at ``now`` (s): all of them (``stepped`` None) or those whose flag is true."""

    def tick_done(self, now: float) -> None:
        """Every controller of the tick at ``now`` has been stepped."""


@runtime_checkable
class Observed(Protocol):
    """A backend whose run must be observed (a recording backend): its observers join the
    runner's own."""

    @property
    def run_observers(self) -> Sequence[RunObserver]: ...


@runtime_checkable
class StepsSomeRobots(Protocol):
    """A backend that says, each tick, which robots' controllers are stepped (a hardware
    backend holding a faulty robot, :mod:`hal.hardware`; a replay of such a run)."""

    def robots_to_step(self) -> Sequence[bool]: ...


def _observers(backend: Backend, observers: Sequence[RunObserver]) -> list[RunObserver]:
    own = list(backend.run_observers) if isinstance(backend, Observed) else []
    return [*observers, *own]


@dataclass
class Timing:
    """Where the wall time went: seconds spent in the backend and in the controllers."""

    backend_s: float = 0.0
    controllers_s: float = 0.0
    ticks: int = 0
    sections: dict[str, float] = field(default_factory=dict)


def _step_controllers(
    robots: Sequence[Robot], controllers: Sequence[Controller], now: float, backend: Backend,
    which: Sequence[bool] | None = None,
) -> None:
    for i, (robot, controller) in enumerate(zip(robots, controllers, strict=True)):
        if which is not None and not which[i]:
            continue
        try:
            controller.step(now)
        except PshalError:
            backend.deactivate()
            raise
        except Exception as exc:
            backend.deactivate()
            raise ControllerError(robot.name, now, exc) from exc


class LockstepRunner:
    """Run a stepped backend and its controllers tick by tick."""

    def __init__(
        self,
        backend: SteppedBackend,
        controllers: Sequence[Controller],
        on_tick: TickHook | None = None,
        observers: Sequence[RunObserver] = (),
    ) -> None:
        if len(controllers) != len(backend.robots):
            raise ValueError(
                f"{len(controllers)} controllers for {len(backend.robots)} robots"
            )
        self.backend = backend
        self.controllers = list(controllers)
        self.on_tick = on_tick
        self.observers = _observers(backend, observers)
        self.timing = Timing()

    def run(self, duration_s: float | None = None, max_ticks: int | None = None) -> int:
        """Run until ``duration_s`` of backend time, ``max_ticks``, or the hook says stop.
        Returns the number of ticks run."""
        if duration_s is None and max_ticks is None and self.on_tick is None:
            raise ValueError("a run needs a duration, a tick limit or a stopping hook")
        backend, robots = self.backend, self.backend.robots
        ticks_limit = max_ticks
        if duration_s is not None:
            by_time = round(duration_s / backend.dt_s)
            ticks_limit = by_time if ticks_limit is None else min(ticks_limit, by_time)
        perf = time.perf_counter
        observers = self.observers
        some = backend.robots_to_step if isinstance(backend, StepsSomeRobots) else None
        done = 0
        try:
            while ticks_limit is None or done < ticks_limit:
                t0 = perf()
                backend.step()
                t1 = perf()
                now = backend.clock.now()
                which = None if some is None else some()
                for observer in observers:
                    observer.tick(now, which)
                _step_controllers(robots, self.controllers, now, backend, which)
                for observer in observers:
                    observer.tick_done(now)
                t2 = perf()
                self.timing.backend_s += t1 - t0
                self.timing.controllers_s += t2 - t1
                done += 1
                if self.on_tick is not None and self.on_tick(now):
                    break
        except BaseException:
            backend.deactivate()
            raise
        self.timing.ticks += done
        return done


class FixedRateRunner:
    """Run controllers at ``rate_hz`` against wall time (hardware).

    Each tick calls the backend's ``check()`` and then, for a :class:`StepsSomeRobots`,
    ``robots_to_step()`` — a flag per robot — and steps only those robots' controllers (a
    hardware backend holds a robot whose device is down: :mod:`hal.hardware`); any other
    backend has every robot stepped. (The lockstep runner does the same.)"""

    def __init__(
        self,
        backend: Backend,
        controllers: Sequence[Controller],
        rate_hz: float = 10.0,
        on_tick: TickHook | None = None,
        clock: WallClock | None = None,
        observers: Sequence[RunObserver] = (),
    ) -> None:
        if not rate_hz > 0:
            raise ValueError(f"rate must be positive; got {rate_hz!r} Hz")
        self.backend = backend
        self.controllers = list(controllers)
        self.period_s = 1.0 / rate_hz
        self.on_tick = on_tick
        self.clock = clock or WallClock()
        self.observers = _observers(backend, observers)
        self.overruns = 0

    def run(self, duration_s: float | None = None, max_ticks: int | None = None) -> int:
        backend, robots = self.backend, self.backend.robots
        some = backend.robots_to_step if isinstance(backend, StepsSomeRobots) else None
        observers = self.observers
        start = self.clock.now()
        done = 0
        try:
            while max_ticks is None or done < max_ticks:
                now = self.clock.now()
                if duration_s is not None and now - start >= duration_s:
                    break
                backend.check()
                at = backend.clock.now()
                which = None if some is None else some()
                for observer in observers:
                    observer.tick(at, which)
                _step_controllers(robots, self.controllers, at, backend, which)
                for observer in observers:
                    observer.tick_done(at)
                done += 1
                if self.on_tick is not None and self.on_tick(now):
                    break
                deadline = start + done * self.period_s
                if self.clock.now() > deadline:
                    self.overruns += 1
                if duration_s is not None:   # a slow rate must not outlast the run
                    deadline = min(deadline, start + duration_s)
                self.clock.sleep_until(deadline)
        except BaseException:
            backend.deactivate()
            raise
        return done
