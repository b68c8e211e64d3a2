"""Local radio between simulated robots (the paper's 2 m broadcast).

``send(payload)`` queues a message stamped with the send time and the sender's true pose at
that moment (the paper's GPS tag). At the start of the next world step every queued message is
delivered to every *other* robot whose true position was within ``radius`` metres of the
sender's when it was sent (positions do not change between a step and the next, so both are
the positions at send time). A message is therefore never received in the tick it was sent,
and always in the next one. Each robot's inbox keeps at most ``inbox_size`` messages; a
delivery into a full inbox drops the oldest and counts it in ``dropped``. Payloads are bytes of
at most ``max_payload`` bytes; anything else raises :class:`~hal.errors.CommandError`.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from hal.errors import CommandError
from hal.geometry import Pose2d
from hal.interfaces.comms import CommsMessage
from sim_backend.worldfile import CommsConfig

F64 = npt.NDArray[np.float64]


class CommsHub:
    """Queues sends and delivers them by distance, for N robots."""

    def __init__(self, config: CommsConfig, n_robots: int, truth: Callable[[], F64],
                 now: Callable[[], float]) -> None:
        self.config = config
        self.n = n_robots
        self._truth = truth
        self._now = now
        self._pending: list[tuple[int, CommsMessage]] = []
        self.inboxes: list[deque[CommsMessage]] = [
            deque(maxlen=config.inbox_size) for _ in range(n_robots)]
        self.dropped = [0] * n_robots
        self.sent = 0
        self.delivered = 0

    def post(self, sender: int, payload: bytes) -> None:
        if not isinstance(payload, bytes | bytearray | memoryview):
            raise CommandError(
                f"comms:0 of robot {sender}: payload must be bytes; got {type(payload).__name__}")
        data = bytes(payload)
        if len(data) > self.config.max_payload:
            raise CommandError(
                f"comms:0 of robot {sender}: payload of {len(data)} bytes exceeds the "
                f"{self.config.max_payload}-byte limit (comms.max_payload)")
        x, y, yaw = self._truth()[sender].tolist()
        yaw = (yaw + np.pi) % (2.0 * np.pi) - np.pi
        self._pending.append((sender, CommsMessage(self._now(), sender, Pose2d(x, y, yaw), data)))
        self.sent += 1

    def deliver(self) -> None:
        """Deliver every queued message (call at the start of a step)."""
        pending = self._pending
        if not pending:
            return
        self._pending = []
        pos = self._truth()[:, :2]
        senders = np.fromiter((s for s, _ in pending), dtype=np.intp, count=len(pending))
        diff = pos[None, :, :] - pos[senders][:, None, :]
        reach = np.einsum("mnk,mnk->mn", diff, diff) <= self.config.radius ** 2
        reach[np.arange(len(pending)), senders] = False
        inboxes, dropped, cap = self.inboxes, self.dropped, self.config.inbox_size
        rows, cols = np.nonzero(reach)
        for m, r in zip(rows.tolist(), cols.tolist(), strict=True):
            box = inboxes[r]
            if len(box) == cap:
                dropped[r] += 1
            box.append(pending[m][1])
        self.delivered += len(rows)

    def clear(self) -> None:
        self._pending.clear()
        for box in self.inboxes:
            box.clear()


class SimComms:
    """``comms:0`` of one simulated robot (implements :class:`hal.interfaces.Comms`)."""

    address = "comms:0"

    def __init__(self, hub: CommsHub, robot_id: int) -> None:
        self._hub = hub
        self._id = robot_id
        self._inbox = hub.inboxes[robot_id]

    @property
    def robot_id(self) -> int:
        return self._id

    @property
    def dropped(self) -> int:
        return self._hub.dropped[self._id]

    def send(self, payload: bytes) -> None:
        self._hub.post(self._id, payload)

    def receive(self) -> tuple[CommsMessage, ...]:
        box = self._inbox
        if not box:
            return ()
        out = tuple(box)
        box.clear()
        return out
