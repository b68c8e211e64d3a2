"""Stage worlds run in pshal's simulator: what their sensors read, and a minute of running."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from pshal.sim_backend.world import SimBackend

HEAD = 'include "pioneer.inc"\ninclude "sick.inc"\ninclude "map.inc"\n'
WorldWriter = Callable[..., Path]


def test_a_laser_in_a_known_room_reads_the_walls_within_a_centimetre(
        write_world: WorldWriter, save_bitmap: Callable[[Path, np.ndarray], Path],
        room_mask: Callable[[int, int], np.ndarray]) -> None:
    # 100 × 80 px over 10 × 8 m, a one-pixel (10 cm) frame: the inner faces at x = ±4.9 m,
    # y = ±3.9 m. The robot at (1, 0.5) facing +x, its laser 4 samples over 270°.
    save_bitmap(write_world("", "room.png").parent / "room.png", room_mask(80, 100))
    path = write_world(HEAD + """
floorplan( size [ 10 8 0.5 ] bitmap "room.png" )
position( name "r" size [ 0.4 0.4 0.2 ]  pose [ 1 0.5 0 0 ]
          ranger( sensor( range [ 0 10 ] fov 270 samples 4 ) ) )
""")
    sim = SimBackend.from_file(path, seed=0)
    sim.configure()
    scan = sim.robots[0].laser().latest()
    bearings = np.linspace(-3 * math.pi / 4, 3 * math.pi / 4, 4)
    # Each beam from (1, 0.5) to the first inner face it meets.
    expected = []
    for b in bearings:
        c, s = math.cos(b), math.sin(b)
        tx = ((4.9 - 1) / c) if c > 0 else ((-4.9 - 1) / c)
        ty = ((3.9 - 0.5) / s) if s > 0 else ((-3.9 - 0.5) / s)
        expected.append(min(tx, ty))
    assert np.asarray(scan.ranges) == pytest.approx(expected, abs=0.01)
    sim.close()


def test_two_robots_each_read_the_wall_in_front_of_them(write_world: WorldWriter) -> None:
    path = write_world(HEAD + """
model( name "wall" pose [ 0 0 0 0 ] size [ 0.2 6 1 ] )
define bot pioneer2dx ( sicklaser( samples 3 fov 20 ) )
bot( name "west" pose [ -2 0 0 0 ] )
bot( name "east" pose [ 3 0 0 180 ] )
""")
    sim = SimBackend.from_file(path, seed=0)
    sim.configure()
    west, east = (r.laser().latest().ranges[1] for r in sim.robots)
    assert west == pytest.approx(1.9, abs=0.01)      # -2 → the wall's face at -0.1
    assert east == pytest.approx(2.9, abs=0.01)      # 3 → its face at 0.1
    sim.close()


def test_a_stage_world_with_wanderers_runs_a_simulated_minute(
        write_world: WorldWriter, save_bitmap: Callable[[Path, np.ndarray], Path],
        room_mask: Callable[[int, int], np.ndarray]) -> None:
    from pshal.tools import session

    mask = room_mask(60, 60)
    mask[20:40, 30] = True
    save_bitmap(write_world("", "cave.png").parent / "cave.png", mask)
    path = write_world(HEAD + """
interval_sim 100
quit_time 60
floorplan( name "cave" size [ 6 6 0.6 ] bitmap "cave.png" )
define wanderer pioneer2dx ( sicklaser( samples 60 ) ctrl "wander" color "blue" )
wanderer( name "a" pose [ -1.5 -1.5 0 45 ] )
wanderer( name "b" pose [ 1.5 1.5 0 -135 ] )
""")
    sim = SimBackend.from_file(path, seed=4)
    assert sim.spec.controller == "wander" and sim.spec.quit_time == 60.0
    controllers = session.build_controllers(sim.robots, "wander", 4, session.sim_context(sim))
    start = sim.truth_poses()
    for _ in range(600):
        sim.step()
        now = sim.clock.now()
        for c in controllers:
            c.step(now)
    assert sim.clock.now() == pytest.approx(60.0)
    moved = np.hypot(*(sim.truth_poses()[:, :2] - start[:, :2]).T)
    assert (moved > 0.5).all()
    assert (np.abs(sim.truth_poses()[:, :2]) < 3.0).all()     # still inside the cave
    sim.close()
