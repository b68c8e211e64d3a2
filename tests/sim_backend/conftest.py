"""Small worlds for the simulator's tests, built in code rather than files."""

from __future__ import annotations

import copy
from collections.abc import Callable, Iterator
from typing import Any

import pytest

from pshal.hal.config import ConfigNode
from pshal.sim_backend.world import SimBackend

BASE_WORLD: dict[str, Any] = {
    "arena": {"size": [6, 4]},
    "robots": [{"name": "r0", "pose": [0, 0, 0]}],
    "odometry": {"trans_noise": 0.0, "rot_noise": 0.0, "drift_noise": 0.0},
}

WorldFactory = Callable[..., ConfigNode]
SimFactory = Callable[..., SimBackend]


def _node(**sections: Any) -> ConfigNode:
    value = copy.deepcopy(BASE_WORLD)
    value.update(copy.deepcopy(sections))
    return ConfigNode(value, "test.yaml")


@pytest.fixture
def world_node() -> WorldFactory:
    """``world_node(robots=[...], ...)``: a world file's contents, sections replaced."""
    return _node


@pytest.fixture
def sim() -> Iterator[SimFactory]:
    """``sim(seed=0, robots=[...], ...)``: a configured, active backend for such a world."""
    made: list[SimBackend] = []

    def factory(seed: int = 0, **sections: Any) -> SimBackend:
        backend = SimBackend.from_config(_node(**sections), seed=seed)
        backend.configure()
        backend.activate()
        made.append(backend)
        return backend

    yield factory
    for backend in made:
        backend.close()
