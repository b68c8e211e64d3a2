"""The controller contract (as small as Gymnasium's ``Env``).

A controller is a plain object bound to one :class:`~hal.robot.Robot`. Each tick the runner
calls ``step(now)``: read the latest samples, decide, command. It owns no loop, no thread, no
wall clock and no global random state: its randomness comes from the generator it was built
with, so the same seed gives the same run.

A controller factory has the signature ``factory(robot, rng, options) -> Controller``.
``options`` holds the user's options (``--options FILE``, ``--set key=value``) and what the
runner tells every controller in advance (:data:`CONTEXT_KEYS`); a controller checks the
user's options and raises :class:`~hal.errors.ConfigError` for an unknown or bad one.

Optional: ``summary() -> dict`` (per-robot figures ``pshal run`` prints at the end) and
``summary_legend`` (a mapping from each of those names to a few words saying what it means).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, Protocol, runtime_checkable

import numpy as np

from pshal.hal.robot import Robot


@runtime_checkable
class Controller(Protocol):
    def step(self, now: float) -> None:
        """Read sensors, decide and command; ``now`` is the backend clock's time in seconds."""
        ...


ControllerFactory = Callable[[Robot, np.random.Generator, Mapping[str, Any]], Controller]

#: Options the runner adds for every controller, as a lab knows its room in advance: the
#: beacons (a list of ``{name, id, x, y}``, world frame, m), the arena's size ``(x, y)`` in m
#: and the tick length ``dt_s`` in s (simulation). A controller that does not use them
#: accepts and ignores them.
CONTEXT_KEYS = frozenset({"beacons", "arena_size", "dt_s"})


def robot_rng(seed: int, index: int) -> np.random.Generator:
    """The generator of robot ``index`` (its place, or its id on real robots), derived from
    the run seed: ``SeedSequence(seed, spawn_key=(index,))``, which is exactly
    ``SeedSequence(seed).spawn(n)[index]``, so robots 0..n-1 draw what :func:`robot_rngs`
    gives them."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(int(index),)))


def robot_rngs(seed: int, count: int) -> list[np.random.Generator]:
    """One independent generator per robot, derived from the run seed (numpy SeedSequence)."""
    return [robot_rng(seed, i) for i in range(count)]
