"""Local comms: delivered by distance, next tick, bounded inboxes."""

from __future__ import annotations

import math

import pytest

from pshal.hal.errors import CommandError
from pshal.hal.interfaces.comms import Comms


def pair(sim, distance: float, **sections):
    robots = [{"name": "a", "pose": [-1.0, 0, 0]},
              {"name": "b", "pose": [-1.0 + distance, 0, 90]}]
    backend = sim(robots=robots, **sections)
    return backend, backend.robots[0].comms(), backend.robots[1].comms()


def test_comms_device_implements_the_hal_protocol(sim) -> None:
    assert isinstance(sim().robots[0].comms(), Comms)


def test_message_is_delivered_within_the_radius(sim) -> None:
    backend, a, b = pair(sim, 1.9)
    a.send(b"hello")
    backend.step()
    assert [m.payload for m in b.receive()] == [b"hello"]


def test_message_is_not_delivered_beyond_the_radius(sim) -> None:
    backend, a, b = pair(sim, 2.1)
    a.send(b"hello")
    backend.step()
    assert b.receive() == ()


def test_radius_comes_from_the_world_file(sim) -> None:
    backend, a, b = pair(sim, 2.1, comms={"radius": 2.5})
    a.send(b"hello")
    backend.step()
    assert len(b.receive()) == 1


def test_sender_does_not_hear_itself(sim) -> None:
    backend, a, _ = pair(sim, 1.0)
    a.send(b"me")
    backend.step()
    assert a.receive() == ()


def test_message_arrives_on_the_next_tick_not_the_same_one(sim) -> None:
    backend, a, b = pair(sim, 1.0)
    a.send(b"x")
    assert b.receive() == ()
    backend.step()
    assert len(b.receive()) == 1
    backend.step()
    assert b.receive() == ()  # delivered once


def test_message_carries_sender_id_true_pose_and_send_time(sim) -> None:
    backend, a, b = pair(sim, 1.0)
    backend.step()
    sent_at = backend.clock.now()
    b.send(b"tag")
    backend.step()
    (msg,) = a.receive()
    assert msg.sender == b.robot_id == 1
    assert msg.timestamp == sent_at
    assert (msg.sender_pose.x, msg.sender_pose.y, msg.sender_pose.yaw) == pytest.approx(
        (0.0, 0.0, math.pi / 2))


def test_range_is_judged_at_send_time(sim) -> None:
    backend, a, b = pair(sim, 1.9)
    b_pos = backend.robots[1].position2d()
    a.send(b"before")
    b_pos.set_cmd_vel(0.5, 0.0)  # b drives away during the delivering step
    backend.step()
    assert [m.payload for m in b.receive()] == [b"before"]


def test_flood_is_bounded_and_drops_are_counted(sim) -> None:
    backend, a, b = pair(sim, 1.0, comms={"inbox_size": 8})
    for i in range(20):
        a.send(bytes([i]))
    backend.step()
    got = b.receive()
    assert len(got) == 8
    assert [m.payload[0] for m in got] == list(range(12, 20))  # the oldest were dropped
    assert b.dropped == 12
    assert a.dropped == 0


def test_receive_drains_the_inbox(sim) -> None:
    backend, a, b = pair(sim, 1.0)
    a.send(b"1")
    a.send(b"2")
    backend.step()
    assert len(b.receive()) == 2
    assert b.receive() == ()


def test_oversized_payload_is_refused(sim) -> None:
    _, a, _ = pair(sim, 1.0, comms={"max_payload": 16})
    a.send(bytes(16))
    with pytest.raises(CommandError, match="17 bytes exceeds the 16-byte limit"):
        a.send(bytes(17))


def test_non_bytes_payload_is_refused(sim) -> None:
    _, a, _ = pair(sim, 1.0)
    with pytest.raises(CommandError, match="bytes"):
        a.send("text")  # type: ignore[arg-type]


def test_everyone_in_range_hears_a_broadcast(sim) -> None:
    robots = [{"name": f"r{i}", "pose": [-2.0 + i, 0.0, 0]} for i in range(5)]
    backend = sim(robots=robots)
    backend.robots[2].comms().send(b"all")
    backend.step()
    heard = [len(r.comms().receive()) for r in backend.robots]
    assert heard == [1, 1, 0, 1, 1]


def test_small_and_large_delivery_paths_agree() -> None:
    import numpy as np

    from pshal.sim_backend.comms import CommsHub
    from pshal.sim_backend.worldfile import CommsConfig

    rng = np.random.default_rng(5)
    truth = np.column_stack([rng.uniform(-4, 4, 40), rng.uniform(-3, 3, 40), np.zeros(40)])
    truth[1, :2] = truth[0, :2] + (2.0, 0.0)  # exactly at the radius: delivered
    hub = CommsHub(CommsConfig(radius=2.0, inbox_size=1000), 40, lambda: truth, lambda: 0.0)
    for sender in [*rng.integers(0, 40, 30).tolist(), 0]:
        hub.post(sender, b"m")
    pending = list(hub._pending)
    small = hub._pairs_python(pending, truth)
    large = hub._pairs_numpy(pending, truth)
    assert small == large
    assert (len(pending) - 1, 1) in small
