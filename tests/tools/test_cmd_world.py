"""pshal world convert: a Stage world written as pshal's YAML; pshal run on a .world."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from pshal.hal.config import load_yaml
from pshal.sim_backend.worldfile import load_world, parse_world
from pshal.tools.cli import main

WORLD = """include "pioneer.inc"
include "sick.inc"
include "map.inc"
quit_time 30
model( name "crate" pose [ 1 1 0 30 ] size [ 0.5 0.4 0.5 ] )
model( name "post" pose [ -2 1 0 0 ] size [ 0.15 0.15 0.5 ] fiducial_return 3 )
define bot pioneer2dx ( sicklaser( samples 90 ) ctrl "wander" )
bot( name "r0" pose [ -1 -1 0 0 ] )
bot( name "r1" pose [ 1 -1 0 180 ] )
"""


@pytest.fixture
def stage_world(tmp_path: Path) -> Path:
    path = tmp_path / "two.world"
    path.write_text(WORLD)
    return path


def one_error_line(capsys: pytest.CaptureFixture[str], prefix: str) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(prefix)
    return lines[0]


def test_convert_writes_yaml_that_loads_as_the_same_world(
        stage_world: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "two.yaml"
    assert main(["world", "convert", str(stage_world), str(out)]) == 0
    said = capsys.readouterr().out
    assert said.startswith(f"{out}: 2 robots, 1 walls, 1 beacons from {stage_world}")
    from_yaml = parse_world(load_yaml(out))
    from_stage = load_world(stage_world)
    assert dataclasses.replace(from_yaml, source="", name="") == \
        dataclasses.replace(from_stage, source="", name="")
    assert from_yaml.controller == "wander" and from_yaml.quit_time == 30.0


def test_convert_never_overwrites_without_force(stage_world: Path, tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "two.yaml"
    out.write_text("mine")
    assert main(["world", "convert", str(stage_world), str(out)]) == 2
    assert "exists; pass --force" in one_error_line(capsys, "pshal world convert: error: ")
    assert out.read_text() == "mine"
    assert main(["world", "convert", str(stage_world), str(out), "--force"]) == 0
    assert out.read_text().startswith("# pshal world converted from the Stage world")


def test_convert_refuses_to_write_its_input(stage_world: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["world", "convert", str(stage_world), str(stage_world), "--force"]) == 2
    assert "is an input" in one_error_line(capsys, "pshal world convert: error: ")
    assert stage_world.read_text() == WORLD


def test_a_malformed_world_is_one_line_with_file_line_and_column(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.world"
    bad.write_text('include "pioneer.inc"\npioneer2dx( pose [ 1 2 0 0 ]\n')
    assert main(["world", "convert", str(bad), str(tmp_path / "o.yaml")]) == 2
    line = one_error_line(capsys, "pshal world convert: error: ")
    assert f"{bad}:2:11: this '(' is never closed" in line
    assert not (tmp_path / "o.yaml").exists()


def test_run_takes_a_stage_world_and_its_wander_controller(
        stage_world: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", str(stage_world), "--duration", "3", "--json", "--no-progress"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["controller"] == "wander"
    assert [r["robot"] for r in result["robots"]] == ["r0", "r1"]
    assert result["simulated_s"] == pytest.approx(3.0)
    assert all(r["distance_m"] > 0.3 for r in result["robots"])


def test_run_refuses_a_stage_world_with_a_missing_include_in_one_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    world = tmp_path / "w.world"
    world.write_text('include "pioneer.inc"\ninclude "walle.inc"\npioneer2dx( )\n')
    assert main(["run", str(world), "--duration", "1", "--no-progress"]) == 2
    line = one_error_line(capsys, "pshal run: error: ")
    assert f"{world}:2:9: include 'walle.inc': no such file in {tmp_path}" in line


def test_convert_keeps_robots_of_several_kinds_and_colours(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    world = tmp_path / "kinds.world"
    world.write_text('include "pioneer.inc"\ninclude "sick.inc"\n'
                     'pioneer2dx( name "a" sicklaser( ) color "green" )\n'
                     'amigobot( name "b" pose [ 2 0 0 0 ] color "blue" )\n'
                     'position( name "c" pose [ -2 0 0 0 ] drive "omni" size [ 0.3 0.3 0.2 ] )\n')
    out = tmp_path / "kinds.yaml"
    assert main(["world", "convert", str(world), str(out)]) == 0
    capsys.readouterr()
    from_yaml, from_stage = parse_world(load_yaml(out)), load_world(world)
    assert dataclasses.replace(from_yaml, source="", name="") == \
        dataclasses.replace(from_stage, source="", name="")
    assert [from_yaml.kind_of(i).model.drive for i in range(3)] == ["diff", "diff", "omni"]
    assert [r.color for r in from_yaml.robots] == [0x00FF00, 0x0000FF, 0xFF0000]


def test_run_of_a_stage_world_lasts_its_quit_time_unless_told(
        stage_world: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", str(stage_world), "--json", "--no-progress"]) == 0
    assert json.loads(capsys.readouterr().out)["simulated_s"] == pytest.approx(30.0)
    assert main(["run", str(stage_world), "--json", "--no-progress", "--duration", "2"]) == 0
    assert json.loads(capsys.readouterr().out)["simulated_s"] == pytest.approx(2.0)
