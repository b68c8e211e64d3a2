"""Wiring shared by the commands: build a backend, its controllers, run them.

This is the one place that knows both the simulator and the controllers; the packages below it
do not know each other.
"""

from __future__ import annotations

import importlib
import os
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pshal.controllers import registry as controller_registry
from pshal.hal.backend import Backend
from pshal.hal.config import load_yaml
from pshal.hal.controller import Controller, ControllerFactory, robot_rngs
from pshal.hal.errors import ConfigError, PshalError
from pshal.hal.robot import Robot


def default_controller() -> str:
    """The paper's controller once it is registered, the wander otherwise."""
    default = controller_registry.DEFAULT
    return default if default in controller_registry.CONTROLLERS else "wander"


def controller_factory(name: str) -> ControllerFactory:
    """The factory ``--controller NAME`` means, imported now.

    ``NAME`` is a built-in name (:data:`controllers.registry.CONTROLLERS`), a name another
    installed package registers in the ``pshal.controllers`` entry-point group, or
    ``package.module:factory`` importable from the current folder (put first on the import
    path, as ``python -m`` does) or from the installed packages. Anything else, and a module
    or factory that cannot be imported, is a one-line :class:`PshalError` naming it."""
    if ":" in name:
        return _import_factory(name, name, from_cwd=True)
    table = controller_registry.known()
    if name not in table:
        raise PshalError(
            f"unknown controller {name!r}; known: {', '.join(sorted(table))} "
            "(or package.module:factory for your own)"
        )
    return _import_factory(name, table[name], from_cwd=False)


def _import_factory(name: str, target: str, *, from_cwd: bool) -> ControllerFactory:
    # An entry point's value may carry extras ("mod:attr [extra]"): they do not matter here.
    module_name, _, attr = (part.strip() for part in target.split("[")[0].partition(":"))
    parts = [*module_name.split("."), *attr.split(".")]
    if not module_name or not attr or not all(p.isidentifier() for p in parts):
        raise PshalError(f"controller {name!r}: expected a controller's name or "
                         f"package.module:factory, got {target!r}")
    where = "the installed packages"
    if from_cwd:
        cwd = os.getcwd()
        where = f"the current folder ({cwd}) and the installed packages"
        if cwd not in sys.path and "" not in sys.path:
            sys.path.insert(0, cwd)
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        missing = exc.name or ""
        if missing and (module_name == missing or module_name.startswith(missing + ".")):
            raise PshalError(f"controller {name!r}: no module named {missing!r} in "
                             f"{where}") from None
        raise PshalError(f"controller {name!r}: importing {module_name!r} failed: {exc}"
                         ) from None
    except ImportError as exc:
        raise PshalError(f"controller {name!r}: importing {module_name!r} failed: {exc}"
                         ) from None
    factory: Any = module
    for part in attr.split("."):
        try:
            factory = getattr(factory, part)
        except AttributeError:
            raise PshalError(f"controller {name!r}: module {module_name!r} has no "
                             f"{attr!r}") from None
    if not callable(factory):
        raise PshalError(f"controller {name!r}: {module_name}:{attr} is not callable; "
                         "expected a factory(robot, rng, options)")
    return factory


def sensor_kernels_cached() -> bool | None:
    """Whether the simulator's compiled sensor kernels are in numba's on-disk cache, valid for
    this source and this machine, so that the first tick loads them in milliseconds (True), or
    whether the first tick compiles them (False: about 25 s on two cores). None when there is
    no telling (a numba whose cache is laid out otherwise). Looks where numba itself looks,
    ``__pycache__`` next to the module or ``NUMBA_CACHE_DIR``; takes a few milliseconds."""
    from pshal.sim_backend.sensors import _compiled

    if not _compiled.AVAILABLE:
        return True   # the numpy kernels: nothing to compile
    from numba.core.registry import CPUDispatcher

    try:
        for kernel in vars(_compiled).values():
            if not isinstance(kernel, CPUDispatcher):
                continue
            # numba's own cache, its private parts: an AttributeError if they change.
            dispatcher: Any = kernel
            cache, codegen = dispatcher._cache, dispatcher.targetctx.codegen()
            index = cache._cache_file._load_index()
            # An entry counts only if it was compiled from this code for this CPU.
            if not any(cache._index_key(key[0], codegen) == key for key in index):
                return False
    except AttributeError:
        return None
    return True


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
        key = key.strip()
        if not sep or not key:
            raise ConfigError("--set", "", item, "key=value")
        try:
            options[key] = yaml.safe_load(raw)
        except yaml.YAMLError:
            raise ConfigError("--set", key, raw, "a value as YAML writes one (0.2, fast, "
                              "true, [1, 2])") from None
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
    options: Mapping[str, Any] | Sequence[Mapping[str, Any]],
    seeds: Sequence[int | None] = (),
) -> list[Controller]:
    """One controller ``name`` per robot. ``options``: every robot's, or one mapping per
    robot (a fleet file's per-robot options, already merged with the command line's).
    Each robot's random stream is derived from the run ``seed`` (:func:`robot_rngs`) unless
    ``seeds`` gives it its own (None: derived), as a robot file's ``seed`` does."""
    factory = controller_factory(name)
    return [factory(robot, rng, robot_options)
            for robot, rng, robot_options in zip(robots, controller_rngs(seed, len(robots), seeds),
                                                 per_robot(options, len(robots)), strict=True)]


def controller_rngs(seed: int, count: int, seeds: Sequence[int | None] = ()
                    ) -> list[np.random.Generator]:
    """Each robot's generator: its own ``seeds[i]`` where given, else the one derived from the
    run seed for its place (so robots without a seed draw the streams they always drew)."""
    rngs = robot_rngs(seed, count)
    if seeds:
        if len(seeds) != count:
            raise ValueError(f"seeds: one per robot ({count}), got {len(seeds)}")
        rngs = [rng if own is None else np.random.default_rng(own)
                for rng, own in zip(rngs, seeds, strict=True)]
    return rngs


def per_robot(options: Mapping[str, Any] | Sequence[Mapping[str, Any]], count: int
              ) -> list[dict[str, Any]]:
    """``options`` as one fresh dict per robot (a mapping is every robot's)."""
    if isinstance(options, Mapping):
        return [dict(options) for _ in range(count)]
    if len(options) != count:
        raise ValueError(f"options: one mapping per robot ({count}), got {len(options)}")
    return [dict(o) for o in options]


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


def start_recording(backend: Any, path: str | Path, metadata: Mapping[str, Any], *,
                    overwrite: bool = False) -> tuple[Any, Any, Any]:
    """Record ``backend`` to ``path`` (:func:`hal.recorder.record_backend`) with SIGINT and
    SIGTERM flushing the log: returns the recording backend to use in its place, the recorder
    and the function that puts the previous signal handlers back. ``overwrite``: replace an
    existing file (the user said ``--force``)."""
    from pshal.hal.recorder import install_signal_handlers, record_backend

    recording, recorder = record_backend(backend, path, metadata, overwrite=overwrite)
    return recording, recorder, install_signal_handlers(recorder)


def record_decisions(controllers: Sequence[Any], recorder: Any) -> None:
    """Have every controller that reports its decisions report them to ``recorder``."""
    from pshal.hal.decisions import attach_decision_sink

    for controller in controllers:
        attach_decision_sink(controller, recorder)
