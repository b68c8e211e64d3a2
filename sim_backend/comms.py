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

from pshal.hal.errors import CommandError
from pshal.hal.geometry import Pose2d
from pshal.hal.interfaces.comms import CommsMessage
from pshal.sim_backend.sensors._records import slot_builder
from pshal.sim_backend.worldfile import CommsConfig

F64 = npt.NDArray[np.float64]

#: Up to this many (message, robot) pairs per tick, delivery is computed with plain floats.
PYTHON_DELIVERY_PAIRS = 1024

_message = slot_builder(CommsMessage)
_pose = slot_builder(Pose2d)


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
        if not isinstance(payload, (bytes, bytearray, memoryview)):  # tuple: faster than a union
            raise CommandError(
                f"comms:0 of robot {sender}: payload must be bytes; got {type(payload).__name__}")
        data = bytes(payload)
        if len(data) > self.config.max_payload:
            raise CommandError(
                f"comms:0 of robot {sender}: payload of {len(data)} bytes exceeds the "
                f"{self.config.max_payload}-byte limit (comms.max_payload)")
        x, y, yaw = self._truth()[sender].tolist()  # yaw already wrapped
        self._pending.append((sender, _message(self._now(), sender, _pose(x, y, yaw), data)))
        self.sent += 1

    def deliver(self) -> None:
        """Deliver every queued message (call at the start of a step)."""
        pending = self._pending
        if not pending:
            return
        self._pending = []
        truth = self._truth()
        if len(pending) * self.n <= PYTHON_DELIVERY_PAIRS:
            pairs = self._pairs_python(pending, truth)
        else:
            pairs = self._pairs_numpy(pending, truth)
        inboxes, dropped, cap = self.inboxes, self.dropped, self.config.inbox_size
        for m, r in pairs:
            box = inboxes[r]
            if len(box) == cap:
                dropped[r] += 1
            box.append(pending[m][1])
        self.delivered += len(pairs)

    def _pairs_python(self, pending: list[tuple[int, CommsMessage]], truth: F64
                      ) -> list[tuple[int, int]]:
        """(message, receiver) pairs in range, message order then robot order; plain floats
        (cheaper than numpy for a few robots)."""
        r2 = self.config.radius ** 2
        xy = truth[:, :2].tolist()
        out = []
        for m, (sender, msg) in enumerate(pending):
            sx, sy = msg.sender_pose.x, msg.sender_pose.y
            for r, (x, y) in enumerate(xy):
                dx, dy = x - sx, y - sy
                if dx * dx + dy * dy <= r2 and r != sender:
                    out.append((m, r))
        return out

    def _pairs_numpy(self, pending: list[tuple[int, CommsMessage]], truth: F64
                     ) -> list[tuple[int, int]]:
        """The same pairs as :meth:`_pairs_python`, for many messages and robots at once."""
        pos = truth[:, :2]
        senders = np.fromiter((s for s, _ in pending), dtype=np.intp, count=len(pending))
        origin = np.array([(msg.sender_pose.x, msg.sender_pose.y) for _, msg in pending])
        dx = pos[None, :, 0] - origin[:, None, 0]
        dy = pos[None, :, 1] - origin[:, None, 1]
        reach = dx * dx + dy * dy <= self.config.radius ** 2
        reach[np.arange(len(pending)), senders] = False
        rows, cols = np.nonzero(reach)
        return list(zip(rows.tolist(), cols.tolist(), strict=True))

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
        self._last_received: float | None = None   # timestamp of the latest message (s)

    @property
    def connected(self) -> bool:
        """A simulated link never drops."""
        return True

    def age_s(self) -> float | None:
        """Simulated seconds since the latest message received was sent; ``None`` before."""
        last = self._last_received
        return None if last is None else self._hub._now() - last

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
        self._last_received = out[-1].timestamp
        return out
