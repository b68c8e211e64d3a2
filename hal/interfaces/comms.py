"""comms: local broadcast messages between robots (Player has no such interface; on a Player
wire it travels as ``opaque``).

``send`` broadcasts a payload; the backend delivers it to every other robot within its radius
(2 m by default) on the next tick. ``receive`` drains the bounded inbox, oldest first; when the
inbox overflows the oldest messages are dropped and counted in ``dropped``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from pshal.hal.geometry import Pose2d


@dataclass(frozen=True, slots=True)
class CommsMessage:
    """One received message: who sent it, from where, when, and its bytes."""

    timestamp: float
    sender: int
    sender_pose: Pose2d
    payload: bytes


@runtime_checkable
class Comms(Protocol):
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
