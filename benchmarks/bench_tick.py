"""The simulator's share of one experiment tick, old code against new, measured in one run.

    python benchmarks/bench_tick.py --old /tmp/sim_old --ticks 4000 --rounds 4
    python benchmarks/bench_tick.py --ticks 4000           # this tree only

A tick of the paper's experiment (:mod:`tools.experiment_run`) is: ``backend.step()``, then
every transport controller's ``step``. Here the tick is split in three, timed separately:

* ``step`` — ``SimBackend.step`` (comms, physics, odometry, scene, laser, blobfinder,
  fiducial);
* ``samples`` — the first ``latest()`` of every device the transport controller reads
  (position2d, laser, fiducial, blobfinder; ``comms.receive()``) and, every 5th tick,
  ``truth_poses()`` as the experiment's occupancy map does: the sample wrapping the simulator
  does on the controllers' behalf;
* ``controllers`` — the controllers' ``step`` (their ``latest()`` calls now return the samples
  already wrapped).

"sim" = step + samples is the simulator's share.

``--check`` runs no timing: each variant steps the same world and hashes, every tick, every
sample the devices hand out (type, value and read-only flag of each field, floats exactly) and
the true poses; the digests of the variants must be equal. (``recording_frame()`` is left out:
its layout belongs to the recorder and changes with it; the recorder's tests hold it to the
samples.)
``--no-numba`` makes ``import numba`` fail in the workers, so the numpy fallback runs.

Both variants run in one process, tick by tick in turn (which goes first alternates every
tick), so that whatever else the machine is doing slows both alike: the ``--old`` tree's
``sim_backend`` (e.g. a ``git worktree`` of an older commit) is imported beside this tree's,
and both share this tree's hal/, controllers/ and tools/, so the controllers' work is the
same (their ratio is a check of the method: it should be 1.00). Times are CPU µs per tick
(``time.thread_time``: a process waiting for its core is not charged for the wait); the
figures are medians over rounds, the ratios old / new of those medians. Both worlds run the
same seed, so they drive the same trajectories (checked at the end: same true poses).
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
#: The packages taken from this tree in every variant (only sim_backend varies).
SHARED_PACKAGES = ("hal", "controllers", "tools", "drivers")
PARTS = ("step", "samples", "controllers", "sim", "tick")


def _sim_backend_names() -> list[str]:
    return [k for k in sys.modules if k == "sim_backend" or k.startswith("sim_backend.")]


def _import_world_from(directory: Path) -> Any:
    """``SimBackend`` of the ``sim_backend`` package in ``directory``, imported beside the one
    already imported: its modules are taken out of ``sys.modules`` again afterwards (they keep
    working through their own references), and the ones that were there are put back. hal and
    the rest must already be imported, so that both share them."""
    saved = {k: sys.modules.pop(k) for k in _sim_backend_names()}
    sys.path.insert(0, str(directory))
    try:
        world = importlib.import_module("pshal.sim_backend.world")
    finally:
        sys.path.remove(str(directory))
        for k in _sim_backend_names():
            del sys.modules[k]
        sys.modules.update(saved)
    return world.SimBackend


class _Variant:
    """One world with its transport controllers, stepped one tick at a time, timed in parts."""

    def __init__(self, world_class: Any, seed: int, condition: str) -> None:
        from pshal.tools import session

        self.backend = backend = world_class.from_file(None, seed=seed)
        options = {**session.sim_context(backend), "condition": condition}
        self.controllers = session.build_controllers(backend.robots, "transport", seed, options)
        self.reads = [(r.position2d(), r.laser(), r.fiducial(), r.blobfinder(), r.comms())
                      for r in backend.robots]
        self.totals = dict.fromkeys(("step", "samples", "controllers"), 0.0)
        backend.configure()
        backend.activate()

    def tick(self) -> None:
        # CPU time of this thread, not wall time: a process that loses its core for a while
        # would otherwise charge the wait to whatever part it was in.
        perf = time.thread_time
        backend = self.backend
        t0 = perf()
        backend.step()
        t1 = perf()
        for pos, laser, fid, blob, comms in self.reads:
            pos.latest()
            laser.latest()
            fid.latest()
            blob.latest()
            comms.receive()
        if backend.clock.ticks % 5 == 0:
            backend.truth_poses().tolist()
        t2 = perf()
        now = backend.clock.now()
        for c in self.controllers:
            c.step(now)
        t3 = perf()
        totals = self.totals
        totals["step"] += t1 - t0
        totals["samples"] += t2 - t1
        totals["controllers"] += t3 - t2

    def take(self, ticks: int) -> dict[str, float]:
        """Mean µs per tick of each part since the last ``take``."""
        us = {k: 1e6 * v / ticks for k, v in self.totals.items()}
        self.totals = dict.fromkeys(self.totals, 0.0)
        us["sim"] = us["step"] + us["samples"]
        us["tick"] = us["sim"] + us["controllers"]
        return us


def worker(old: Path | None, ticks: int, warmup: int, rounds: int, seed: int,
           condition: str) -> dict[str, Any]:
    """Both variants in this process, stepped tick by tick in turn (which one goes first
    alternates every tick); per round, each variant's mean µs per tick of each part."""
    import pshal.sim_backend as sim_backend
    import pshal.tools.session  # noqa: F401  (hal and tools first: both variants share them)
    from pshal.sim_backend.world import SimBackend

    classes = {"new": SimBackend}
    paths = {"new": str(Path(sim_backend.__file__).resolve().parent)}
    if old is not None:
        with tempfile.TemporaryDirectory(prefix="bench_tick_") as tmp:
            # A directory holding only the old sim_backend: nothing else can come from there.
            (Path(tmp) / "sim_backend").symlink_to(old.resolve() / "sim_backend")
            classes = {"old": _import_world_from(Path(tmp)), **classes}
            paths["old"] = str((old / "sim_backend").resolve())
    variants = {name: _Variant(cls, seed, condition) for name, cls in classes.items()}
    order = list(variants.values())
    for k in range(warmup):
        for v in order if k % 2 else order[::-1]:
            v.tick()
    for v in order:
        v.take(1)
    per_round: dict[str, list[dict[str, float]]] = {name: [] for name in variants}
    for _ in range(rounds):
        for k in range(ticks):
            for v in order if k % 2 else order[::-1]:
                v.tick()
        for name, v in variants.items():
            per_round[name].append(v.take(ticks))
    truths = [v.backend.truth_poses().tolist() for v in order]
    return {"rounds": per_round, "sim_backend": paths,
            "same_trajectories": all(t == truths[0] for t in truths)}


def _feed(h: Any, value: Any) -> None:
    """Hash ``value`` exactly: type names, floats bit for bit, arrays with dtype, shape and
    the read-only flag, dataclasses field by field."""
    import dataclasses

    import numpy as np

    h.update(type(value).__name__.encode())
    if isinstance(value, np.ndarray):
        h.update(f"{value.dtype.str}{value.shape}{value.flags.writeable}".encode())
        h.update(np.ascontiguousarray(value).tobytes())
    elif isinstance(value, float | np.floating):
        h.update(float(value).hex().encode())
    elif isinstance(value, bool | int | np.integer | str | bytes | type(None)):
        h.update(repr(value).encode())
    elif isinstance(value, tuple | list):
        h.update(str(len(value)).encode())
        for v in value:
            _feed(h, v)
    elif dataclasses.is_dataclass(value):
        for f in dataclasses.fields(value):
            _feed(h, getattr(value, f.name))
    else:
        raise TypeError(f"cannot hash {type(value).__name__}")


def digest(ticks: int, seed: int, condition: str) -> dict[str, Any]:
    """Step the experiment's world ``ticks`` times; the SHA-256 of everything it published."""
    import hashlib

    import pshal.sim_backend as sim_backend
    from pshal.hal.backend import running
    from pshal.sim_backend.sensors import _compiled
    from pshal.sim_backend.world import SimBackend
    from pshal.tools import session

    backend = SimBackend.from_file(None, seed=seed)
    options = {**session.sim_context(backend), "condition": condition}
    controllers = session.build_controllers(backend.robots, "transport", seed, options)
    devices = [[r.device(a) for a in ("position2d:0", "laser:0", "fiducial:0", "blobfinder:0",
                                      "groundtruth:0")] for r in backend.robots]
    h = hashlib.sha256()
    with running(backend):
        clock = backend.clock
        for _ in range(ticks):
            backend.step()
            for devs in devices:
                for d in devs:
                    sample = d.latest()
                    _feed(h, sample)
                    if d.latest() is not sample:
                        raise AssertionError(f"{d.address}: latest() changed within a tick")
            _feed(h, backend.truth_poses())
            for c in controllers:
                c.step(clock.now())
    return {"digest": h.hexdigest(), "ticks": ticks, "numba": _compiled.AVAILABLE,
            "sim_backend": str(Path(sim_backend.__file__).resolve().parent)}


def _overlay(tree: Path, into: Path) -> Path:
    """A directory for PYTHONPATH: ``sim_backend`` from ``tree``, the rest from this tree."""
    into.mkdir(parents=True, exist_ok=True)
    (into / "sim_backend").symlink_to(tree.resolve() / "sim_backend")
    for name in SHARED_PACKAGES:
        if (ROOT / name).is_dir():
            (into / name).symlink_to(ROOT / name)
    return into


def _run_variant(path: Path, args: argparse.Namespace) -> dict[str, Any]:
    env = {**os.environ, "PYTHONPATH": str(path)}
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", "--ticks", str(args.ticks),
           "--warmup", str(args.warmup), "--seed", str(args.seed), "--condition",
           args.condition]
    if args.check:
        cmd.append("--check")
    if args.no_numba:
        cmd.append("--no-numba")
    out = subprocess.run(cmd, env=env, cwd=tempfile.gettempdir(), check=True,
                         capture_output=True, text=True)
    result: dict[str, Any] = json.loads(out.stdout.strip().splitlines()[-1])
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--old", type=Path, help="a tree whose sim_backend is the baseline")
    parser.add_argument("--ticks", type=int, default=4000, help="timed ticks per round")
    parser.add_argument("--warmup", type=int, default=200, help="untimed ticks first")
    parser.add_argument("--rounds", type=int, default=4)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--condition", default="none", help="none, ebe or imitation")
    parser.add_argument("--check", action="store_true",
                        help="compare digests of every published sample instead of timing")
    parser.add_argument("--no-numba", action="store_true",
                        help="run the workers without numba (the numpy fallback)")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        if args.no_numba:
            sys.modules["numba"] = None  # type: ignore[assignment]  # import numba fails
        if args.check:
            print(json.dumps(digest(args.ticks, args.seed, args.condition)))
        else:
            print(json.dumps(worker(args.old, args.ticks, args.warmup, args.rounds, args.seed,
                                    args.condition)))
        return
    with tempfile.TemporaryDirectory(prefix="bench_tick_") as tmp:
        variants = {"new": _overlay(ROOT, Path(tmp) / "new")}
        if args.old is not None:
            variants = {"old": _overlay(args.old, Path(tmp) / "old"), **variants}
        if args.check:
            found = {name: _run_variant(path, args) for name, path in variants.items()}
            for name, res in found.items():
                print(f"{name:>3} ({res['sim_backend']}, numba {res['numba']}): "
                      f"{res['ticks']} ticks, sha256 {res['digest']}")
            same = len({res["digest"] for res in found.values()}) == 1
            print("identical" if same else "DIFFERENT")
            sys.exit(0 if same else 1)
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", "--ticks", str(args.ticks),
           "--warmup", str(args.warmup), "--rounds", str(args.rounds), "--seed", str(args.seed),
           "--condition", args.condition]
    if args.old is not None:
        cmd += ["--old", str(args.old.resolve())]
    out = subprocess.run(cmd, cwd=tempfile.gettempdir(), check=True, capture_output=True,
                         text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    found = json.loads(out.stdout.strip().splitlines()[-1])
    results: dict[str, list[dict[str, float]]] = found["rounds"]
    for r in range(args.rounds):
        for name, runs in results.items():
            print(f"round {r + 1} {name:>3}: " + "  ".join(
                f"{k} {runs[r][k]:7.1f}" for k in PARTS) + " µs/tick")
    print(f"\nmedian over {args.rounds} rounds of {args.ticks} ticks, CPU µs per tick (5 robots, "
          f"transport, condition {args.condition}, variants interleaved tick by tick):")
    medians = {name: {k: statistics.median(x[k] for x in runs) for k in PARTS}
               for name, runs in results.items()}
    for name, m in medians.items():
        print(f"  {name:>3} ({found['sim_backend'][name]}): "
              + "  ".join(f"{k} {m[k]:7.1f}" for k in PARTS))
    if "old" in medians:
        old, new = medians["old"], medians["new"]
        print("  old / new: " + "  ".join(f"{k} {old[k] / new[k]:5.2f}×" for k in PARTS))
        ratios = [o["sim"] / n["sim"] for o, n in zip(results["old"], results["new"],
                                                      strict=True)]
        print("  sim ratio per round: " + " ".join(f"{x:.2f}" for x in ratios))
        print(f"  both drove the same trajectories: {found['same_trajectories']}")


if __name__ == "__main__":
    main()
