"""The runner steps backends and controllers; robots stop whatever goes wrong."""

from collections.abc import Sequence

import pytest

from pshal.hal.backend import running
from pshal.hal.clock import SimClock, WallClock
from pshal.hal.errors import ControllerError
from pshal.hal.robot import Robot
from pshal.hal.runner import FixedRateRunner, LockstepRunner


class FakeBackend:
    def __init__(self, n: int = 2) -> None:
        self._robots = [Robot(f"r{i}", i, {}) for i in range(n)]
        self._clock = SimClock(0.1)
        self.events: list[str] = []
        self.deactivations = 0

    @property
    def robots(self) -> Sequence[Robot]:
        return self._robots

    @property
    def clock(self) -> SimClock:
        return self._clock

    @property
    def dt_s(self) -> float:
        return 0.1

    def configure(self) -> None:
        self.events.append("configure")

    def activate(self) -> None:
        self.events.append("activate")

    def deactivate(self) -> None:
        self.deactivations += 1
        self.events.append("deactivate")

    def close(self) -> None:
        self.events.append("close")

    def check(self) -> None:
        pass

    def step(self) -> None:
        self._clock.tick()
        self.events.append("step")


class Recorder:
    def __init__(self, name: str, log: list[str], fail_at: float | None = None,
                 exc: BaseException | None = None) -> None:
        self.name, self.log, self.fail_at = name, log, fail_at
        self.exc = exc or RuntimeError("boom")

    def step(self, now: float) -> None:
        if self.fail_at is not None and now >= self.fail_at - 1e-9:
            raise self.exc
        self.log.append(f"{self.name}@{now:.1f}")


def test_lockstep_steps_world_then_controllers_in_order() -> None:
    backend = FakeBackend()
    log: list[str] = []
    runner = LockstepRunner(backend, [Recorder("a", log), Recorder("b", log)])
    assert runner.run(duration_s=0.3) == 3
    assert log == ["a@0.1", "b@0.1", "a@0.2", "b@0.2", "a@0.3", "b@0.3"]
    assert backend.events.count("step") == 3


def test_controller_that_raises_stops_all_robots_and_names_itself() -> None:
    backend = FakeBackend()
    log: list[str] = []
    runner = LockstepRunner(backend, [Recorder("a", log), Recorder("b", log, fail_at=0.2)])
    with pytest.raises(ControllerError) as err:
        runner.run(duration_s=1.0)
    assert err.value.robot == "r1"
    assert "t=0.2" in str(err.value) and "boom" in str(err.value)
    assert backend.deactivations >= 1


def test_ctrl_c_stops_the_robots_and_propagates() -> None:
    backend = FakeBackend()
    runner = LockstepRunner(
        backend, [Recorder("a", [], fail_at=0.1, exc=KeyboardInterrupt()), Recorder("b", [])])
    with pytest.raises(KeyboardInterrupt), running(backend):
        runner.run(duration_s=1.0)
    assert backend.events[:2] == ["configure", "activate"]
    assert backend.events[-2:] == ["deactivate", "close"]


def test_running_deactivates_and_closes_on_error() -> None:
    backend = FakeBackend()
    with pytest.raises(ValueError), running(backend):
        raise ValueError("x")
    assert backend.events == ["configure", "activate", "deactivate", "close"]


def test_tick_hook_can_stop_the_run() -> None:
    backend = FakeBackend()
    runner = LockstepRunner(backend, [Recorder("a", []), Recorder("b", [])],
                            on_tick=lambda now: now >= 0.5 - 1e-9)
    assert runner.run() == 5


def test_controller_count_must_match_robots() -> None:
    with pytest.raises(ValueError, match="1 controllers for 2 robots"):
        LockstepRunner(FakeBackend(), [Recorder("a", [])])


def test_sim_clock_is_exact_after_many_ticks() -> None:
    clock = SimClock(0.1)
    for _ in range(100_000):
        clock.tick()
    assert clock.now() == 100_000 * 0.1
    with pytest.raises(ValueError):
        SimClock(0.0)


def test_fixed_rate_runner_keeps_the_rate() -> None:
    backend = FakeBackend()
    log: list[str] = []
    clock = WallClock()
    runner = FixedRateRunner(backend, [Recorder("a", log), Recorder("b", log)], rate_hz=50.0,
                             clock=clock)
    t0 = clock.now()
    assert runner.run(max_ticks=10) == 10
    elapsed = clock.now() - t0
    assert 0.18 <= elapsed < 0.6
    assert len(log) == 20


def test_fixed_rate_runner_ends_at_its_duration_even_at_a_slow_rate() -> None:
    """One step every 1000 s, a run of 0.2 s: it ends after 0.2 s, not after the next step's
    deadline."""
    backend = FakeBackend()
    log: list[str] = []
    clock = WallClock()
    runner = FixedRateRunner(backend, [Recorder("a", log), Recorder("b", log)], rate_hz=0.001,
                             clock=clock)
    t0 = clock.now()
    assert runner.run(duration_s=0.2) == 1
    assert 0.19 <= clock.now() - t0 < 2.0


def test_running_closes_what_was_opened_when_configure_fails() -> None:
    backend = FakeBackend()

    def fail() -> None:
        backend.events.append("configure")
        raise OSError("second port missing")

    backend.configure = fail  # type: ignore[method-assign]
    with pytest.raises(OSError), running(backend):
        pass
    assert backend.events == ["configure", "deactivate", "close"]


class HoldingBackend(FakeBackend):
    """A backend that says which robots to step: after each check, the flags given."""

    def __init__(self, flags: list[tuple[bool, ...]]) -> None:
        super().__init__(2)
        self.flags = flags
        self.checks = 0

    def check(self) -> None:
        self.checks += 1

    def robots_to_step(self) -> tuple[bool, ...]:
        return self.flags[self.checks - 1]


def test_fixed_rate_runner_steps_only_the_robots_the_backend_flags() -> None:
    backend = HoldingBackend([(True, True), (True, False), (False, False), (True, True)])
    log: list[str] = []
    runner = FixedRateRunner(backend, [Recorder("a", log), Recorder("b", log)], rate_hz=200)
    assert runner.run(max_ticks=4) == 4       # a tick with nobody stepped is still a tick
    assert [entry.split("@")[0] for entry in log] == ["a", "b", "a", "a", "b"]


def test_lockstep_runner_steps_only_the_robots_the_backend_flags() -> None:
    """A replay of a hardware run steps the controllers the fault policy stepped then."""
    backend = HoldingBackend([(True, False), (False, False), (True, True)])
    backend.step = lambda: (backend.clock.tick(), setattr(backend, "checks",  # type: ignore
                                                          backend.checks + 1))
    log: list[str] = []
    assert LockstepRunner(backend, [Recorder("a", log), Recorder("b", log)]).run(
        max_ticks=3) == 3
    assert log == ["a@0.1", "a@0.3", "b@0.3"]


class Watcher:
    """A run observer that notes every call, beside the controllers' own steps."""

    def __init__(self, log: list[str]) -> None:
        self.log = log

    def tick(self, now: float, stepped: Sequence[bool] | None) -> None:
        self.log.append(f"tick@{now:.1f}:{stepped}")

    def tick_done(self, now: float) -> None:
        self.log.append(f"done@{now:.1f}")


@pytest.mark.parametrize("fixed_rate", [False, True])
def test_observers_see_each_tick_before_and_after_its_controllers(fixed_rate: bool) -> None:
    backend = HoldingBackend([(True, False), (True, True)])
    if not fixed_rate:
        backend.step = lambda: (backend.clock.tick(), setattr(  # type: ignore
            backend, "checks", backend.checks + 1))
    log: list[str] = []
    controllers = [Recorder("a", log), Recorder("b", log)]
    runner = (FixedRateRunner(backend, controllers, rate_hz=500, observers=[Watcher(log)])
              if fixed_rate else LockstepRunner(backend, controllers, observers=[Watcher(log)]))
    assert runner.run(max_ticks=2) == 2
    t1, t2 = ("0.0", "0.0") if fixed_rate else ("0.1", "0.2")
    assert log == [f"tick@{t1}:(True, False)", f"a@{t1}", f"done@{t1}",
                   f"tick@{t2}:(True, True)", f"a@{t2}", f"b@{t2}", f"done@{t2}"]


def test_a_backend_brings_its_own_observers() -> None:
    log: list[str] = []
    backend = FakeBackend(1)
    backend.run_observers = [Watcher(log)]  # type: ignore[attr-defined]
    LockstepRunner(backend, [Recorder("a", log)]).run(max_ticks=1)
    assert log == ["tick@0.1:None", "a@0.1", "done@0.1"]
