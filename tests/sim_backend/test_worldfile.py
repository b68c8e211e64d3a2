"""World files: the default world, units, and errors that name file, key and expectation."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from pshal.hal.errors import ConfigError
from pshal.sim_backend.worldfile import default_world_path, load_world, parse_world


def test_default_world_is_the_papers_arena() -> None:
    spec = load_world(None)
    assert spec.arena_size == (8.0, 6.0)
    assert [r.name for r in spec.robots] == ["r0", "r1", "r2", "r3", "r4"]
    assert spec.model.length == 0.44 and spec.model.width == 0.38
    assert spec.dt_s == pytest.approx(0.1)


def test_default_world_has_source_and_sink_near_opposite_short_walls() -> None:
    spec = load_world(None)
    by_name = {b.name: b for b in spec.beacons}
    source, sink = by_name["source"], by_name["sink"]
    assert source.x < -3.0 and sink.x > 3.0
    assert source.y == 0.0 and sink.y == 0.0
    assert source.id != sink.id


def test_default_world_path_points_at_the_shipped_file() -> None:
    path = default_world_path()
    assert path.is_file() and path.suffix == ".yaml"
    assert load_world(path) == load_world(None)


def test_angles_in_world_files_are_degrees(world_node) -> None:
    spec = parse_world(world_node(robots=[{"name": "a", "pose": [0, 0, 90]}],
                                  pioneer2dx={"max_turn": 45}, laser={"fov": 90}))
    assert spec.robots[0].yaw == pytest.approx(math.pi / 2)
    assert spec.model.max_turn == pytest.approx(math.pi / 4)
    assert spec.laser.fov == pytest.approx(math.pi / 2)


def test_interval_sim_is_milliseconds_and_defaults_to_100(world_node) -> None:
    assert parse_world(world_node()).dt_s == pytest.approx(0.1)
    assert parse_world(world_node(interval_sim=50)).dt_s == pytest.approx(0.05)


def test_unknown_top_level_key_is_rejected_with_a_suggestion(world_node) -> None:
    with pytest.raises(ConfigError, match=r"did you mean 'beacons'"):
        parse_world(world_node(beacon=[]))


def test_unknown_nested_key_names_its_path(world_node) -> None:
    with pytest.raises(ConfigError) as info:
        parse_world(world_node(pioneer2dx={"max_sped": 1.0}))
    assert info.value.key_path == "pioneer2dx.max_sped"
    assert "max_speed" in str(info.value)


def test_bad_value_names_file_key_value_and_expectation(world_node) -> None:
    with pytest.raises(ConfigError) as info:
        parse_world(world_node(robots=[{"name": "r0", "pose": [1, 2]}]))
    err = info.value
    assert err.source == "test.yaml"
    assert err.key_path == "robots[0].pose"
    assert err.value == [1, 2]
    assert "yaw_deg" in err.expected


def test_negative_speed_limit_is_rejected(world_node) -> None:
    with pytest.raises(ConfigError, match=r"pioneer2dx\.max_speed"):
        parse_world(world_node(pioneer2dx={"max_speed": -1}))


def test_robot_outside_the_arena_is_rejected_by_name(world_node) -> None:
    with pytest.raises(ConfigError, match=r"robots\[0\]\.pose.*'far'.*inside"):
        parse_world(world_node(robots=[{"name": "far", "pose": [2.9, 0, 0]}]))


def test_robot_inside_a_beacon_is_rejected_naming_both(world_node) -> None:
    beacons = [{"name": "source", "id": 1, "pose": [1.0, 0.0]}]
    with pytest.raises(ConfigError, match=r"'r0' clear of beacon 'source'"):
        parse_world(world_node(beacons=beacons, robots=[{"name": "r0", "pose": [1.1, 0, 0]}]))


def test_overlapping_robots_are_rejected_naming_both(world_node) -> None:
    robots = [{"name": "a", "pose": [0, 0, 0]}, {"name": "b", "pose": [0.3, 0.1, 30]}]
    with pytest.raises(ConfigError, match=r"robots\[1\]\.pose.*'b' not overlapping robot 'a'"):
        parse_world(world_node(robots=robots))


def test_robots_side_by_side_but_apart_are_accepted(world_node) -> None:
    robots = [{"name": "a", "pose": [0, 0, 0]}, {"name": "b", "pose": [0, 0.4, 0]}]
    assert len(parse_world(world_node(robots=robots)).robots) == 2


def test_robot_across_an_extra_wall_is_rejected(world_node) -> None:
    walls = [[[0.0, -1.0], [0.0, 1.0]]]
    with pytest.raises(ConfigError, match=r"'r0' clear of the walls"):
        parse_world(world_node(walls=walls))


def test_extra_walls_become_segments(world_node) -> None:
    spec = parse_world(world_node(walls=[[[1, -1], [1, 1], [2, 1]]],
                                  robots=[{"name": "r0", "pose": [-1, 0, 0]}]))
    segs = spec.wall_segments()
    assert segs.shape == (6, 4)
    assert segs[4:].tolist() == [[1, -1, 1, 1], [1, 1, 2, 1]]


def test_malformed_wall_point_names_its_index(world_node) -> None:
    with pytest.raises(ConfigError) as info:
        parse_world(world_node(walls=[[[1, -1], [1, "x"]]]))
    assert info.value.key_path == "walls[0][1]"


def test_duplicate_robot_names_are_rejected(world_node) -> None:
    robots = [{"name": "a", "pose": [-1, 0, 0]}, {"name": "a", "pose": [1, 0, 0]}]
    with pytest.raises(ConfigError, match=r"robots\[1\]\.name"):
        parse_world(world_node(robots=robots))


def test_duplicate_beacon_ids_are_rejected(world_node) -> None:
    beacons = [{"name": "a", "id": 1, "pose": [-2, 1]}, {"name": "b", "id": 1, "pose": [2, 1]}]
    with pytest.raises(ConfigError, match=r"beacons\[1\]\.id"):
        parse_world(world_node(beacons=beacons))


def test_colours_accept_names_hex_strings_ints_and_null(world_node) -> None:
    model = parse_world(world_node(pioneer2dx={
        "color_left": "red", "color_right": "#00ff00", "color_rear": 0xFFFF00,
        "color_front": None})).model
    assert (model.color_left, model.color_right, model.color_rear, model.color_front) == (
        0xFF0000, 0x00FF00, 0xFFFF00, None)


def test_bad_colour_is_rejected(world_node) -> None:
    with pytest.raises(ConfigError, match=r"pioneer2dx\.color_left"):
        parse_world(world_node(pioneer2dx={"color_left": "reddish"}))


def test_world_without_robots_is_rejected(world_node) -> None:
    with pytest.raises(ConfigError, match="at least one robot"):
        parse_world(world_node(robots=[]))


def test_missing_file_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="an existing file"):
        load_world(tmp_path / "nope.yaml")


def test_seed_is_optional_and_read_when_given(world_node) -> None:
    assert parse_world(world_node()).seed is None
    assert parse_world(world_node(seed=7)).seed == 7


def test_a_world_file_on_disk_names_itself_in_errors(tmp_path: Path) -> None:
    path = tmp_path / "arena.yaml"
    path.write_text("arena: {size: [8, 6]}\nrobots: [{name: r0, pose: [0, 0, 0]}]\n"
                    "comms: {radius: -1}\n")
    with pytest.raises(ConfigError) as info:
        load_world(path)
    assert info.value.source == str(path) and info.value.key_path == "comms.radius"
