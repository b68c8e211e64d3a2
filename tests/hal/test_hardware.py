"""Robot files assemble drivers by interface address; a bad file names what is wrong."""

import _thread
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pytest
from structlog.testing import capture_logs

from pshal.hal import registry
from pshal.hal.backend import running
from pshal.hal.clock import Clock, WallClock
from pshal.hal.config import ConfigNode
from pshal.hal.errors import (
    ConfigError,
    DeviceTimeout,
    DisconnectedError,
    GaveUpError,
    PshalError,
)
from pshal.hal.geometry import Pose2d
from pshal.hal.hardware import HardwareBackend, RobotHealth, load_robot_file
from pshal.hal.robot import Robot
from pshal.hal.robotfile import FaultPolicy
from pshal.hal.runner import FixedRateRunner

EVENTS: list[str] = []


class FakeDriver:
    def __init__(self, address: str, options: ConfigNode, devices: dict[str, Any],
                 clock: Clock) -> None:
        options.check_keys({"driver", "port", "over", "fail_stop"})
        self.address = address
        self.port = options.string("port", "none")
        self.fail_stop = options.boolean("fail_stop", False)
        over = options.get("over")
        self.over = devices[over] if over else None
        self.device = self

    def configure(self) -> None:
        EVENTS.append(f"configure {self.address}")

    def activate(self) -> None:
        EVENTS.append(f"activate {self.address}")

    def deactivate(self) -> None:
        EVENTS.append(f"deactivate {self.address}")
        if self.fail_stop:
            raise OSError("port gone")

    def close(self) -> None:
        EVENTS.append(f"close {self.address}")

    def check(self) -> None:
        pass

    def set_odometry(self, pose: Pose2d) -> None:
        EVENTS.append(f"set_odometry {self.address} {pose.x:g} {pose.y:g} {pose.yaw:.4f}")


@pytest.fixture(autouse=True)
def fake_registry(monkeypatch: pytest.MonkeyPatch) -> None:
    EVENTS.clear()
    monkeypatch.setitem(registry.DRIVERS, "fake", f"{__name__}:FakeDriver")


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "robot.yaml"
    path.write_text(text)
    return path


def test_robot_file_builds_devices_in_order(tmp_path: Path) -> None:
    path = write(tmp_path, """
name: p1
devices:
  position2d:0: {driver: fake, port: /dev/ttyS0}
  laser:0: {driver: fake, port: /dev/ttyS1}
  fiducial:0: {driver: fake, over: "laser:0"}
""")
    backend = load_robot_file(path)
    robot = backend.robots[0]
    assert robot.name == "p1"
    assert robot.position2d().port == "/dev/ttyS0"  # type: ignore[attr-defined]
    assert robot.fiducial().over is robot.laser()  # type: ignore[attr-defined]
    backend.configure()
    backend.activate()
    backend.deactivate()
    backend.close()
    assert EVENTS == [
        "configure position2d:0", "configure laser:0", "configure fiducial:0",
        "activate position2d:0", "activate laser:0", "activate fiducial:0",
        "deactivate fiducial:0", "deactivate laser:0", "deactivate position2d:0",
        "close fiducial:0", "close laser:0", "close position2d:0",
    ]


def test_fleet_file_lists_robots(tmp_path: Path) -> None:
    path = write(tmp_path, """
robots:
  - {name: a, devices: {position2d:0: {driver: fake}}}
  - {name: b, devices: {position2d:0: {driver: fake}}}
""")
    backend = load_robot_file(path)
    assert [r.name for r in backend.robots] == ["a", "b"]
    assert [r.id for r in backend.robots] == [0, 1]


def test_unknown_driver_names_file_and_key(tmp_path: Path) -> None:
    path = write(tmp_path, "devices:\n  laser:0: {driver: lidar9000}\n")
    with pytest.raises(ConfigError) as err:
        load_robot_file(path)
    assert "robot.yaml: devices.laser:0.driver: got 'lidar9000'" in str(err.value)


def test_unknown_interface_address(tmp_path: Path) -> None:
    path = write(tmp_path, "devices:\n  sonarr:0: {driver: fake}\n")
    with pytest.raises(ConfigError, match="sonarr:0"):
        load_robot_file(path)


def test_unknown_driver_option_is_rejected(tmp_path: Path) -> None:
    path = write(tmp_path, "devices:\n  laser:0: {driver: fake, prot: /dev/ttyS1}\n")
    with pytest.raises(ConfigError, match="did you mean 'port'"):
        load_robot_file(path)


def test_a_failing_stop_still_stops_the_others(tmp_path: Path) -> None:
    path = write(tmp_path, """
devices:
  position2d:0: {driver: fake}
  laser:0: {driver: fake, fail_stop: true}
""")
    backend = load_robot_file(path)
    backend.configure()
    with pytest.raises(PshalError, match="failed to stop"):
        backend.deactivate()
    assert "deactivate position2d:0" in EVENTS


ARENA = """
arena:
  size: [8, 6]
  beacons:
    - {name: source, id: 1, x: -3.4, y: 0.0}
    - {name: sink, id: 2, x: 3.4, y: 0.5}
"""


def test_a_robot_files_arena_is_the_controllers_context(tmp_path: Path) -> None:
    path = write(tmp_path, "devices:\n  position2d:0: {driver: fake}\n" + ARENA)
    assert load_robot_file(path).context() == {
        "beacons": [{"name": "source", "id": 1, "x": -3.4, "y": 0.0},
                    {"name": "sink", "id": 2, "x": 3.4, "y": 0.5}],
        "arena_size": (8.0, 6.0),
    }


def test_a_robot_file_without_an_arena_gives_no_context(tmp_path: Path) -> None:
    path = write(tmp_path, "devices:\n  position2d:0: {driver: fake}\n")
    assert load_robot_file(path).context() == {}


def test_an_arena_without_a_size_gives_only_the_beacons(tmp_path: Path) -> None:
    path = write(tmp_path, "devices: {position2d:0: {driver: fake}}\n"
                           "arena: {beacons: [{name: source, id: 1, x: 10.0, y: 0.0}]}\n")
    assert load_robot_file(path).context() == {
        "beacons": [{"name": "source", "id": 1, "x": 10.0, "y": 0.0}]}


def test_a_fleet_shares_one_arena(tmp_path: Path) -> None:
    path = write(tmp_path, ARENA + """
robots:
  - {name: a, devices: {position2d:0: {driver: fake}}}
  - {name: b, devices: {position2d:0: {driver: fake}}}
""")
    backend = load_robot_file(path)
    assert ([r.name for r in backend.robots], [b["name"] for b in backend.context()["beacons"]]
            ) == (["a", "b"], ["source", "sink"])


def test_a_fleet_robot_of_its_own_arena_is_an_error(tmp_path: Path) -> None:
    path = write(tmp_path, """
robots:
  - {name: a, devices: {position2d:0: {driver: fake}}, arena: {size: [8, 6]}}
""")
    with pytest.raises(ConfigError, match=r"robot.yaml: robots\[0\].arena: got 'arena'"):
        load_robot_file(path)


def test_an_unknown_key_beside_a_fleets_robots_is_an_error(tmp_path: Path) -> None:
    path = write(tmp_path, "arina: {}\nrobots:\n  - {devices: {position2d:0: {driver: fake}}}\n")
    with pytest.raises(ConfigError, match="robot.yaml: arina: .*did you mean 'arena'"):
        load_robot_file(path)


@pytest.mark.parametrize(("old", "new", "key", "expected"), [
    ("x: 3.4, y: 0.5", "x: 4.4, y: 0.5", "arena.beacons[1].x", "inside the 8 × 6 m arena"),
    ("x: 3.4, y: 0.5", "x: 3.4, y: -3.5", "arena.beacons[1].y", "inside the 8 × 6 m arena"),
    ("x: 3.4, y: 0.5", "x: .nan, y: 0.5", "arena.beacons[1].x", "a finite number"),
    ("x: 3.4, y: 0.5", "y: 0.5", "arena.beacons[1].x", "this key to be present"),
    ("name: sink, id: 2", "name: sink, id: 1", "arena.beacons[1].id", "no other beacon"),
    ("name: sink, id: 2", "name: source, id: 2", "arena.beacons[1].name", "no other beacon"),
    ("name: sink, id: 2", "name: sink, id: -2", "arena.beacons[1].id", "an integer >= 0"),
    ("name: sink, id: 2", "name: sink, id: 2, z: 1", "arena.beacons[1].z", "one of: id"),
    ("size: [8, 6]", "size: [8, 0]", "arena.size", "item 1 must be > 0"),
    ("size: [8, 6]", "sise: [8, 6]", "arena.sise", "did you mean 'size'"),
])
def test_a_mistake_in_the_arena_names_the_file_and_the_key(
        tmp_path: Path, old: str, new: str, key: str, expected: str) -> None:
    text = "devices: {position2d:0: {driver: fake}}\n" + ARENA
    assert text.count(old) == 1
    path = write(tmp_path, text.replace(old, new))
    with pytest.raises(ConfigError) as caught:
        load_robot_file(path)
    assert (caught.value.source, caught.value.key_path) == (str(path), key)
    assert expected in str(caught.value)


def test_a_robots_pose_sets_its_odometry_after_every_driver_is_configured(
        tmp_path: Path) -> None:
    path = write(tmp_path, """
pose: [1.5, -2.0, 90]
devices:
  position2d:0: {driver: fake}
  laser:0: {driver: fake}
""")
    backend = load_robot_file(path)
    backend.configure()
    assert EVENTS == ["configure position2d:0", "configure laser:0",
                      "set_odometry position2d:0 1.5 -2 1.5708"]


def test_a_robot_without_a_pose_keeps_the_odometry_it_starts_with(tmp_path: Path) -> None:
    path = write(tmp_path, "devices:\n  position2d:0: {driver: fake}\n")
    backend = load_robot_file(path)
    backend.configure()
    assert (backend.start_poses, EVENTS) == ([None], ["configure position2d:0"])


def test_each_robot_of_a_fleet_has_its_own_pose(tmp_path: Path) -> None:
    path = write(tmp_path, ARENA + """
robots:
  - {name: a, pose: [-2.0, -1.5, 0], devices: {position2d:0: {driver: fake}}}
  - {name: b, devices: {position2d:0: {driver: fake}}}
  - {name: c, pose: [1.0, 1.5, 180], devices: {position2d:0: {driver: fake}}}
""")
    backend = load_robot_file(path)
    assert backend.start_poses == [Pose2d(-2.0, -1.5, 0.0), None,
                                   Pose2d(1.0, 1.5, 3.141592653589793)]


@pytest.mark.parametrize(("pose", "expected"), [
    ("[5.0, 0.0, 0]", "a place inside the 8 × 6 m arena"),
    ("[1.0, 2.0]", "[x, y, yaw_deg]"),
    ("[1.0, .inf, 0]", "[x, y, yaw_deg]"),
])
def test_a_bad_pose_names_the_file_and_the_key(tmp_path: Path, pose: str, expected: str
                                               ) -> None:
    path = write(tmp_path, f"pose: {pose}\ndevices: {{position2d:0: {{driver: fake}}}}\n"
                 + ARENA)
    with pytest.raises(ConfigError) as caught:
        load_robot_file(path)
    assert (caught.value.key_path, expected in str(caught.value)) == ("pose", True)


def test_a_pose_for_a_robot_without_a_base_is_an_error(tmp_path: Path) -> None:
    path = write(tmp_path, "pose: [0, 0, 0]\ndevices: {laser:0: {driver: fake}}\n")
    with pytest.raises(ConfigError, match="robot.yaml: pose: .*position2d:0"):
        load_robot_file(path)


# -- the driver registry: drivers only ---------------------------------------------------------

def test_a_backend_named_as_a_driver_is_a_config_error_saying_so(tmp_path: Path) -> None:
    path = write(tmp_path, "devices:\n  position2d:0: {driver: sim}\n")
    with pytest.raises(ConfigError) as caught:
        load_robot_file(path)
    err = caught.value
    assert (err.source, err.key_path) == (str(path), "devices.position2d:0.driver")
    assert "'sim' is a backend" in str(err)
    assert "acts, fake, laserbeacon, p2os, player, sicklms200" in str(err)


def test_a_misspelt_driver_is_told_the_nearest(tmp_path: Path) -> None:
    path = write(tmp_path, "devices:\n  position2d:0: {driver: p2so}\n")
    with pytest.raises(ConfigError, match=r"did you mean 'p2os'\?"):
        load_robot_file(path)


def test_the_registries_keep_backends_and_drivers_apart() -> None:
    assert set(registry.backends()) >= {"sim", "replay"}
    assert set(registry.drivers()) >= {"p2os", "sicklms200", "acts", "laserbeacon"}
    assert not set(registry.backends()) & set(registry.drivers())
    with pytest.raises(registry.UnknownDriverError, match="'replay' is a backend"):
        registry.load_driver("replay")
    with pytest.raises(registry.UnknownBackendError, match="'p2os'.*a driver"):
        registry.load_backend("p2os")


@pytest.fixture
def installed_plugin(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A folder as pip leaves site-packages after installing a package that adds a driver and
    a backend through entry points, on the import path."""
    site = tmp_path / "site"
    (site / "mybot").mkdir(parents=True)
    (site / "mybot" / "__init__.py").write_text(
        "class Base:\n"
        "    PROVIDES = ('position2d',)\n"
        "    def __init__(self, addresses, options, devices, clock):\n"
        "        options.check_keys({'driver', 'provides', 'port'})\n"
        "        self.port = options.string('port')\n"
        "        self.devices = {a: self for a in addresses}\n"
        "class World:\n"
        "    pass\n")
    info = site / "mybot-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: mybot\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[pshal.drivers]\nmybase = mybot:Base\n\n"
                                           "[pshal.backends]\nmyworld = mybot:World\n")
    monkeypatch.syspath_prepend(str(site))
    return site


def test_an_installed_packages_driver_is_found_by_its_entry_point(
        tmp_path: Path, installed_plugin: Path) -> None:
    path = write(tmp_path, "devices:\n  position2d:0: {driver: mybase, port: /dev/ttyACM0}\n")
    backend = load_robot_file(path)
    base = backend.robots[0].position2d()
    assert (type(base).__module__, base.port) == ("mybot", "/dev/ttyACM0")  # type: ignore[attr-defined]
    assert registry.drivers()["mybase"] == "mybot:Base"


def test_an_installed_packages_backend_is_no_driver(tmp_path: Path,
                                                    installed_plugin: Path) -> None:
    path = write(tmp_path, "devices:\n  position2d:0: {driver: myworld}\n")
    with pytest.raises(ConfigError, match="'myworld' is a backend"):
        load_robot_file(path)
    assert registry.load_backend("myworld").__name__ == "World"


# -- drivers that provide several addresses ----------------------------------------------------

BUILT: list[tuple[str, ...]] = []


class MultiDriver:
    """The new contract: PROVIDES, built with every address it provides, ``devices``."""

    PROVIDES = ("position2d", "fiducial", "laser")

    def __init__(self, addresses: tuple[str, ...], options: ConfigNode,
                 devices: dict[str, Any], clock: Clock) -> None:
        options.check_keys({"driver", "provides", "port", "forget"})
        BUILT.append(addresses)
        self.port = options.string("port", "none")
        forget = options.get("forget")
        self.devices = {a: FakeDevice(a, self) for a in addresses if a != forget}

    def configure(self) -> None:
        EVENTS.append("configure multi")

    def activate(self) -> None:
        EVENTS.append("activate multi")

    def deactivate(self) -> None:
        EVENTS.append("deactivate multi")

    def close(self) -> None:
        EVENTS.append("close multi")

    def check(self) -> None:
        pass


class FakeDevice:
    def __init__(self, address: str, driver: MultiDriver) -> None:
        self.address, self.driver = address, driver

    def set_odometry(self, pose: Pose2d) -> None:
        EVENTS.append(f"set_odometry {self.address}")


@pytest.fixture
def multi(monkeypatch: pytest.MonkeyPatch) -> None:
    BUILT.clear()
    monkeypatch.setitem(registry.DRIVERS, "multi", f"{__name__}:MultiDriver")


def test_one_entry_provides_several_addresses_from_one_driver(tmp_path: Path, multi: None
                                                              ) -> None:
    path = write(tmp_path, """
pose: [0, 0, 0]
devices:
  position2d:0: {driver: multi, port: /dev/ttyS0, provides: [laser:0, fiducial:0]}
  laser:1: {driver: fake}
""")
    backend = load_robot_file(path)
    robot = backend.robots[0]
    assert BUILT == [("position2d:0", "laser:0", "fiducial:0")]
    assert robot.addresses == ("position2d:0", "laser:0", "fiducial:0", "laser:1")
    (driver, _) = backend.drivers
    assert {a: robot.device(a).driver for a in robot.addresses[:3]} == dict.fromkeys(  # type: ignore[attr-defined]
        robot.addresses[:3], driver)
    assert [backend.driver_of(robot, a) for a in robot.addresses] == [
        driver, driver, driver, backend.drivers[1]]
    with running_backend(backend):
        pass
    # One driver, one lifecycle, whatever it provides.
    assert EVENTS == ["configure multi", "configure laser:1", "set_odometry position2d:0",
                      "activate multi", "activate laser:1", "deactivate laser:1",
                      "deactivate multi", "close laser:1", "close multi"]


def running_backend(backend: Any) -> Any:
    from pshal.hal.backend import running

    return running(backend)


def test_an_address_the_driver_cannot_provide_is_refused(tmp_path: Path, multi: None) -> None:
    path = write(tmp_path, "devices:\n  position2d:0: {driver: multi, provides: "
                 "[laser:0, blobfinder:0]}\n")
    with pytest.raises(ConfigError) as caught:
        load_robot_file(path)
    assert caught.value.key_path == "devices.position2d:0.provides[1]"
    assert "driver 'multi' provides: position2d, fiducial, laser" in str(caught.value)
    assert BUILT == []


def test_an_entry_key_the_driver_cannot_provide_is_refused(tmp_path: Path, multi: None) -> None:
    path = write(tmp_path, "devices:\n  blobfinder:0: {driver: multi}\n")
    with pytest.raises(ConfigError) as caught:
        load_robot_file(path)
    assert caught.value.key_path == "devices.blobfinder:0"


def test_a_driver_of_the_old_contract_refuses_provides(tmp_path: Path) -> None:
    path = write(tmp_path, "devices:\n  position2d:0: {driver: fake, provides: [laser:0]}\n")
    with pytest.raises(ConfigError) as caught:
        load_robot_file(path)
    assert caught.value.key_path == "devices.position2d:0.provides"
    assert "provides only the address it is listed under" in str(caught.value)


def test_a_driver_that_leaves_out_an_address_asked_for_is_a_bug_said(tmp_path: Path,
                                                                    multi: None) -> None:
    path = write(tmp_path, "devices:\n  position2d:0: {driver: multi, provides: [laser:0], "
                 "forget: 'laser:0'}\n")
    with pytest.raises(PshalError, match="asked for position2d:0, laser:0 and provides "
                                         "position2d:0: a bug in the driver"):
        load_robot_file(path)


def test_a_driver_option_changed_by_a_fleet_is_checked_in_the_fleet_file(tmp_path: Path) -> None:
    robot = tmp_path / "bot.yaml"
    robot.write_text("devices:\n  position2d:0: {driver: fake, port: /dev/ttyS0}\n")
    fleet = tmp_path / "fleet.yaml"
    fleet.write_text("robots:\n  - {file: bot.yaml, devices: {position2d:0: {prot: x}}}\n")
    with pytest.raises(ConfigError) as caught:
        load_robot_file(fleet)
    assert (caught.value.source, caught.value.key_path) == (
        str(fleet), "robots[0].devices.position2d:0.prot")
    fleet.write_text("robots:\n  - {file: bot.yaml, devices: {position2d:0: {over: x}}}\n")
    robot.write_text("devices:\n  position2d:0: {driver: fake, fail_stop: maybe}\n")
    with pytest.raises(ConfigError) as caught:
        load_robot_file(fleet)
    assert (caught.value.source, caught.value.key_path) == (
        str(robot), "devices.position2d:0.fail_stop")


def test_a_fleet_entry_changes_one_option_of_a_referenced_robots_device(tmp_path: Path) -> None:
    (tmp_path / "bot.yaml").write_text(
        "devices:\n  position2d:0: {driver: fake, port: /dev/ttyS0, fail_stop: true}\n")
    fleet = tmp_path / "fleet.yaml"
    fleet.write_text("robots:\n  - {file: bot.yaml, name: a}\n"
                     "  - {file: bot.yaml, name: b, devices: {position2d:0: {port: /dev/ttyS9}}}\n")
    backend = load_robot_file(fleet)
    bases = [r.position2d() for r in backend.robots]
    assert [(b.port, b.fail_stop) for b in bases] == [  # type: ignore[attr-defined]
        ("/dev/ttyS0", True), ("/dev/ttyS9", True)]
    assert backend.fleet is not None and [r.name for r in backend.fleet.robots] == ["a", "b"]


# -- the fault policy and parallel start-up (issue 16), with link-like fakes and no I/O -------



class LinkFake:
    """A driver like the link base: ``connected``, ``check()`` raising a pending error once,
    ``counts()``, one device whose commands are logged; ``start_s`` a configure's delay."""

    def __init__(self, name: str, address: str, start_s: float = 0.0,
                 fail: BaseException | None = None) -> None:
        self.NAME, self.address = name, address
        self.up = True
        self.pending: BaseException | None = None
        self.start_s, self.fail = start_s, fail
        self.reconnects = 0
        self.commands: list[tuple[str, Any]] = []
        self.events: list[str] = []
        self.device = LinkFakeDevice(self)

    def configure(self) -> None:
        self.events.append("configure")
        time.sleep(self.start_s)
        if self.fail is not None:
            raise self.fail

    def activate(self) -> None:
        self.events.append("activate")

    def deactivate(self) -> None:
        self.events.append("deactivate")

    def close(self) -> None:
        self.events.append("close")

    def check(self) -> None:
        error, self.pending = self.pending, None
        if error is not None:
            raise error

    def counts(self) -> dict[str, int]:
        return {"disconnects": 0, "reconnects": self.reconnects}

    def drop(self) -> None:
        self.up = False
        self.pending = DisconnectedError(f"{self.NAME} {self.address}: link lost")

    def back(self) -> None:
        self.up = True
        self.reconnects += 1


class LinkFakeDevice:
    def __init__(self, driver: LinkFake) -> None:
        self.driver = driver

    @property
    def connected(self) -> bool:
        return self.driver.up

    def age_s(self) -> float | None:
        return 0.0

    def set_cmd_vel(self, vx: float, va: float, vy: float = 0.0) -> None:
        if not self.driver.up:
            raise DisconnectedError("base link down")
        self.driver.commands.append(("vel", (vx, va)))

    def set_motor_power(self, on: bool) -> None:
        self.driver.commands.append(("motors", on))

    def set_odometry(self, pose: Pose2d) -> None:
        self.driver.commands.append(("odometry", pose))


def fleet_of(n: int, policies: Sequence[FaultPolicy | None] = (), start_s: float = 0.0,
             fails: dict[int, BaseException] | None = None
             ) -> tuple[HardwareBackend, list[LinkFake], list[LinkFake]]:
    """``n`` robots, each a base then a laser (file order), and their drivers."""
    bases, lasers, robots, owners = [], [], [], []
    for i in range(n):
        base = LinkFake("p2os", "position2d:0")
        laser = LinkFake("sicklms200", "laser:0", start_s, (fails or {}).get(i))
        bases.append(base)
        lasers.append(laser)
        robots.append(Robot(f"r{i}", i, {"position2d:0": base.device, "laser:0": laser.device}))
        owners.append({"position2d:0": base, "laser:0": laser})
    drivers = [d for pair in zip(bases, lasers, strict=True) for d in pair]
    backend = HardwareBackend(robots, drivers, WallClock(), owners=owners,
                              policies=policies or [None] * n)
    return backend, bases, lasers


def started(backend: HardwareBackend) -> HardwareBackend:
    backend.configure()
    backend.activate()
    return backend


def states(backend: HardwareBackend) -> list[str]:
    return [h.state for h in backend.health()]


def test_a_laser_gone_holds_its_robot_stops_its_base_at_once_and_it_resumes() -> None:
    backend, bases, lasers = fleet_of(3)
    started(backend)
    backend.check()
    assert backend.robots_to_step() == (True, True, True)
    lasers[1].drop()
    with capture_logs() as logs:
        backend.check()
    assert states(backend) == ["running", "held", "running"]
    assert backend.robots_to_step() == (True, False, True)
    assert bases[1].commands == [("vel", (0.0, 0.0))]      # at once, in this very check
    assert bases[0].commands == bases[2].commands == []    # the others are not touched
    assert [(e["event"], e["robot"]) for e in logs] == [("robot held", "r1")]
    backend.check()                                        # still down: still held
    assert backend.robots_to_step() == (True, False, True)
    lasers[1].back()
    with capture_logs() as logs:
        backend.check()
    assert backend.robots_to_step() == (True, True, True)
    assert [(e["event"], e["robot"]) for e in logs] == [("robot resumed", "r1")]
    health = backend.health()[1]
    assert (health.state, health.faults, health.reconnects) == ("running", 1, 1)
    assert health.held_s > 0.0 and "link lost" in (health.last_error or "")


def test_a_base_link_down_sends_it_nothing_and_it_resumes_when_back() -> None:
    backend, bases, _ = fleet_of(2)
    started(backend)
    bases[0].drop()
    backend.check()
    backend.check()
    assert backend.robots_to_step() == (False, True)
    assert bases[0].commands == []     # nothing can reach it: its firmware watchdog stops it
    bases[0].back()
    backend.check()
    assert backend.robots_to_step() == (True, True)


def test_a_device_timeout_or_a_stall_is_a_fault_too() -> None:
    backend, _, lasers = fleet_of(2)
    started(backend)
    lasers[0].pending = DeviceTimeout("laser:0 on /dev/x: no scan")
    backend.check()
    assert states(backend) == ["held", "running"]
    backend.check()                   # the timeout was raised once and the link is up
    assert states(backend) == ["running", "running"]
    backend.stall_s = 0.5
    lasers[1].device.age_s = lambda: 0.8  # type: ignore[method-assign]
    backend.check()
    assert states(backend) == ["running", "held"]
    assert "stalled" in (backend.health()[1].last_error or "")


def test_a_robots_own_stall_limit_holds_it_alone() -> None:
    backend, _, lasers = fleet_of(2, [FaultPolicy(stall_s=0.5), None])
    started(backend)
    for laser in lasers:
        laser.device.age_s = lambda: 0.8  # type: ignore[method-assign]
    backend.check()
    assert states(backend) == ["held", "running"]


def test_operator_resume_comes_back_with_motors_off_until_resumed() -> None:
    backend, bases, lasers = fleet_of(2, [FaultPolicy(resume="operator"), None])
    started(backend)
    lasers[0].drop()
    backend.check()
    lasers[0].back()
    backend.check()
    backend.check()
    assert states(backend) == ["held", "running"]
    assert ("motors", False) in bases[0].commands
    assert bases[0].commands.count(("motors", False)) == 1
    with pytest.raises(PshalError, match="'r1' is running, not held"):
        backend.resume("r1")
    with pytest.raises(PshalError, match="no robot 'nope'"):
        backend.resume("nope")
    backend.resume("r0")
    backend.check()
    assert states(backend) == ["running", "running"]
    assert bases[0].commands[-1] == ("motors", True)


def test_a_driver_that_gives_up_gives_its_robot_up_and_the_others_go_on() -> None:
    backend, bases, lasers = fleet_of(2)
    started(backend)
    lasers[0].up = False
    lasers[0].pending = GaveUpError("sicklms200 laser:0", "/dev/x", 3)
    with capture_logs() as logs:
        backend.check()
    assert states(backend) == ["given_up", "running"]
    assert bases[0].commands == [("vel", (0.0, 0.0))]
    assert [(e["event"], e["robot"], e["log_level"]) for e in logs] == [
        ("robot given up", "r0", "error")]
    lasers[0].back()
    backend.check()                   # never stepped again, even with the device back
    assert backend.robots_to_step() == (False, True)
    lasers[1].pending = GaveUpError("sicklms200 laser:0", "/dev/y", 3)
    with pytest.raises(PshalError, match=r"every robot given up \(r0, r1\)"):
        backend.check()


def test_a_bug_in_a_drivers_thread_still_ends_the_run() -> None:
    backend, _, lasers = fleet_of(2)
    started(backend)
    lasers[0].pending = RuntimeError("reader thread failed")
    with pytest.raises(RuntimeError, match="reader thread failed"):
        backend.check()


def test_the_fixed_rate_runner_steps_only_the_robots_the_backend_says() -> None:
    backend, _, lasers = fleet_of(2)
    steps: list[str] = []

    class Counting:
        def __init__(self, name: str) -> None:
            self.name = name

        def step(self, now: float) -> None:
            steps.append(self.name)

    lasers[1].drop()
    with running(backend):
        FixedRateRunner(backend, [Counting("r0"), Counting("r1")], rate_hz=100).run(
            max_ticks=3)
    assert steps == ["r0", "r0", "r0"]


def test_nine_robots_start_in_parallel_in_file_order_within_each() -> None:
    backend, bases, lasers = fleet_of(9, start_s=0.5)
    t0 = time.perf_counter()
    started(backend)
    elapsed = time.perf_counter() - t0
    assert elapsed < 9 * 0.5 / 3, f"start-up took {elapsed:.2f} s: not in parallel"
    assert all(b.events == ["configure", "activate"] for b in bases)
    assert states(backend) == ["running"] * 9
    backend.deactivate()
    backend.close()
    assert all(laser.events[-2:] == ["deactivate", "close"] for laser in lasers)


def test_a_robot_that_fails_to_start_is_reported_and_left_out() -> None:
    backend, bases, lasers = fleet_of(3, fails={1: DeviceTimeout("laser on /dev/ttyUSB1: no "
                                                                 "answer")})
    with capture_logs() as logs:
        started(backend)
    assert states(backend) == ["running", "not_started", "running"]
    assert backend.robots_to_step() == (True, False, True)
    errors = [e for e in logs if e["log_level"] == "error"]
    assert len(errors) == 1
    assert errors[0]["robot"] == "r1" and "sicklms200 laser:0" in errors[0]["device"]
    assert "/dev/ttyUSB1" in errors[0]["error"]
    assert bases[1].events == ["configure", "deactivate", "close"]   # what it opened, closed
    assert "activate" not in lasers[1].events
    backend.check()
    backend.deactivate()
    backend.close()
    assert lasers[1].events.count("close") == 1     # the left-out robot is not closed twice


def test_a_required_robot_that_fails_fails_the_start() -> None:
    backend, bases, _ = fleet_of(2, [None, FaultPolicy(required=True)],
                                 fails={1: DeviceTimeout("laser on /dev/ttyUSB1: no answer")})
    with pytest.raises(PshalError, match=r"sicklms200 laser:0.*required.*/dev/ttyUSB1"), \
            running(backend):
        pass
    assert bases[0].events == ["configure", "deactivate", "close"]   # the other, stopped


def test_when_no_robot_starts_the_first_error_is_raised() -> None:
    backend, _, _ = fleet_of(2, fails={0: DeviceTimeout("first"), 1: DeviceTimeout("second")})
    with pytest.raises(DeviceTimeout, match="first"):
        backend.configure()


def test_a_stop_that_fails_on_one_robot_still_stops_the_others() -> None:
    backend, bases, _ = fleet_of(3)
    started(backend)

    def broken() -> None:
        raise OSError("port gone")

    bases[0].deactivate = broken  # type: ignore[method-assign]
    with pytest.raises(PshalError, match="1 driver\\(s\\) failed to stop: port gone"):
        backend.deactivate()
    assert bases[1].events[-1] == bases[2].events[-1] == "deactivate"


def test_ctrl_c_during_start_up_stops_what_started_and_what_was_starting() -> None:
    backend, bases, lasers = fleet_of(2, start_s=0.3)

    def interrupt() -> None:
        time.sleep(0.1)
        _thread.interrupt_main()

    threading.Thread(target=interrupt).start()
    with pytest.raises(KeyboardInterrupt), running(backend):
        pass
    time.sleep(0.5)   # the lasers were still configuring: each stops itself once done
    for base, laser in zip(bases, lasers, strict=True):
        assert base.events == ["configure", "deactivate", "close"]
        assert laser.events == ["configure", "deactivate", "close"]


def test_health_is_a_frozen_record() -> None:
    backend, _, _ = fleet_of(1)
    assert backend.health() == (RobotHealth("r0", "not_started", 0, 0, 0.0, None),)
    with pytest.raises(AttributeError):
        backend.health()[0].state = "held"  # type: ignore[misc]
