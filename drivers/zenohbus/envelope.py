"""The fleet bus's envelope: versioned, authenticated, replay-checked (pure: bytes in, values
out, no I/O).

Every message on the bus is one envelope, all integers little-endian::

    magic   3 bytes  b"PSF"
    version u8       1 (a receiver drops any other version as malformed)
    kind    u8       0 comms, 1 stop (every robot), 2 resume (the robot named in the payload)
    sender  u32      the sender's robot id (the operator's tools: OPERATOR_ID)
    seq     u64      the sender's sequence number, strictly increasing
    time    f64      the sender's wall time at sending (s since the Unix epoch)
    x, y    f64      the sender's own pose estimate (m), from its odometry
    yaw     f64      (rad)
    length  u16      payload length, then the payload
    tag     32 bytes HMAC-SHA256 over everything before it, keyed with the fleet's key

A message whose tag does not verify (a process without the key, a bit flipped) is
:data:`UNAUTHENTICATED`; one too short, of another magic or version or whose length does not
add up is :data:`MALFORMED`; the tag is checked before anything else is read. :class:`ReplayGuard`
then refuses an authentic message seen before (its sequence number not above the sender's
last) or sent outside the time window (a captured message played back later).

A sequence starts at the sender's wall time in microseconds, so a restarted process's
messages still count up past the ones it sent before the restart.
"""

from __future__ import annotations

import hashlib
import hmac
import math
import struct
from dataclasses import dataclass
from enum import IntEnum

from pshal.hal.geometry import Pose2d

MAGIC = b"PSF"
VERSION = 1
#: The sender id of the operator's tools (``pshal fleet stop`` / ``resume``).
OPERATOR_ID = 0xFFFF_FFFF
TAG_BYTES = 32
#: The largest payload one envelope carries (its length is a u16).
MAX_PAYLOAD = 0xFFFF

_HEADER = struct.Struct("<3sBBIQddddH")
HEADER_BYTES = _HEADER.size
#: Why a received envelope was refused (the names the counters use).
MALFORMED, UNAUTHENTICATED, REPLAYED, STALE = "malformed", "unauthenticated", "replayed", "stale"


class Kind(IntEnum):
    COMMS = 0
    STOP = 1
    RESUME = 2


@dataclass(frozen=True, slots=True)
class Envelope:
    """One message on the bus: what it is, from whom, when (sender's wall time, s) and where
    the sender believed it was."""

    kind: Kind
    sender: int
    seq: int
    time_s: float
    pose: Pose2d
    payload: bytes


class FleetKey:
    """The fleet's shared secret. Its ``repr`` and ``str`` never show the key, so it cannot
    end up in a log line or a traceback's locals by accident."""

    __slots__ = ("_key",)

    def __init__(self, key: bytes) -> None:
        if len(key) < 16:
            raise ValueError("a fleet key of at least 16 bytes")
        self._key = bytes(key)

    def __repr__(self) -> str:
        return "FleetKey(<hidden>)"

    __str__ = __repr__

    def tag(self, data: bytes) -> bytes:
        return hmac.new(self._key, data, hashlib.sha256).digest()


class Rejected(Exception):
    """An envelope refused; ``reason`` is one of MALFORMED, UNAUTHENTICATED, REPLAYED, STALE."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason


def encode(env: Envelope, key: FleetKey) -> bytes:
    """The envelope's bytes, tag included."""
    if len(env.payload) > MAX_PAYLOAD:
        raise ValueError(f"payload of {len(env.payload)} bytes; at most {MAX_PAYLOAD}")
    p = env.pose
    head = _HEADER.pack(MAGIC, VERSION, int(env.kind), env.sender, env.seq, env.time_s,
                        p.x, p.y, p.yaw, len(env.payload))
    body = head + bytes(env.payload)
    return body + key.tag(body)


def decode(data: bytes, key: FleetKey) -> Envelope:
    """The envelope in ``data``, or :class:`Rejected` saying why not (tag checked first)."""
    if len(data) < HEADER_BYTES + TAG_BYTES:
        raise Rejected(MALFORMED, f"{len(data)} bytes, shorter than any envelope")
    body, tag = data[:-TAG_BYTES], data[-TAG_BYTES:]
    if not hmac.compare_digest(key.tag(body), tag):
        raise Rejected(UNAUTHENTICATED, "tag does not verify with the fleet's key")
    magic, version, kind, sender, seq, t, x, y, yaw, length = _HEADER.unpack_from(body)
    if magic != MAGIC or version != VERSION:
        raise Rejected(MALFORMED, f"magic {magic!r} version {version}; expected "
                       f"{MAGIC!r} version {VERSION}")
    if length != len(body) - HEADER_BYTES:
        raise Rejected(MALFORMED, f"length {length} but {len(body) - HEADER_BYTES} "
                       "payload bytes")
    if kind not in Kind._value2member_map_:
        raise Rejected(MALFORMED, f"kind {kind}")
    if not all(math.isfinite(v) for v in (t, x, y, yaw)):
        raise Rejected(MALFORMED, "a time or pose that is not finite")
    return Envelope(Kind(kind), sender, seq, t, Pose2d(x, y, yaw), bytes(body[HEADER_BYTES:]))


class ReplayGuard:
    """Per-sender monotonic sequence numbers and a time window: ``check`` raises
    :class:`Rejected` (REPLAYED or STALE) for an envelope seen before or sent more than
    ``window_s`` seconds from the receiver's wall time, and otherwise records it."""

    def __init__(self, window_s: float = 2.0) -> None:
        self.window_s = window_s
        self._last: dict[int, int] = {}

    def check(self, env: Envelope, now_s: float) -> None:
        if abs(now_s - env.time_s) > self.window_s:
            raise Rejected(STALE, f"sent {now_s - env.time_s:+.3f} s from now "
                           f"(window ±{self.window_s:g} s)")
        last = self._last.get(env.sender)
        if last is not None and env.seq <= last:
            raise Rejected(REPLAYED, f"sequence {env.seq} of sender {env.sender} not above "
                           f"{last}")
        self._last[env.sender] = env.seq
