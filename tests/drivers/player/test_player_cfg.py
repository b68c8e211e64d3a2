"""Player .cfg files (STAGE.md §2.8): which robot is served at which address."""

from __future__ import annotations

from pathlib import Path

import pytest

from pshal.drivers.player.cfg import parse_address, parse_cfg, read_cfg
from pshal.hal.errors import ConfigError
from pshal.sim_backend.world import SimBackend

SIMPLE = """\
# as Stage's worlds/simple.cfg
driver
(
  name "stage"
  provides [ "simulation:0" ]
  plugin "stageplugin"
  worldfile "simple.world"
)
driver ( name "stage" provides [ "6665:position2d:0" "6665:ranger:0" ] model "r0" )
driver ( name "stage" provides [ "6666:position2d:0" "6666:ranger:0" "6666:opaque:0" ]
         model "r1" )
driver ( name "rangertolaser" requires [ "6665:ranger:0" ] provides [ "6665:laser:0" ] )
"""


@pytest.fixture(scope="module")
def robots() -> list:
    return SimBackend.from_file(None, seed=0).robots


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "x.cfg"
    path.write_text(text)
    return path


def test_entities_and_their_properties() -> None:
    ents = parse_cfg(SIMPLE, "x.cfg")
    assert [e.props["name"] for e in ents] == ["stage", "stage", "stage", "rangertolaser"]
    assert ents[0].line == 2 and ents[0].props["provides"] == ["simulation:0"]
    assert ents[2].props["provides"][2] == "6666:opaque:0"


def test_addresses() -> None:
    assert parse_address("6666:ranger:1", 6665, "x", 1).port == 6666
    a = parse_address("position2d:0", 7000, "x", 1)
    assert (a.port, a.interface, a.index) == (7000, "position2d", 0)
    assert parse_address("localhost:6667:laser:2", 6665, "x", 1).port == 6667
    with pytest.raises(ConfigError, match="line 4: address: got 'ptz:0'"):
        parse_address("ptz:0", 6665, "x.cfg", 4)


def test_a_stage_cfg_gives_the_layout(tmp_path: Path, robots: list) -> None:
    layout = read_cfg(write(tmp_path, SIMPLE), robots, 6665)
    got = {(s.port, s.interface, s.index, s.robot.name if s.robot else None)
           for s in layout.served}
    assert got == {(6665, "simulation", 0, None), (6665, "position2d", 0, "r0"),
                   (6665, "ranger", 0, "r0"), (6665, "laser", 0, "r0"),
                   (6666, "position2d", 0, "r1"), (6666, "ranger", 0, "r1"),
                   (6666, "opaque", 0, "r1")}
    laser = next(s for s in layout.served if s.interface == "laser")
    assert laser.device is robots[0].laser() and laser.driver_name == "rangertolaser"
    assert layout.worldfile == tmp_path / "simple.world"


@pytest.mark.parametrize(("text", "message"), [
    ('driver ( name "vfh" provides ["position2d:1"] )', r"line 1: driver.name: got 'vfh'"),
    ('driver ( name "stage" provides ["position2d:0"] model "r9" )',
     r"driver.model: got 'r9'; expected a robot of the world: r0, r1"),
    ('driver ( name "stage" provides ["sonar:0"] model "r0" )',
     r"provides: got 'sonar:0'; expected an interface robot 'r0' has"),
    ('driver ( name "stage" provides ["position2d:0"] model "r0" )\n'
     'driver ( name "stage" provides ["position2d:0"] model "r1" )',
     r"line 2: provides: got '6665:position2d:0'; expected each address once"),
    ('driver ( name "stage" provides ["position2d:0"] model "r0" ',
     r"closed with \)"),
    ('driver ( name "stage provides )', r"a closed string"),
])
def test_mistakes_name_the_file_and_line(tmp_path: Path, robots: list, text: str,
                                         message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        read_cfg(write(tmp_path, text), robots, 6665)


def test_a_missing_file(tmp_path: Path, robots: list) -> None:
    with pytest.raises(ConfigError, match="a readable Player .cfg"):
        read_cfg(tmp_path / "none.cfg", robots, 6665)
