"""The zenohbus driver's options, as a robot file gives them: the key's place, the pose source."""

from __future__ import annotations

from pathlib import Path

import pytest
from zenohbus_support import KEY, FixedPose

from pshal.drivers.zenohbus.driver import ZenohComms
from pshal.hal.clock import WallClock
from pshal.hal.config import ConfigNode
from pshal.hal.errors import ConfigError, PshalError


def build(options: dict[str, object], source: str = "fleet.yaml",
          devices: dict[str, object] | None = None) -> ZenohComms:
    node = ConfigNode({"driver": "zenohbus", **options}, source, ("devices", "comms:0"))
    return ZenohComms("comms:0", node, {"position2d:0": FixedPose(0, 0)}
                      if devices is None else devices, WallClock())


def test_the_key_is_read_from_a_file_relative_to_the_robot_file(tmp_path: Path) -> None:
    (tmp_path / "fleet.key").write_text(KEY + "\n")
    driver = build({"key_file": "fleet.key"}, str(tmp_path / "robot.yaml"))
    assert driver.settings.key_file == tmp_path / "fleet.key"
    assert KEY not in repr(driver.__dict__)


def test_a_missing_key_variable_is_named_and_the_key_is_not(
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("NO_SUCH_FLEET_KEY", raising=False)
    with pytest.raises(PshalError, match="key_env NO_SUCH_FLEET_KEY: the environment variable "
                       "is not set"):
        build({"key_env": "NO_SUCH_FLEET_KEY"})


def test_a_short_key_is_refused_without_showing_it(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("SHORT_FLEET_KEY", "tiny-secret")
    with pytest.raises(PshalError, match="11 bytes; at least 16") as err:
        build({"key_env": "SHORT_FLEET_KEY"})
    assert "tiny-secret" not in str(err.value)


def test_a_literal_key_in_the_options_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(ConfigError, match="no key in the file") as err:
        build({"key": "hunter2hunter2hunter2"})
    assert "hunter2" not in str(err.value)


def test_the_pose_source_must_be_a_device_built_before(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("FLEET_KEY_T", KEY)
    with pytest.raises(ConfigError, match="pose.*built so far: none"):
        build({"key_env": "FLEET_KEY_T"}, devices={})
