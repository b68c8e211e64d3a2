"""Config errors name the file, the key path, the bad value and what was expected."""

from pathlib import Path

import pytest

from pshal.hal.config import load_yaml, parse_yaml
from pshal.hal.errors import ConfigError


def test_missing_file_names_the_path(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="nope.yaml"):
        load_yaml(tmp_path / "nope.yaml")


def test_yaml_syntax_error_names_line_and_file() -> None:
    with pytest.raises(ConfigError) as err:
        parse_yaml("robots:\n  - name: r0\n   pose: [1, 2\n", "w.yaml")
    assert "w.yaml" in str(err.value)
    assert "line" in str(err.value)


def test_error_names_key_path_value_and_expectation() -> None:
    node = parse_yaml("robots:\n  - {name: r0, pose: [1, 2]}\n", "w.yaml")
    robot = node.sequence("robots")[0]
    with pytest.raises(ConfigError) as err:
        robot.vector("pose", 3, what="[x, y, yaw_deg]")
    msg = str(err.value)
    assert msg.startswith("w.yaml: robots[0].pose: got [1, 2]")
    assert "[x, y, yaw_deg]" in msg


def test_number_bounds_and_types() -> None:
    node = parse_yaml("a: -1\nb: yes\nc: .nan\n", "f.yaml")
    with pytest.raises(ConfigError, match=r"f.yaml: a: got -1; expected a number >= 0"):
        node.number("a", min=0)
    with pytest.raises(ConfigError, match="finite number"):
        node.number("b")
    with pytest.raises(ConfigError, match="finite number"):
        node.number("c")
    assert node.number("missing", 2.5) == 2.5


def test_unknown_key_suggests_the_nearest() -> None:
    node = parse_yaml("intervl_sim: 100\n", "w.yaml")
    with pytest.raises(ConfigError, match="did you mean 'interval_sim'"):
        node.check_keys({"interval_sim", "robots"})


def test_missing_required_key() -> None:
    node = parse_yaml("a: 1\n", "w.yaml")
    with pytest.raises(ConfigError, match="w.yaml: b: got '<missing>'"):
        node.child("b")


def test_string_choices_and_integers() -> None:
    node = parse_yaml("mode: fast\nn: 2.5\n", "c.yaml")
    with pytest.raises(ConfigError, match="one of: lockstep, realtime"):
        node.string("mode", choices=("lockstep", "realtime"))
    with pytest.raises(ConfigError, match="an integer"):
        node.integer("n")


def test_empty_file_is_an_empty_mapping() -> None:
    assert parse_yaml("", "e.yaml").key_list() == []
