"""Stage's own kinds of world, loaded from Stage world files, timed beside Stage's figures.

    python benchmarks/bench_stage.py                   # all three worlds, ~4 s each
    python benchmarks/bench_stage.py --seconds 2 --only fasr

The worlds are written as Stage ``.world`` files (pshal's built-in ``pioneer.inc``,
``sick.inc`` and ``map.inc``) into a temporary folder, with a 16 × 16 m bitmap floorplan
drawn from a seeded generator (a framed cave of random blocks, like Stage's ``cave.png``),
and loaded exactly as ``pshal run FILE.world`` loads them:

* ``pioneers5``: 5 Pioneer 2DX with a 180-sample SICK laser (sick.inc's), wandering, 100 ms
  steps — Stage 4.3: 111–136× real time (``shared/STAGE.md`` §1);
* ``fasr``: 20 Pioneers with 32-sample 5 m lasers and a fiducial finder, 20 ms steps, as in
  Stage's ``fasr.world`` — Stage 56–75×;
* ``bitmap``: one Pioneer with its 16-sonar ring and the SICK laser in the bitmap floorplan —
  reported (Stage has no figure for it).

Every robot runs pshal's wander controller (the ``ctrl "wander"`` of the world file) and
every sensor of every robot is computed every step (pshal has no "only when subscribed":
blobfinder, fiducial and comms run too). The real-time factor is simulated seconds over wall
seconds of stepping the world and the controllers (loading excluded, as in Stage's figures);
the median of batches of ``BATCH`` steps, and the best batch. The ``CPU`` column is the same
median over this process's CPU seconds: on a shared machine it moves less than wall time, so
before/after comparisons quote it. Run under ``nice`` on a shared machine and compare figures
of one run.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from pshal.sim_backend.world import SimBackend

#: Steps per timed batch.
BATCH = 50

#: Stage 4.3's real-time factors on this kind of machine (shared/STAGE.md §1), and the goals.
STAGE = {"pioneers5": ("111–136×", 500.0), "fasr": ("56–75×", 200.0), "bitmap": ("–", None)}

HEAD = 'include "pioneer.inc"\ninclude "sick.inc"\ninclude "map.inc"\nresolution 0.02\n'
FLOOR = 'floorplan( name "cave" size [ 16 16 0.8 ] pose [ 0 0 0 0 ] bitmap "cave.png" )\n'


def cave(path: Path, seed: int = 7, pixels: int = 256) -> Path:
    """A framed floorplan of random dark blocks (1 px = 6.25 cm over 16 m), kept clear in
    the middle and in the start corners."""
    from PIL import Image

    rng = np.random.default_rng(seed)
    dark = np.zeros((pixels, pixels), dtype=bool)
    dark[:3, :] = dark[-3:, :] = dark[:, :3] = dark[:, -3:] = True
    for _ in range(40):
        r, c = rng.integers(10, pixels - 30, size=2)
        h, w = rng.integers(4, 24, size=2)
        dark[r:r + h, c:c + w] = True
    clear = pixels // 4
    dark[clear:3 * clear, clear:3 * clear] = False     # the middle, where robots start
    Image.fromarray(np.where(dark, 0, 255).astype(np.uint8), mode="L").save(path)
    return path


def _grid(n: int, spacing: float, centre: tuple[float, float]) -> list[tuple[float, float]]:
    side = int(np.ceil(np.sqrt(n)))
    x0 = centre[0] - spacing * (side - 1) / 2
    y0 = centre[1] - spacing * (side - 1) / 2
    return [(x0 + spacing * (k % side), y0 + spacing * (k // side)) for k in range(n)]


def world_text(name: str) -> str:
    if name == "pioneers5":
        bots = "".join(f'bot( name "r{k}" pose [ {x:.2f} {y:.2f} 0 {37 * k} ] )\n'
                       for k, (x, y) in enumerate(_grid(5, 1.2, (0.0, 0.0))))
        return (HEAD + "interval_sim 100\n" + FLOOR
                + 'define bot pioneer2dx_base_no_sonar ( sicklaser( ) ctrl "wander" )\n' + bots)
    if name == "fasr":
        bots = "".join(f'autorob( name "r{k}" pose [ {x:.2f} {y:.2f} 0 {53 * k} ] )\n'
                       for k, (x, y) in enumerate(_grid(20, 0.8, (0.0, 0.0))))
        return (HEAD + "interval_sim 20\n" + FLOOR
                + 'model( name "source" pose [ -2.5 -2.5 0 0 ] size [ 0.2 0.2 0.5 ] '
                  "fiducial_return 1 )\n"
                + 'model( name "sink" pose [ 2.5 2.5 0 0 ] size [ 0.2 0.2 0.5 ] '
                  "fiducial_return 2 )\n"
                + "define autorob pioneer2dx_base_no_sonar ( sicklaser( samples 32 range_max 5 )"
                  ' fiducial( range_max 8 range_max_id 5 fov 180 ) ctrl "wander" )\n' + bots)
    if name == "bitmap":
        return (HEAD + "interval_sim 100\n" + FLOOR
                + 'pioneer2dx( name "r0" pose [ 0 0 0 30 ] sicklaser( ) ctrl "wander" )\n')
    raise ValueError(name)


def measure(path: Path, seconds: float) -> dict[str, Any]:
    from pshal.tools import session

    t0 = time.perf_counter()
    sim = SimBackend.from_file(path, seed=1)
    controllers = session.build_controllers(sim.robots, "wander", 1, session.sim_context(sim))
    sim.activate()
    load_s = time.perf_counter() - t0
    dt = sim.dt_s
    clock = sim.clock

    def steps(n: int) -> None:
        for _ in range(n):
            sim.step()
            now = clock.now()
            for c in controllers:
                c.step(now)

    steps(20)        # warm-up: compilation, first allocations
    rates, cpu_rates = [], []
    start = time.perf_counter()
    while time.perf_counter() - start < seconds or len(rates) < 3:
        b0, c0 = time.perf_counter(), time.process_time()
        steps(BATCH)
        c1 = time.process_time()
        rates.append(BATCH * dt / (time.perf_counter() - b0))
        if c1 > c0:     # a batch shorter than the CPU clock's tick has no CPU figure
            cpu_rates.append(BATCH * dt / (c1 - c0))
    spec = sim.spec
    out = {"robots": len(spec.robots), "walls": len(spec.walls), "step_ms": dt * 1000,
           "laser": spec.laser.samples, "sonar": 0 if spec.model.sonar is None
           else len(spec.model.sonar.poses), "load_s": load_s,
           "median": statistics.median(rates), "best": max(rates), "batches": len(rates),
           "cpu": statistics.median(cpu_rates) if cpu_rates else float("nan")}
    sim.close()
    return out


def main() -> None:
    import logging

    import structlog

    structlog.configure(wrapper_class=structlog.make_filtering_bound_logger(logging.WARNING))
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=4.0, help="wall seconds per world")
    parser.add_argument("--only", choices=sorted(STAGE), action="append", default=None)
    args = parser.parse_args()
    names = args.only or ["pioneers5", "fasr", "bitmap"]
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        cave(folder / "cave.png")
        print(f"{'world':10} {'robots':>6} {'step':>6} {'laser':>5} {'sonar':>5} {'walls':>5} "
              f"{'pshal median':>13} {'best':>8} {'CPU':>7} {'Stage 4.3':>10} {'goal':>6} "
              f"{'x Stage':>8}")
        for name in names:
            path = folder / f"{name}.world"
            path.write_text(world_text(name))
            r = measure(path, args.seconds)
            stage, goal = STAGE[name]
            low = float(stage.split("–")[0]) if stage != "–" else None
            goal_s = "" if goal is None else f"{goal:.0f}×"
            times_stage = "" if low is None else f"{r['median'] / low:.1f}"
            print(f"{name:10} {r['robots']:6d} {r['step_ms']:4.0f}ms {r['laser']:5d} "
                  f"{r['sonar']:5d} {r['walls']:5d} {r['median']:12.0f}× {r['best']:7.0f}× "
                  f"{r['cpu']:6.0f}× "
                  f"{stage:>10} {goal_s:>6} {times_stage:>8}")
        print("x Stage: pshal's median over the low end of Stage's range. CPU: simulated "
              "seconds over this process's CPU seconds (median of batches): on a shared "
              "machine steadier than wall time, for before/after comparisons.")

if __name__ == "__main__":
    main()
