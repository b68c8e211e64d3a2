"""Wiring shared by the commands: build a backend, its controllers, run them.

This is the one place that knows both the simulator and the controllers; the packages below it
do not know each other.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pshal.controllers.registry import CONTROLLERS
from pshal.hal import registry
from pshal.hal.backend import Backend
from pshal.hal.config import load_yaml
from pshal.hal.controller import Controller, robot_rngs
from pshal.hal.errors import ConfigError, PshalError
from pshal.hal.robot import Robot


def default_controller() -> str:
    """The paper's controller once it is registered, the wander otherwise."""
    return "transport" if "transport" in CONTROLLERS else "wander"


def controller_factory(name: str) -> Any:
    if name not in CONTROLLERS:
        raise PshalError(
            f"unknown controller {name!r}; known: {', '.join(sorted(CONTROLLERS))}"
        )
    return registry.resolve(CONTROLLERS[name])


def load_options(path: str | None, overrides: Sequence[str] = ()) -> dict[str, Any]:
    """Controller options from a YAML file plus ``key=value`` overrides (values parsed as
    YAML scalars, so ``alpha=0.2`` is a float)."""
    import yaml

    options: dict[str, Any] = {}
    if path:
        node = load_yaml(path)
        if not isinstance(node.value, dict):
            raise node.error(node.value, "a mapping of controller options")
        options.update(node.value)
    for item in overrides:
        key, sep, raw = item.partition("=")
        if not sep or not key:
            raise ConfigError("--set", "", item, "key=value")
        options[key] = yaml.safe_load(raw)
    return options


def sim_context(backend: Any) -> dict[str, Any]:
    """What a controller may know about a simulated world in advance, as a real lab would:
    the beacons' names, ids and positions, the arena size and the tick length."""
    return {
        "beacons": [
            {"name": b.name, "id": b.id, "x": b.x, "y": b.y} for b in backend.beacons
        ],
        "arena_size": tuple(backend.arena_size),
        "dt_s": backend.dt_s,
    }


def build_controllers(
    robots: Sequence[Robot],
    name: str,
    seed: int,
    options: Mapping[str, Any],
) -> list[Controller]:
    factory = controller_factory(name)
    rngs = robot_rngs(seed, len(robots))
    return [factory(robot, rng, dict(options)) for robot, rng in zip(robots, rngs, strict=True)]


@dataclass
class RobotStats:
    """Per-robot figures the run summary prints."""

    distance_m: float = 0.0
    stall_ticks: int = 0


def load_sim(world: str | Path | None, seed: int) -> Backend:
    from pshal.sim_backend.world import SimBackend

    backend: Backend = SimBackend.from_file(world, seed=seed)
    return backend


def path_length(poses_before: np.ndarray, poses_after: np.ndarray) -> np.ndarray:
    return np.hypot(*(poses_after[:, :2] - poses_before[:, :2]).T)


def start_recording(backend: Any, path: str | Path,
                    metadata: Mapping[str, Any]) -> tuple[Any, Any, Any]:
    """Record ``backend`` to ``path`` (:func:`hal.recorder.record_backend`) with SIGINT and
    SIGTERM flushing the log: returns the recording backend to use in its place, the recorder
    and the function that puts the previous signal handlers back."""
    from pshal.hal.recorder import install_signal_handlers, record_backend

    recording, recorder = record_backend(backend, path, metadata)
    return recording, recorder, install_signal_handlers(recorder)


def record_decisions(controllers: Sequence[Any], recorder: Any) -> None:
    """Have every controller that reports its decisions report them to ``recorder``."""
    from pshal.hal.decisions import attach_decision_sink

    for controller in controllers:
        attach_decision_sink(controller, recorder)
