"""Wiring shared by the commands: build a backend, its controllers, run them.

This is the one place that knows both the simulator and the controllers; the packages below it
do not know each other.
"""

from __future__ import annotations

import importlib
import os
import signal
import sys
import threading
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np
import structlog

from pshal.controllers import registry as controller_registry
from pshal.hal.backend import Backend
from pshal.hal.config import load_yaml
from pshal.hal.controller import Controller, ControllerFactory, robot_rng, robot_rngs
from pshal.hal.errors import ConfigError, PshalError
from pshal.hal.robot import Robot

log = structlog.get_logger(__name__)


def default_controller() -> str:
    """The paper's controller once it is registered, the wander otherwise."""
    default = controller_registry.DEFAULT
    return default if default in controller_registry.CONTROLLERS else "wander"


def world_run_hints(world: str | Path | None) -> tuple[str | None, float]:
    """The controller a world file names for its robots (a Stage world's ``ctrl``) and its
    run length (Stage's ``quit_time``, s; 0: none)."""
    from pshal.sim_backend.worldfile import world_run_hints as hints

    return hints(world)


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
    ids: Sequence[int] | None = None,
) -> list[Controller]:
    """One controller ``name`` per robot. ``options``: every robot's, or one mapping per
    robot (a fleet file's per-robot options, already merged with the command line's).
    Each robot's random stream is derived from the run ``seed`` (:func:`controller_rngs`:
    from its place, or from its id where ``ids`` are given) unless ``seeds`` gives it its own
    (None: derived), as a robot file's ``seed`` does."""
    factory = controller_factory(name)
    rngs = controller_rngs(seed, len(robots), seeds, ids)
    return [factory(robot, rng, robot_options)
            for robot, rng, robot_options in zip(robots, rngs, per_robot(options, len(robots)),
                                                 strict=True)]


def controller_rngs(seed: int, count: int, seeds: Sequence[int | None] = (),
                    ids: Sequence[int] | None = None) -> list[np.random.Generator]:
    """Each robot's generator: its own ``seeds[i]`` where given, else the one derived from the
    run seed for its place (so robots without a seed draw the streams they always drew) or,
    with ``ids``, for its id: ``SeedSequence(seed, spawn_key=(id,))``, which is
    ``SeedSequence(seed).spawn(n)[id]``, so a fleet whose ids are its places 0..n-1 draws
    exactly what it drew by place, and two single-robot processes with ids 1 and 2 (each
    robot 0 of its own file) draw different streams from the same run seed."""
    if ids is None:
        rngs = robot_rngs(seed, count)
    else:
        if len(ids) != count:
            raise ValueError(f"ids: one per robot ({count}), got {len(ids)}")
        rngs = [robot_rng(seed, i) for i in ids]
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
                    overwrite: bool = False, attachments: Mapping[str, bytes] = {},
                    wall_time: bool = False) -> tuple[Any, Any]:
    """Record ``backend`` to ``path`` (:func:`hal.recorder.record_backend`): returns the
    recording backend to use in its place and the recorder. A signal stops the run at a tick
    boundary (:func:`stop_on_signals`), and closing the backend finishes the log.
    ``attachments``: files to store in the log (name → bytes); ``wall_time``: stamp the log
    with Unix-epoch time (real robots); ``overwrite``: replace an existing file (the user
    said ``--force``)."""
    from pshal.hal.recorder import record_backend

    return record_backend(backend, path, metadata, overwrite=overwrite,
                          attachments=attachments, wall_time=wall_time)


#: Option names whose values never go into a log (a fleet's key lives in its own file, but an
#: option of this name would be one too).
SECRET_NAMES = frozenset({"key", "secret", "password", "token", "passphrase"})


def without_secrets(value: Any) -> Any:
    """``value`` with the value of every mapping key in :data:`SECRET_NAMES` replaced."""
    if isinstance(value, Mapping):
        return {k: "<not recorded>" if str(k).lower() in SECRET_NAMES else without_secrets(v)
                for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [without_secrets(v) for v in value]
    return value


def run_attachments(*, world: str | None = None, robot_file: str | None = None,
                    options: Any = None) -> dict[str, bytes]:
    """What a recording stores beside the run: the world file (the built-in one when none is
    given) or the robot file, and the controller's resolved options (one mapping, or one per
    robot), as JSON — with no secret (:func:`without_secrets`)."""
    import yaml

    from pshal.hal import logschema as ls

    out: dict[str, bytes] = {}
    if robot_file is not None:
        text = Path(robot_file).read_text()
        parsed = yaml.safe_load(text)
        if without_secrets(parsed) != parsed:
            text = yaml.safe_dump(without_secrets(parsed), sort_keys=False)
        out[Path(robot_file).name] = text.encode()
    else:
        from pshal.sim_backend.worldfile import default_world_path

        path = Path(world) if world else Path(default_world_path())
        out[path.name] = path.read_bytes()
    if options is not None:
        out["controller_options.json"] = ls.dumps(without_secrets(options))
    return out


def controller_specs(robots: Sequence[Robot], seed: int,
                     options: Sequence[Mapping[str, Any]], seeds: Sequence[int | None],
                     ids: Sequence[int]) -> list[dict[str, Any]]:
    """Per robot, what a replay needs to build its controller again: its options and its
    random stream (``seed``/``stream``: :func:`hal.controller.robot_rng`, or ``own_seed``:
    the robot file's seed), as :func:`controller_rngs` draws them."""
    out = []
    for robot, opts, own, ident in zip(robots, options, seeds, ids, strict=True):
        rng: dict[str, Any] = ({"own_seed": own} if own is not None
                               else {"seed": seed, "stream": ident})
        out.append({"robot": robot.name, "options": without_secrets(dict(opts)), **rng})
    return out


def record_decisions(controllers: Sequence[Any], recorder: Any) -> None:
    """Have every controller that reports its decisions report them to ``recorder``."""
    from pshal.hal.decisions import attach_decision_sink

    for controller in controllers:
        attach_decision_sink(controller, recorder)


# -- signals ----------------------------------------------------------------------------------

#: The signals :func:`stop_on_signals` turns into an :class:`Interrupted`: Ctrl-C, and what
#: systemd, ``timeout`` and ``docker stop`` (SIGTERM) or a closed terminal or ssh hang-up
#: (SIGHUP) send.
STOP_SIGNALS: tuple[signal.Signals, ...] = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class Interrupted(KeyboardInterrupt):
    """Ctrl-C, or SIGTERM or SIGHUP turned into the same stop: a ``KeyboardInterrupt``, so
    every ``except KeyboardInterrupt`` and :func:`hal.backend.running` stop the robots as for
    Ctrl-C, carrying the signal (``signum``) that the command line names and exits with
    (128 + signum)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)


class SignalStop:
    """What :func:`stop_on_signals` yields: a :class:`hal.runner.RunObserver` for the runner
    (``observers=[stop]``), so that a signal arriving during a tick stops the run at the end
    of it, never half-way (a recording then holds no tick of which some robots' commands are
    missing)."""

    def __init__(self) -> None:
        self.in_tick = False
        self.pending: int | None = None

    def tick(self, now: float, stepped: Sequence[bool] | None) -> None:
        self.in_tick = True

    def tick_done(self, now: float) -> None:
        self.in_tick = False
        if self.pending is not None:
            signum, self.pending = self.pending, None
            raise Interrupted(signum)


@contextmanager
def stop_on_signals(signals: Sequence[int] = STOP_SIGNALS) -> Iterator[SignalStop]:
    """While inside, SIGINT, SIGTERM and SIGHUP raise :class:`Interrupted` in the main thread,
    the path Ctrl-C takes: the runner stops the controllers, :func:`hal.backend.running`
    deactivates (zero velocity, motors off) and closes (STOP, CLOSE) every robot. A runner
    given the yielded :class:`SignalStop` as an observer raises it at the end of the tick
    the signal arrived in (a tick boundary); elsewhere it is raised at once. Only the first
    signal raises: one arriving while the robots are being stopped is logged and ignored, so
    a second Ctrl-C or a repeated SIGTERM cannot cut the stopping short. A signal ignored when
    this starts (SIG_IGN, as ``nohup`` leaves SIGHUP) stays ignored. The previous handlers are
    back on leaving. Off the main thread (where Python cannot take signals) it does nothing.

        with session.stop_on_signals() as stop, running(backend):
            FixedRateRunner(backend, controllers, observers=[stop]).run(duration_s=60)
    """
    stop = SignalStop()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return
    raised: list[int] = []

    def handler(signum: int, frame: FrameType | None) -> None:
        if raised:
            log.warning("signal ignored: the robots are being stopped",
                        signal=signal.Signals(signum).name, first=signal.Signals(raised[0]).name)
            return
        raised.append(signum)
        if stop.in_tick:
            stop.pending = signum       # raised at the end of this tick
            return
        raise Interrupted(signum)

    previous: dict[int, Any] = {}
    try:
        for signum in signals:
            if signal.getsignal(signum) is signal.SIG_IGN:
                continue
            previous[signum] = signal.signal(signum, handler)
        yield stop
    finally:
        for signum, old in previous.items():
            signal.signal(signum, old)


#: The signal an operator sends to resume the robots held for them (``resume: operator``).
RESUME_SIGNAL = signal.SIGUSR1


@contextmanager
def resume_on_signal(backend: Any, signum: int = RESUME_SIGNAL) -> Iterator[None]:
    """While inside, ``kill -USR1 PID`` is the operator's word: every held robot of
    ``backend`` (a hardware backend with ``health()`` and ``resume(name)``) is resumed — a
    robot held for an operator (``faults: {resume: operator}``) goes on at the backend's next
    check once its devices are back; the rest resume by themselves anyway. Off the main
    thread it does nothing; the previous handler is back on leaving."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signo: int, frame: FrameType | None) -> None:
        held = [h.name for h in backend.health() if h.state == "held"]
        for name in held:
            backend.resume(name)
        log.warning("operator resume", robots=held or "none held")

    previous = signal.signal(signum, handler)
    try:
        yield
    finally:
        signal.signal(signum, previous)
