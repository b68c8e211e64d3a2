"""Time the simulator's sensor kernels: µs per call for 5, 50 and 500 robots.

The 5-robot world is the paper's (8 × 6 m arena, 2 beacons, Pioneer 2DX boxes); larger fleets
get an arena scaled to keep the density (50: ~25 × 19 m, 500: ~80 × 60 m) and two beacons per
five robots. Each robot carries the default laser (361 beams, 8 m), blobfinder (80 columns,
12 m) and fiducial sensor (8 m).

    python benchmarks/bench_sensors.py            # 5, 50, 500 robots
    python benchmarks/bench_sensors.py 5 --repeat 20 --kernel numba

Times are process CPU time per call (best of the repeats, all cases interleaved); "tick" is a
whole tick of sensing: the scene plus the three sensors. The numba kernels are compiled (or
loaded from their cache) before timing.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import timeit
from collections.abc import Callable
from typing import Any

import numpy as np

from pshal.sim_backend.sensors import (
    BlobfinderSpec,
    FiducialSpec,
    LaserSpec,
    _compiled,
    blobfinder_scans,
    build_scene,
    fiducial_scans,
    laser_scans,
    polyline_segments,
    static_geometry,
    warm_up,
)

LENGTH, WIDTH, ORIGIN_X = 0.44, 0.38, -0.04


def world(n: int, seed: int = 1) -> tuple[object, np.ndarray, np.ndarray, np.ndarray]:
    scale = math.sqrt(n / 5.0)
    hx, hy = 4.0 * scale, 3.0 * scale
    walls = polyline_segments([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]], closed=True)
    rng = np.random.default_rng(seed)
    k = max(2, 2 * n // 5)
    beacon_xy = np.column_stack((rng.uniform(-hx + 0.6, hx - 0.6, k),
                                 rng.uniform(-hy + 0.6, hy - 0.6, k)))
    if n == 5:
        beacon_xy = np.array([[-3.4, 0.0], [3.4, 0.0]])
    static = static_geometry(walls, beacon_xy, beacon_size=0.15, beacon_reflect=1)
    # Robots on a jittered grid so they do not overlap.
    cols = math.ceil(math.sqrt(n * hx / hy))
    rows = math.ceil(n / cols)
    gx, gy = np.meshgrid(np.linspace(-hx + 1, hx - 1, cols), np.linspace(-hy + 1, hy - 1, rows))
    poses = np.column_stack((gx.ravel()[:n] + rng.uniform(-0.2, 0.2, n),
                             gy.ravel()[:n] + rng.uniform(-0.2, 0.2, n),
                             rng.uniform(-math.pi, math.pi, n)))
    return static, poses, beacon_xy, np.arange(1, k + 1)


def best_us(cases: dict[str, Callable[[], object]], repeat: int) -> dict[str, float]:
    """µs per call of each case: the best of ``repeat`` rounds, each round timing every case
    once in turn (so a burst of load on the shared machine hits all cases alike), in process
    CPU time, which other processes disturb far less than wall time."""
    timers = {name: timeit.Timer(fn, timer=time.process_time) for name, fn in cases.items()}
    number = {}
    for name, timer in timers.items():
        k = 1
        while timer.timeit(number=k) < 0.02 and k < 10_000:
            k *= 4
        number[name] = k
    best = dict.fromkeys(cases, math.inf)
    for _ in range(repeat):
        for name, timer in timers.items():
            best[name] = min(best[name], timer.timeit(number=number[name]) / number[name])
    return {name: t * 1e6 for name, t in best.items()}


def bench(n: int, repeat: int, kernel: str) -> dict[str, float]:
    static, poses, beacon_xy, beacon_ids = world(n)
    exclude = np.arange(n, dtype=np.int32)
    laser, blob, fid = LaserSpec(), BlobfinderSpec(), FiducialSpec()
    scene = build_scene(static, poses, LENGTH, WIDTH, origin_x=ORIGIN_X)  # type: ignore[arg-type]
    k: Any = kernel

    def tick() -> None:
        sc = build_scene(static, poses, LENGTH, WIDTH, origin_x=ORIGIN_X)  # type: ignore[arg-type]
        laser_scans(sc, poses, laser, exclude, kernel=k)
        blobfinder_scans(sc, poses, blob, exclude, kernel=k)
        fiducial_scans(sc, poses, fid, exclude, beacon_xy, beacon_ids, kernel=k)

    cases: dict[str, Callable[[], object]] = {
        "build_scene": lambda: build_scene(static, poses, LENGTH, WIDTH,  # type: ignore[arg-type]
                                           origin_x=ORIGIN_X),
        "laser": lambda: laser_scans(scene, poses, laser, exclude, kernel=k),
        "blobfinder": lambda: blobfinder_scans(scene, poses, blob, exclude, kernel=k),
        "fiducial": lambda: fiducial_scans(scene, poses, fid, exclude, beacon_xy, beacon_ids,
                                           kernel=k),
        "tick": tick,
    }
    return best_us(cases, repeat)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("robots", nargs="*", type=int, default=[5, 50, 500])
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--kernel", choices=["numba", "numpy", "both"], default="both")
    args = parser.parse_args(argv)
    kernels = ["numba", "numpy"] if args.kernel == "both" else [args.kernel]
    if not _compiled.AVAILABLE and "numba" in kernels:
        print("numba is not installed: timing the numpy kernels only")
        kernels = ["numpy"]
    warm_up()
    names = ["build_scene", "laser", "blobfinder", "fiducial", "tick"]
    print(f"{'kernel':>6} {'robots':>6} " + " ".join(f"{n:>11}" for n in names)
          + f"   (µs per call, best of {args.repeat})")
    for kernel in kernels:
        for n in args.robots:
            if kernel == "numpy" and n > 50 and args.kernel == "both":
                continue  # minutes per call: ask for it explicitly
            r = bench(n, args.repeat, kernel)
            print(f"{kernel:>6} {n:>6} " + " ".join(f"{r[k]:>11.1f}" for k in names)
                  + f"   {r['tick'] / n:8.1f} µs/robot", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
