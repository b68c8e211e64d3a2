"""How fast the simulator runs: ticks per second, real-time factor, where the time goes.

    python benchmarks/bench_world.py                 # 5 (paper's world), 50, 500 robots
    python benchmarks/bench_world.py --robots 5 --seconds 5

Every robot gets a scripted command each tick (drive and turn, varying) and every device's
``latest()`` is read each tick, as a controller would; every sensor is computed every tick.
The time of reading samples is reported as "samples"; "other" is what the backend's own
sections do not account for. Wall-clock figures suffer on a shared machine (another process
holding the core stretches them); the CPU-time figures (``time.process_time``) count only this
process's own work and are the fairer "one core" measure there, and the fastest batch of
``BATCH`` ticks (like ``timeit``'s best-of) estimates the speed of an unloaded core. Compare
ratios measured in one run.
"""

from __future__ import annotations

import argparse
import math
import time
from typing import Any

from pshal.sim_backend.bench import generated_world
from pshal.sim_backend.world import TIMING_SECTIONS, SimBackend

#: Ticks per timed batch; the fastest batch estimates the speed without interference.
BATCH = 16


def make_backend(n_robots: int, seed: int = 0) -> SimBackend:
    """The default world for 5 robots, a generated world otherwise."""
    if n_robots == 5:
        return SimBackend.from_file(None, seed=seed)
    return SimBackend.from_config(generated_world(n_robots, seed), seed=seed)


def measure(backend: SimBackend, seconds: float = 3.0, read_samples: bool = True
            ) -> dict[str, Any]:
    """Step ``backend`` for about ``seconds`` of wall time; return its figures."""
    robots = backend.robots
    devices = [(r.position2d(), r.laser(), r.blobfinder(), r.fiducial(), r.groundtruth(),
                r.comms()) for r in robots]
    backend.configure()
    backend.activate()
    perf = time.perf_counter

    def tick(k: int) -> float:
        for i, (pos, *_rest) in enumerate(devices):
            pos.set_cmd_vel(0.4 * math.cos(0.03 * k + i), 0.9 * math.sin(0.07 * k - i))
        backend.step()
        t = perf()
        if read_samples:
            for pos, laser, blob, fid, gt, comms in devices:
                pos.latest()
                laser.latest()
                blob.latest()
                fid.latest()
                gt.latest()
                comms.receive()
        return perf() - t

    for k in range(10):  # warm-up: first-call allocations, JIT compilation
        tick(k)
    before = dict(backend.timing)
    samples_s = 0.0
    ticks = 0
    c0 = time.process_time()
    t0 = perf()
    best = math.inf
    while perf() - t0 < seconds:
        b0 = perf()
        for _ in range(BATCH):
            samples_s += tick(ticks)
            ticks += 1
        best = min(best, (perf() - b0) / BATCH)
    wall = perf() - t0
    cpu = time.process_time() - c0
    sections = {k: backend.timing[k] - before[k] for k in TIMING_SECTIONS}
    sections["samples"] = samples_s
    sections["other"] = max(wall - sum(sections.values()), 0.0)
    return {
        "robots": len(robots),
        "ticks": ticks,
        "ticks_per_s": ticks / wall,
        "real_time_factor": ticks * backend.dt_s / wall,
        "us_per_tick": 1e6 * wall / ticks,
        "cpu_real_time_factor": ticks * backend.dt_s / cpu,
        "cpu_us_per_tick": 1e6 * cpu / ticks,
        "best_us_per_tick": 1e6 * best,
        "best_real_time_factor": backend.dt_s / best,
        "us_per_tick_by_section": {k: 1e6 * v / ticks for k, v in sections.items()},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, nargs="+", default=[5, 50, 500])
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-read", action="store_true", help="do not read samples")
    args = parser.parse_args()
    for n in args.robots:
        r = measure(make_backend(n, args.seed), args.seconds, not args.no_read)
        parts = "  ".join(f"{k} {v:,.0f}" for k, v in r["us_per_tick_by_section"].items())
        print(f"{n:4d} robots: {r['ticks_per_s']:9,.0f} ticks/s  {r['real_time_factor']:8,.1f}× "
              f"real time  {r['us_per_tick']:9,.0f} µs/tick (wall)  "
              f"{r['cpu_real_time_factor']:8,.1f}×  {r['cpu_us_per_tick']:9,.0f} µs/tick (CPU)  "
              f"{r['best_real_time_factor']:8,.1f}×  {r['best_us_per_tick']:9,.0f} µs/tick "
              f"(best batch of {BATCH})\n      [wall µs: {parts}]")


if __name__ == "__main__":
    main()
