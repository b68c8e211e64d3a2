"""Worlds for benchmarks: the paper's arena scaled up to any number of robots.

:func:`generated_world` keeps the paper's density (8 × 6 m for five robots, i.e. 9.6 m² per
robot) and aspect ratio (4 : 3), so 50 robots get ≈ 25 × 19 m and 500 robots 80 × 60 m
(never smaller than 8 × 6 m). Robots stand on a grid, one per cell, with seeded random
headings; a source and a sink beacon stand 0.6 m from the short walls, as in the paper. Every
sensor keeps its default settings.

    node = generated_world(500, seed=0)
    backend = SimBackend.from_config(node, seed=0)
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from pshal.hal.config import ConfigNode

#: The paper's arena area per robot (8 × 6 m / 5 robots), m².
AREA_PER_ROBOT_M2 = 8.0 * 6.0 / 5.0


def generated_world(n_robots: int, seed: int = 0) -> ConfigNode:
    """A world file (as a :class:`ConfigNode`) with ``n_robots`` Pioneers on a grid."""
    if n_robots < 1:
        raise ValueError(f"generated_world: {n_robots} robots; expected at least 1")
    length = max(8.0, math.sqrt(n_robots * AREA_PER_ROBOT_M2 * 4.0 / 3.0))
    width = 0.75 * length
    cols = math.ceil(math.sqrt(n_robots * 4.0 / 3.0))
    rows = math.ceil(n_robots / cols)
    dx, dy = length / cols, width / rows
    rng = np.random.default_rng(np.random.SeedSequence([0xBE_7C, seed]))
    yaws = rng.uniform(-180.0, 180.0, n_robots).round(1).tolist()
    robots: list[dict[str, Any]] = []
    for i in range(n_robots):
        r, c = divmod(i, cols)
        x = -length / 2 + (c + 0.5) * dx
        y = -width / 2 + (r + 0.5) * dy
        robots.append({"name": f"r{i}", "pose": [round(x, 3), round(y, 3), yaws[i]]})
    beacon_x = length / 2 - 0.6
    value: dict[str, Any] = {
        "name": f"generated-{n_robots}",
        "arena": {"size": [round(length, 3), round(width, 3)]},
        "beacons": [
            {"name": "source", "id": 1, "pose": [-beacon_x, 0.0], "size": 0.15, "reflect": 1},
            {"name": "sink", "id": 2, "pose": [beacon_x, 0.0], "size": 0.15, "reflect": 1},
        ],
        "robots": robots,
    }
    return ConfigNode(value, f"<generated world: {n_robots} robots, seed {seed}>")
