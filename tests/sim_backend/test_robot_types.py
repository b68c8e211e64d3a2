"""Robots of different kinds in one YAML world: ``robot_types`` and a robot's ``type``."""

from __future__ import annotations

import math

import pytest

from pshal.hal.errors import ConfigError
from pshal.sim_backend.worldfile import parse_world


def test_a_type_overrides_the_worlds_robot_and_sensors_only_where_it_says(world_node) -> None:
    spec = parse_world(world_node(
        pioneer2dx={"max_speed": 0.4, "color_left": "blue"},
        laser={"samples": 181, "range_max": 6.0},
        robot_types={"scout": {"size": [0.3, 0.2], "laser": {"samples": 31}}},
        robots=[{"name": "p", "pose": [-1, 0, 0]}, {"name": "s", "pose": [1, 0, 0],
                                                     "type": "scout"}]))
    p, s = spec.kind_of(0), spec.kind_of(1)
    assert spec.mixed and s.name == "scout"
    assert (s.model.length, s.model.width) == (0.3, 0.2)
    assert s.model.max_speed == 0.4 and s.model.color_left == 0x0000FF     # the world's
    assert (s.laser.samples, s.laser.range_max) == (31, 6.0)
    assert (p.laser.samples, p.model.length) == (181, 0.44)


def test_a_world_without_types_is_of_one_kind(world_node) -> None:
    spec = parse_world(world_node())
    assert not spec.mixed and len(spec.kinds) == 1
    assert spec.kind_of(0).model == spec.model


def test_an_unknown_type_names_the_robot_and_the_types(world_node) -> None:
    with pytest.raises(ConfigError, match=r"robots\[0\]\.type: got 'scuot'.*scout"):
        parse_world(world_node(robot_types={"scout": {}},
                               robots=[{"name": "a", "pose": [0, 0, 0], "type": "scuot"}]))


def test_a_bad_value_in_a_type_names_its_path(world_node) -> None:
    with pytest.raises(ConfigError, match=r"robot_types\.scout\.laser\.fov"):
        parse_world(world_node(robot_types={"scout": {"laser": {"fov": -5}}},
                               robots=[{"name": "a", "pose": [0, 0, 0], "type": "scout"}]))


def test_placements_use_each_robots_own_size(world_node) -> None:
    # A long robot at x = 0 and a small one 0.4 m ahead: the long one's nose reaches it.
    nodes = dict(robot_types={"long": {"size": [1.2, 0.3], "origin_x": 0.0},
                              "small": {"size": [0.2, 0.2], "origin_x": 0.0}},
                 robots=[{"name": "l", "pose": [0, 0, 0], "type": "long"},
                         {"name": "s", "pose": [0.6, 0, 0], "type": "small"}])
    with pytest.raises(ConfigError, match="robot 's' not overlapping robot 'l'"):
        parse_world(world_node(**nodes))
    nodes["robots"][1]["pose"] = [0.75, 0, 0]
    assert parse_world(world_node(**nodes)).kind_of(1).model.length == 0.2
    assert math.isclose(parse_world(world_node(**nodes)).robots[1].x, 0.75)


def test_an_omni_robot_drives_sideways_and_a_diff_robot_does_not(world_node) -> None:
    from pshal.sim_backend.world import SimBackend

    sim = SimBackend.from_config(world_node(
        robot_types={"omni": {"drive": "omni", "max_speed_y": 0.25}},
        robots=[{"name": "d", "pose": [-1, 0, 0]},
                {"name": "o", "pose": [1, 0, 90], "type": "omni"}]), seed=0)
    diff, omni = sim.robots
    sim.activate()
    for _ in range(20):                               # 2 s
        diff.position2d().set_cmd_vel(0.0, 0.0, 0.3)
        omni.position2d().set_cmd_vel(0.0, 0.0, 0.3)  # clamped to 0.25 m/s
        sim.step()
    (dx, dy, _), (ox, oy, oyaw) = sim.truth_poses().tolist()
    assert (dx, dy) == pytest.approx((-1.0, 0.0), abs=1e-9)
    # Facing +y, its left is -x: 2 s at 0.25 m/s, less the first sub-step's lag (50 ms).
    assert ox == pytest.approx(1.0 - 0.25 * 1.95, abs=0.01)
    assert oy == pytest.approx(0.0, abs=1e-6) and oyaw == pytest.approx(math.pi / 2)
    vel = omni.position2d().latest().velocity
    assert vel.vy == pytest.approx(0.25, abs=1e-6) and vel.vx == pytest.approx(0.0, abs=1e-6)
    sim.close()


def test_a_stage_omni_robot_is_omni_with_its_sideways_bound(tmp_path) -> None:
    from pshal.sim_backend.worldfile import load_world

    path = tmp_path / "omni.world"
    path.write_text('position( drive "omni" velocity_bounds [ -1 1 -0.4 0.4 0 0 -90 90 ] )\n')
    model = load_world(path).model
    assert (model.drive, model.max_speed_y, model.max_speed) == ("omni", 0.4, 1.0)


BOX_WORLD = dict(
    boxes=[{"name": "crate", "pose": [0, 0, 0], "size": [0.4, 0.4], "mass": 5,
            "color": "orange"}],
    laser={"samples": 3, "fov": 20},
    robots=[{"name": "pusher", "pose": [-0.6, 0, 0]}, {"name": "watcher", "pose": [2.5, 0, 180]}])


def test_a_robot_pushes_a_box_and_another_robot_sees_it_come(world_node) -> None:
    from pshal.sim_backend.world import SimBackend

    sim = SimBackend.from_config(world_node(**BOX_WORLD), seed=0)
    sim.activate()
    watcher = sim.robots[1]
    before = watcher.laser().latest().ranges[1]
    assert before == pytest.approx(2.5 - 0.2, abs=0.01)            # the crate's near face
    for _ in range(30):                                            # 3 s at 0.3 m/s
        sim.robots[0].position2d().set_cmd_vel(0.3, 0.0)
        sim.step()
    (x, y, _), = sim.box_poses().tolist()
    assert x > 0.5 and abs(y) < 0.05                               # pushed along x
    assert watcher.laser().latest().ranges[1] == pytest.approx(2.5 - x - 0.2, abs=0.02)
    sim.close()


def test_a_box_nobody_pushes_stays_where_it_is(world_node) -> None:
    from pshal.sim_backend.world import SimBackend

    sim = SimBackend.from_config(world_node(**BOX_WORLD), seed=0)
    for _ in range(20):
        sim.step()
    assert sim.box_poses().tolist() == [[0.0, 0.0, 0.0]]
    sim.close()


def test_a_robot_placed_on_a_box_is_refused(world_node) -> None:
    nodes = dict(BOX_WORLD, robots=[{"name": "r", "pose": [0.1, 0, 0]}])
    with pytest.raises(ConfigError, match="robot 'r' clear of box 'crate'"):
        parse_world(world_node(**nodes))


def test_blobfinder_false_leaves_robots_without_one_and_records_without_it(
        world_node, tmp_path) -> None:
    from mcap.reader import make_reader

    from pshal.hal.recorder import record_backend
    from pshal.sim_backend.world import SimBackend

    sim = SimBackend.from_config(world_node(blobfinder=False), seed=0)
    assert not sim.robots[0].has("blobfinder:0") and sim.robots[0].has("laser:0")
    backend, _ = record_backend(sim, tmp_path / "nb.mcap", {"seed": 0}, foxglove_hz=None)
    assert backend.framed                      # one kind: the packed frames, as ever
    backend.configure()
    backend.activate()
    for _ in range(3):
        backend.robots[0].position2d().set_cmd_vel(0.1, 0.0)
        backend.step()
    backend.close()
    with open(tmp_path / "nb.mcap", "rb") as f:
        topics = {channel.topic for _, channel, _ in make_reader(f).iter_messages()}
    assert "/r0/laser:0" in topics and "/r0/fiducial:0" in topics
    assert not any("blobfinder" in t for t in topics)


def test_a_type_may_have_a_blobfinder_where_the_world_has_none(world_node) -> None:
    spec = parse_world(world_node(
        blobfinder=False, robot_types={"eyes": {"blobfinder": {"fov": 40}}},
        robots=[{"name": "a", "pose": [-1, 0, 0]}, {"name": "b", "pose": [1, 0, 0],
                                                     "type": "eyes"}]))
    assert not spec.kind_of(0).blobfinder.enabled
    assert spec.kind_of(1).blobfinder.enabled
    assert spec.kind_of(1).blobfinder.fov == pytest.approx(math.radians(40))


def test_a_fiducial_finder_mounted_ahead_reads_a_beacon_that_much_nearer(world_node) -> None:
    from pshal.sim_backend.world import SimBackend

    def reading(pose: list[float]) -> float:
        sim = SimBackend.from_config(world_node(
            beacons=[{"name": "b", "id": 4, "pose": [2.0, 0.0], "size": 0.1}],
            fiducial={"pose": pose}, robots=[{"name": "r", "pose": [0, 0, 0]}]), seed=0)
        sim.configure()
        (item,) = sim.robots[0].fiducial().latest().items
        sim.close()
        return math.hypot(item.pose.px, item.pose.py)

    at_axle, ahead = reading([0.0, 0.0]), reading([0.3, 0.0])
    assert at_axle - ahead == pytest.approx(0.3, abs=1e-6)


def test_a_type_with_its_own_odometry_error_reads_long_and_the_others_exact(world_node
                                                                             ) -> None:
    from pshal.sim_backend.world import SimBackend

    sim = SimBackend.from_config(world_node(
        robot_types={"long": {"odometry": {"trans_bias": 0.1}}},
        robots=[{"name": "a", "pose": [-1, -1, 0]}, {"name": "b", "pose": [-1, 1, 0],
                                                     "type": "long"}]), seed=0)
    sim.activate()
    for _ in range(10):
        for r in sim.robots:
            r.position2d().set_cmd_vel(0.3, 0.0)
        sim.step()
    truth = sim.truth_poses()
    ax, bx = (r.position2d().latest().pose.x for r in sim.robots)
    assert ax == pytest.approx(truth[0, 0], abs=1e-9)                   # the world's: exact
    assert bx - (-1.0) == pytest.approx(1.1 * (truth[1, 0] - (-1.0)), rel=1e-6)
    sim.close()
