"""``comms`` on real robots: the fleet bus (Zenoh) with the simulator's contract.

A robot file's entry::

    comms:0: {driver: zenohbus, id: 3, pose: "position2d:0", key_file: fleet.key,
              connect: ["tcp/10.0.0.2:7447"], multicast: false}

``send(payload)`` publishes an envelope (:mod:`.envelope`) carrying this robot's ``id`` and
its own pose estimate — the latest ``pose`` sample (its odometry: indoors there is no ground
truth) — and the wall time. Another robot's envelope is delivered when its tag verifies with
the fleet's key, it is not a replay (per-sender sequence, ``window_s`` seconds of clock
difference at most) and the sender's pose in it is within ``radius_m`` metres of this robot's
own estimate when it arrives. Refused envelopes are only counted (:meth:`counts`): nothing
on the bus can raise in the robot. The inbox keeps ``inbox_size`` messages, a full inbox drops
the oldest (``dropped``); a payload over ``max_payload`` bytes is a
:class:`~hal.errors.CommandError`, as in the simulator.

The operator's ``stop`` (``pshal fleet stop``) holds the robot: from then on :meth:`check`
raises :class:`~hal.errors.DisconnectedError` ("fleet stop"), so the fault policy stops the
base and steps no controller, until a ``resume`` naming this robot's id arrives.

Options: id (0), pose ("position2d:0"), radius_m (2.0), inbox_size (64), max_payload (1024),
window_s (2.0), prefix ("pshal/fleet"), and the bus section's keys: mode (peer), connect,
listen, multicast (true), key_file or key_env (exactly one; the key itself never in a file
that is shared or recorded).
"""

from __future__ import annotations

import math
import threading
from collections import deque
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from pshal.drivers.link import canonical_addresses
from pshal.drivers.zenohbus.bus import DEFAULT_PREFIX, FleetBus, load_key
from pshal.drivers.zenohbus.envelope import MAX_PAYLOAD, Envelope, Kind
from pshal.hal.clock import Clock
from pshal.hal.config import ConfigNode
from pshal.hal.errors import CommandError, DisconnectedError, PshalError
from pshal.hal.geometry import Pose2d
from pshal.hal.hardware import driver_options
from pshal.hal.interfaces.comms import CommsMessage, check_send
from pshal.hal.robot import format_address, parse_address
from pshal.hal.robotfile import BUS_KEYS, parse_bus

OPTIONS: dict[str, Any] = {
    "id": 0,
    "pose": "position2d:0",
    "inbox_size": 64,
    "max_payload": 1024,
    "window_s": 2.0,
    "prefix": DEFAULT_PREFIX,
}


class ZenohCommsDevice:
    """The ``comms`` device (implements :class:`hal.interfaces.Comms`)."""

    def __init__(self, address: str, driver: ZenohComms) -> None:
        self.address = address
        self._driver = driver

    @property
    def connected(self) -> bool:
        """The session is open and no fleet stop holds the robot."""
        return self._driver.bus.is_open and not self._driver.stopped

    def age_s(self) -> float | None:
        """Seconds since the latest message delivered was sent; ``None`` before the first."""
        last = self._driver.last_received
        return None if last is None else max(0.0, self._driver.clock.now() - last)

    @property
    def robot_id(self) -> int:
        return self._driver.robot_id

    @property
    def dropped(self) -> int:
        return self._driver.dropped

    def send(self, payload: bytes) -> None:
        self._driver.send(payload)

    def receive(self) -> tuple[CommsMessage, ...]:
        return self._driver.receive()


class ZenohComms:
    """The ``zenohbus`` driver: one Zenoh session, one comms device."""

    PROVIDES = ("comms",)
    NAME = "zenohbus"

    def __init__(self, addresses: Sequence[str] | str, options: ConfigNode,
                 devices: Mapping[str, Any], clock: Clock) -> None:
        # The bus keys first: a literal key is refused saying where a key goes.
        bus_node = ConfigNode({k: v for k, v in options.value.items()
                               if k in BUS_KEYS or k == "key"}, options.source, options.path)
        self.settings = parse_bus(bus_node, Path(options.source).parent)
        driver_options(options, {*OPTIONS, *BUS_KEYS})
        self.addresses = canonical_addresses(addresses, self.PROVIDES, self.NAME)
        self.address = self.addresses[0]
        self.clock = clock
        self.robot_id = options.integer("id", OPTIONS["id"], min=0, max=0xFFFF_FFFE)
        self.inbox_size = options.integer("inbox_size", OPTIONS["inbox_size"], min=1)
        self.max_payload = options.integer("max_payload", OPTIONS["max_payload"], min=1,
                                           max=MAX_PAYLOAD)
        window_s = options.number("window_s", OPTIONS["window_s"], positive=True)
        prefix = options.string("prefix", OPTIONS["prefix"])
        self._pose_source = _lookup(options, devices, options.string("pose", OPTIONS["pose"]))
        self._where = f"{options.source}: {self.address}"
        self._key = load_key(self.settings, self._where)
        self.bus = FleetBus(self.settings, self._key, self.robot_id,
                            on_envelope=self._on_envelope, prefix=prefix, window_s=window_s)
        self._lock = threading.Lock()
        self._inbox: deque[CommsMessage] = deque(maxlen=self.inbox_size)
        self.dropped = 0
        self.delivered = 0
        self.out_of_range = 0
        self.stopped = False
        self._resume_requested = False
        self.last_received: float | None = None
        self.devices = {a: ZenohCommsDevice(a, self) for a in self.addresses}

    @property
    def device(self) -> ZenohCommsDevice:
        return self.devices[self.address]

    @property
    def radius_m(self) -> float:
        return self.settings.radius_m

    # -- lifecycle ---------------------------------------------------------------------------
    def configure(self) -> None:
        self.bus.open()

    def activate(self) -> None:
        pass

    def deactivate(self) -> None:
        pass

    def close(self) -> None:
        self.bus.close()

    def check(self) -> None:
        """A :class:`DisconnectedError` while a fleet stop holds this robot."""
        if self.stopped:
            raise DisconnectedError(f"{self._where}: fleet stop (resume with pshal fleet "
                                    "resume NAME)")

    def take_resume(self) -> bool:
        """Whether the operator resumed this robot over the bus since the last call (for a
        robot held with motors off, ``resume: operator``, the run resumes it then)."""
        taken, self._resume_requested = self._resume_requested, False
        return taken

    def counts(self) -> dict[str, int]:
        """The link counters every driver has (a Zenoh session reconnects by itself: zero),
        and the bus's: sent, accepted, refused by reason, delivered, out_of_range, dropped."""
        return {"disconnects": 0, "reconnects": 0, "failed_reconnects": 0,
                **self.bus.counts(), "delivered": self.delivered,
                "out_of_range": self.out_of_range, "dropped": self.dropped}

    # -- comms -------------------------------------------------------------------------------
    def own_pose(self) -> Pose2d | None:
        """This robot's pose estimate now (None before its first odometry sample)."""
        sample = self._pose_source.latest()
        return None if sample is None else sample.pose

    def send(self, payload: bytes) -> None:
        (data,) = check_send(payload, where=self._where)
        if len(data) > self.max_payload:
            raise CommandError(f"{self._where}: payload of {len(data)} bytes exceeds the "
                               f"{self.max_payload}-byte limit (max_payload)")
        pose = self.own_pose()
        if pose is None:
            raise CommandError(f"{self._where}: no pose estimate yet to send with")
        self.bus.publish(Kind.COMMS, pose, data)

    def receive(self) -> tuple[CommsMessage, ...]:
        with self._lock:
            out = tuple(self._inbox)
            self._inbox.clear()
        return out

    def _on_envelope(self, env: Envelope, received_s: float) -> None:
        if env.kind is Kind.STOP:
            self.stopped = True
            return
        if env.kind is Kind.RESUME:
            if env.payload == str(self.robot_id).encode():
                self.stopped = False
                self._resume_requested = True
            return
        own = self.own_pose()
        if own is None or math.hypot(env.pose.x - own.x, env.pose.y - own.y) > self.radius_m:
            with self._lock:
                self.out_of_range += 1
            return
        # Stamped in this robot's clock: its now, less the time the message took.
        t = self.clock.now() - max(0.0, received_s - env.time_s)
        message = CommsMessage(t, env.sender, env.pose, env.payload)
        with self._lock:
            if len(self._inbox) == self.inbox_size:
                self.dropped += 1
            self._inbox.append(message)
            self.delivered += 1
            self.last_received = t


def _lookup(options: ConfigNode, devices: Mapping[str, Any], address: str) -> Any:
    try:
        address = format_address(*parse_address(address))
    except PshalError:
        raise options.error(address, "a device address like 'position2d:0'", "pose") from None
    if address not in devices or not hasattr(devices[address], "latest"):
        have = ", ".join(sorted(devices)) or "none"
        raise options.error(address, "the address of a device listed before this one on the "
                            f"same robot whose samples have a pose (built so far: {have})",
                            "pose")
    return devices[address]

