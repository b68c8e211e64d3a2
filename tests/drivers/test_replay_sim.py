"""Round trip on the simulator: record a run, replay it with the same controller and seed, and
every command matches bit for bit."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from pshal.controllers.registry import CONTROLLERS
from pshal.drivers.replay import ReplayBackend, compare_commands
from pshal.hal import LockstepRunner, robot_rngs, running
from pshal.hal.logschema import loads
from pshal.hal.recorder import record_backend
from pshal.hal.registry import resolve
from pshal.sim_backend.world import SimBackend

TICKS = 80


def record_sim(path: Path, controller: str, seed: int, **recording: Any) -> int:
    factory = resolve(CONTROLLERS[controller])
    sim = SimBackend.from_file(None, seed=seed)
    options = {"beacons": [{"name": b.name, "id": b.id, "x": b.x, "y": b.y}
                           for b in sim.beacons]}
    backend, _ = record_backend(sim, path, {"seed": seed, "controller": controller,
                                            "controller_options": options, "world": "default"},
                                **recording)
    n = len(backend.robots)
    controllers = [factory(r, g, options)
                   for r, g in zip(backend.robots, robot_rngs(seed, n), strict=True)]
    with running(backend):
        LockstepRunner(backend, controllers).run(max_ticks=TICKS)
    return n


def replay_with(path: Path, controller: str, seed: int) -> ReplayBackend:
    factory = resolve(CONTROLLERS[controller])
    backend = ReplayBackend(path)
    rngs = robot_rngs(seed, len(backend.robots))
    options = loads(backend.log.run["controller_options"])
    controllers = [factory(r, rngs[i.index], options)
                   for r, i in zip(backend.robots, backend.infos, strict=True)]
    with running(backend):
        LockstepRunner(backend, controllers, on_tick=lambda now: backend.finished).run()
    return backend


@pytest.mark.parametrize("controller", sorted(CONTROLLERS))
@pytest.mark.parametrize("recording", [{}, {"frames": False}, {"writer": "inline"},
                                       {"writer": "inline", "complete": True}],
                         ids=["frames", "wrapped", "inline-on-read", "inline-complete"])
def test_replaying_a_simulated_run_reproduces_every_command(
        tmp_path: Path, controller: str, recording: dict[str, Any]) -> None:
    n = record_sim(tmp_path / "sim.mcap", controller, seed=11, **recording)
    backend = replay_with(tmp_path / "sim.mcap", controller, seed=11)
    assert backend.ticks == TICKS
    assert len(backend.logged_commands) >= n * TICKS
    assert compare_commands(backend.logged_commands, backend.commands) is None


def test_replaying_with_another_seed_is_caught(tmp_path: Path) -> None:
    record_sim(tmp_path / "sim.mcap", "wander", seed=11)
    backend = replay_with(tmp_path / "sim.mcap", "wander", seed=12)
    divergence = compare_commands(backend.logged_commands, backend.commands)
    assert divergence is not None and divergence.expected != divergence.got
