"""Where recording's cost in the simulating process goes: one part switched off at a time.

    python benchmarks/bench_record_parts.py                    # transport, 150 rounds
    python benchmarks/bench_record_parts.py wander --rounds 300

The paper's world with five robots and 361-beam lasers (``bench_mcap.world``) is built
several times in one process, unrecorded and recorded, and the recorded copies have parts of
the recording switched off on the instance (private attributes: this is a developer's tool):

- ``full``: recording as it is (the default mode of ``bench_mcap.py``);
- ``no commands``: velocity commands neither journaled nor wrapped;
- ``ring only``: and each tick's frame only copied into the ring (no operation, no hand-over:
  the writer process idles);
- ``no hand-over``: and the frame built but dropped;
- ``sim packing only``: and the recorder not called after a step (the simulator still packs
  its record);
- ``wrappers only``: and the simulator not packing either.

Each round runs a block of ``--block`` ticks of every copy, in a shuffled (seeded) order; the
garbage collector is off while measuring (a full collection would land on whichever copy is
running). Reported: CPU µs per tick of each copy and what it adds to the unrecorded one. The
difference between two neighbouring lines is what that part costs. The machine is shared and
noisy: compare the lines of one run.
"""

from __future__ import annotations

import argparse
import gc
import logging
import random
import sys
import time
from pathlib import Path
from tempfile import TemporaryDirectory
from typing import Any

import structlog

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_mcap as bm  # a sibling script

VARIANTS = ("full", "no commands", "ring only", "no hand-over", "sim packing only",
            "wrappers only")


def _switch_off(name: str, backend: Any) -> None:
    """Switch off, on this recorded copy, what ``name`` leaves out (see the docstring)."""
    level = VARIANTS.index(name)
    recorder = backend.recorder
    if level >= 1:                       # no commands: neither journaled nor wrapped
        for robot in backend.robots:
            device = robot.position2d()
            device.set_cmd_vel = device._inner.set_cmd_vel
        backend._take_commands = None
        backend.inner.command_journal = None
    if level == 2:                       # the frame copied into the ring, nothing else
        ring = recorder._proc.ring

        def ring_only(t: float, frame: Any, commands: Any = ()) -> None:
            recorder.now = t
            ring.put(frame)
            ring._consumed = ring.head   # never full: nobody reads it
        backend.inner.record_ticks(ring_only)
    if level == 3:
        backend.inner.record_ticks(lambda t, frame, commands=(): None)
    if level >= 4:                       # the recorder not called after a step
        backend.inner.record_ticks(None)
    if level >= 5:
        backend.inner.sensing.recording = False


def main() -> None:
    structlog.configure(wrapper_class=structlog.make_filtering_bound_logger(logging.INFO))
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("controller", nargs="?", default="transport",
                        choices=("wander", "transport", "reads-all"))
    parser.add_argument("--rounds", type=int, default=150)
    parser.add_argument("--block", type=int, default=20)
    args = parser.parse_args()
    with TemporaryDirectory() as tmp:
        runs: dict[str, tuple[Any, list[Any]]] = {
            "unrecorded": bm.build(None, args.controller, Path(tmp) / "none.mcap")}
        for i, name in enumerate(VARIANTS):
            backend, controllers = bm.build({}, args.controller, Path(tmp) / f"{i}.mcap")
            _switch_off(name, backend)
            runs[name] = (backend, controllers)
        cpu = dict.fromkeys(runs, 0.0)
        order = list(runs.items())
        shuffle = random.Random(0).shuffle
        gc.collect()
        gc.disable()
        try:
            for _ in range(args.rounds):
                shuffle(order)
                for name, (backend, controllers) in order:
                    c0 = time.process_time()
                    for _ in range(args.block):
                        bm.step(backend, controllers)
                    cpu[name] += time.process_time() - c0
        finally:
            gc.enable()
        for backend, _ in runs.values():
            backend.deactivate()
            backend.close()
    ticks = args.rounds * args.block
    base = cpu["unrecorded"]
    print(f"== recording's parts, controller {args.controller}, {ticks} ticks each, "
          f"shuffled blocks of {args.block}, GC off ==")
    for name, total in cpu.items():
        added = "" if name == "unrecorded" else (
            f"  {(total - base) / ticks * 1e6:+6.1f} µs  {(total / base - 1) * 100:+5.1f} %")
        print(f"{name:18s} {total / ticks * 1e6:7.1f} µs/tick{added}")


if __name__ == "__main__":
    main()
