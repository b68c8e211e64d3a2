"""The Player server over a simulated world, driven by the independent client
(``player_client.py``: written from player.md's bytes, real TCP)."""

from __future__ import annotations

import socket
import struct
import time
from collections.abc import Iterator

import pytest
from player_client import (
    ACK,
    CMD,
    DATA,
    FIDUCIAL,
    LASER,
    NACK,
    OPAQUE,
    PLAYER,
    POSITION2D,
    PTZ,
    PULL,
    RANGER,
    REQ,
    REQ_ADD_REPLACE_RULE,
    REQ_DEVLIST,
    REQ_DRIVERINFO,
    SIMULATION,
    SYNCH,
    PlayerClient,
    laser,
    position2d,
    ranger_doubles,
    xdr_bytes,
)

from pshal.drivers.player.server import (
    QUEUE_MAX,
    PlayerServer,
    ServerThread,
    per_robot_layout,
    shared_layout,
)
from pshal.sim_backend.world import SimBackend

RTF = 20.0   # 5 ms of wall time per 100 ms tick: the tests see many ticks quickly


@pytest.fixture(scope="module")
def served() -> Iterator[ServerThread]:
    backend = SimBackend.from_file(None, seed=0)
    backend.activate()     # the first sensing (numba's kernels loaded) before clients come
    server = PlayerServer(backend, shared_layout(backend.robots, 0, simulated=True), rtf=RTF)
    with ServerThread(server) as running:
        yield running


@pytest.fixture
def port(served: ServerThread) -> int:
    return served.server.bound_ports[0]


def wait_for(predicate: object, timeout_s: float = 5.0) -> None:
    assert callable(predicate)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.01)
    raise AssertionError("condition not met in time")


# -- banner and the meta-device ---------------------------------------------------------------

def test_banner_is_32_bytes_of_player_version(port: int) -> None:
    with PlayerClient(port) as cl:
        assert len(cl.banner) == 32 and cl.banner.startswith(b"Player v.3")


def test_subscribe_is_acked_with_the_driver_name(port: int) -> None:
    with PlayerClient(port) as cl:
        m = cl.subscribe(POSITION2D, 0)
        assert (m.interf, m.index, m.type, m.subtype) == (PLAYER, 0, ACK, 3)
        _host, _robot, interf, index, access, count, length = struct.unpack_from(">7I", m.body)
        assert (interf, index, access) == (POSITION2D, 0, 1)
        assert count == length == len(b"pshal\0") and m.body[28:34] == b"pshal\0"


def test_unknown_device_is_nacked_with_access_error(port: int) -> None:
    with PlayerClient(port) as cl:
        m = cl.subscribe(PTZ, 0)
        assert m.type == NACK and m.subtype == 3
        assert len(m.body) == 28
        assert struct.unpack(">7I", m.body)[2:] == (PTZ, 0, 3, 0, 0)
        assert cl.subscribe(POSITION2D, 99).type == NACK      # a robot that is not there


def test_devlist_lists_every_robot_device(port: int) -> None:
    with PlayerClient(port) as cl:
        m = cl.request(PLAYER, 0, REQ_DEVLIST)
        assert m.type == ACK
        n, n2 = struct.unpack_from(">II", m.body)
        assert n == n2 and len(m.body) == 8 + 16 * n
        addrs = {struct.unpack_from(">4I", m.body, 8 + 16 * i)[2:] for i in range(n)}
        for robot in range(5):
            assert {(POSITION2D, robot), (LASER, robot), (RANGER, robot),
                    (FIDUCIAL, robot), (OPAQUE, robot)} <= addrs
        assert (SIMULATION, 0) in addrs


def test_driverinfo_names_the_driver(port: int) -> None:
    with PlayerClient(port) as cl:
        m = cl.request(PLAYER, 0, REQ_DRIVERINFO, struct.pack(">4I", 0, 0, LASER, 0))
        assert m.type == ACK and m.body[16:24] == struct.pack(">II", 6, 6)
        assert m.body[24:30] == b"pshal\0"


def test_capabilities(port: int) -> None:
    with PlayerClient(port) as cl:
        assert cl.request(POSITION2D, 0, 255, struct.pack(">II", CMD, 1)).type == ACK
        assert cl.request(POSITION2D, 0, 255, struct.pack(">II", CMD, 2)).type == NACK
        assert cl.request(LASER, 0, 255, struct.pack(">II", REQ, 1)).type == ACK


# -- data ---------------------------------------------------------------------------------------

def test_pull_frame_is_ack_then_data_then_synch(port: int) -> None:
    with PlayerClient(port) as cl:
        assert cl.datamode(PULL).type == ACK
        cl.subscribe(POSITION2D, 1)
        cl.subscribe(LASER, 1)
        # A tick between the two subscriptions queues position2d alone: the first frame
        # brings what was queued before the laser's subscription. Every later one, both.
        first = cl.pull_frame()
        assert {m.kind for m in first[1:-1]} <= {(POSITION2D, 1, DATA, 1), (LASER, 1, DATA, 1)}
        for _ in range(3):
            frame = cl.pull_frame()
            assert frame[0].kind == (PLAYER, 0, ACK, 4) and frame[0].size == 0
            assert frame[-1].kind == (PLAYER, 0, SYNCH, 1) and frame[-1].size == 0
            middle = {m.kind for m in frame[1:-1]}
            assert middle == {(POSITION2D, 1, DATA, 1), (LASER, 1, DATA, 1)}
            pos = next(m for m in frame if m.interf == POSITION2D)
            assert len(pos.body) == 52


def test_pull_gives_nothing_until_asked(port: int) -> None:
    with PlayerClient(port) as cl:
        cl.datamode(PULL)
        cl.subscribe(POSITION2D, 1)
        time.sleep(0.1)    # ticks go by; nothing may be sent
        cl.sock.settimeout(0.2)
        with pytest.raises(TimeoutError):
            cl.sock.recv(1)


def test_push_streams_data_without_being_asked(port: int) -> None:
    with PlayerClient(port) as cl:
        cl.subscribe(POSITION2D, 2)
        stamps = [cl.data_until(POSITION2D, 2, 1).timestamp for _ in range(5)]
        assert stamps == sorted(stamps) and len(set(stamps)) == 5


def test_a_velocity_command_moves_the_simulated_robot(port: int) -> None:
    with PlayerClient(port) as cl:
        cl.datamode(PULL)                  # with a replace rule: each frame the newest pose
        cl.request(PLAYER, 0, REQ_ADD_REPLACE_RULE, struct.pack(">5i", -1, -1, DATA, -1, 1))
        cl.subscribe(POSITION2D, 3)
        x0 = position2d(cl.pull_frame()[1].body)
        cl.cmd_vel(3, 0.3, 0.0, 0.0)
        time.sleep(1.0 / RTF)                  # about 1 s simulated
        x1 = position2d(cl.pull_frame()[1].body)
        cl.cmd_vel(3, 0.0, 0.0, 0.0)
        # r3 faces -x (yaw 180°): driving forward makes x smaller, and it reports the speed.
        assert x1[0] < x0[0] - 0.1
        assert x1[3] == pytest.approx(0.3, abs=0.05)


def test_geometry_request(port: int) -> None:
    with PlayerClient(port) as cl:
        m = cl.request(POSITION2D, 0, 1)
        assert m.type == ACK and len(m.body) == 72
        px, _py, _pz, _roll, _pitch, _yaw, sw, sl, _sh = struct.unpack(">9d", m.body)
        assert (sl, sw) == (0.44, 0.38)          # the world's pioneer2dx size
        assert px == pytest.approx(-0.04)       # its origin_x


def test_ranger_and_laser_give_the_same_scan(port: int) -> None:
    with PlayerClient(port) as cl:
        cl.datamode(PULL)
        cl.subscribe(LASER, 4)
        cl.subscribe(RANGER, 4)
        # A tick may come between the two subscriptions (laser data, no ranger yet): drain
        # what was queued, then compare the newest of each from ticks that had both.
        cl.pull_frame()
        frame = cl.pull_frame()
        scan = [m for m in frame if m.kind == (LASER, 4, DATA, 1)][-1]
        ranges = [m for m in frame if m.kind == (RANGER, 4, DATA, 1)][-1]
        _, laser_ranges, intensity, _ = laser(scan.body)
        assert len(laser_ranges) == 361
        assert ranger_doubles(ranges.body) == laser_ranges
        intns = [m for m in frame if m.kind == (RANGER, 4, DATA, 3)][-1]
        assert ranger_doubles(intns.body) == [float(b) for b in intensity]


def test_laser_config_request(port: int) -> None:
    with PlayerClient(port) as cl:
        m = cl.request(LASER, 0, 3)
        assert m.type == ACK and len(m.body) == 28
        lo, _hi, _res, max_range, _rr = struct.unpack_from(">5f", m.body)
        assert max_range == 8.0 and lo == pytest.approx(-1.5708, abs=1e-3)


def test_simulation_pose_of_a_named_robot(port: int) -> None:
    with PlayerClient(port) as cl:
        m = cl.request(SIMULATION, 0, 1, xdr_bytes(b"r0\0") + bytes(24))
        assert m.type == ACK
        x, y, _ = struct.unpack_from(">3d", m.body, 12)
        assert (x, y) == pytest.approx((-2.0, -1.5), abs=0.5)
        assert cl.request(SIMULATION, 0, 1, xdr_bytes(b"nobody\0") + bytes(24)).type == NACK


def test_replace_rule_keeps_only_the_newest_while_not_pulled(port: int) -> None:
    with PlayerClient(port) as cl:
        cl.datamode(PULL)
        assert cl.request(PLAYER, 0, REQ_ADD_REPLACE_RULE,
                          struct.pack(">5i", -1, -1, DATA, -1, 1)).type == ACK
        cl.subscribe(POSITION2D, 0)
        time.sleep(0.1)            # about 20 ticks queue up … replaced by the newest
        frame = cl.pull_frame()
        assert [m.kind for m in frame[1:-1]] == [(POSITION2D, 0, DATA, 1)]


def test_without_a_rule_pull_gets_every_queued_sample(port: int) -> None:
    with PlayerClient(port) as cl:
        cl.datamode(PULL)
        cl.subscribe(POSITION2D, 0)
        time.sleep(0.1)
        frame = cl.pull_frame()
        assert len(frame[1:-1]) >= 5


# -- robustness -----------------------------------------------------------------------------

def test_a_robot_is_stopped_when_its_commanding_client_goes(served: ServerThread,
                                                            port: int) -> None:
    robot = served.server.robots[1].position2d()
    with PlayerClient(port) as cl:
        cl.subscribe(POSITION2D, 1)
        cl.cmd_vel(1, 0.2, 0.0, 0.0)
        wait_for(lambda: (s := robot.latest()) is not None and s.velocity.vx > 0.1)
    wait_for(lambda: (s := robot.latest()) is not None and abs(s.velocity.vx) < 1e-6)


def test_malformed_header_closes_only_that_connection(port: int) -> None:
    with PlayerClient(port) as good, PlayerClient(port) as bad:
        good.subscribe(POSITION2D, 0)
        bad.sock.sendall(struct.pack(">IIIIIIdII", 0, 0, 4, 0, 9, 1, 0.0, 0, 0))  # type 9
        bad.sock.settimeout(2.0)
        assert bad.sock.recv(100) == b""                # closed by the server
        good.data_until(POSITION2D, 0, 1)


def test_oversize_message_closes_the_connection(port: int) -> None:
    with PlayerClient(port) as bad:
        bad.sock.sendall(struct.pack(">IIIIIIdII", 0, 0, 4, 0, 3, 1, 0.0, 0, 64 * 1024 * 1024))
        bad.sock.settimeout(2.0)
        assert bad.sock.recv(100) == b""


def test_a_body_that_does_not_decode_is_nacked(port: int) -> None:
    with PlayerClient(port) as cl:
        m = cl.request(PLAYER, 0, 3, b"\x00" * 5)      # a device request of 5 bytes
        assert m.type == NACK
        assert cl.subscribe(POSITION2D, 0).type == ACK  # the connection carries on


def test_a_bad_command_is_dropped(served: ServerThread, port: int) -> None:
    with PlayerClient(port) as cl:
        cl.send(POSITION2D, 2, CMD, 1, struct.pack(">dddI", float("nan"), 0, 0, 1))
        cl.send(POSITION2D, 2, CMD, 1, b"short")
        assert cl.subscribe(POSITION2D, 2).type == ACK
        vx = served.server.robots[2].position2d().latest()
        assert vx is not None and vx.velocity.vx == 0.0


def test_disconnect_mid_message_leaves_the_others_served(port: int) -> None:
    with PlayerClient(port) as good:
        good.subscribe(POSITION2D, 0)
        s = socket.create_connection(("127.0.0.1", port))
        s.recv(32)
        s.sendall(struct.pack(">IIIIIIdII", 0, 0, 1, 0, 3, 3, 0.0, 0, 28)[:30])
        s.close()
        for _ in range(3):
            good.data_until(POSITION2D, 0, 1)


def test_a_client_that_stops_reading_does_not_slow_the_others(served: ServerThread,
                                                              port: int) -> None:
    server = served.server
    before = set(server.clients)
    with PlayerClient(port) as silent, PlayerClient(port) as good:
        silent.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        for robot in range(5):
            silent.subscribe(LASER, robot)
        good.subscribe(POSITION2D, 0)
        t0, ticks0 = time.monotonic(), server.stats.ticks
        stamps = []
        # Until the silent client's socket is full and its data waits in its queue …
        while not any(c.queue for c in server.clients - before):
            stamps.append(good.data_until(POSITION2D, 0, 1).timestamp)
            assert time.monotonic() - t0 < 20, "the silent client never backed up"
        for _ in range(20):                      # … and a while after
            stamps.append(good.data_until(POSITION2D, 0, 1).timestamp)
        wall = time.monotonic() - t0
        ticks = server.stats.ticks - ticks0
        assert len(set(stamps)) == len(stamps)   # the good client got every tick's sample
        assert ticks / wall > 0.5 * RTF * 10     # the world kept its pace (loose: a shared CI)
        assert all(len(c.queue) <= QUEUE_MAX for c in server.clients)


def test_per_robot_ports() -> None:
    backend = SimBackend.from_file(None, seed=0)
    backend.activate()     # the first sensing (numba's kernels loaded) before clients come
    ports = []
    for _ in range(2):
        s = socket.socket()
        s.bind(("127.0.0.1", 0))
        ports.append(s.getsockname()[1])
        s.close()
    layout = [d for d in per_robot_layout(backend.robots, 0, simulated=True)
              if d.port in (0, 1)]
    layout = [type(d)(ports[d.port], d.interface, d.index, d.robot, d.device)
              for d in layout]
    with ServerThread(PlayerServer(backend, layout, rtf=RTF)):
        for i, port in enumerate(ports):
            with PlayerClient(port) as cl:
                assert cl.subscribe(POSITION2D, 0).type == ACK
                assert cl.subscribe(POSITION2D, 1).type == NACK
                x = position2d(cl.data_until(POSITION2D, 0, 1).body)[0]
                assert x == pytest.approx([-2.0, -1.0][i], abs=0.2)


def test_lockstep_ticks_once_per_request_of_every_pull_client() -> None:
    backend = SimBackend.from_file(None, seed=0)
    backend.activate()
    server = PlayerServer(backend, shared_layout(backend.robots, 0, simulated=True),
                          lockstep=True)
    with ServerThread(server):
        port = server.bound_ports[0]
        with PlayerClient(port) as a, PlayerClient(port) as b:
            for cl, robot in ((a, 0), (b, 1)):
                cl.datamode(PULL)
                cl.subscribe(POSITION2D, robot)
            time.sleep(0.1)
            assert server.stats.ticks == 0            # nobody asked yet
            a.send(PLAYER, 0, REQ, 4)
            time.sleep(0.1)
            assert server.stats.ticks == 0            # b has not asked
            frame_b = b.pull_frame()                  # now both have: one tick
            frame_a = [a.read() for _ in range(3)]
            assert server.stats.ticks == 1
            assert [m.type for m in frame_a] == [ACK, DATA, SYNCH]
            # lockstep data carries the world's time
            assert frame_a[1].timestamp == frame_b[1].timestamp == pytest.approx(0.1)
            for k in range(2, 5):
                a.send(PLAYER, 0, REQ, 4)
                assert b.pull_frame()[1].timestamp == pytest.approx(0.1 * k)
                a.read(), a.read(), a.read()
            assert server.stats.ticks == 4


def test_sonar_bumper_and_power_of_a_world_that_has_them() -> None:
    from pshal.sim_backend.worldfile import default_world_path

    backend = SimBackend.from_file(default_world_path().parent / "sonar_demo.yaml", seed=0)
    backend.activate()
    server = PlayerServer(backend, shared_layout(backend.robots, 0, simulated=True), rtf=RTF)
    with ServerThread(server), PlayerClient(server.bound_ports[0]) as cl:
        cl.datamode(PULL)
        for interf in (5, 14, 2):                      # sonar, bumper, power
            assert cl.subscribe(interf, 0).type == ACK
        time.sleep(0.05)                               # a tick after the last subscription
        frame = cl.pull_frame()
        by_kind = {m.kind: m.body for m in frame}
        sonar = by_kind[(5, 0, DATA, 1)]               # ranges_count, count, floats
        n, n2 = struct.unpack_from(">II", sonar)
        assert n == n2 == 16 and len(sonar) == 8 + 4 * n
        bumper = by_kind[(14, 0, DATA, 1)]             # count, XDR bytes of the bits
        n, n2 = struct.unpack_from(">II", bumper)
        assert n == n2 == 10 and len(bumper) == 8 + 12
        valid, volts = struct.unpack_from(">If", by_kind[(2, 0, DATA, 1)])
        assert valid & 1 and 10.0 < volts < 14.0
        geom = cl.request(5, 0, 1)                     # sonar geometry: 16 pose3d
        assert geom.type == ACK and len(geom.body) == 8 + 16 * 48
        assert cl.request(14, 0, 1).type == ACK        # bumper geometry


def test_the_libplayerc_client_flow(port: int) -> None:
    """player.md §1.10, step by step: banner, DATAMODE PULL at once, subscribe, reads,
    a velocity, unsubscribe (access 2 back, as libplayerc checks on close), disconnect."""
    with PlayerClient(port) as cl:
        assert cl.datamode(PULL).type == ACK                        # step 2
        ack = cl.subscribe(POSITION2D, 2)                           # step 4
        assert ack.type == ACK and struct.unpack_from(">I", ack.body, 16)[0] == 1
        for _ in range(3):                                          # step 5
            frame = cl.pull_frame()
            assert any(m.kind == (POSITION2D, 2, DATA, 1) for m in frame)
        cl.cmd_vel(2, 0.0, 0.0, 0.0)                                # step 6
        bye = cl.subscribe(POSITION2D, 2, access=2)                 # step 7
        assert bye.type == ACK and struct.unpack_from(">I", bye.body, 16)[0] == 2
        cl.subscribe(LASER, 2)
        cl.pull_frame()                       # may still hold position2d queued before
        time.sleep(0.02)
        frame = cl.pull_frame()
        assert {m.interf for m in frame[1:-1]} == {LASER}          # position2d no more
