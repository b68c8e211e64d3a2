"""``pshal fleet``'s mistakes: each one line naming what and where, exit 2, nothing started."""

from __future__ import annotations

from pathlib import Path

import pytest

from pshal.tools.cli import main

FLEET = """\
robots:
  - name: alpha
    devices:
      position2d:0: {driver: p2os, port: "socket://127.0.0.1:9"}
"""


def write(tmp_path: Path, text: str) -> str:
    path = tmp_path / "fleet.yaml"
    path.write_text(text)
    return str(path)


def test_only_a_robot_the_fleet_has(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                    ) -> None:
    fleet = write(tmp_path, FLEET)
    assert main(["fleet", "run", fleet, "--only", "omega", "--controller", "wander"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"pshal fleet run: error: --only omega: {fleet} has no robot 'omega'; its "
                   "robots: alpha")


@pytest.mark.parametrize("command", [["stop"], ["resume", "alpha"]])
def test_stop_and_resume_need_the_bus_section(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], command: list[str]) -> None:
    fleet = write(tmp_path, FLEET)
    args = ["fleet", command[0], fleet, *command[1:]]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no bus section" in err[0]


def test_resume_names_a_robot_of_the_fleet(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    fleet = write(tmp_path, FLEET + "bus: {key_env: PSHAL_NO_SUCH_KEY_VAR}\n")
    assert main(["fleet", "resume", fleet, "omega"]) == 2
    assert "has no robot 'omega'; its robots: alpha" in capsys.readouterr().err


def test_stop_without_the_key_says_where_the_key_should_be(
        tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("PSHAL_NO_SUCH_KEY_VAR", raising=False)
    fleet = write(tmp_path, FLEET + "bus: {key_env: PSHAL_NO_SUCH_KEY_VAR}\n")
    assert main(["fleet", "stop", fleet]) == 2
    err = capsys.readouterr().err.strip()
    assert err.endswith("bus key_env PSHAL_NO_SUCH_KEY_VAR: the environment variable is not "
                        "set (it holds the fleet's key)")


def test_a_robot_of_a_fleet_with_a_bus_gets_comms_on_it(tmp_path: Path) -> None:
    from pshal.hal.robotfile import load_fleet
    from pshal.tools.fleet_robot import pick, with_bus_comms

    text = FLEET + ("  - name: beta\n    id: 7\n    devices:\n"
                    '      position2d:0: {driver: p2os, port: "socket://127.0.0.1:9"}\n'
                    "bus: {key_file: fleet.key, multicast: false, "
                    'connect: ["tcp/127.0.0.1:7447"]}\n')
    fleet = load_fleet(write(tmp_path, text))
    spec = with_bus_comms(fleet, pick(fleet, "beta"))
    entry = spec.devices[-1]
    assert (entry.addresses, entry.driver) == (("comms:0",), "zenohbus")
    assert entry.options.value == {"driver": "zenohbus", "id": 7, "pose": "position2d:0",
                                   "key_file": "fleet.key", "multicast": False,
                                   "connect": ["tcp/127.0.0.1:7447"]}
    assert entry.options.source == str(tmp_path / "fleet.yaml")   # key_file beside it


def test_a_fleet_without_a_bus_adds_no_comms(tmp_path: Path) -> None:
    from pshal.hal.robotfile import load_fleet
    from pshal.tools.fleet_robot import pick, with_bus_comms

    fleet = load_fleet(write(tmp_path, FLEET))
    spec = pick(fleet, "alpha")
    assert with_bus_comms(fleet, spec) is spec


@pytest.mark.parametrize("other", [["--serve"], ["--record", "run.mcap"]])
def test_hil_bus_refuses_serve_and_record(capsys: pytest.CaptureFixture[str],
                                          other: list[str]) -> None:
    assert main(["hil", "--bus", *other]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"--bus runs the robot processes here: not with {other[0]}" in err[0]
