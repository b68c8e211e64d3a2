"""``simulation:0`` SET_POSE2D over real TCP, by the independent client (``player_client.py``):
a named robot is placed, its pose read back, its laser sees the new place; refusals NACK.
Also position2d's CMD CAR, which Stage's plugin takes as (velocity, turn rate)."""

from __future__ import annotations

import struct
from collections.abc import Iterator

import pytest
from player_client import (
    ACK,
    CMD,
    DATA,
    LASER,
    NACK,
    PLAYER,
    POSITION2D,
    PULL,
    REQ,
    REQ_ADD_REPLACE_RULE,
    SIMULATION,
    PlayerClient,
    laser,
    position2d,
    xdr_bytes,
)

from pshal.drivers.player.server import PlayerServer, ServerThread, shared_layout
from pshal.sim_backend.world import SimBackend

GET_POSE2D, SET_POSE2D, CAPABILITIES = 1, 2, 255    # player.md §1.9, §1.7


def pose_req(name: bytes, x: float, y: float, yaw: float) -> bytes:
    """player_simulation_pose2d_req_t: name_count, the name (XDR), pose2d (3 doubles)."""
    return xdr_bytes(name + b"\0") + struct.pack(">3d", x, y, yaw)


@pytest.fixture
def port() -> Iterator[int]:
    backend = SimBackend.from_file(None, seed=0)    # r0 at (-2, -1.5), r1 at (-1, 1.5)
    backend.activate()
    server = PlayerServer(backend, shared_layout(backend.robots, 0, simulated=True), rtf=20.0)
    with ServerThread(server) as running:
        yield running.server.bound_ports[0]


def frame_of(cl: PlayerClient) -> tuple[list[float], tuple[float, ...]]:
    """The newest scan and odometry of robot 0 in a frame pulled after everything queued so
    far (a first pull drains what was queued before: PULL keeps every tick's data)."""
    cl.pull_frame()
    msgs = cl.pull_frame()
    scan = [m for m in msgs if (m.interf, m.index, m.type, m.subtype) == (LASER, 0, DATA, 1)]
    pos = [m for m in msgs if (m.interf, m.index, m.type, m.subtype) == (POSITION2D, 0, DATA, 1)]
    assert scan and pos
    return laser(scan[-1].body)[1], position2d(pos[-1].body)[:3]


def test_set_pose_moves_the_robot_and_its_laser(port: int) -> None:
    with PlayerClient(port) as cl:
        cl.datamode(PULL)
        for interf in (LASER, POSITION2D, SIMULATION):
            assert cl.subscribe(interf, 0).type == ACK
        assert cl.request(SIMULATION, 0, CAPABILITIES, struct.pack(">II", REQ, SET_POSE2D)
                          ).type == ACK
        before, odometry = frame_of(cl)
        m = cl.request(SIMULATION, 0, SET_POSE2D, pose_req(b"r0", 0.5, 0.0, 1.0))
        assert m.type == ACK and m.body == b""
        m = cl.request(SIMULATION, 0, GET_POSE2D, pose_req(b"r0", 0.0, 0.0, 0.0))
        assert m.type == ACK
        assert struct.unpack_from(">3d", m.body, 12) == pytest.approx((0.5, 0.0, 1.0), abs=1e-3)
        after, odometry_after = frame_of(cl)
        assert max(abs(a - b) for a, b in zip(after, before, strict=True)) > 0.5
        # Odometry is the robot's own estimate: the placing is not motion it measured.
        assert odometry_after == pytest.approx(odometry, abs=1e-3)


@pytest.mark.parametrize("pose", [(3.95, 0.0, 0.0),      # through the east wall
                                  (-1.0, 1.5, 0.0),      # on r1
                                  (20.0, 0.0, 0.0)])     # outside the arena
def test_set_pose_refused_is_nacked_and_moves_nothing(port: int,
                                                      pose: tuple[float, float, float]) -> None:
    with PlayerClient(port) as cl:
        assert cl.request(SIMULATION, 0, SET_POSE2D, pose_req(b"r0", *pose)).type == NACK
        assert cl.request(SIMULATION, 0, SET_POSE2D, pose_req(b"nobody", 0, 0, 0)).type == NACK
        m = cl.request(SIMULATION, 0, GET_POSE2D, pose_req(b"r0", 0.0, 0.0, 0.0))
        assert struct.unpack_from(">2d", m.body, 12) == pytest.approx((-2.0, -1.5), abs=1e-3)


def test_car_command_drives_like_stage(port: int) -> None:
    # player_position2d_cmd_car_t: double velocity, double angle (004_position2d.def);
    # Stage's p_position.cc sets the speed (velocity, 0, angle): angle is the turn rate.
    with PlayerClient(port) as cl:
        cl.datamode(PULL)
        cl.request(PLAYER, 0, REQ_ADD_REPLACE_RULE, struct.pack(">5i", -1, -1, DATA, -1, 1))
        assert cl.subscribe(POSITION2D, 0).type == ACK
        assert cl.request(POSITION2D, 0, CAPABILITIES, struct.pack(">II", CMD, 3)).type == ACK
        cl.send(POSITION2D, 0, CMD, 3, struct.pack(">2d", 0.0, 0.5))
        state = None
        for _ in range(100):          # until the turn is under way (a few ticks)
            msgs = [m for m in cl.pull_frame() if (m.interf, m.type) == (POSITION2D, DATA)]
            state = position2d(msgs[-1].body) if msgs else state
            if state is not None and state[5] == pytest.approx(0.5, abs=0.05):
                break
        assert state is not None
        assert state[5] == pytest.approx(0.5, abs=0.05) and abs(state[3]) < 0.01
