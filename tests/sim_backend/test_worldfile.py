"""World files: the default world, units, and errors that name file, key and expectation."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from pshal.hal.errors import ConfigError
from pshal.sim_backend.worldfile import (
    default_world_path,
    load_world,
    parse_world,
    shipped_world_path,
)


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


# -- opt-in sonar, bumper and power -----------------------------------------------------------

def test_the_default_world_has_no_sonar_bumper_or_power() -> None:
    model = load_world(None).model
    assert (model.sonar, model.bumper, model.power) == (None, None, None)
    assert model.bumper_segments() == ()


def test_sonar_true_is_the_pioneer_2dx_ring(world_node) -> None:
    sonar = parse_world(world_node(pioneer2dx={"sonar": True})).model.sonar
    assert sonar is not None
    assert len(sonar.poses) == 16
    # ARIA's p2dx table: transducer 0 at (69, 136) mm looking 90°, 11 at (-255, -27) at -170°.
    assert sonar.poses[0] == pytest.approx((0.069, 0.136, math.pi / 2))
    assert sonar.poses[11] == pytest.approx((-0.255, -0.027, math.radians(-170)))
    assert sonar.range_max == 5.0
    assert sonar.rays == 3 and sonar.beam == pytest.approx(math.radians(15))


def test_sonar_poses_given_as_a_list_are_in_metres_and_degrees(world_node) -> None:
    sonar = parse_world(world_node(pioneer2dx={"sonar": {
        "poses": [[0.1, 0.0, 0], [0.0, 0.1, 90]], "range_max": 3, "rays": 5, "beam": 20}}
    )).model.sonar
    assert sonar is not None
    assert sonar.poses[0] == (0.1, 0.0, 0.0)
    assert sonar.poses[1] == pytest.approx((0.0, 0.1, math.pi / 2))
    assert (sonar.range_max, sonar.rays) == (3.0, 5)
    assert sonar.beam == pytest.approx(math.radians(20))


def test_bumper_true_is_five_front_and_five_rear_segments_on_the_outline(world_node) -> None:
    model = parse_world(world_node(pioneer2dx={"bumper": True})).model
    bumpers = model.bumper_segments()
    assert len(bumpers) == 10
    front_x = model.origin_x + model.length / 2
    rear_x = model.origin_x - model.length / 2
    assert all(b.x == pytest.approx(front_x) and b.yaw == 0.0 for b in bumpers[:5])
    assert all(b.x == pytest.approx(rear_x) and b.yaw == pytest.approx(math.pi)
               for b in bumpers[5:])
    # Each ring covers its face edge to edge, left to right seen looking out of it.
    assert [b.y for b in bumpers[:5]] == sorted((b.y for b in bumpers[:5]), reverse=True)
    assert [b.y for b in bumpers[5:]] == sorted(b.y for b in bumpers[5:])
    assert sum(b.length for b in bumpers[:5]) == pytest.approx(model.width)
    assert bumpers[0].ends()[0] == pytest.approx((front_x, model.width / 2))


def test_bumpers_given_as_a_list(world_node) -> None:
    model = parse_world(world_node(pioneer2dx={"bumper": {"bumpers": [[0.2, 0, 0, 0.3]]}})).model
    (b,) = model.bumper_segments()
    assert (b.x, b.y, b.yaw, b.length) == (0.2, 0.0, 0.0, 0.3)


def test_power_defaults_to_a_full_battery_that_never_discharges(world_node) -> None:
    power = parse_world(world_node(pioneer2dx={"power": True})).model.power
    assert power is not None and (power.volts, power.discharge) == (12.6, 0.0)
    power = parse_world(world_node(pioneer2dx={"power": {"volts": 12.0, "discharge": 0.5}})
                        ).model.power
    assert power is not None and (power.volts, power.discharge) == (12.0, 0.5)


def test_false_or_null_leaves_a_device_off(world_node) -> None:
    model = parse_world(world_node(pioneer2dx={"sonar": False, "bumper": None,
                                               "power": False})).model
    assert (model.sonar, model.bumper, model.power) == (None, None, None)


@pytest.mark.parametrize(("section", "where", "expected"), [
    ({"sonar": 3}, "pioneer2dx.sonar", "true, false or a mapping"),
    ({"sonar": {"rays": 0}}, "pioneer2dx.sonar.rays", "between 1 and 64"),
    ({"sonar": {"range_max": -1}}, "pioneer2dx.sonar.range_max", ""),
    ({"sonar": {"poses": "p3dx"}}, "pioneer2dx.sonar.poses", "'p2dx' or a non-empty list"),
    ({"sonar": {"poses": [[0, 0]]}}, "pioneer2dx.sonar.poses[0]", "[x, y, yaw_deg]"),
    ({"sonar": {"beams": 3}}, "pioneer2dx.sonar.beams", "did you mean 'beam'"),
    ({"bumper": {"bumpers": []}}, "pioneer2dx.bumper.bumpers", "non-empty list"),
    ({"bumper": {"bumpers": [[0, 0, 0, 0]]}}, "pioneer2dx.bumper.bumpers[0]", "m > 0"),
    ({"power": {"volts": 0}}, "pioneer2dx.power.volts", ""),
    ({"power": {"discharge": -1}}, "pioneer2dx.power.discharge", ""),
    ({"power": {"volt": 12}}, "pioneer2dx.power.volt", "did you mean 'volts'"),
])
def test_bad_sonar_bumper_and_power_settings_name_file_and_key(
        world_node, section: dict[str, object], where: str, expected: str) -> None:
    with pytest.raises(ConfigError) as err:
        parse_world(world_node(pioneer2dx=section))
    message = str(err.value)
    assert message.startswith(f"test.yaml: {where}:")
    assert expected in message


def test_the_shipped_sonar_demo_world_has_every_opt_in_device() -> None:
    spec = load_world(shipped_world_path("sonar_demo"))
    assert len(spec.robots) == 5
    model = spec.model
    assert model.sonar is not None and len(model.sonar.poses) == 16
    assert len(model.bumper_segments()) == 10
    assert model.power is not None and model.power.discharge > 0
    # The same arena as the default world, so it runs the same experiments.
    default = load_world(None)
    assert (spec.arena_size, spec.beacons, spec.robots) == (default.arena_size,
                                                            default.beacons, default.robots)
