"""Replaying a log through the HAL: same samples at the same ticks, and a controller re-run
on them with the recorded seed commands the same thing bit for bit."""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "hal"))
from recorder_fakes import FakeWorld, make_fake_wanderer

from pshal.drivers.replay import ReplayBackend, compare_commands
from pshal.hal import (
    FixedRateRunner,
    LockstepRunner,
    SteppedBackend,
    WallClock,
    robot_rngs,
    running,
)
from pshal.hal.errors import CommandError, DeviceError, LogError
from pshal.hal.logschema import Command
from pshal.hal.recorder import Recorder, record_backend, record_robot


def record(path: Path, seed: int = 1, ticks: int = 30, n: int = 2, **options: Any) -> list[Any]:
    """Record the fake world with the fake wanderer; returns what r0 saw at each tick."""
    world = FakeWorld(n, seed=seed)
    backend, _ = record_backend(world, path, {"seed": seed}, **options)
    controllers = [make_fake_wanderer(r, g, {})
                   for r, g in zip(backend.robots, robot_rngs(seed, n), strict=True)]
    seen: list[Any] = []
    with running(backend):
        LockstepRunner(backend, controllers,
                       on_tick=lambda now: seen.append(world.laser_samples[0]) and False
                       ).run(max_ticks=ticks)
    return seen


def replay(path: Path, seed: int | None = None, robot: str | list[str] | None = None,
           speed: float | None = None) -> ReplayBackend:
    backend = ReplayBackend(path, robot=robot, speed=speed)
    used = backend.seed if seed is None else seed
    assert used is not None
    rngs = robot_rngs(used, backend.infos[0].count or len(backend.robots))
    controllers = [make_fake_wanderer(r, rngs[i.index], {})
                   for r, i in zip(backend.robots, backend.infos, strict=True)]
    with running(backend):
        LockstepRunner(backend, controllers, on_tick=lambda now: backend.finished).run()
    return backend


def test_a_replay_is_a_stepped_backend(tmp_path: Path) -> None:
    record(tmp_path / "run.mcap", ticks=3)
    backend = ReplayBackend(tmp_path / "run.mcap")
    assert isinstance(backend, SteppedBackend)
    assert [r.name for r in backend.robots] == ["r0", "r1"] and backend.dt_s == 0.1
    backend.close()


def test_same_controller_and_seed_command_the_same_bit_for_bit(tmp_path: Path) -> None:
    record(tmp_path / "run.mcap", seed=7)
    backend = replay(tmp_path / "run.mcap")
    assert len(backend.commands) == len(backend.logged_commands) > 60
    assert compare_commands(backend.logged_commands, backend.commands) is None
    assert backend.ticks == 30 and backend.clock.now() == pytest.approx(3.0)


def test_a_different_seed_is_reported_at_its_first_divergence(tmp_path: Path) -> None:
    record(tmp_path / "run.mcap", seed=7)
    backend = replay(tmp_path / "run.mcap", seed=8)
    divergence = compare_commands(backend.logged_commands, backend.commands)
    assert divergence is not None
    assert divergence.t == 0.1 and divergence.index == 0 and divergence.robot == "r0"
    assert divergence.expected is not None and divergence.got is not None
    assert divergence.expected.args != divergence.got.args
    assert "expected" in str(divergence) and "cmd_vel" in str(divergence)


def test_the_controller_sees_the_recorded_samples_at_the_recorded_ticks(tmp_path: Path) -> None:
    seen = record(tmp_path / "run.mcap", ticks=10)
    backend = ReplayBackend(tmp_path / "run.mcap")
    with running(backend):
        for expected in seen:
            backend.step()
            assert backend.robots[0].laser().latest() == expected
    backend.close()


def test_one_robot_can_be_replayed_alone_with_its_own_random_stream(tmp_path: Path) -> None:
    record(tmp_path / "run.mcap", n=3)
    backend = replay(tmp_path / "run.mcap", robot="r2")
    assert [r.name for r in backend.robots] == ["r2"]
    assert compare_commands(backend.logged_commands, backend.commands) is None
    assert {c.robot for c in backend.logged_commands} == {"r2"}


def test_several_robots_are_replayed_in_their_recorded_order_with_their_streams(
        tmp_path: Path) -> None:
    record(tmp_path / "run.mcap", n=3)
    backend = replay(tmp_path / "run.mcap", robot=["r2", "r0"])
    assert [r.name for r in backend.robots] == ["r0", "r2"]
    assert compare_commands(backend.logged_commands, backend.commands) is None
    assert {c.robot for c in backend.logged_commands} == {"r0", "r2"}


def test_unknown_robots_among_several_are_all_named(tmp_path: Path) -> None:
    record(tmp_path / "run.mcap", ticks=2)
    with pytest.raises(LogError, match="no robots 'r7', 'r9'; it has: r0, r1"):
        ReplayBackend(tmp_path / "run.mcap", robot=["r7", "r0", "r9"])


def test_an_unknown_robot_names_the_robots_the_log_has(tmp_path: Path) -> None:
    record(tmp_path / "run.mcap", ticks=2)
    with pytest.raises(LogError, match="no robot 'r9'; it has: r0, r1"):
        ReplayBackend(tmp_path / "run.mcap", robot="r9")


def test_commands_during_a_replay_are_captured_not_sent(tmp_path: Path) -> None:
    record(tmp_path / "run.mcap", ticks=2)
    backend = ReplayBackend(tmp_path / "run.mcap")
    with running(backend):
        backend.step()
        pos = backend.robots[0].position2d()
        pos.set_cmd_vel(0.5, 0.25)
        pos.set_motor_power(False)
        backend.robots[0].comms().send(b"x")
        with pytest.raises(CommandError):
            pos.set_cmd_vel(float("inf"), 0.0)
    assert backend.commands == [
        Command(0.1, "r0", "position2d:0", "cmd_vel", (0.5, 0.25, 0.0)),
        Command(0.1, "r0", "position2d:0", "motor_power", (False,)),
        Command(0.1, "r0", "comms:0", "send", (b"x",)),
    ]


def test_recorded_geometry_laser_pose_and_comms_id_are_served(tmp_path: Path) -> None:
    record(tmp_path / "run.mcap", ticks=2)
    backend = ReplayBackend(tmp_path / "run.mcap")
    r1 = backend.robots[1]
    assert r1.position2d().geometry().size.length == 0.44
    assert r1.laser().pose().x == 0.16
    assert r1.comms().robot_id == 1
    backend.close()


def test_geometry_that_was_not_recorded_is_a_device_error(tmp_path: Path) -> None:
    with Recorder(tmp_path / "run.mcap", {"seed": 0}) as recorder:
        world = FakeWorld(1)
        def unanswered() -> None:
            raise DeviceError("position2d:0 did not answer")

        world.robots[0].device("position2d:0").geometry = unanswered  # type: ignore[method-assign]
        record_robot(world.robots[0], recorder)
        recorder.tick(0.1)
    backend = ReplayBackend(tmp_path / "run.mcap")
    with pytest.raises(DeviceError, match="no geometry"):
        backend.robots[0].position2d().geometry()
    backend.close()


def test_stepping_past_the_end_is_a_log_error(tmp_path: Path) -> None:
    record(tmp_path / "run.mcap", ticks=2)
    backend = ReplayBackend(tmp_path / "run.mcap")
    backend.step()
    backend.step()
    assert backend.finished
    with pytest.raises(LogError, match="ended after 2 ticks"):
        backend.step()
    backend.close()


def test_speed_paces_the_replay_against_the_wall_clock(tmp_path: Path) -> None:
    record(tmp_path / "run.mcap", ticks=10)            # 1 s of log time
    start = time.monotonic()
    replay(tmp_path / "run.mcap", speed=5.0)
    paced = time.monotonic() - start
    start = time.monotonic()
    replay(tmp_path / "run.mcap")
    lockstep = time.monotonic() - start
    assert paced >= 0.9 / 5.0
    assert lockstep < paced


def test_a_bad_speed_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="positive"):
        ReplayBackend(tmp_path / "whatever.mcap", speed=0.0)


def test_a_replayed_robot_can_itself_be_recorded_and_replayed(tmp_path: Path) -> None:
    record(tmp_path / "first.mcap", seed=3)
    first = ReplayBackend(tmp_path / "first.mcap")
    again, _ = record_backend(first, tmp_path / "second.mcap", {"seed": 3})
    rngs = robot_rngs(3, 2)
    controllers = [make_fake_wanderer(r, rngs[i], {}) for i, r in enumerate(again.robots)]
    with running(again):
        LockstepRunner(again, controllers, on_tick=lambda now: first.finished).run()
    second = replay(tmp_path / "second.mcap")
    assert compare_commands(second.logged_commands, second.commands) is None
    assert compare_commands(first.logged_commands, second.commands) is None


def test_a_truncated_log_points_to_recover(tmp_path: Path) -> None:
    record(tmp_path / "run.mcap", ticks=5)
    data = (tmp_path / "run.mcap").read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[: len(data) - 100])
    with pytest.raises(LogError, match="pshal log recover"):
        ReplayBackend(tmp_path / "cut.mcap")


def test_logged_decisions_are_read_back(tmp_path: Path) -> None:
    world = FakeWorld(1)
    backend, recorder = record_backend(world, tmp_path / "run.mcap", {"seed": 0})
    wanderer = make_fake_wanderer(backend.robots[0], np.random.default_rng(0), {})
    wanderer.decision_sink = recorder
    with running(backend):
        LockstepRunner(backend, [wanderer]).run(max_ticks=3)
    replayed = ReplayBackend(tmp_path / "run.mcap")
    with running(replayed):
        LockstepRunner(replayed, [make_fake_wanderer(replayed.robots[0],
                                                     np.random.default_rng(0), {})],
                       on_tick=lambda now: replayed.finished).run()
    assert [d["t"] for d in replayed.logged_decisions] == [0.1, 0.2, 0.30000000000000004]
    assert replayed.logged_decisions[0]["behaviour"] == "wander"


class WallWorld:
    """The fake world run like hardware: wall clock, samples renewed as if by reader threads
    (here: at each ``check()`` the runner makes once per tick)."""

    def __init__(self) -> None:
        self.world = FakeWorld(2, seed=4)
        self._clock = WallClock()

    @property
    def robots(self) -> list[Any]:
        return self.world.robots

    @property
    def clock(self) -> WallClock:
        return self._clock

    def configure(self) -> None:
        self.world.configure()

    def activate(self) -> None:
        pass

    def deactivate(self) -> None:
        self.world.deactivate()

    def close(self) -> None:
        pass

    def check(self) -> None:
        self.world.step()


def test_a_wall_clock_run_replays_in_lockstep_with_the_same_commands(tmp_path: Path) -> None:
    hardware = WallWorld()
    backend, _ = record_backend(hardware, tmp_path / "hw.mcap", {"seed": 4})
    assert not isinstance(backend, SteppedBackend)
    controllers = [make_fake_wanderer(r, g, {})
                   for r, g in zip(backend.robots, robot_rngs(4, 2), strict=True)]
    with running(backend):
        FixedRateRunner(backend, controllers, rate_hz=100.0).run(max_ticks=15)
    replayed = replay(tmp_path / "hw.mcap")
    assert replayed.ticks == 15
    assert compare_commands(replayed.logged_commands, replayed.commands) is None


def test_a_log_without_ticks_steps_once_per_observation_time(tmp_path: Path) -> None:
    world = FakeWorld(1, seed=2)
    world.configure()
    with Recorder(tmp_path / "bare.mcap", {"seed": 2}) as recorder:
        robot = record_robot(world.robots[0], recorder, clock=world.clock)
        for _ in range(4):
            world.step()
            robot.laser().latest()
            robot.position2d().set_cmd_vel(0.1, 0.0)
    backend = ReplayBackend(tmp_path / "bare.mcap")
    assert backend.tick_count is None
    times = []
    with running(backend):
        while not backend.finished:
            backend.step()
            times.append(backend.clock.now())
            scan = backend.robots[0].laser().latest()
            assert scan is not None and scan.timestamp == backend.clock.now()
    assert times == pytest.approx([0.1, 0.2, 0.3, 0.4])
    assert [c.t for c in backend.logged_commands] == pytest.approx(times)
