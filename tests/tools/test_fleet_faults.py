"""Three fake robots (a P2OS base and a SICK laser each, real ptys and TCP) under the fault
policy: one robot's cable pulled mid-run holds that robot alone, and it resumes once the
device is back, while the other two never stop (issue 16).

Timing: the SICK driver here notices a dead line after ``data_timeout_s`` 0.2 s without a scan
and the controllers run at 10 Hz, so the held robot's zero velocity comes 0.2–0.35 s after the
pull; the bound asserted is the issue's 0.5 s, by the fake base's own command timestamps.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

from pshal.drivers.p2os import protocol as p2
from pshal.drivers.p2os.fake import FakeP2osRobot, ReceivedCommand
from pshal.drivers.sicklms200.fake import FakeSickLms200
from pshal.hal.backend import running
from pshal.hal.hardware import HardwareBackend, load_robot_file
from pshal.hal.robot import Robot
from pshal.hal.runner import FixedRateRunner

BASE = ("timeout_s: 0.1, reconnect_s: 0.1, pulse_s: 0.2, sip_timeout_s: 0.3, "
        "use_vel2: true")
LASER = "settle_s: 0.0, timeout_s: 0.2, retries: 2, reconnect_s: 0.1, data_timeout_s: 0.2"


class Drive:
    """A controller that drives forward at 0.2 m/s on every step."""

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self.steps = 0

    def step(self, now: float) -> None:
        self.robot.position2d().set_cmd_vel(0.2, 0.0)
        self.steps += 1


@dataclass
class Fleet:
    bases: list[FakeP2osRobot]
    lasers: list[FakeSickLms200]
    path: Path
    tcp_port: int          # robot 1's base listens here (so its cable can be pulled)
    events: dict[str, float] = field(default_factory=dict)


@pytest.fixture
def fleet(tmp_path: Path) -> Iterator[Fleet]:
    bases = [FakeP2osRobot(sip_period_s=0.05) for _ in range(3)]
    ports = [bases[0].pty(), "", bases[2].pty()]
    tcp_port = bases[1].serve_tcp()
    ports[1] = f"socket://127.0.0.1:{tcp_port}"
    lasers = [FakeSickLms200(rate_hz=20) for _ in range(3)]
    for fake in (*bases, *lasers):
        fake.start()
    try:
        lines = ["robots:"]
        for i in range(3):
            lines.append(f"  - {{name: r{i}, id: {i}, devices: {{"
                         f"position2d:0: {{driver: p2os, port: '{ports[i]}', {BASE}}}, "
                         f"laser:0: {{driver: sicklms200, port: '{lasers[i].url}', "
                         f"{LASER}}}}}}}")
        path = tmp_path / "fleet.yaml"
        path.write_text("\n".join(lines) + "\n")
        yield Fleet(bases, lasers, path, tcp_port)
    finally:
        for fake in (*bases, *lasers):
            fake.stop()


def closed_soon(*bases: FakeP2osRobot, within_s: float = 1.0) -> bool:
    """Every fake has seen its CLOSE within ``within_s`` (each fake reads in its own thread)."""
    deadline = time.monotonic() + within_s
    while any(base.is_open for base in bases) and time.monotonic() < deadline:
        time.sleep(0.01)
    return not any(base.is_open for base in bases)


def is_velocity(cmd: ReceivedCommand) -> bool:
    return cmd.number in (p2.Command.VEL2, p2.Command.VEL)


def is_zero(cmd: ReceivedCommand) -> bool:
    return cmd.arg in (0, (0, 0))


def run_with(fleet: Fleet, schedule: dict[float, Any], duration_s: float
             ) -> tuple[HardwareBackend, list[list[tuple[float, tuple[float, float]]]], float]:
    """Run the fleet for ``duration_s`` at 10 Hz, calling ``schedule[t]()`` once the run is
    ``t`` s old; the fakes' wheel speeds sampled every tick, and when the run began."""
    backend = load_robot_file(fleet.path)
    wheels: list[list[tuple[float, tuple[float, float]]]] = [[], [], []]
    pending = sorted(schedule.items())
    with running(backend):
        controllers = [Drive(robot) for robot in backend.robots]
        t0 = time.monotonic()

        def tick(_now: float) -> bool:
            t = time.monotonic()
            while pending and t - t0 >= pending[0][0]:
                pending.pop(0)[1]()
            for i, base in enumerate(fleet.bases):
                wheels[i].append((t, base.wheel_speeds_mm_s))
            return False

        FixedRateRunner(backend, controllers, rate_hz=10, on_tick=tick).run(
            duration_s=duration_s)
    return backend, wheels, t0


def velocities(base: FakeP2osRobot, since: float, until: float) -> list[ReceivedCommand]:
    return [c for c in base.commands if is_velocity(c) and since <= c.t <= until]


def assert_never_stopped(fleet: Fleet, wheels: list[list[tuple[float, tuple[float, float]]]],
                         i: int, t0: float, t_end: float) -> None:
    """Robot ``i`` was sent only non-zero velocities and its wheels kept turning from 1 s
    into the run until its end."""
    sent = velocities(fleet.bases[i], t0 + 1.0, t_end)
    assert sent and not [c for c in sent if is_zero(c)], f"r{i} was sent a zero velocity"
    turning = [speeds for t, speeds in wheels[i] if t >= t0 + 1.0]
    assert turning and all(left != 0 or right != 0 for left, right in turning), (
        f"r{i}'s wheels stopped")


def test_a_pulled_laser_cable_holds_its_robot_alone_and_it_resumes(fleet: Fleet) -> None:
    laser = fleet.lasers[1]

    def pull() -> None:
        fleet.events["pull"] = time.monotonic()
        laser.pull_cable()

    def plug() -> None:
        fleet.events["plug"] = time.monotonic()
        laser.plug_cable()

    backend, wheels, t0 = run_with(fleet, {1.5: pull, 4.5: plug}, duration_s=7.0)
    t_end = max(t for t, _ in wheels[0])
    t_pull, t_plug = fleet.events["pull"], fleet.events["plug"]
    base = fleet.bases[1]
    zeros = [c for c in velocities(base, t_pull, t_plug) if is_zero(c)]
    assert zeros, "the held robot's base was never sent a zero velocity"
    print(f"laser cable pulled: zero velocity to its base {zeros[0].t - t_pull:.3f} s after")
    assert zeros[0].t - t_pull <= 0.5, f"zero velocity {zeros[0].t - t_pull:.3f} s after"
    # Held: nothing but zero velocities from then until the laser is back.
    assert all(is_zero(c) for c in velocities(base, zeros[0].t, t_plug))
    resumed = [c for c in velocities(base, t_plug, t_end) if not is_zero(c)]
    assert resumed, "the robot did not resume after the laser came back"
    health = {h.name: h for h in backend.health()}
    assert (health["r1"].faults, health["r1"].reconnects) == (1, 1)
    assert 2.0 < health["r1"].held_s < 4.5
    for i in (0, 2):
        assert (health[f"r{i}"].state, health[f"r{i}"].faults) == ("running", 0)
        assert_never_stopped(fleet, wheels, i, t0, t_end)


def test_a_pulled_base_cable_reaches_nothing_then_it_resyncs_and_resumes(fleet: Fleet) -> None:
    base = fleet.bases[1]
    back = threading.Event()

    def pull() -> None:
        fleet.events["pull"] = time.monotonic()
        base.drop_connection()
        fleet.events["dropped"] = time.monotonic()

    def plug() -> None:
        fleet.events["plug"] = time.monotonic()
        base.serve_tcp(fleet.tcp_port)
        back.set()

    backend, wheels, t0 = run_with(fleet, {1.5: pull, 4.5: plug}, duration_s=7.5)
    t_end = max(t for t, _ in wheels[0])
    assert back.is_set()
    t_dropped, t_plug = fleet.events["dropped"], fleet.events["plug"]
    assert not [c for c in base.commands if t_dropped < c.t < t_plug], (
        "a command reached the robot while its cable was out")
    after = [c.number for c in base.commands if c.t >= t_plug]
    first_velocity = next((i for i, n in enumerate(after)
                           if n in (p2.Command.VEL2, p2.Command.VEL)), len(after))
    # SYNC0, SYNC1, SYNC2 then OPEN (0, 1, 2, 1) before it is driven again; what comes before
    # them (a SYNC0 the robot, still open, answered otherwise; a CLOSE) is the driver's own.
    sync = [p2.Command.SYNC0, p2.Command.SYNC1, p2.Command.SYNC2, p2.Command.OPEN]
    before = after[:first_velocity]
    assert any(before[i:i + 4] == sync for i in range(len(before))), (
        f"no re-sync before the robot was driven again: {before}")
    resumed = [c for c in velocities(base, t_plug, t_end) if not is_zero(c)]
    assert resumed, "the robot did not resume after its base came back"
    health = {h.name: h for h in backend.health()}
    assert health["r1"].state == "running" and health["r1"].faults == 1
    assert health["r1"].reconnects >= 1
    for i in (0, 2):
        assert (health[f"r{i}"].state, health[f"r{i}"].faults) == ("running", 0)
        assert_never_stopped(fleet, wheels, i, t0, t_end)


def two_robot_fleet(tmp_path: Path, bases: list[FakeP2osRobot], laser_ports: list[str],
                    faults: str = "") -> Path:
    lines = ["robots:"]
    for i, (base, laser) in enumerate(zip(bases, laser_ports, strict=True)):
        lines.append(f"  - {{name: r{i}, id: {i}, {faults if i == 1 else ''} devices: {{"
                     f"position2d:0: {{driver: p2os, port: '{base.pty()}', {BASE}}}, "
                     f"laser:0: {{driver: sicklms200, port: '{laser}', {LASER}}}}}}}")
    path = tmp_path / "fleet.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_a_robot_whose_laser_is_missing_is_reported_and_left_out(tmp_path: Path) -> None:
    from structlog.testing import capture_logs

    bases = [FakeP2osRobot(sip_period_s=0.05) for _ in range(2)]
    missing = str(tmp_path / "no-such-laser")
    with FakeSickLms200(rate_hz=20) as laser:
        path = two_robot_fleet(tmp_path, bases, [laser.url, missing])
        with bases[0], bases[1]:
            backend = load_robot_file(path)
            with capture_logs() as logs, running(backend):
                assert [h.state for h in backend.health()] == ["running", "not_started"]
                FixedRateRunner(backend, [Drive(r) for r in backend.robots], rate_hz=10).run(
                    max_ticks=5)
            errors = [e for e in logs if e["event"] == "robot failed to start"]
            assert len(errors) == 1 and errors[0]["robot"] == "r1"
            assert "sicklms200 laser:0" in errors[0]["device"]
            assert "no-such-laser" in errors[0]["error"]
            assert [c for c in velocities(bases[0], 0, time.monotonic()) if not is_zero(c)]
            # Left out: never driven (only its stop, when what it had opened was closed).
            assert all(is_zero(c) for c in velocities(bases[1], 0, time.monotonic()))
            assert closed_soon(bases[1])     # what it had opened (its base) was closed


def test_a_required_robot_whose_laser_is_missing_fails_the_start(tmp_path: Path) -> None:
    from pshal.hal.errors import PshalError

    bases = [FakeP2osRobot(sip_period_s=0.05) for _ in range(2)]
    with FakeSickLms200(rate_hz=20) as laser:
        path = two_robot_fleet(tmp_path, bases, [laser.url, str(tmp_path / "no-such-laser")],
                               faults="faults: {required: true},")
        with bases[0], bases[1]:
            backend = load_robot_file(path)
            with pytest.raises(PshalError, match=r"robot 'r1': configure of sicklms200 "
                                                 r"laser:0.*required.*no-such-laser"), \
                    running(backend):
                pass
            assert closed_soon(bases[0], bases[1])   # the other one stopped, its own base too


def test_a_laser_that_never_comes_back_gives_its_robot_up_and_the_other_goes_on(
        tmp_path: Path) -> None:
    bases = [FakeP2osRobot(sip_period_s=0.05) for _ in range(2)]
    with FakeSickLms200(rate_hz=20) as one, FakeSickLms200(rate_hz=20) as two:
        path = two_robot_fleet(tmp_path, bases, [one.url, two.url],
                               faults="faults: {max_reconnects: 1},")
        with bases[0], bases[1]:
            backend = load_robot_file(path)
            given_up_at: list[float] = []

            def tick(_now: float) -> bool:
                if len(given_up_at) == 0 and backend.health()[1].state == "given_up":
                    given_up_at.append(time.monotonic())
                return bool(given_up_at) and time.monotonic() > given_up_at[0] + 0.5

            with running(backend):
                two.pull_cable()
                t_pull = time.monotonic()
                FixedRateRunner(backend, [Drive(r) for r in backend.robots], rate_hz=10,
                                on_tick=tick).run(duration_s=8.0)
                health = backend.health()
            assert given_up_at, "the robot was never given up"
            assert [h.state for h in health] == ["running", "given_up"]
            assert "gave up after 1 failed reconnect" in (health[1].last_error or "")
            # Stopped when held and never driven again; the other kept going to the end.
            late = velocities(bases[1], t_pull + 0.5, time.monotonic())
            assert late and all(is_zero(c) for c in late)
            assert [c for c in velocities(bases[0], given_up_at[0], time.monotonic())
                    if not is_zero(c)]
