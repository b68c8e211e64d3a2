"""Worlds written here with the features Stage's own example worlds use (docs/stage-worlds.md
lists those worlds and the verdict for each): each loads, warns about exactly what pshal does
not simulate, and runs a simulated minute."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from pshal.sim_backend.stage import load_stage_world
from pshal.sim_backend.world import SimBackend

HEAD = 'include "pioneer.inc"\ninclude "sick.inc"\ninclude "map.inc"\n'
WorldWriter = Callable[..., Path]

#: Like fasr.world: zones with controller plugins, charging stations made of nested models
#: (one of them a fiducial target, all with the same id, one outside the floorplan), robots
#: whose laser is a sickbase with its own sensor and whose fiducial finder sits on a body
#: part, energy properties, threads and speedup.
FORAGING = """
interval_sim 20
speedup 100
threads 2
quit_time 60
floorplan( name "cave" pose [ 0 0 0 0 ] size [ 8 8 0.6 ] bitmap "cave.png" )
zone( size [ 1 1 0.01 ] color "green" pose [ -3 -3 0 0 ] name "source" ctrl "source 1" )
define bump model ( pose [ 0.24 0 -0.1 0 ] size [ 0.12 0.05 0.1 ] take_watts 2000.0
                    obstacle_return 0 )
define station model (
  size [ 0.1 0.3 0.1 ] color "purple"
  model( color "purple" size [ 0.1 0.05 0.25 ] pose [ 0 0.1 0 0 ] )
  model( pose [ 0.01 0 0 0 ] color "yellow" size [ 0.05 0.2 0.1 ] joules -1
         give_watts 2000 fiducial_return 2 alwayson 1 )
)
station( pose [ 3.5 -1 0 0 ] )
station( pose [ 3.5 1 0 0 ] )
station( pose [ 6 0 0 30 ] )
define forager pioneer2dx (
  sickbase( sensor( samples 32 range [ 0 3 ] fov 180 color_rgba [ 0 0 1 0.15 ] )
            ranger_return 2.0 watts 30 )
  ctrl "wander"
  fiducial_return 0
  bump( fiducial( range_max 5 pose [ 0 0 -0.1 0 ] ) )
)
forager( pose [ -1 -1 0 45 ] kjoules 500 name "r0" )
forager( pose [ 1 -1 0 135 ] kjoules 500 name "r1" )
forager( pose [ 0 1 0 -90 ] kjoules 600 )
"""

#: Like everything.world and lsp_test.world: robots of several kinds and colours, an empty
#: ranger, a gripper, a camera, a blobfinder with channels, pucks sharing a fiducial id, a
#: robot whose body is a bitmap, Stage 3's blobfinder names.
ZOO = """
define puck model( size [ 0.08 0.08 0.1 ] gripper_return 1 gui_move 1 fiducial_return 10 )
puck( pose [ 2 2 0 0 ] color "red" )
puck( pose [ 2.2 2 0 0 ] color "purple" )
define tricked pioneer2dx (
  ranger( alwayson 0 )
  sicklaser( pose [ 0.03 0 0 0 ] alwayson 1 )
  fiducial( range_max 8 range_max_id 5 )
  fiducial_return 17
)
tricked( name "robot1" pose [ -2 0 0 0 ] gripper( pose [ 0.23 0 -0.2 0 ] color "gray" )
         blobfinder( colors_count 2 colors [ "red" "NavyBlue" ] alwayson 1 ) )
tricked( name "cam" color "red" pose [ 0 0 0 180 ]
         camera( pose [ 0 0 0 0 ] range [ 0.2 8.0 ] resolution [ 100 100 ] fov [ 70 40 ] ) )
tricked( name "p1" color "NavyBlue" pose [ 0 -2 0 90 ]
         blobfinder( channel_count 1 channels [ "red" ] ) )
define silly position ( size [ 1 1 0.5 ] fiducial_return 22 laser_return 2 )
silly( name "ghost" pose [ 2 -2 0 0 ] color "blue" bitmap "ghost.png" )
"""

#: Stage 2/3 syntax, as old example worlds and include files still have it: a laser model,
#: dotted block indices, size3, the old sonar ring.
OLD = """
define oldlaser laser ( range_min 0.0 range_max 8.0 fov 180.0 samples 91 size3 [ 0.15 0.15 0.2 ] )
define oldbot position (
  size [ 0.44 0.38 0.22 ]
  blocks 1
  block[0].points 3
  block[0].point[0] [ 0 0 ]
  block[0].point[1] [ 1 0 ]
  block[0].point[2] [ 0 1 ]
  oldlaser( )
)
oldbot( pose [ 0 0 0 0 ] )
"""


@pytest.fixture
def bitmaps(tmp_path: Path, save_bitmap: Callable[[Path, np.ndarray], Path],
            room_mask: Callable[[int, int], np.ndarray]) -> Path:
    cave = room_mask(80, 80)
    cave[30:50, 55:60] = True
    save_bitmap(tmp_path / "cave.png", cave)
    ghost = np.zeros((10, 10), dtype=bool)
    ghost[2:8, 2:8] = True
    save_bitmap(tmp_path / "ghost.png", ghost)
    return tmp_path


def run_a_minute(path: Path) -> SimBackend:
    from pshal.tools import session

    sim = SimBackend.from_file(path, seed=2)
    controllers = session.build_controllers(sim.robots, "wander", 2, session.sim_context(sim))
    for _ in range(round(60.0 / sim.dt_s)):
        sim.step()
        now = sim.clock.now()
        for c in controllers:
            c.step(now)
    assert sim.clock.now() == pytest.approx(60.0)
    return sim


def test_a_foraging_world_like_fasr_loads_warns_and_runs(write_world: WorldWriter,
                                                         bitmaps: Path) -> None:
    path = write_world(HEAD + FORAGING)
    w = load_stage_world(path, quiet=True)
    spec = SimBackend.from_file(path, seed=2).spec
    # Three charging blocks, all id 2, the third outside the floorplan: the arena grows.
    assert [b.id for b in spec.beacons] == [2, 2, 2]
    assert spec.arena_size[0] > 12.0
    assert spec.dt_s == pytest.approx(0.02) and spec.physics_substeps == 1
    assert spec.laser.samples == 32 and spec.laser.range_max == 3.0
    assert spec.fiducial.range_max == 5.0
    assert any("model 'source': ctrl: controller plugin 'source 1' on a fixed model is not "
               "run" in x for x in w.warnings)
    # A define's line warned for each of its three robots is one warning naming them.
    (bump,) = [x for x in w.warnings if "a model on a robot is not simulated" in x]
    assert ": models 'r0', 'r1', 'position:0': bump: " in bump
    # Its fiducial finder sits on the bump, 0.24 m ahead: no warning, its pose kept.
    assert not any("fiducial pose" in x for x in w.warnings)
    assert spec.fiducial.pose == (0.24, 0.0)
    sim = run_a_minute(path)
    assert sim.spec.controller == "wander"
    sim.close()


def test_a_zoo_of_kinds_like_everything_world_loads_warns_and_runs(write_world: WorldWriter,
                                                                   bitmaps: Path) -> None:
    path = write_world(HEAD + ZOO)
    w = load_stage_world(path, quiet=True)
    text = "\n".join(w.warnings)
    assert "model 'robot1': gripper: a gripper is not simulated" in text
    assert "model 'cam': camera: a camera is not simulated" in text
    assert "model 'ghost': bitmap: a robot's body is the box of its size" in text
    sim = run_a_minute(path)
    spec = sim.spec
    assert spec.mixed and len({r.kind for r in spec.robots}) == 4   # 3 blobfinders; silly
    assert [b.id for b in spec.beacons] == [10, 10]
    names = [r.name for r in spec.robots]
    assert spec.kind_of(names.index("robot1")).blobfinder.colors == (0xFF0000, 0x000080)
    assert spec.kind_of(names.index("p1")).blobfinder.colors == (0xFF0000,)
    assert spec.kind_of(names.index("ghost")).model.length == 1.0
    assert spec.kind_of(names.index("cam")).model.sonar is not None
    sim.close()


def test_stage_3s_sonar_ring_and_an_unbuilt_wifi_model_like_chatterbox_and_wifi_world(
        write_world: WorldWriter) -> None:
    w = load_stage_world(write_world("""
position( name "cb" size [ 0.3 0.3 0.1 ]
  ranger( scount 2 spose[0] [ 0.05 0 0 ] spose[1] [ 0 0.05 90 ] sview [ 0 1.5 20 ] )
  wifi( ip "192.168.0.2" model "raytrace" ) )
"""), quiet=True)
    sonar = w.world["pioneer2dx"]["sonar"]  # type: ignore[index]
    assert sonar["poses"] == [[0.05, 0.0, 0.0], [0.0, 0.05, 90.0]]
    assert (sonar["range_max"], sonar["beam"]) == (1.5, 20.0)
    assert [x.split(": ", 1)[1] for x in w.warnings] == [
        "model 'cb': wifi: a wifi is not simulated; ignored"]


def test_stage_2_syntax_loads_with_its_laser(write_world: WorldWriter) -> None:
    w = load_stage_world(write_world(OLD), quiet=True)
    spec = SimBackend.from_file(write_world(OLD, "again.world"), seed=0).spec
    assert spec.laser.samples == 91 and spec.laser.range_max == 8.0
    assert any("size3" in x for x in w.warnings)
    assert any("block[0].points" in x for x in w.warnings)
