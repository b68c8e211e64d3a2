"""The robot and fleet file format: robots inline or by reference, the layers of options and
rates, the sections later commands use, every mistake named by file and key. Nothing here
builds a driver: :func:`hal.robotfile.load_fleet` only reads and checks."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from pshal.hal.errors import ConfigError, PshalError
from pshal.hal.geometry import Pose2d
from pshal.hal.robotfile import (
    BusSettings,
    FaultPolicy,
    RecordSettings,
    ServeSettings,
    load_fleet,
)

PIONEER = """\
name: pioneer
id: 0
rate_hz: 10
seed: 1
options: {speed: 0.3, turn: 1.0}
devices:
  position2d:0: {driver: p2os, port: /dev/ttyS0, max_speed: 0.5}
  laser:0: {driver: sicklms200, port: /dev/ttyS1}
arena:
  size: [8, 6]
  beacons:
    - {name: source, id: 1, x: -3.4, y: 0.0}
"""


def write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return path


def fleet_of(tmp_path: Path, text: str, pioneer: str = PIONEER) -> Path:
    write(tmp_path, "robots/pioneer.yaml", pioneer)
    return write(tmp_path, "lab/fleet.yaml", text)


def caught(path: Path) -> ConfigError:
    with pytest.raises(ConfigError) as err:
        load_fleet(path)
    return err.value


# -- a robot file ------------------------------------------------------------------------------

def test_a_robot_file_is_a_fleet_of_one_with_its_own_keys(tmp_path: Path) -> None:
    fleet = load_fleet(write(tmp_path, "p.yaml", PIONEER + "pose: [1, 2, 90]\n"))
    (robot,) = fleet.robots
    assert (fleet.is_fleet, robot.name, robot.id, robot.rate_hz, robot.seed) == (
        False, "pioneer", 0, 10.0, 1)
    assert robot.options == {"speed": 0.3, "turn": 1.0}
    assert robot.pose == Pose2d(1.0, 2.0, math.pi / 2)
    assert [(d.addresses, d.driver) for d in robot.devices] == [
        (("position2d:0",), "p2os"), (("laser:0",), "sicklms200")]
    assert fleet.arena.size == (8.0, 6.0) and fleet.sections() == ()


def test_one_entry_provides_its_key_first_then_its_provides(tmp_path: Path) -> None:
    path = write(tmp_path, "p.yaml", "devices:\n  position2d:0: {driver: p2os, "
                 "provides: [fiducial:0, 'laser:1']}\n")
    (entry,) = load_fleet(path).robots[0].devices
    assert (entry.address, entry.addresses) == ("position2d:0",
                                                ("position2d:0", "fiducial:0", "laser:1"))


def test_two_entries_providing_one_address_is_an_error_naming_both(tmp_path: Path) -> None:
    path = write(tmp_path, "p.yaml", "devices:\n"
                 "  position2d:0: {driver: p2os, provides: [fiducial:0]}\n"
                 "  fiducial:0: {driver: laserbeacon}\n")
    err = caught(path)
    assert (err.source, err.key_path) == (str(path), "devices.fiducial:0")
    assert f"{path}: devices.position2d:0.provides[0] provides fiducial:0 too" in str(err)


def test_an_address_provided_twice_by_one_entry_is_an_error(tmp_path: Path) -> None:
    path = write(tmp_path, "p.yaml",
                 "devices: {position2d:0: {driver: p2os, provides: [laser:0, 'laser:0']}}\n")
    assert caught(path).key_path == "devices.position2d:0.provides[1]"


@pytest.mark.parametrize(("provides", "key"), [
    ("[sonarr:0]", "devices.position2d:0.provides[0]"),
    ("[3]", "devices.position2d:0.provides[0]"),
    ("laser:0", "devices.position2d:0.provides"),
])
def test_a_bad_provides_names_the_key(tmp_path: Path, provides: str, key: str) -> None:
    path = write(tmp_path, "p.yaml",
                 f"devices: {{position2d:0: {{driver: p2os, provides: {provides}}}}}\n")
    assert caught(path).key_path == key


@pytest.mark.parametrize(("line", "key", "expected"), [
    ("rate_hz: 0", "rate_hz", "> 0"),
    ("rate_hz: fast", "rate_hz", "a finite number"),
    ("seed: -1", "seed", ">= 0"),
    ("options: [1]", "options", "a mapping of controller options"),
    ("faults: {resume: later}", "faults.resume", "auto, operator"),
    ("faults: {max_reconects: 3}", "faults.max_reconects", "did you mean 'max_reconnects'"),
    ("rate: 10", "rate", "did you mean 'rate_hz'"),
])
def test_a_mistake_in_a_robots_keys_names_the_file_and_key(
        tmp_path: Path, line: str, key: str, expected: str) -> None:
    path = write(tmp_path, "p.yaml", "devices: {position2d:0: {driver: p2os}}\n" + line + "\n")
    err = caught(path)
    assert (err.source, err.key_path) == (str(path), key)
    assert expected in str(err)


def test_faults_are_read_when_given_and_none_when_not(tmp_path: Path) -> None:
    given = write(tmp_path, "a.yaml", "devices: {position2d:0: {driver: p2os}}\n"
                  "faults: {resume: operator, max_reconnects: 3, stall_s: 0.5}\n")
    silent = write(tmp_path, "b.yaml", "devices: {position2d:0: {driver: p2os}}\n")
    assert load_fleet(given).robots[0].faults == FaultPolicy("operator", 3, False, 0.5)
    assert load_fleet(given).sections() == ("faults",)
    assert load_fleet(silent).robots[0].faults is None


# -- fleets: inline and by reference ----------------------------------------------------------

def test_a_fleet_refers_to_robot_files_relative_to_itself_with_overrides(
        tmp_path: Path) -> None:
    path = fleet_of(tmp_path, """
robots:
  - file: ../robots/pioneer.yaml
    name: p1
    id: 1
    seed: 11
    pose: [-2.0, -1.5, 0]
    devices: {position2d:0: {port: /dev/ttyUSB0}}
  - {file: ../robots/pioneer.yaml, name: p2, id: 2, seed: 12,
     devices: {position2d:0: {port: /dev/ttyUSB1}, laser:0: {port: /dev/ttyUSB2}}}
""")
    fleet = load_fleet(path)
    p1, p2 = fleet.robots
    assert [(r.name, r.id, r.seed) for r in fleet.robots] == [("p1", 1, 11), ("p2", 2, 12)]
    assert p1.pose == Pose2d(-2.0, -1.5, 0.0) and p2.pose is None
    ports = [[d.options.string("port") for d in r.devices] for r in fleet.robots]
    assert ports == [["/dev/ttyUSB0", "/dev/ttyS1"], ["/dev/ttyUSB1", "/dev/ttyUSB2"]]
    # The keys the entry does not change are the file's.
    assert p1.devices[0].options.number("max_speed") == 0.5
    assert p1.source == str(tmp_path / "lab" / "../robots/pioneer.yaml")
    # The fleet has no arena: the robot file's is every robot's.
    assert [b.name for b in fleet.arena.beacons] == ["source"]


def test_a_mistake_is_named_in_the_file_it_was_made_in(tmp_path: Path) -> None:
    in_fleet = fleet_of(tmp_path, "robots:\n  - {file: ../robots/pioneer.yaml, "
                        "devices: {laser:0: {driver: [acts]}}}\n")
    err = caught(in_fleet)
    assert (err.source, err.key_path) == (str(in_fleet), "robots[0].devices.laser:0.driver")
    robot_file = tmp_path / "lab/../robots/pioneer.yaml"
    err = caught(fleet_of(tmp_path, "robots:\n  - {file: ../robots/pioneer.yaml}\n",
                          PIONEER.replace("driver: p2os", "driver: [p2os]")))
    assert (err.source, err.key_path) == (str(robot_file), "devices.position2d:0.driver")


def test_an_entry_device_with_a_driver_replaces_the_files_entry(tmp_path: Path) -> None:
    path = fleet_of(tmp_path, "robots:\n  - {file: ../robots/pioneer.yaml, devices: "
                    "{laser:0: {driver: acts, host: cam}, fiducial:0: {driver: laserbeacon}}}\n")
    (robot,) = load_fleet(path).robots
    laser = robot.devices[1]
    assert (laser.driver, laser.options.value) == ("acts", {"driver": "acts", "host": "cam"})
    assert robot.addresses == ("position2d:0", "laser:0", "fiducial:0")


def test_an_entry_device_new_to_the_file_needs_a_driver(tmp_path: Path) -> None:
    path = fleet_of(tmp_path, "robots:\n  - {file: ../robots/pioneer.yaml, "
                    "devices: {blobfinder:0: {port: 5001}}}\n")
    err = caught(path)
    assert (err.source, err.key_path) == (str(path), "robots[0].devices.blobfinder:0.driver")


def test_layers_lowest_first_file_then_fleet_then_entry(tmp_path: Path) -> None:
    path = fleet_of(tmp_path, """
rate_hz: 5
options: {turn: 2.0, gain: 7}
faults: {resume: operator}
robots:
  - {file: ../robots/pioneer.yaml, name: a, id: 1, seed: 3}
  - {file: ../robots/pioneer.yaml, name: b, id: 2, seed: 4, rate_hz: 20, options: {gain: 9},
     faults: {max_reconnects: 2}}
  - {name: c, id: 3, devices: {position2d:0: {driver: p2os}}}
""")
    a, b, c = load_fleet(path).robots
    assert (a.rate_hz, b.rate_hz, c.rate_hz) == (5.0, 20.0, 5.0)
    assert a.options == {"speed": 0.3, "turn": 2.0, "gain": 7}
    assert b.options == {"speed": 0.3, "turn": 2.0, "gain": 9}
    assert c.options == {"turn": 2.0, "gain": 7}
    assert (a.faults, b.faults) == (FaultPolicy("operator"), FaultPolicy("operator", 2))


def test_robots_of_different_rates_cannot_share_one_run(tmp_path: Path) -> None:
    path = fleet_of(tmp_path, "robots:\n  - {file: ../robots/pioneer.yaml, name: a}\n"
                    "  - {file: ../robots/pioneer.yaml, name: b, id: 1, seed: 2, rate_hz: 4}\n")
    fleet = load_fleet(path)
    with pytest.raises(PshalError, match=r"a 10 Hz, b 4 Hz.*--rate"):
        fleet.rate_hz()


def test_inline_robots_are_numbered_and_named_by_their_place(tmp_path: Path) -> None:
    path = write(tmp_path, "f.yaml", "robots:\n  - {devices: {position2d:0: {driver: p2os}}}\n"
                 "  - {devices: {position2d:0: {driver: p2os}}}\n")
    fleet = load_fleet(path)
    assert [(r.name, r.id, r.seed) for r in fleet.robots] == [("robot0", 0, None),
                                                              ("robot1", 1, None)]


@pytest.mark.parametrize(("second", "key", "expected"), [
    ("{name: a, devices: {position2d:0: {driver: p2os}}}", "robots[1].name", "a name no other"),
    ("{name: b, id: 0, devices: {position2d:0: {driver: p2os}}}", "robots[1].id",
     "an id no other"),
    ("{name: b, seed: 5, devices: {position2d:0: {driver: p2os}}}", "robots[1].seed",
     "a seed no other"),
])
def test_two_robots_of_one_name_id_or_seed_is_an_error(
        tmp_path: Path, second: str, key: str, expected: str) -> None:
    path = write(tmp_path, "f.yaml", "robots:\n  - {name: a, seed: 5, devices: "
                 f"{{position2d:0: {{driver: p2os}}}}}}\n  - {second}\n")
    err = caught(path)
    assert err.key_path == key and expected in str(err) and "robots[0]" in str(err)


def test_the_same_robot_file_twice_needs_its_own_name_id_and_seed(tmp_path: Path) -> None:
    path = fleet_of(tmp_path, "robots:\n  - {file: ../robots/pioneer.yaml, name: a}\n"
                    "  - {file: ../robots/pioneer.yaml, name: b}\n")
    err = caught(path)
    # The id comes from the robot file: the error says where, and to give each entry its own.
    assert (err.source, err.key_path) == (str(tmp_path / "lab/../robots/pioneer.yaml"), "id")
    assert "give each entry its own" in str(err)


@pytest.mark.parametrize(("entry", "key", "expected"), [
    ("{file: ../robots/nope.yaml}", "robots[0].file", "not a file"),
    ("{file: ../robots/pioneer.yaml, arena: {}}", "robots[0].arena", "one of: devices"),
    ("{file: ../robots/pioneer.yaml, nmae: x}", "robots[0].nmae", "did you mean 'name'"),
    ("{name: x, devices: {position2d:0: {driver: p2os}}, arena: {}}", "robots[0].arena",
     "one of: devices"),
    ("[1, 2]", "robots[0]", "a robot: a mapping"),
])
def test_a_bad_fleet_entry_names_the_key(tmp_path: Path, entry: str, key: str,
                                         expected: str) -> None:
    path = fleet_of(tmp_path, f"robots:\n  - {entry}\n")
    err = caught(path)
    assert (err.source, err.key_path) == (str(path), key) and expected in str(err)


def test_a_fleet_cannot_refer_to_a_fleet(tmp_path: Path) -> None:
    write(tmp_path, "other.yaml", "robots: [{devices: {position2d:0: {driver: p2os}}}]\n")
    path = write(tmp_path, "f.yaml", "robots: [{file: other.yaml}]\n")
    assert "this one is a fleet" in str(caught(path))


def test_a_fleet_wide_section_in_a_referenced_robot_file_is_refused(tmp_path: Path) -> None:
    path = fleet_of(tmp_path, "robots: [{file: ../robots/pioneer.yaml}]\n",
                    PIONEER + "serve: {port: 7000}\n")
    err = caught(path)
    assert err.key_path == "serve" and f"in the fleet file ({path})" in str(err)


def test_the_fleets_arena_is_every_robots_over_the_robot_files(tmp_path: Path) -> None:
    path = fleet_of(tmp_path, "arena: {size: [20, 10]}\n"
                    "robots: [{file: ../robots/pioneer.yaml, pose: [9, 0, 0]}]\n")
    fleet = load_fleet(path)
    assert (fleet.arena.size, fleet.arena.beacons) == ((20.0, 10.0), ())


def test_robot_files_of_different_arenas_need_the_fleets_own(tmp_path: Path) -> None:
    write(tmp_path, "robots/small.yaml", PIONEER.replace("size: [8, 6]", "size: [4, 6]")
          .replace("x: -3.4", "x: -1.4"))
    path = fleet_of(tmp_path, "robots:\n  - {file: ../robots/pioneer.yaml}\n"
                    "  - {file: ../robots/small.yaml, name: s, id: 1, seed: 2}\n")
    err = caught(path)
    assert err.key_path == "arena" and "or an arena in the fleet file" in str(err)


def test_a_pose_outside_the_fleets_arena_is_an_error(tmp_path: Path) -> None:
    path = fleet_of(tmp_path, "robots: [{file: ../robots/pioneer.yaml, pose: [5, 0, 0]}]\n")
    err = caught(path)
    assert (err.source, err.key_path) == (str(path), "robots[0].pose")


def test_an_empty_fleet_is_an_error(tmp_path: Path) -> None:
    assert caught(write(tmp_path, "f.yaml", "robots: []\n")).key_path == "robots"


# -- the sections for later commands ----------------------------------------------------------

INLINE = "robots: [{name: a, devices: {position2d:0: {driver: p2os}}}]\n"


def test_the_bus_serve_and_record_sections_are_read_into_their_types(tmp_path: Path) -> None:
    path = write(tmp_path, "lab/f.yaml", INLINE + """
bus:
  mode: client
  connect: [tcp/10.0.0.2:7447]
  multicast: false
  radius_m: 2.5
  key_file: secrets/fleet.key
serve: {port: 7000, ports: shared}
record: {path: "logs/{robot}.mcap"}
""")
    fleet = load_fleet(path)
    assert fleet.bus == BusSettings(key_file=tmp_path / "lab/secrets/fleet.key", key_env=None,
                                    mode="client", connect=("tcp/10.0.0.2:7447",),
                                    multicast=False, radius_m=2.5)
    assert fleet.serve == ServeSettings(port=7000, ports="shared")
    assert fleet.record == RecordSettings(str(tmp_path / "lab/logs/{robot}.mcap"))
    assert fleet.sections() == ("bus", "serve", "record")


def test_the_bus_key_from_an_environment_variable(tmp_path: Path) -> None:
    path = write(tmp_path, "f.yaml", INLINE + "bus: {key_env: PSHAL_FLEET_KEY}\n")
    bus = load_fleet(path).bus
    assert bus is not None and (bus.key_env, bus.key_file, bus.mode, bus.radius_m) == (
        "PSHAL_FLEET_KEY", None, "peer", 2.0)


def test_a_key_in_the_fleet_file_is_refused_and_never_repeated(tmp_path: Path) -> None:
    path = write(tmp_path, "f.yaml", INLINE + "bus: {key: s3cret-fleet-key}\n")
    err = caught(path)
    assert err.key_path == "bus.key"
    assert "key_file" in str(err) and "key_env" in str(err)
    assert "s3cret" not in str(err)


@pytest.mark.parametrize(("bus", "key", "expected"), [
    ("{}", "bus", "exactly one of key_file"),
    ("{key_file: k, key_env: K}", "bus", "exactly one of key_file"),
    ("{key_env: 'not a name'}", "bus.key_env", "an environment variable's name"),
    ("{key_env: K, mode: mesh}", "bus.mode", "peer, client, router"),
    ("{key_env: K, connect: ['10.0.0.2:7447']}", "bus.connect[0]", "a Zenoh endpoint"),
    ("{key_env: K, radius_m: 0}", "bus.radius_m", "> 0"),
    ("{key_env: K, radius: 2}", "bus.radius", "did you mean 'radius_m'"),
])
def test_a_bad_bus_section_names_the_key(tmp_path: Path, bus: str, key: str,
                                         expected: str) -> None:
    err = caught(write(tmp_path, "f.yaml", INLINE + f"bus: {bus}\n"))
    assert err.key_path == key and expected in str(err)


@pytest.mark.parametrize(("section", "key", "expected"), [
    ("serve: {port: 70000}", "serve.port", "between 1 and 65535"),
    ("serve: {ports: each}", "serve.ports", "per_robot, shared"),
    ("record: {path: out.txt}", "record.path", "MCAP"),
    ("record: {path: '{name}.mcap'}", "record.path", "only {…} is {robot}"),
    ("record: {}", "record.path", "present"),
])
def test_a_bad_serve_or_record_section_names_the_key(tmp_path: Path, section: str, key: str,
                                                     expected: str) -> None:
    err = caught(write(tmp_path, "f.yaml", INLINE + section + "\n"))
    assert err.key_path == key and expected in str(err)


def test_several_robots_recording_need_the_robots_name_in_the_path(tmp_path: Path) -> None:
    path = write(tmp_path, "f.yaml", "robots:\n  - {devices: {position2d:0: {driver: p2os}}}\n"
                 "  - {devices: {position2d:0: {driver: p2os}}}\nrecord: {path: run.mcap}\n")
    assert "{robot}" in str(caught(path))


# -- the documented examples -------------------------------------------------------------------

DOCS = Path(__file__).resolve().parents[2] / "docs" / "robot-files.md"
ROBOTS = Path(__file__).resolve().parents[2] / "drivers" / "robots"


def documented_yaml() -> list[str]:
    text = DOCS.read_text(encoding="utf-8")
    return [block.split("```", 1)[0] for block in text.split("```yaml\n")[1:]]


def test_the_documented_robot_file_builds_every_driver_it_names(tmp_path: Path) -> None:
    from pshal.hal.hardware import build_fleet

    robot_file = documented_yaml()[0]
    fleet = load_fleet(write(tmp_path, "robot.yaml", robot_file))
    (robot,) = fleet.robots
    assert (robot.name, robot.rate_hz, robot.seed, robot.faults) == (
        "pioneer2dx", 10.0, 7, FaultPolicy("auto", 10, True, 1.0))
    backend = build_fleet(fleet)    # every driver checks its options; nothing is opened
    assert backend.robots[0].addresses == ("position2d:0", "sonar:0", "bumper:0", "power:0",
                                           "laser:0", "blobfinder:0", "fiducial:0")


def test_the_documented_fleet_file_builds_next_to_the_shipped_robot_file(tmp_path: Path) -> None:
    from pshal.hal.hardware import build_fleet

    fleet_file = documented_yaml()[-1]
    write(tmp_path, "pioneer2dx.yaml", (ROBOTS / "pioneer2dx.yaml").read_text(encoding="utf-8"))
    fleet = load_fleet(write(tmp_path, "lab-fleet.yaml", fleet_file))
    assert [(r.name, r.id, r.seed, r.options) for r in fleet.robots] == [
        ("pioneer1", 0, None, {"speed": 0.3}), ("pioneer2", 1, 3, {"speed": 0.2}),
        ("simple", 2, None, {"speed": 0.3})]
    assert fleet.sections() == ("bus", "serve", "record", "faults")
    assert [r.faults for r in fleet.robots] == [FaultPolicy("operator")] * 3
    build_fleet(fleet)
