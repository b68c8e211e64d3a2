"""The comms device over a real Zenoh session on localhost: delivery by the senders' own pose
estimates, and a bus with a rogue without the key, a replayer and a random-bytes sender."""

from __future__ import annotations

import time
from collections.abc import Callable

import pytest
from zenohbus_support import Processes, comms_driver, free_port

from pshal.drivers.zenohbus.driver import ZenohComms
from pshal.hal.errors import CommandError, DisconnectedError


def wait_for(condition: Callable[[], bool], timeout_s: float = 5.0) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if condition():
            return True
        time.sleep(0.02)
    return condition()


def explicit(port: int, *, listen: bool) -> dict[str, object]:
    endpoint = f"tcp/127.0.0.1:{port}"
    return {"multicast": False, "listen" if listen else "connect": [endpoint]}


def connected_pair(prefix: str, b_xy: tuple[float, float], **b_options: object
                   ) -> tuple[ZenohComms, ZenohComms]:
    """Robot 0 at the origin listening on a port, robot 1 at ``b_xy`` connecting to it."""
    port = free_port()
    a = comms_driver(0, 0.0, 0.0, prefix=prefix, **explicit(port, listen=True))
    b = comms_driver(1, b_xy[0], b_xy[1], prefix=prefix, **explicit(port, listen=False),
                     **b_options)
    a.configure()
    b.configure()
    return a, b


def send_until_heard(sender: ZenohComms, listener: ZenohComms, timeout_s: float = 5.0) -> bool:
    """Send until ``listener`` has accepted an envelope from the bus (the session is up)."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        sender.device.send(b"ping")
        if listener.bus.counts()["accepted"]:
            return True
        time.sleep(0.05)
    return False


@pytest.mark.usefixtures("fleet_key")
@pytest.mark.parametrize(("distance", "delivered"), [(1.9, True), (2.1, False)])
def test_delivered_within_the_radius_of_the_senders_own_estimate(
        prefix: str, distance: float, delivered: bool) -> None:
    a, b = connected_pair(prefix, (distance, 0.0))
    try:
        assert send_until_heard(a, b)
        messages = b.device.receive()
        assert bool(messages) is delivered
        if delivered:
            assert messages[0].sender == 0 and messages[0].payload == b"ping"
            assert (messages[0].sender_pose.x, messages[0].sender_pose.y) == (0.0, 0.0)
        else:
            assert b.out_of_range >= 1
    finally:
        a.close()
        b.close()


@pytest.mark.usefixtures("fleet_key")
def test_a_payload_over_the_limit_is_refused(prefix: str) -> None:
    a = comms_driver(0, 0.0, 0.0, prefix=prefix, max_payload=8, multicast=False)
    a.configure()
    try:
        with pytest.raises(CommandError, match="8-byte limit"):
            a.device.send(bytes(9))
    finally:
        a.close()


@pytest.mark.usefixtures("fleet_key")
def test_a_full_inbox_drops_the_oldest_and_counts_it(prefix: str) -> None:
    a, b = connected_pair(prefix, (1.0, 0.0), inbox_size=3)
    try:
        assert send_until_heard(a, b)
        time.sleep(0.3)          # the pings still in flight arrive
        b.device.receive()
        before, dropped_before = b.delivered, b.device.dropped
        for n in range(5):
            a.device.send(bytes([n]))
        assert wait_for(lambda: b.delivered >= before + 5)
    finally:
        a.close()
        b.close()
    assert [m.payload for m in b.device.receive()] == [b"\x02", b"\x03", b"\x04"]
    assert b.device.dropped - dropped_before == 2


@pytest.mark.usefixtures("fleet_key")
def test_a_fleet_stop_holds_the_robot_until_resumed_by_its_id(prefix: str) -> None:
    from pshal.drivers.zenohbus.envelope import OPERATOR_ID, Kind
    from pshal.hal.geometry import Pose2d
    a, b = connected_pair(prefix, (50.0, 0.0))   # out of range: control ignores distance
    try:
        assert send_until_heard(a, b)
        operator = a.bus
        operator.sender = OPERATOR_ID
        operator.publish(Kind.STOP, Pose2d())
        assert wait_for(lambda: b.stopped)
        with pytest.raises(DisconnectedError, match="fleet stop"):
            b.check()
        assert not b.device.connected
        operator.publish(Kind.RESUME, Pose2d(), b"5")       # another robot's id
        time.sleep(0.3)
        assert b.stopped
        operator.publish(Kind.RESUME, Pose2d(), b"1")
        assert wait_for(lambda: not b.stopped)
        b.check()
    finally:
        a.close()
        b.close()


def test_delivery_between_robot_processes_by_their_own_estimates(
        fleet_key: str, prefix: str, processes: Processes) -> None:
    """This process at (0, 0); robot 1 at 1.9 m, robot 2 at 2.1 m (and 2.83 m from robot 1)."""
    port = free_port()
    here = comms_driver(0, 0.0, 0.0, prefix=prefix, **explicit(port, listen=True))
    here.configure()
    try:
        common = ["--key-env", "PSHAL_TEST_FLEET_KEY", "--prefix", prefix,
                  "--connect", f"tcp/127.0.0.1:{port}", "--duration", "2"]
        near = processes.start("robot_process.py", "--id", "1", "--x", "1.9", *common)
        far = processes.start("robot_process.py", "--id", "2", "--y", "2.1", *common)
        heard: list[int] = []
        end = time.monotonic() + 2.5
        while time.monotonic() < end:
            here.device.send(b"0")
            heard.extend(m.sender for m in here.device.receive())
            time.sleep(0.1)
        near_out, far_out = processes.result(near), processes.result(far)
    finally:
        here.close()
    assert set(heard) == {1}
    assert {s for s, _ in near_out["received"]} == {0}
    assert far_out["received"] == []
    assert far_out["counts"]["out_of_range"] > 0 and here.out_of_range > 0


@pytest.mark.parametrize("multicast", [False, True], ids=["explicit-endpoints", "multicast"])
def test_rogues_are_refused_and_counted_and_legit_messages_still_arrive(
        fleet_key: str, prefix: str, processes: Processes, multicast: bool) -> None:
    port = free_port()
    bus: dict[str, object] = ({"multicast": True} if multicast
                              else explicit(port, listen=True))
    here = comms_driver(0, 0.0, 0.0, prefix=prefix, window_s=1.0, **bus)
    here.configure()
    where = ["--multicast"] if multicast else ["--connect", f"tcp/127.0.0.1:{port}"]
    try:
        legit = processes.start("robot_process.py", "--id", "1", "--x", "1.0",
                                "--key-env", "PSHAL_TEST_FLEET_KEY", "--prefix", prefix,
                                "--duration", "3", *where)
        rogues = [processes.start("rogue_process.py", role, "--prefix", prefix,
                                  "--duration", "2.8", "--delay", "1.3", *where)
                  for role in ("nokey", "replay", "random")]
        heard: list[bytes] = []
        end = time.monotonic() + 3.2
        while time.monotonic() < end:
            heard.extend(m.payload for m in here.device.receive())
            time.sleep(0.1)
        for rogue in rogues:
            assert processes.result(rogue)["sent"] > 0
        legit_out = processes.result(legit)
        heard.extend(m.payload for m in here.device.receive())
        here.check()             # the rogue's forged stops did nothing
    finally:
        here.close()
    counts = here.counts()
    assert counts["unauthenticated"] > 0
    assert counts["malformed"] > 0
    assert counts["replayed"] > 0
    assert counts["stale"] > 0
    assert b"forged" not in heard
    # Once the legit robot's session is up, every message it sends arrives, once.
    numbers = [int(p[2:]) for p in heard if p.startswith(b"1:")]
    assert numbers and numbers[0] < legit_out["sent"] // 2
    assert numbers == list(range(numbers[0], legit_out["sent"]))
    assert not here.stopped
