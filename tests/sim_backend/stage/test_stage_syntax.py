"""Stage's world-file syntax: tokens, properties, entities, include and define."""

from __future__ import annotations

from pathlib import Path

import pytest

from pshal.sim_backend.stage.syntax import StageSyntaxError, parse_text, tokenize


def test_comments_strings_numbers_and_tuples_are_read() -> None:
    wf = parse_text('# a world\nname "my world" # its name\nresolution 0.02\n'
                    'model( pose [ -1.5 2 0 45 ] color "dark blue" point[3] [1e-1 .5] )\n')
    assert wf.value("name") == ("my world",)
    assert wf.value("resolution") == (0.02,)
    e = wf.entities[0]
    assert e.base == "model"
    assert e.value("pose") == (-1.5, 2.0, 0.0, 45.0)
    assert e.value("color") == ("dark blue",)
    assert e.value("point[3]") == (0.1, 0.5)


def test_tokens_know_their_line_and_column() -> None:
    tokens = tokenize('a 1\n  b [ "x" ]\n', "f.world")
    assert [(t.text, t.where.line, t.where.col) for t in tokens] == [
        ("a", 1, 1), ("1", 1, 3), ("b", 2, 3), ("[", 2, 5), ('"x"', 2, 7), ("]", 2, 11)]


def test_define_inheritance_overrides_exactly_what_it_names() -> None:
    wf = parse_text("""
define base position ( color "red" size [ 1 2 3 ] mass 5 drive "diff" )
define blue base ( color "blue" )
blue( mass 7 )
base( )
""")
    b, a = wf.entities
    assert b.base == a.base == "position"
    assert b.chain == ("blue", "base", "position")
    assert {k: p.values for k, p in b.props.items()} == {
        "color": ("blue",), "size": (1.0, 2.0, 3.0), "mass": (7.0,), "drive": ("diff",)}
    assert {k: p.values for k, p in a.props.items()} == {
        "color": ("red",), "size": (1.0, 2.0, 3.0), "mass": (5.0,), "drive": ("diff",)}


def test_a_defines_children_come_first_then_the_instances_own() -> None:
    wf = parse_text("""
define las ranger ( sensor( samples 10 ) )
define bot position ( las( pose [ 0.1 0 0 0 ] ) )
bot( fiducial( ) )
""")
    robot = wf.entities[0]
    assert [c.base for c in robot.children] == ["ranger", "fiducial"]
    ranger = robot.children[0]
    assert ranger.value("pose") == (0.1, 0.0, 0.0, 0.0)
    assert [(s.base, s.value("samples")) for s in ranger.children] == [("sensor", (10.0,))]


def test_each_instance_of_a_define_gets_its_own_children() -> None:
    wf = parse_text("define bot position ( ranger( ) )\nbot( )\nbot( )\n")
    a, b = wf.entities
    assert a.children[0] is not b.children[0]


def test_include_reads_the_file_next_to_the_world_first(tmp_path: Path) -> None:
    (tmp_path / "mine.inc").write_text("define thing model ( color \"green\" )\n")
    (tmp_path / "map.inc").write_text("define floorplan model ( color \"pink\" )\n")
    world = tmp_path / "w.world"
    world.write_text('include "mine.inc"\ninclude "map.inc"\nthing( )\nfloorplan( )\n')
    from pshal.sim_backend.stage.syntax import parse_file

    wf = parse_file(world)
    assert [e.value("color") for e in wf.entities] == [("green",), ("pink",)]
    assert wf.files == [str(world), str(tmp_path / "mine.inc"), str(tmp_path / "map.inc")]


def test_include_then_searches_pshal_stage_path(tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    lib = tmp_path / "lib"
    lib.mkdir()
    (lib / "robots.inc").write_text("define r position ( mass 3 )\n")
    monkeypatch.setenv("PSHAL_STAGE_PATH", f"{tmp_path / 'nowhere'}:{lib}")
    wf = parse_text('include "robots.inc"\nr( )\n', tmp_path / "w.world")
    assert wf.entities[0].value("mass") == (3.0,)


def test_standard_includes_fall_back_to_the_built_in_ones(tmp_path: Path) -> None:
    wf = parse_text('include "pioneer.inc"\ninclude "sick.inc"\npioneer2dx( sicklaser( ) )\n',
                    tmp_path / "w.world")
    assert wf.files[1:] == ["<builtin pioneer.inc>", "<builtin sick.inc>"]
    robot = wf.entities[0]
    assert robot.value("size") == (0.44, 0.38, 0.22)
    assert [c.chain[0] for c in robot.children] == ["p2dx_sonar", "sicklaser"]


@pytest.mark.parametrize(("text", "line", "col", "what"), [
    ("model( pose [ 1 2 ]\n", 1, 6, "never closed"),
    ("model( pose [ 1 2 )\n", 1, 19, "in the tuple of .pose.; got .[)]."),
    ('name "open\n', 1, 6, "does not end"),
    ("a 1\n  thing( )\n", 2, 3, "unknown model type 'thing'"),
    ("model( color )\n", 1, 14, "expected the value of property 'color'"),
    ("model( ) )\n", 1, 10, "got .[)]."),
    ("model( include \"x\" )\n", 1, 8, "only at the top level"),
    ("define loop loop ( )\nloop( )\n", 1, 8, "cycle"),
    ("a @\n", 1, 3, "unexpected character '@'"),
])
def test_a_malformed_file_names_file_line_and_column(text: str, line: int, col: int,
                                                     what: str) -> None:
    with pytest.raises(StageSyntaxError, match=what) as info:
        parse_text(text, "bad.world")
    assert str(info.value).startswith(f"bad.world:{line}:{col}: ")
    assert "\n" not in str(info.value)


def test_a_missing_include_is_named_with_where_it_was_looked_for(tmp_path: Path) -> None:
    with pytest.raises(StageSyntaxError, match=r"include 'nope.inc': no such file") as info:
        parse_text('\n include "nope.inc"\n', tmp_path / "w.world")
    assert str(info.value).startswith(f"{tmp_path / 'w.world'}:2:10: ")


def test_an_include_cycle_is_refused(tmp_path: Path) -> None:
    (tmp_path / "a.inc").write_text('include "b.inc"\n')
    (tmp_path / "b.inc").write_text('include "a.inc"\n')
    with pytest.raises(StageSyntaxError, match="nested deeper"):
        parse_text('include "a.inc"\n', tmp_path / "w.world")
