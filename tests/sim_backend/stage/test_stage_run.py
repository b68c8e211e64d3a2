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


MIXED = """
model( name "wall" pose [ 4 0 0 0 ] size [ 0.2 10 1 ] )
position( name "big" pose [ -2 0 0 0 ] size [ 0.6 0.5 0.3 ] color "red"
  ranger( sensor( range [ 0 8 ] fov 180 samples 5 ) )
  blobfinder( colors_count 1 colors [ "blue" ] ) )
position( name "small" pose [ 0 0 0 0 ] size [ 0.2 0.2 0.2 ] color "blue"
  ranger( sensor( range [ 0 3 ] fov 90 samples 3 ) )
  ranger( sensor( pose [ 0.1 0 0 0 ] range [ 0 5 ] fov 15 samples 1 )
          sensor( pose [ -0.1 0 0 180 ] range [ 0 5 ] fov 15 samples 1 ) ) )
"""


def test_two_robots_of_different_sizes_and_sensor_sets_each_read_their_own(
        write_world: WorldWriter) -> None:
    sim = SimBackend.from_file(write_world(MIXED), seed=0)
    sim.configure()
    big, small = sim.robots
    # big: 5 beams over 180°; its middle one meets small's rear face (small is 0.2 m long).
    big_scan = big.laser().latest()
    assert len(big_scan.ranges) == 5
    assert big_scan.ranges[2] == pytest.approx(1.9, abs=0.01)
    # small: 3 beams over 90° reaching 3 m: the wall at 3.9 m is out of its reach.
    small_scan = small.laser().latest()
    assert len(small_scan.ranges) == 3
    assert small_scan.max_range == 3.0
    assert small_scan.ranges[1] == pytest.approx(3.0)
    # small's two sonars: the wall ahead (from x = 0.1) and big's front face behind it
    # (big is 0.6 m long: its front at -1.7).
    ahead, behind = small.sonar().latest().ranges
    assert ahead == pytest.approx(3.8, abs=0.01)
    assert behind == pytest.approx(1.6, abs=0.01)
    assert not big.has("sonar:0")
    # big's blobfinder tracks blue: small, dead ahead, its whole rear face.
    (blob,) = big.blobfinder().latest().blobs
    assert blob.color == 0x0000FF and blob.range == pytest.approx(1.9, abs=0.02)
    assert abs(blob.x - 40) <= 1
    sim.close()


def test_robots_of_several_kinds_stop_at_their_own_size(write_world: WorldWriter) -> None:
    sim = SimBackend.from_file(write_world(MIXED.replace('pose [ 0 0 0 0 ]',
                                                         'pose [ 0 2 0 0 ]')), seed=0)
    big, small = sim.robots
    for _ in range(150):                 # 15 s at 0.5 m/s: both reach the wall at x = 3.9
        big.position2d().set_cmd_vel(0.5, 0.0)
        small.position2d().set_cmd_vel(0.5, 0.0)
        sim.step()
    x_big, x_small = sim.truth_poses()[:, 0]
    assert x_big == pytest.approx(3.9 - 0.3, abs=0.02)
    assert x_small == pytest.approx(3.9 - 0.1, abs=0.02)
    assert big.position2d().latest().stall and small.position2d().latest().stall
    sim.close()


def test_a_world_of_several_kinds_records_each_robots_own_sensors(
        write_world: WorldWriter, tmp_path: Path) -> None:
    from mcap.reader import make_reader

    from pshal.hal.recorder import record_backend

    sim = SimBackend.from_file(write_world(MIXED), seed=0)
    backend, _ = record_backend(sim, tmp_path / "mixed.mcap", {"seed": 0}, foxglove_hz=None)
    backend.configure()
    backend.activate()
    for _ in range(5):
        for robot in backend.robots:
            robot.position2d().set_cmd_vel(0.1, 0.0)
            robot.laser().latest()
            if robot.has("sonar:0"):
                robot.sonar().latest()
        backend.step()
    backend.deactivate()
    backend.close()
    with open(tmp_path / "mixed.mcap", "rb") as f:
        topics: dict[str, int] = {}
        for _, channel, _ in make_reader(f).iter_messages():
            topics[channel.topic] = topics.get(channel.topic, 0) + 1
    assert topics.get("/big/laser:0", 0) >= 5 and topics.get("/small/laser:0", 0) >= 5
    assert topics.get("/small/sonar:0", 0) >= 5 and "/big/sonar:0" not in topics


def test_a_robot_with_two_lasers_reads_each_with_its_own_pose_and_config(
        write_world: WorldWriter) -> None:
    path = write_world("""
model( name "front" pose [ 3 0 0 0 ] size [ 0.2 6 1 ] )
model( name "back" pose [ -2 0 0 0 ] size [ 0.2 6 1 ] )
position( name "r" size [ 0.4 0.4 0.2 ] pose [ 0 0 0 0 ]
  ranger( sensor( range [ 0 8 ] fov 90 samples 3 ) )
  ranger( pose [ -0.2 0 0 180 ] sensor( range [ 0 5 ] fov 20 samples 5 ) ) )
position( name "plain" size [ 0.4 0.4 0.2 ] pose [ 0 2 0 0 ]
  ranger( sensor( range [ 0 8 ] fov 90 samples 3 ) ) )
""")
    sim = SimBackend.from_file(path, seed=0)
    sim.configure()
    r, plain = sim.robots
    ahead, behind = r.laser(0).latest(), r.laser(1).latest()
    assert len(ahead.ranges) == 3 and len(behind.ranges) == 5
    assert ahead.ranges[1] == pytest.approx(2.9, abs=0.01)      # the wall at x = 2.9 .. 3.1
    assert behind.ranges[2] == pytest.approx(1.7, abs=0.01)     # from x = -0.2 to -1.9
    assert behind.max_range == 5.0
    assert not plain.has("laser:1")
    sim.close()
