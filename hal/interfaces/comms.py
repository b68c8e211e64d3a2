"""comms: local broadcast messages between robots (Player has no such interface; on a Player
wire it travels as ``opaque``).

``send`` broadcasts a payload; the backend delivers it to every other robot within its radius
(2 m by default) on the next tick. ``receive`` drains the bounded inbox, oldest first; when the
inbox overflows the oldest messages are dropped and counted in ``dropped``.
"""

from __future__ import annotations

import base64
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

from pshal.hal.errors import CommandError
from pshal.hal.geometry import Pose2d
from pshal.hal.interfaces.codec import B64, INT, NUM, json_schema
from pshal.hal.interfaces.codec import num as _num
from pshal.hal.interfaces.spec import CommandSpec, Device, InterfaceSpec


@dataclass(frozen=True, slots=True)
class CommsMessage:
    """One received message: who sent it, from where, when, and its bytes."""

    timestamp: float
    sender: int
    sender_pose: Pose2d
    payload: bytes


@runtime_checkable
class Comms(Device, Protocol):
    address: str

    @property
    def robot_id(self) -> int:
        """This robot's id as other robots see it in ``CommsMessage.sender``."""
        ...

    @property
    def dropped(self) -> int:
        """Messages lost to a full inbox so far."""
        ...

    def send(self, payload: bytes) -> None:
        """Broadcast ``payload`` to the robots in range (delivered on the next tick)."""
        ...

    def receive(self) -> tuple[CommsMessage, ...]:
        """All messages received since the last call, oldest first. Never blocks."""
        ...


# -- in a log -------------------------------------------------------------------------------

def encode_comms(m: CommsMessage, dropped: int = 0) -> dict[str, Any]:
    p = m.sender_pose
    return {"t": m.timestamp, "sender": m.sender, "x": p.x, "y": p.y, "yaw": p.yaw,
            "payload": base64.b64encode(bytes(m.payload)).decode("ascii"), "dropped": dropped}


def decode_comms(d: Mapping[str, Any]) -> tuple[CommsMessage, int]:
    """A received message and the inbox's drop count when it was received."""
    msg = CommsMessage(_num(d["t"]), int(d["sender"]),
                       Pose2d(_num(d["x"]), _num(d["y"]), _num(d["yaw"])),
                       base64.b64decode(d["payload"]))
    return msg, int(d.get("dropped", 0))


MESSAGE_SCHEMA = json_schema(
    "pshal.CommsMessage", "a message received by comms: sender id and pose, payload "
    "(base64), inbox drops so far",
    {"t": NUM, "sender": INT, "x": NUM, "y": NUM, "yaw": NUM, "payload": B64,
     "dropped": INT},
    ("t", "sender", "x", "y", "yaw", "payload"))


def check_send(payload: Any, *, where: str) -> tuple[bytes]:
    """``(payload as bytes,)`` if it is bytes, a bytearray or a memoryview, else
    :class:`CommandError` (``bytes(5)`` would be five zero bytes, not a message). A backend
    adds its own limits (the simulator's ``comms.max_payload``)."""
    if isinstance(payload, (bytes, bytearray, memoryview)):
        return (bytes(payload),)
    raise CommandError(f"{where} send payload: got {type(payload).__name__}; expected bytes")


#: comms has no Player interface; it travels as ``opaque`` (51) on a Player wire. Its
#: messages are received (``receive()``), not polled: no sample codec, the messages' own
#: channel (:data:`MESSAGE_SCHEMA`).
SPEC = InterfaceSpec(
    name="comms", code=51, data=CommsMessage, protocol=Comms, codec=None,
    schema=MESSAGE_SCHEMA,
    commands=(
        CommandSpec(
            "send", "send", (("payload", "bytes"),), check_send,
            json_schema("pshal.CommsSend", "comms send: payload (base64)", {"payload": B64},
                        ("payload",)),
            lambda a: {"payload": base64.b64encode(bytes(a[0])).decode("ascii")},
            lambda d: (base64.b64decode(d["payload"]),)),
    ),
)
