"""One declaration per interface: every table the robot, the log, the recorder, replay and the
HIL proxies keep is derived from ``pshal.hal.interfaces.SPECS``; power, sonar and bumper are
recorded by the generic wrapper and replayed by the generic replay device bit for bit."""

from __future__ import annotations

import json
import math
import sys
import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from recorder_fakes import FakeWorld

from pshal.drivers import replay as replay_module
from pshal.drivers.replay import ReplayBackend
from pshal.hal import LockstepRunner, logschema, recorder, running
from pshal.hal.errors import CommandError, DeviceError
from pshal.hal.geometry import Pose2d
from pshal.hal.interfaces import (
    MODULES,
    SPECS,
    BumperData,
    BumperDefinition,
    BumperGeometry,
    Device,
    PowerData,
    SonarData,
    SonarGeometry,
)
from pshal.hal.recorder import record_backend
from pshal.hal.robot import INTERFACES, Robot
from pshal.tools.hil import locked

PLAYER_CODES = {"power": 2, "position2d": 4, "sonar": 5, "laser": 6, "blobfinder": 7,
                "fiducial": 10, "bumper": 14, "comms": 51, "groundtruth": None}
NEW = ("power", "sonar", "bumper")
SONAR_POSES = tuple(Pose2d(0.1 * math.cos(a), 0.1 * math.sin(a), a)
                    for a in np.linspace(-math.pi / 2, math.pi / 2, 8))
BUMPERS = BumperGeometry(tuple(BumperDefinition(Pose2d(0.2, 0.05 * k, 0.0), 0.1, 0.25 * k)
                               for k in range(5)))


# -- the tables come from the specs ------------------------------------------------------------

def test_every_interface_module_declares_a_spec_with_player_s_code() -> None:
    assert tuple(SPECS) == MODULES
    assert {name: spec.code for name, spec in SPECS.items()} == PLAYER_CODES
    for name, spec in SPECS.items():
        assert spec.name == name
        assert Device in spec.protocol.__mro__    # connected, age_s on every device


def test_the_robot_has_an_accessor_for_every_interface() -> None:
    assert tuple(SPECS) == INTERFACES
    devices = {f"{name}:0": object() for name in SPECS}
    robot = Robot("r0", 0, devices)
    for name in SPECS:
        assert getattr(robot, name)() is devices[f"{name}:0"]


def test_the_log_s_tables_are_the_specs() -> None:
    sampled = {n for n, s in SPECS.items() if s.codec is not None}
    assert set(logschema.ENCODERS) == set(logschema.DECODERS) == sampled
    assert {n: s.schema.name for n, s in SPECS.items() if s.schema} == logschema.SAMPLE_SCHEMAS
    assert set(logschema.COMMANDS) == {c.name for s in SPECS.values() for c in s.commands}
    for spec in SPECS.values():
        if spec.schema is not None:
            assert logschema.schema_record(spec.schema.name) == (
                spec.schema.encoding, spec.schema.message_encoding, spec.schema.data)
        for command in spec.commands:
            assert logschema.COMMAND_SCHEMAS[command.name] == command.schema.name
            assert logschema.schema_record(command.schema.name)[2] == command.schema.data


def test_the_recorder_and_replay_have_a_device_class_for_every_interface() -> None:
    assert set(recorder._WRAPPERS) == set(SPECS)
    assert set(replay_module._DEVICES) == set(SPECS)
    for name, spec in SPECS.items():
        for command in spec.commands:
            assert callable(getattr(recorder._WRAPPERS[name], command.method))
            assert callable(getattr(replay_module._DEVICES[name], command.method))
        for request in spec.requests:
            assert callable(getattr(replay_module._DEVICES[name], request.name))


def _walk(schema: Any) -> list[Any]:
    found = [schema]
    if isinstance(schema, dict):
        for value in schema.values():
            found += _walk(value)
    elif isinstance(schema, list):
        for value in schema:
            found += _walk(value)
    return found


@pytest.mark.parametrize("name", NEW)
def test_new_schemas_load_in_foxglove_no_union_types_no_arrays_of_arrays(name: str) -> None:
    spec = SPECS[name]
    assert spec.schema is not None and spec.schema.encoding == "jsonschema"
    for node in _walk(json.loads(spec.schema.data)):
        if isinstance(node, dict):
            assert not isinstance(node.get("type"), list), node
            if node.get("type") == "array":
                assert node.get("items", {}).get("type") != "array", node


SAMPLES = {
    "power": [PowerData(1.5, 12.25), PowerData(0.1, 11.7, 64.5, True),
              PowerData(2.0, 12.0, None, False)],
    "sonar": [SonarData(0.3, np.array([0.5, 5.0, 1e-7, np.inf], np.float32)),
              SonarData(0.0, np.zeros(0, np.float32))],
    "bumper": [BumperData(0.7, (False,) * 10), BumperData(0.8, (True, False, True))],
}


@pytest.mark.parametrize("name", NEW)
def test_new_codecs_are_exact(name: str) -> None:
    codec = SPECS[name].codec
    assert codec is not None
    for sample in SAMPLES[name]:
        back = codec.decode(codec.encode(sample))
        if name == "sonar":
            assert back.timestamp == sample.timestamp
            assert back.ranges.tobytes() == sample.ranges.tobytes()
        else:
            assert back == sample


def test_geometry_requests_round_trip() -> None:
    (sonar,) = SPECS["sonar"].requests
    (bumper,) = SPECS["bumper"].requests
    geometry = SonarGeometry(SONAR_POSES)
    assert sonar.decode(json.loads(json.dumps(sonar.encode(geometry)))) == geometry
    assert bumper.decode(json.loads(json.dumps(bumper.encode(BUMPERS)))) == BUMPERS


# -- a fake robot with power, sonar and bumper, recorded and replayed ------------------------

class _Sensor:
    def __init__(self, world: SensorWorld, i: int, address: str, table: str,
                 geometry: Any = None) -> None:
        self.address, self.world, self.i, self.table = address, world, i, table
        self._geometry = geometry

    def latest(self) -> Any:
        return getattr(self.world, self.table)[self.i]

    def geometry(self) -> Any:
        return self._geometry

    @property
    def connected(self) -> bool:
        return True

    def age_s(self) -> float | None:
        sample = self.latest()
        return None if sample is None else self.world.clock.now() - sample.timestamp


class SensorWorld(FakeWorld):
    """The recorder's fake world whose robots also have power:0, sonar:0 and bumper:0."""

    def __init__(self, n: int = 2, seed: int = 0) -> None:
        self.power_samples: list[PowerData | None] = [None] * n
        self.sonar_samples: list[SonarData | None] = [None] * n
        self.bumper_samples: list[BumperData | None] = [None] * n
        super().__init__(n, seed)
        for i, robot in enumerate(self._robots):
            devices = {a: robot.device(a) for a in robot.addresses} | {
                "power:0": _Sensor(self, i, "power:0", "power_samples"),
                "sonar:0": _Sensor(self, i, "sonar:0", "sonar_samples",
                                   SonarGeometry(SONAR_POSES)),
                "bumper:0": _Sensor(self, i, "bumper:0", "bumper_samples", BUMPERS),
            }
            self._robots[i] = Robot(robot.name, robot.id, devices)

    def _sense(self) -> None:
        super()._sense()
        t = self._clock.now()
        for i in range(self.n):
            if self.steps % 3 == i % 3:       # power reported every third tick
                self.power_samples[i] = PowerData(t, 12.6 - 0.01 * self.steps, None,
                                                  None if i else self.steps % 2 == 0)
            self.sonar_samples[i] = SonarData(
                t, self.rng.uniform(0.1, 5.0, len(SONAR_POSES)).astype(np.float32))
            self.bumper_samples[i] = BumperData(
                t, tuple(bool(b) for b in self.rng.integers(0, 2, 10)))


class Reader:
    """A controller that reads the new devices each step and drives a little."""

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self.seen: list[tuple[Any, Any, Any]] = []

    def step(self, now: float) -> None:
        r = self.robot
        self.seen.append((r.power().latest(), r.sonar().latest(), r.bumper().latest()))
        bumped = (b := r.bumper().latest()) is not None and b.pressed
        r.position2d().set_cmd_vel(0.0 if bumped else 0.2, 0.1)


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, SonarData) and isinstance(b, SonarData):
        return a.timestamp == b.timestamp and a.ranges.tobytes() == b.ranges.tobytes()
    return bool(a == b)


def _run(backend: Any, ticks: int | None = None) -> list[Reader]:
    readers = [Reader(r) for r in backend.robots]
    with running(backend):
        if ticks is None:
            LockstepRunner(backend, readers, on_tick=lambda now: backend.finished).run()
        else:
            LockstepRunner(backend, readers).run(max_ticks=ticks)
    return readers


def test_power_sonar_and_bumper_replay_bit_for_bit(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    backend, _ = record_backend(SensorWorld(2, seed=4), path, {"seed": 4})
    recorded = _run(backend, ticks=20)
    replay = ReplayBackend(path)
    replayed = _run(replay)
    for was, now in zip(recorded, replayed, strict=True):
        assert len(was.seen) == len(now.seen) == 20
        for a, b in zip(was.seen, now.seen, strict=True):
            assert all(_same(x, y) for x, y in zip(a, b, strict=True)), (a, b)
    assert any(s[0] is not None and s[0].charging is not None for s in recorded[0].seen)
    assert [c.args for c in replay.commands] == [c.args for c in replay.logged_commands]
    robot = replay.robots[0]
    assert robot.sonar().geometry() == SonarGeometry(SONAR_POSES)
    assert robot.bumper().geometry() == BUMPERS


def test_a_replayed_device_is_connected_and_ages_on_the_log_s_clock(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    backend, _ = record_backend(SensorWorld(1, seed=1), path, {"seed": 1})
    _run(backend, ticks=6)
    replay = ReplayBackend(path)
    with running(replay):
        power = replay.robots[0].power()
        assert power.connected and power.age_s() is None   # before the first sample
        ages: list[tuple[float | None, float]] = []
        for _ in range(6):
            replay.step()
            sample = power.latest()
            if sample is not None:
                ages.append((power.age_s(), replay.clock.now() - sample.timestamp))
    assert ages and all(age == expected for age, expected in ages)
    # reported every third tick: between reports the age grows by the tick
    assert {round(age, 9) for age, _ in ages if age is not None} >= {0.0, 0.1}


def test_the_recorder_passes_connected_and_age_through(tmp_path: Path) -> None:
    backend, _ = record_backend(SensorWorld(1), tmp_path / "run.mcap", {"seed": 0})
    with running(backend):
        backend.step()
        sonar = backend.robots[0].sonar()
        assert sonar.connected is True
        assert sonar.age_s() == 0.0          # the sample of this tick


def test_a_bad_command_through_the_recorder_reaches_neither_device_nor_log(
        tmp_path: Path) -> None:
    world = SensorWorld(1)
    backend, _ = record_backend(world, tmp_path / "run.mcap", {"seed": 0})
    with running(backend):
        backend.step()
        with pytest.raises(CommandError, match="robot 'r0' position2d:0 set_motor_power"):
            backend.robots[0].position2d().set_motor_power(1)  # type: ignore[arg-type]
        assert world.states[0].power is True
        with pytest.raises(CommandError, match="robot 'r0' comms:0 send payload"):
            backend.robots[0].comms().send(5)  # type: ignore[arg-type]


def test_a_request_the_log_does_not_have_is_a_device_error(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    world = SensorWorld(1)
    world.robots[0].device("sonar:0")._geometry = None

    def unanswered() -> Any:
        raise DeviceError("no geometry")

    world.robots[0].device("sonar:0").geometry = unanswered
    backend, _ = record_backend(world, path, {"seed": 0})
    _run(backend, ticks=2)
    replay = ReplayBackend(path)
    with pytest.raises(DeviceError, match="the log has no geometry of sonar:0"):
        replay.robots[0].sonar().geometry()


def test_the_locked_hil_proxy_holds_the_lock_for_every_call() -> None:
    world = SensorWorld(1)
    world.configure()
    lock = threading.Lock()
    held: list[bool] = []
    sonar = world.robots[0].device("sonar:0")
    sonar.geometry = lambda: held.append(lock.locked()) or SonarGeometry(SONAR_POSES)
    proxy = locked(sonar, lock)
    assert proxy.geometry() == SonarGeometry(SONAR_POSES) and held == [True]
    assert proxy.latest() is world.sonar_samples[0]
    assert proxy.address == "sonar:0"


def test_simulated_devices_are_connected_and_age_on_the_simulated_clock() -> None:
    from pshal.sim_backend.world import SimBackend

    sim = SimBackend.from_file(None, seed=1)
    robot = sim.robots[0]
    devices = [robot.device(a) for a in robot.addresses]
    assert all(d.connected is True for d in devices)
    with running(sim):
        sim.step()
        for device in devices:
            if device.address.startswith("comms"):
                assert device.age_s() is None          # nothing received yet
            else:
                assert device.age_s() == 0.0, device.address
        assert isinstance(robot.position2d(), Device)


@pytest.mark.parametrize("name", NEW)
def test_new_samples_validate_against_their_own_schema(name: str) -> None:
    import jsonschema

    spec = SPECS[name]
    assert spec.schema is not None and spec.codec is not None
    schema = json.loads(spec.schema.data)
    validator = jsonschema.validators.validator_for(schema)(schema)
    for sample in SAMPLES[name]:
        validator.validate(json.loads(spec.codec.encode(sample)))
    with pytest.raises(jsonschema.ValidationError):
        validator.validate({"t": 1.0})              # a required field missing
