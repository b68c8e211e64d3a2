"""What the ``transport`` controller costs per robot-tick, without the simulator.

    python benchmarks/bench_controller.py                          # this tree's controller
    python benchmarks/bench_controller.py --old /tmp/ctl_old --sim-between   # vs another's
    python benchmarks/bench_controller.py --condition ebe --skip-ticks 10000 --ticks 3000

One simulated run per condition is recorded first (the default world, five robots, this
tree's controllers): every sample each robot's controller reads (odometry, laser, fiducial,
blobfinder, received messages) tick by tick, and what it commanded and sent. The recording is
then replayed into fresh controllers through fake devices that only hand back the recorded
samples (the very objects the simulator made), so the time measured is the controller's own
(``step`` and everything it calls), not the simulator's devices'.

With ``--old`` (the root of another checkout, e.g. ``git worktree add /tmp/ctl_old HEAD``, or
a folder holding just its ``controllers`` package) that ``controllers`` is loaded beside this
tree's, and both step through the same recording in one loop, tick by tick, taking turns
(which goes first alternates), so machine load and cache state fall on both alike; the report
gives each one's µs per robot-tick, the ratio of their totals and the range of the per-round
ratios. ``--sim-between`` steps a world of its own before each tick (untimed), which leaves
the caches as a real run leaves them for the controllers. ``--skip-ticks`` replays an early
stretch untimed (a later phase of learning). Every replay must repeat the recorded run's
commands and payloads tick by tick and end with the same Q-tables, tried counts and arrivals,
so the comparison also proves that the two controllers behave identically on these ticks.
Quote ratios from one run: the machine is shared.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any

from pshal.hal.backend import running
from pshal.hal.controller import robot_rngs
from pshal.hal.robot import Robot
from pshal.tools import session

CONDITIONS = ("none", "ebe", "imitation")


# -- recording -----------------------------------------------------------------------------
@dataclass
class RobotTape:
    """One robot's samples, per tick (None where the controller did not read that device)."""

    name: str
    robot_id: int
    comms_id: int | None
    odometry: list[Any] = field(default_factory=list)
    laser: list[Any] = field(default_factory=list)
    fiducial: list[Any] = field(default_factory=list)
    blobfinder: list[Any] = field(default_factory=list)
    received: list[Any] = field(default_factory=list)
    #: What the recorded run's controller commanded and sent (the replays must match it).
    commands: list[Any] = field(default_factory=list)


@dataclass
class Recording:
    condition: str
    seed: int
    options: dict[str, Any]
    times: list[float]
    tapes: list[RobotTape]


class _Tap:
    """Wraps a real device; stores what ``latest()``/``receive()`` returned at each tick."""

    def __init__(self, device: Any, store: list[Any], clock: list[int], copy: bool = False
                 ) -> None:
        self._device = device
        self._store = store
        self._clock = clock
        self._copy = copy
        self.address = device.address

    def _put(self, value: Any) -> Any:
        while len(self._store) <= self._clock[0]:
            self._store.append(None)
        if self._copy and value is not None:
            # Our own arrays: the producer may reuse its buffers after this tick.
            value = dataclasses.replace(value, ranges=value.ranges.copy(),
                                        intensity=value.intensity.copy())
        self._store[self._clock[0]] = value
        return value

    def latest(self) -> Any:
        return self._put(self._device.latest())

    def receive(self) -> Any:
        return self._put(self._device.receive())

    def __getattr__(self, name: str) -> Any:
        return getattr(self._device, name)


class _TapCommands(_Tap):
    """Also notes the commands and payloads the controller sent, as the replay does."""

    def __init__(self, device: Any, store: list[Any], clock: list[int], out: list[Any]
                 ) -> None:
        super().__init__(device, store, clock)
        self._out = out

    def set_cmd_vel(self, vx: float, va: float, vy: float = 0.0) -> None:
        self._out.append((self._clock[0], vx, va))
        self._device.set_cmd_vel(vx, va, vy)

    def set_motor_power(self, on: bool) -> None:
        self._out.append((self._clock[0], "power", on))
        self._device.set_motor_power(on)

    def send(self, payload: bytes) -> None:
        self._out.append((self._clock[0], payload))
        self._device.send(payload)


def record(condition: str, seed: int, ticks: int) -> Recording:
    """Run the default world with this tree's transport controllers for ``ticks``."""
    from pshal.controllers.transport import make_transport

    backend: Any = session.load_sim(None, seed)
    options = {**session.sim_context(backend), "condition": condition}
    clock = [0]
    tapes: list[RobotTape] = []
    taps: list[Robot] = []
    for robot in backend.robots:
        comms = robot.comms() if robot.has("comms:0") else None
        tape = RobotTape(robot.name, robot.id, comms.robot_id if comms is not None else None)
        devices: dict[str, Any] = {
            "position2d:0": _TapCommands(robot.position2d(), tape.odometry, clock,
                                         tape.commands),
            "laser:0": _Tap(robot.laser(), tape.laser, clock, copy=True),
            "fiducial:0": _Tap(robot.fiducial(), tape.fiducial, clock),
            "blobfinder:0": _Tap(robot.blobfinder(), tape.blobfinder, clock),
        }
        if comms is not None:
            devices["comms:0"] = _TapCommands(comms, tape.received, clock, tape.commands)
        tapes.append(tape)
        taps.append(Robot(robot.name, robot.id, devices))
    rngs = robot_rngs(seed, len(taps))
    controllers = [make_transport(r, g, dict(options)) for r, g in zip(taps, rngs, strict=True)]
    times: list[float] = []
    with running(backend):
        for k in range(ticks):
            clock[0] = k
            backend.step()
            now = backend.clock.now()
            times.append(now)
            for c in controllers:
                c.step(now)
    for tape in tapes:
        for store in (tape.odometry, tape.laser, tape.fiducial, tape.blobfinder, tape.received):
            store.extend([None] * (ticks - len(store)))
    return Recording(condition, seed, options, times, tapes)


# -- replay --------------------------------------------------------------------------------
class _Replay:
    """Fake devices of one robot: hand back the tape's sample of the current tick."""

    def __init__(self, samples: list[Any], clock: list[int], address: str) -> None:
        self._samples = samples
        self._clock = clock
        self.address = address

    def latest(self) -> Any:
        return self._samples[self._clock[0]]


class _ReplayPosition(_Replay):
    def __init__(self, samples: list[Any], clock: list[int], out: list[Any]) -> None:
        super().__init__(samples, clock, "position2d:0")
        self._out = out

    def set_cmd_vel(self, vx: float, va: float, vy: float = 0.0) -> None:
        self._out.append((self._clock[0], vx, va))

    def set_motor_power(self, on: bool) -> None:
        self._out.append((self._clock[0], "power", on))


class _ReplayComms(_Replay):
    def __init__(self, samples: list[Any], clock: list[int], out: list[Any], robot_id: int
                 ) -> None:
        super().__init__(samples, clock, "comms:0")
        self._out = out
        self.robot_id = robot_id
        self.dropped = 0

    def receive(self) -> Any:
        got = self._samples[self._clock[0]]
        return () if got is None else got

    def send(self, payload: bytes) -> None:
        self._out.append((self._clock[0], payload))


def _replay_robots(recording: Recording, clock: list[int]
                   ) -> tuple[list[Robot], list[list[Any]]]:
    outs: list[list[Any]] = []
    robots = []
    for tape in recording.tapes:
        out: list[Any] = []
        outs.append(out)
        devices: dict[str, Any] = {
            "position2d:0": _ReplayPosition(tape.odometry, clock, out),
            "laser:0": _Replay(tape.laser, clock, "laser:0"),
            "fiducial:0": _Replay(tape.fiducial, clock, "fiducial:0"),
            "blobfinder:0": _Replay(tape.blobfinder, clock, "blobfinder:0"),
        }
        if tape.comms_id is not None:
            devices["comms:0"] = _ReplayComms(tape.received, clock, out, tape.comms_id)
        robots.append(Robot(tape.name, tape.robot_id, devices))
    return robots, outs


def replay(recording: Recording, makes: Sequence[Callable[..., Any]],
           between: Callable[[], Any] | None = None, skip_ticks: int = 0
           ) -> tuple[list[float], list[Any]]:
    """Step fresh controllers of each factory (``make(robot, rng, options)``) through
    ``recording``, all in one loop: at every tick each factory's five controllers take their
    step, the factories in turn (the first one first on even ticks, last on odd ones), so
    machine load and cache state fall on all of them alike. Returns each factory's seconds
    spent in ``step`` (ticks from ``skip_ticks`` on) and its outputs (the identity check).

    ``between``: called before each tick, untimed — e.g. a simulator step, which leaves the
    caches as a real run leaves them for the controllers (colder than back-to-back replay)."""
    clock = [0]
    runs = []
    for make in makes:
        robots, outs = _replay_robots(recording, clock)
        rngs = robot_rngs(recording.seed, len(robots))
        controllers = [make(r, g, dict(recording.options))
                       for r, g in zip(robots, rngs, strict=True)]
        runs.append((controllers, outs))
    steps = [[c.step for c in controllers] for controllers, _ in runs]
    order = list(range(len(steps)))
    elapsed = [0.0] * len(steps)
    perf = time.perf_counter
    for k, now in enumerate(recording.times):
        clock[0] = k
        if between is not None:
            between()
        for j in (order if k % 2 == 0 else order[::-1]):
            t0 = perf()
            for step in steps[j]:
                step(now)
            if k >= skip_ticks:
                elapsed[j] += perf() - t0
    results = [(outs, [c.learner.q.tobytes() for c in controllers],
                [c.learner.tried.tobytes() for c in controllers],
                [[dataclasses.astuple(a) for a in c.arrivals] for c in controllers])
               for controllers, outs in runs]
    return elapsed, results


def load_transport(root: str | None) -> ModuleType:
    """``controllers.transport`` of this tree (None) or of the checkout at ``root``, loaded
    beside this tree's (the other tree's ``controllers`` modules are kept apart)."""
    if root is None:
        return importlib.import_module("pshal.controllers.transport")
    mine = {k: v for k, v in sys.modules.items()
            if k == "pshal" or k.startswith("pshal.")}
    for k in mine:
        del sys.modules[k]
    sys.path.insert(0, root)
    try:
        module = importlib.import_module("pshal.controllers.transport")
        if not (module.__file__ or "").startswith(root):
            raise SystemExit(f"--old {root}: imported {module.__file__} instead")
    finally:
        sys.path.remove(root)
        for k in [k for k in sys.modules if k == "pshal" or k.startswith("pshal.")]:
            del sys.modules[k]
        sys.modules.update(mine)
    return module


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--condition", choices=(*CONDITIONS, "all"), default="all")
    ap.add_argument("--ticks", type=int, default=3000, help="ticks timed per condition")
    ap.add_argument("--skip-ticks", type=int, default=0,
                    help="ticks replayed untimed first (a later phase of learning)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--rounds", type=int, default=3, help="replays (each times all controllers)")
    ap.add_argument("--old", help="root of another checkout to compare with")
    ap.add_argument("--sim-between", action="store_true",
                    help="step a simulated world before each replayed tick (untimed), so the "
                         "controllers meet the caches a real run leaves them")
    args = ap.parse_args(argv)
    new = load_transport(None)
    old = load_transport(args.old) if args.old else None
    kinds: list[tuple[str, ModuleType]] = [("new", new)] + ([("old", old)] if old else [])
    conditions = CONDITIONS if args.condition == "all" else (args.condition,)
    between = None
    if args.sim_between:
        # A world of its own, stepped with its robots commanded to drive in circles (their
        # controllers are the replayed ones; this world only does a real tick's work).
        world: Any = session.load_sim(None, args.seed + 1)
        world.configure()
        world.activate()
        for i, robot in enumerate(world.robots):
            robot.position2d().set_cmd_vel(0.2, 0.3 * (i - 2))
        between = world.step
    identical = True
    totals: dict[str, float] = {name: 0.0 for name, _ in kinds}
    for condition in conditions:
        rec = record(condition, args.seed, args.skip_ticks + args.ticks)
        robot_ticks = args.ticks * len(rec.tapes)
        times: dict[str, list[float]] = {name: [] for name, _ in kinds}
        live = [tape.commands for tape in rec.tapes]
        for _ in range(args.rounds):
            elapsed, results = replay(rec, [m.make_transport for _, m in kinds], between,
                                      args.skip_ticks)
            for (name, _), seconds, result in zip(kinds, elapsed, results, strict=True):
                times[name].append(seconds)
                if result[0] != live:
                    identical = False
                    print(f"  {condition}: the {name} replay does not repeat the recorded run")
                elif result != results[0]:
                    identical = False
                    print(f"  {condition}: the {name} replay's Q-tables or arrivals differ")
        line = [f"{condition:9s} {robot_ticks} robot-ticks:"]
        for name, _ in kinds:
            total = sum(times[name])
            totals[name] += total
            line.append(f"{name} {total / args.rounds / robot_ticks * 1e6:6.1f} µs")
        if old is not None:
            ratios = [o / n for o, n in zip(times["old"], times["new"], strict=True)]
            line.append(f"old/new {sum(times['old']) / sum(times['new']):.2f}× "
                        f"(rounds {min(ratios):.2f}–{max(ratios):.2f}×)")
        print("  ".join(line), flush=True)
    if old is not None:
        print(f"all conditions: old/new {totals['old'] / totals['new']:.2f}×")
    print("outputs identical in every replay" if identical else "OUTPUTS DIFFER")
    return 0 if identical else 1


if __name__ == "__main__":
    raise SystemExit(main())
