"""A Stage world translated to pshal's: Stage's standard models, colours, units, what is
refused and what is warned about."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from pshal.sim_backend.stage import load_stage_world
from pshal.sim_backend.stage.colors import x11_color
from pshal.sim_backend.worldfile import load_world

HEAD = 'include "pioneer.inc"\ninclude "sick.inc"\ninclude "map.inc"\n'
WorldWriter = Callable[..., Path]


def test_pioneer2dx_has_stages_numbers(write_world: WorldWriter) -> None:
    spec = load_world(write_world(HEAD + 'pioneer2dx( name "p" pose [ 1 2 0 90 ] )\n'))
    m = spec.model
    assert (m.length, m.width, m.origin_x, m.mass) == (0.44, 0.38, -0.04, 23.0)
    assert m.max_speed == 0.5 and m.max_turn == pytest.approx(math.pi / 2)
    assert m.sonar is not None and len(m.sonar.poses) == 16
    assert m.sonar.range_max == 5.0 and m.sonar.rays == 1
    assert m.color_left == 0xFF0000               # pioneer_base's red, on every side
    (r,) = spec.robots
    assert (r.name, r.x, r.y, r.yaw) == ("p", 1.0, 2.0, pytest.approx(math.pi / 2))
    assert spec.odometry.trans_noise == 0.0      # localization "gps": exact


def test_sicklaser_is_the_laser_and_a_use_overrides_its_samples_and_range(
        write_world: WorldWriter) -> None:
    plain = load_world(write_world(HEAD + "pioneer2dx( sicklaser( ) )\n", "a.world"))
    assert (plain.laser.samples, plain.laser.range_max) == (180, 8.0)
    assert plain.laser.fov == pytest.approx(math.pi)
    short = load_world(write_world(
        HEAD + "pioneer2dx( sicklaser( samples 32 range_max 5 pose [ 0.1 0 0 0 ] ) )\n",
        "b.world"))
    assert (short.laser.samples, short.laser.range_max) == (32, 5.0)
    assert short.laser.pose == (0.1, 0.0, 0.0)


def test_colours_are_x11s() -> None:
    assert x11_color("gray30") == 0x4D4D4D
    assert x11_color("green") == 0x00FF00          # X11's green, not CSS's
    assert x11_color("dark blue") == x11_color("DarkBlue") == x11_color("darkblue") == 0x00008B
    assert x11_color("no such colour") is None


def test_an_unknown_colour_is_black_with_a_warning(write_world: WorldWriter) -> None:
    w = load_stage_world(write_world(HEAD + 'pioneer2dx( name "r" color "blurple" )\n'),
                         quiet=True)
    assert w.world["pioneer2dx"]["color_left"] == "#000000"    # type: ignore[index]
    assert len(w.warnings) == 1
    assert w.warnings[0].endswith(":4: model 'r': color: 'blurple' is not an X11 colour "
                                  "name; black, as Stage does")


def test_random_colours_follow_the_seed(write_world: WorldWriter) -> None:
    path = write_world(HEAD + 'pioneer2dx( color "random" )\n')

    def colour(seed: int) -> object:
        return load_stage_world(path, seed=seed, quiet=True).world["pioneer2dx"]["color_left"]  # type: ignore[index]

    assert colour(1) == colour(1)
    assert len({colour(s) for s in range(5)}) > 1


def test_unsupported_models_and_properties_give_one_warning_each(
        write_world: WorldWriter) -> None:
    w = load_stage_world(write_world(HEAD + """
window( size [ 600 600 ] scale 30 show_data 1 )
speedup 10
pioneer2dx(
  name "r"
  camera( )
  gripper( )
  sicklaser( laser_sample_skip 4 )
)
"""), quiet=True)
    assert len(w.warnings) == 3, w.warnings
    assert any(":9: model 'r': camera: a camera is not simulated" in x for x in w.warnings)
    assert any(":10: model 'r': gripper: a gripper is not simulated" in x for x in w.warnings)
    assert any(":11: model 'r': laser_sample_skip: not a property pshal reads" in x
               for x in w.warnings)


def test_robots_of_different_kinds_become_robot_types(write_world: WorldWriter) -> None:
    spec = load_world(write_world(HEAD + 'pioneer2dx( name "a" sicklaser( ) )\n'
                                  'amigobot( name "b" pose [ 2 0 0 0 ] color "blue" )\n'
                                  'pioneer2dx( name "c" pose [ -2 0 0 0 ] sicklaser( ) )\n'))
    assert spec.mixed
    a, b, c = (spec.kind_of(i) for i in range(3))
    assert a == c and a.name == "default" and b.name == "amigobot"
    assert (a.model.length, b.model.length) == (0.44, 0.33)
    assert a.model.sonar is not None and b.model.sonar is None
    assert (a.laser.samples, b.laser.samples) == (180, 361)   # b has no laser: pshal's own
    # Colours differ: each robot's own, on all its sides.
    assert [r.color for r in spec.robots] == [0xFF0000, 0x0000FF, 0xFF0000]


def test_robots_alike_but_for_their_colour_are_one_kind_of_several_colours(
        write_world: WorldWriter) -> None:
    spec = load_world(write_world(HEAD + 'define bot pioneer2dx ( color "random" )\n'
                                  + "".join(f"bot( pose [ {x} 0 0 0 ] )\n" for x in range(3))))
    assert spec.mixed and {r.kind for r in spec.robots} == {0}
    assert len({r.color for r in spec.robots}) == 3


def test_robots_whose_localization_differs_each_keep_their_own_odometry(
        write_world: WorldWriter) -> None:
    spec = load_world(write_world(HEAD + 'pioneer2dx( name "a" )\n'
                                  'pioneer2dx( name "b" pose [ 2 0 0 0 ] localization "odom" '
                                  'odom_error [ 0.1 0.1 0 0.1 ] )\n'))
    a, b = spec.kind_of(0), spec.kind_of(1)
    assert a.odometry is None and spec.odometry.trans_noise == 0.0     # gps: exact
    assert b.odometry is not None
    assert (b.odometry.trans_bias, b.odometry.rot_bias) == (0.1, 0.1)


def test_ctrl_wander_runs_pshals_wander_and_other_plugins_warn(
        write_world: WorldWriter) -> None:
    wander = load_world(write_world(HEAD + 'pioneer2dx( ctrl "wander" )\n', "w.world"))
    assert wander.controller == "wander"
    other = load_stage_world(write_world(HEAD + 'pioneer2dx( name "f" ctrl "fasr" )\n',
                                         "f.world"), quiet=True)
    assert other.world["controller"] == "wander"       # the stand-in for Stage's plugins
    assert other.warnings[0].endswith("model 'f': ctrl: controller plugin 'fasr' is Stage's "
                                      "C++; pshal runs its wander instead (another with "
                                      "--controller)")


def test_a_robot_without_a_blobfinder_has_none(write_world: WorldWriter) -> None:
    from pshal.sim_backend.world import SimBackend

    sim = SimBackend.from_file(write_world(
        HEAD + 'pioneer2dx( name "plain" )\n'
        'pioneer2dx( name "eyes" pose [ 2 0 0 0 ] blobfinder( ) )\n'), seed=0)
    plain, eyes = sim.robots
    assert not plain.has("blobfinder:0") and eyes.has("blobfinder:0")
    sim.step()
    assert eyes.blobfinder().latest() is not None
    sim.close()


def test_lengths_follow_unit_length(write_world: WorldWriter) -> None:
    spec = load_world(write_world('unit_length "cm"\nposition( size [ 40 30 ] pose [ 100 0 0 0 ]'
                                  ' velocity_bounds [ -50 50 0 0 0 0 -90 90 ] )\n'))
    assert (spec.model.length, spec.model.width) == (0.4, 0.3)
    assert spec.robots[0].x == 1.0 and spec.model.max_speed == 0.5


def test_angles_follow_unit_angle(write_world: WorldWriter) -> None:
    spec = load_world(write_world(
        f'unit_angle "radians"\nposition( pose [ 0 0 0 {math.pi / 2} ] )\n'))
    assert spec.robots[0].yaw == pytest.approx(math.pi / 2)


def test_fiducial_return_makes_a_beacon_and_a_plain_model_a_fixed_box(
        write_world: WorldWriter) -> None:
    spec = load_world(write_world(HEAD + """
model( name "post" pose [ 2 1 0 0 ] size [ 0.2 0.2 0.5 ] fiducial_return 7 )
model( name "box" pose [ -2 1 0 0 ] size [ 1 0.5 0.5 ] )
zone( pose [ 0 -2 0 0 ] )
pioneer2dx( fiducial( range_max 6 ) )
"""))
    (b,) = spec.beacons
    assert (b.name, b.id, b.x, b.y, b.size) == ("post", 7, 2.0, 1.0, 0.2)
    (box,) = spec.walls                            # the zone is invisible: no wall
    xs, ys = zip(*box, strict=True)
    assert (min(xs), max(xs), min(ys), max(ys)) == (-2.5, -1.5, 0.75, 1.25)
    assert spec.fiducial.range_max == 6.0


def test_blocks_are_scaled_to_the_models_size(write_world: WorldWriter) -> None:
    spec = load_world(write_world("""
model( pose [ 3 0 0 0 ] size [ 2 1 1 ]
  block( points 3 point[0] [ 0 0 ] point[1] [ 10 0 ] point[2] [ 0 10 ] z [ 0 1 ] ) )
position( )
"""))
    (tri,) = spec.walls
    assert tri == ((2.0, -0.5), (4.0, -0.5), (2.0, 0.5), (2.0, -0.5))


def test_floorplan_walls_block_unless_stages_obstacle_return_is_asked_for(
        write_world: WorldWriter, save_bitmap: Callable[[Path, np.ndarray], Path],
        room_mask: Callable[[int, int], np.ndarray], monkeypatch: pytest.MonkeyPatch) -> None:
    from pshal.sim_backend.world import SimBackend

    mask = room_mask(40, 40)
    mask[:, 25] = True                             # a wall across the room at x = 1.25..1.5
    save_bitmap(write_world("", "room.png").parent / "room.png", mask)
    path = write_world(HEAD + 'floorplan( size [ 4 4 0.5 ] bitmap "room.png" )\n'
                       'position( name "r" size [ 0.4 0.4 0.2 ] pose [ 0 0 0 0 ] )\n')

    def drive(walls_block: bool) -> float:
        if not walls_block:
            monkeypatch.setenv("PSHAL_STAGE_OBSTACLE_RETURN", "1")
        sim = SimBackend.from_file(path, seed=0)
        assert sim.spec.walls_block is walls_block
        pos = sim.robots[0].position2d()
        for _ in range(40):
            pos.set_cmd_vel(0.5, 0.0)
            sim.step()
        x = float(sim.truth_poses()[0, 0])
        sim.close()
        return x

    assert drive(True) < 1.25 - 0.19                # stopped by the wall (half a robot short)
    assert drive(False) > 1.5                       # passed through it, as in Stage
