"""The shipped robot files: a real Pioneer 2DX as the lab has it, built without touching a port.

Loading a robot file only builds drivers (options checked, nothing opened); ``configure`` is
where ports and sockets open. A mistake in the file is a ConfigError naming the file and key.
"""

from __future__ import annotations

import math
import socket
from importlib import resources
from pathlib import Path
from typing import Any

import pytest
import serial

from pshal.drivers.acts.driver import ActsDriver
from pshal.drivers.laserbeacon import KnownBeacon, LaserBeaconFiducial
from pshal.drivers.p2os.driver import P2osDriver
from pshal.drivers.sicklms200 import protocol as sick
from pshal.drivers.sicklms200.driver import SickLms200Driver
from pshal.hal.errors import ConfigError, DeviceError
from pshal.hal.hardware import HardwareBackend, load_robot_file

PIONEER = Path(str(resources.files("pshal.drivers") / "robots" / "pioneer2dx.yaml"))


class NoIo:
    """Stands in for every way a driver opens a transport; records what was asked."""

    def __init__(self) -> None:
        self.opened: list[str] = []

    def serial_for_url(self, url: str, *args: Any, **kwargs: Any) -> Any:
        self.opened.append(url)
        raise serial.SerialException(f"could not open port {url}: (test) no such device")

    def create_connection(self, address: tuple[str, int], *args: Any, **kwargs: Any) -> Any:
        self.opened.append(f"{address[0]}:{address[1]}")
        raise ConnectionRefusedError(111, "Connection refused (test)")


@pytest.fixture
def no_io(monkeypatch: pytest.MonkeyPatch) -> NoIo:
    guard = NoIo()
    monkeypatch.setattr(serial, "serial_for_url", guard.serial_for_url)
    monkeypatch.setattr(socket, "create_connection", guard.create_connection)
    return guard


@pytest.fixture
def pioneer(no_io: NoIo) -> HardwareBackend:
    return load_robot_file(PIONEER)


def drivers_by_address(backend: HardwareBackend) -> dict[str, Any]:
    return {driver.address: driver for driver in backend.drivers}  # type: ignore[attr-defined]


def with_mistake(tmp_path: Path, old: str, new: str) -> Path:
    text = PIONEER.read_text(encoding="utf-8")
    assert text.count(old) == 1, f"the shipped file should contain {old!r} once"
    path = tmp_path / "pioneer2dx.yaml"
    path.write_text(text.replace(old, new), encoding="utf-8")
    return path


def test_the_pioneer_file_is_shipped_with_the_drivers_package() -> None:
    assert PIONEER.is_file()


ADDRESSES = ("position2d:0", "sonar:0", "bumper:0", "power:0", "laser:0", "blobfinder:0",
             "fiducial:0")


def test_the_pioneer_file_builds_one_robot_with_seven_devices_from_four_drivers(
        pioneer: HardwareBackend) -> None:
    (robot,) = pioneer.robots
    assert (robot.name, robot.id, robot.addresses, len(pioneer.drivers)) == (
        "pioneer2dx", 0, ADDRESSES, 4)


def test_the_p2os_link_provides_the_base_sonar_bumpers_and_battery(
        pioneer: HardwareBackend) -> None:
    (robot,) = pioneer.robots
    base = drivers_by_address(pioneer)["position2d:0"]
    assert [pioneer.driver_of(robot, a) for a in ADDRESSES[:4]] == [base] * 4
    assert (robot.sonar(), robot.bumper(), robot.power()) == (
        base.devices["sonar:0"], base.devices["bumper:0"], base.devices["power:0"])


def test_each_interface_is_provided_by_the_lab_driver(pioneer: HardwareBackend) -> None:
    kinds = {address: type(d) for address, d in drivers_by_address(pioneer).items()}
    assert kinds == {"position2d:0": P2osDriver, "laser:0": SickLms200Driver,
                     "blobfinder:0": ActsDriver, "fiducial:0": LaserBeaconFiducial}


def test_the_base_is_a_p2os_on_the_first_serial_port(pioneer: HardwareBackend) -> None:
    base = drivers_by_address(pioneer)["position2d:0"]
    assert (base.port, base.max_speed_m_s, base.max_turn_rad_s, base.watchdog_s) == (
        "/dev/ttyS0", 0.5, pytest.approx(math.radians(90), abs=1e-4), 0.5)
    assert pioneer.robots[0].position2d() is base.device


def test_the_laser_is_an_lms200_on_the_second_port_at_38400(pioneer: HardwareBackend) -> None:
    s = drivers_by_address(pioneer)["laser:0"].settings
    assert (s.port, s.baud, s.fov_deg, s.resolution_centideg, s.units, s.intensity) == (
        "/dev/ttyS1", 38400, 180, 50, sick.Units.MM, True)


def test_the_camera_is_acts_on_localhost_5001_with_the_papers_colours(
        pioneer: HardwareBackend) -> None:
    s = drivers_by_address(pioneer)["blobfinder:0"].settings
    assert (s.host, s.port, s.colors) == ("localhost", 5001, (0xFF0000, 0x00FF00, 0xFFFF00))


def test_the_fiducial_finds_source_1_and_sink_2_in_the_lasers_reflector_bits(
        pioneer: HardwareBackend) -> None:
    drivers = drivers_by_address(pioneer)
    finder = drivers["fiducial:0"]
    assert finder.known == (KnownBeacon(1, width_m=0.15), KnownBeacon(2, width_m=0.30))
    assert finder._laser is drivers["laser:0"].device


def test_the_pioneer_file_knows_the_arena_and_beacons_of_the_built_in_world(
        pioneer: HardwareBackend) -> None:
    from pshal.sim_backend.worldfile import load_world

    world = load_world(None)
    assert pioneer.context() == {
        "beacons": [{"name": b.name, "id": b.id, "x": b.x, "y": b.y} for b in world.beacons],
        "arena_size": world.arena_size,
    }


def test_the_arenas_beacons_are_the_ones_the_fiducial_finder_identifies(
        pioneer: HardwareBackend) -> None:
    finder = drivers_by_address(pioneer)["fiducial:0"]
    assert sorted(b["id"] for b in pioneer.context()["beacons"]) == sorted(
        k.id for k in finder.known)


def test_the_default_controller_builds_on_the_pioneer_file_from_its_arena_alone(
        pioneer: HardwareBackend) -> None:
    from pshal.tools import session

    (controller,) = session.build_controllers(pioneer.robots, session.default_controller(), 0,
                                              pioneer.context())
    assert [(b.name, b.x) for b in controller.p.beacons] == [  # type: ignore[attr-defined]
        ("source", -3.4), ("sink", 3.4)]


def test_loading_the_file_opens_no_port_and_no_socket(no_io: NoIo) -> None:
    backend = load_robot_file(PIONEER)
    assert no_io.opened == []
    assert [d.connected for d in backend.drivers if hasattr(d, "connected")] == [
        False, False, False]


def test_configure_is_where_the_first_port_is_opened(pioneer: HardwareBackend,
                                                     no_io: NoIo) -> None:
    with pytest.raises(DeviceError, match="/dev/ttyS0"):
        pioneer.configure()
    assert no_io.opened == ["/dev/ttyS0"]
    pioneer.close()


@pytest.mark.parametrize(("old", "new", "key"), [
    ("    port: /dev/ttyS0", "    prot: /dev/ttyS0", "devices.position2d:0.prot"),
    ("    baud: 38400", "    baud: 38401", "devices.laser:0.baud"),
    ("    driver: acts", "    driver: actz", "devices.blobfinder:0.driver"),
    ("[red, green, yellow]", "[red, green, purple]", "devices.blobfinder:0.channels[2]"),
    ('laser: "laser:0"', 'laser: "laser:1"', "devices.fiducial:0.laser"),
    ("{id: 2, width: 0.30}", "{id: 2, width: -0.30}", "devices.fiducial:0.beacons[1].width"),
    ("{name: sink,   id: 2, x: 3.4,", "{name: sink,   id: 2, x: 34,", "arena.beacons[1].x"),
])
def test_a_mistake_in_a_robot_file_names_the_file_and_the_key(
        tmp_path: Path, no_io: NoIo, old: str, new: str, key: str) -> None:
    path = with_mistake(tmp_path, old, new)
    with pytest.raises(ConfigError) as caught:
        load_robot_file(path)
    assert (caught.value.source, caught.value.key_path) == (str(path), key)
    assert str(caught.value).startswith(f"{path}: {key}: ")
    assert no_io.opened == []


def test_the_pioneer_file_gives_its_controller_rate(pioneer: HardwareBackend) -> None:
    assert pioneer.fleet is not None and pioneer.fleet.rate_hz() == 10.0


# -- the lab's fleet: three Pioneers by reference to pioneer2dx.yaml ---------------------------

LAB_FLEET = PIONEER.with_name("lab-fleet.yaml")


@pytest.fixture
def lab(no_io: NoIo) -> HardwareBackend:
    return load_robot_file(LAB_FLEET)


def test_the_lab_fleet_is_three_pioneers_numbered_by_their_place(lab: HardwareBackend) -> None:
    assert [(r.name, r.id, r.addresses) for r in lab.robots] == [
        (name, i, ADDRESSES)
        for i, name in enumerate(("pioneer1", "pioneer2", "pioneer3"))]


def test_each_lab_robot_reaches_its_own_devices_through_its_bridge(lab: HardwareBackend) -> None:
    seen = []
    for robot in lab.robots:
        base = lab.driver_of(robot, "position2d:0")
        laser = lab.driver_of(robot, "laser:0").settings  # type: ignore[attr-defined]
        camera = lab.driver_of(robot, "blobfinder:0").settings  # type: ignore[attr-defined]
        seen.append((base.port, base.max_speed_m_s, laser.port, laser.baud,  # type: ignore[attr-defined]
                     laser.resolution_centideg, camera.host, camera.port))
    assert seen == [(f"socket://{n}.lab:4001", 0.5, f"socket://{n}.lab:4002", 9600, 50,
                     f"{n}.lab", 5001) for n in ("pioneer1", "pioneer2", "pioneer3")]


def test_the_lab_robots_stand_where_the_built_in_worlds_first_three_start(
        lab: HardwareBackend) -> None:
    from pshal.sim_backend.worldfile import load_world

    world = load_world(None)
    assert [(p.x, p.y, round(p.yaw, 9)) for p in lab.start_poses if p is not None] == [
        (r.x, r.y, round(r.yaw, 9)) for r in world.robots[:3]]
    assert lab.context() == load_robot_file(PIONEER).context()


def test_the_lab_fleet_gives_rate_seeds_and_the_sections_still_to_come(
        lab: HardwareBackend) -> None:
    fleet = lab.fleet
    assert fleet is not None
    assert (fleet.rate_hz(), [r.seed for r in fleet.robots]) == (10.0, [None, None, 3])
    assert fleet.sections() == ("bus", "serve")
    assert fleet.bus is not None and (fleet.bus.key_env, fleet.bus.radius_m) == (
        "PSHAL_FLEET_KEY", 2.0)
    assert fleet.serve is not None and fleet.serve.port == 6665


def test_loading_the_lab_fleet_opens_nothing(no_io: NoIo) -> None:
    load_robot_file(LAB_FLEET)
    assert no_io.opened == []
