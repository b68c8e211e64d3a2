"""The ``player`` driver against pshal's own Player server over real TCP (the server is
checked byte for byte by the independent client in test_player_server.py)."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

from pshal.drivers.player.server import PlayerServer, ServerThread, shared_layout
from pshal.hal import registry
from pshal.hal.backend import running
from pshal.hal.errors import ConfigError, DisconnectedError
from pshal.hal.geometry import Pose2d
from pshal.hal.hardware import load_robot_file
from pshal.sim_backend.world import SimBackend

RTF = 20.0


def wait_for(predicate: Callable[[], object], timeout_s: float = 5.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.01)
    raise AssertionError("condition not met in time")


def start_server(port: int = 0) -> ServerThread:
    backend = SimBackend.from_file(None, seed=0)
    backend.activate()     # the first sensing (numba's kernels loaded) before clients come
    return ServerThread(PlayerServer(backend, shared_layout(backend.robots, port,
                                                            simulated=True), rtf=RTF)).start()


@pytest.fixture(scope="module")
def served() -> Iterator[ServerThread]:
    running_server = start_server()
    yield running_server
    running_server.stop()


def robot_file(tmp_path: Path, port: int, extra: str = "", index: int = 0,
               provides: str = "[laser:0, fiducial:0, blobfinder:0, comms:0]") -> Path:
    path = tmp_path / "robot.yaml"
    path.write_text(f"""\
name: remote
devices:
  position2d:0:
    driver: player
    host: 127.0.0.1
    port: {port}
    index: {index}
    provides: {provides}
    timeout_s: 1.0
    reconnect_s: 0.2
{extra}""")
    return path


def test_player_is_a_registered_driver() -> None:
    assert registry.load_driver("player").__name__ == "PlayerDriver"


def test_devices_stream_and_the_base_drives(served: ServerThread, tmp_path: Path) -> None:
    port = served.server.bound_ports[0]
    backend = load_robot_file(robot_file(tmp_path, port, index=1))
    robot = backend.robots[0]
    sim_r1 = served.server.robots[1]
    with running(backend):
        pos = robot.position2d()
        # One tick's messages are read one after another: wait for every device's first.
        wait_for(lambda: all(d.latest() is not None for d in (
            pos, robot.laser(), robot.fiducial(), robot.blobfinder())))
        assert pos.connected
        start = pos.latest()
        assert start is not None
        assert (start.pose.x, start.pose.y) == pytest.approx((-1.0, 1.5), abs=0.3)   # r1
        scan = robot.laser().latest()
        assert scan is not None and scan.ranges.size == 361
        assert robot.fiducial().latest() is not None
        assert robot.blobfinder().latest() is not None
        assert pos.geometry().size.length == 0.44
        pos.set_cmd_vel(0.3, 0.0)
        wait_for(lambda: (s := sim_r1.position2d().latest()) is not None
                 and s.pose.x > start.pose.x + 0.2)
        age = pos.age_s()
        assert age is not None and age < 0.5
    # deactivate sent zero velocity
    wait_for(lambda: (s := sim_r1.position2d().latest()) is not None
             and abs(s.velocity.vx) < 1e-9)


def test_odometry_requests_reach_the_server(served: ServerThread, tmp_path: Path) -> None:
    port = served.server.bound_ports[0]
    backend = load_robot_file(robot_file(tmp_path, port, index=2, provides="[]"))
    pos = backend.robots[0].position2d()
    with running(backend):
        pos.set_odometry(Pose2d(1.0, 2.0, 0.5))
        wait_for(lambda: (s := pos.latest()) is not None
                 and s.pose.x == pytest.approx(1.0, abs=0.05))
        pos.reset_odometry()
        wait_for(lambda: (s := pos.latest()) is not None and abs(s.pose.x) < 0.05)
        pos.set_motor_power(True)


def test_pull_mode_and_a_laser_from_a_ranger(served: ServerThread, tmp_path: Path) -> None:
    port = served.server.bound_ports[0]
    path = tmp_path / "r.yaml"
    path.write_text(f"""\
name: remote
devices:
  laser:0: {{driver: player, host: 127.0.0.1, port: {port}, index: 3, mode: pull,
             rate_hz: 20, laser: ranger}}
""")
    backend = load_robot_file(path)
    laser = backend.robots[0].laser()
    with running(backend):
        wait_for(lambda: laser.latest() is not None)
        first = laser.latest()
        assert first is not None
        wait_for(lambda: (s := laser.latest()) is not None and s.id > first.id + 2)
        scan = laser.latest()
        direct = served.server.robots[3].laser().latest()
        assert scan is not None and direct is not None
        assert scan.ranges.size == 361 and scan.intensity.size == 361
        assert scan.min_angle == pytest.approx(direct.min_angle)
        assert scan.resolution == pytest.approx(direct.resolution)


def test_a_device_the_server_lacks_is_a_config_error(served: ServerThread,
                                                     tmp_path: Path) -> None:
    port = served.server.bound_ports[0]
    backend = load_robot_file(robot_file(tmp_path, port, index=9, provides="[]"))
    with pytest.raises(ConfigError, match=r"robot.yaml: devices.position2d:0: got "
                                          r"'position2d:0'; expected a device the Player "
                                          r"server at 127.0.0.1:\d+ has \(it refused "
                                          r"position2d:9\)"), running(backend):
        pass


def test_the_link_is_lost_and_comes_back(tmp_path: Path) -> None:
    first = start_server()
    port = first.server.bound_ports[0]
    backend = load_robot_file(robot_file(tmp_path, port, provides="[]"))
    pos = backend.robots[0].position2d()
    driver = backend.drivers[0]
    with running(backend):
        wait_for(lambda: pos.latest() is not None)
        first.stop()
        wait_for(lambda: not pos.connected)
        with pytest.raises(DisconnectedError):
            wait_for(lambda: driver.check() and False, timeout_s=2.0)
        pos.set_cmd_vel(0.2, 0.0)        # goes nowhere while the link is down, never raises
        second = start_server(port)
        try:
            wait_for(lambda: pos.connected, timeout_s=10.0)
            assert driver.reconnects == 1
            before = pos.latest()
            wait_for(lambda: pos.latest() is not before)
        finally:
            second.stop()


def test_lockstep_over_player_is_the_in_process_run(tmp_path: Path) -> None:
    from pshal.drivers.player.lockstep import PlayerLockstepBackend

    served_world = SimBackend.from_file(None, seed=3)
    served_world.activate()
    server = PlayerServer(served_world, shared_layout(served_world.robots, 0, simulated=True),
                          lockstep=True)
    local = SimBackend.from_file(None, seed=3)
    with ServerThread(server):
        port = server.bound_ports[0]
        path = tmp_path / "fleet.yaml"
        path.write_text("robots:\n" + "".join(
            f"  - name: r{i}\n    devices:\n      position2d:0: {{driver: player, "
            f"host: 127.0.0.1, port: {port}, index: {i}, mode: lockstep, provides: "
            f"[laser:0]}}\n" for i in range(2)))
        remote = PlayerLockstepBackend.from_file(path, dt_s=0.1)
        with running(remote), running(local):
            for k in range(30):
                commands = [(0.3, 0.2 * (k % 5 - 2)), (0.2, -0.1)]
                for i, (vx, va) in enumerate(commands):
                    remote.robots[i].position2d().set_cmd_vel(vx, va)
                    local.robots[i].position2d().set_cmd_vel(vx, va)
                remote.step()
                local.step()
                assert remote.clock.now() == local.clock.now()
                for i in range(2):
                    got = remote.robots[i].position2d().latest()
                    want = local.robots[i].position2d().latest()
                    assert got == want                        # bit for bit, time included
                    assert np.array_equal(remote.robots[i].laser().latest().ranges,
                                          local.robots[i].laser().latest().ranges)


def test_a_robot_file_is_served_too(served: ServerThread, tmp_path: Path) -> None:
    """pshal serve --robot: real robots' latest samples go out every period. Here the 'real'
    robot is itself a player driver on the simulated server: a Player client of the second
    server sees and drives simulated r4 through both."""
    import struct

    import player_client as pc

    from pshal.drivers.player.server import per_robot_layout

    port = served.server.bound_ports[0]
    hardware = load_robot_file(robot_file(tmp_path, port, index=4, provides="[laser:0]"))
    relay = PlayerServer(hardware, per_robot_layout(hardware.robots, 0, simulated=False),
                         period_s=0.05)
    assert not relay.stepped
    with running(hardware), ServerThread(relay):
        with pc.PlayerClient(relay.bound_ports[0]) as cl:
            assert cl.subscribe(pc.POSITION2D, 0).type == pc.ACK
            assert cl.subscribe(pc.SIMULATION, 0).type == pc.NACK    # not a simulation
            x0 = pc.position2d(cl.data_until(pc.POSITION2D, 0, 1).body)
            assert (x0[0], x0[1]) == pytest.approx((2.0, -1.5), abs=0.3)   # r4
            cl.cmd_vel(0, 0.0, 0.0, 0.5)
            sim_r4 = served.server.robots[4].position2d()
            wait_for(lambda: (s := sim_r4.latest()) is not None and s.velocity.va > 0.4)
            geom = cl.request(pc.POSITION2D, 0, 1)
            assert struct.unpack(">9d", geom.body)[7] == 0.44
        # the relay's client went away: the relay stopped r4, through the first server
        wait_for(lambda: (s := sim_r4.latest()) is not None and abs(s.velocity.va) < 1e-9)
