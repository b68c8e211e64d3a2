"""Messages of the two communication strategies: pure ``encode``/``decode`` on bytes.

Every message starts with a 5-byte header, little-endian::

    magic u8 = 0xD5 | version u8 = 1 | kind u8 | sender id u16

and then, by kind:

* ``BEHAVIOUR`` (1) — expressed behaviour evaluation, broadcast: state u8, action u8,
  decision number u16 (so a listener judges each of B's decisions once). 9 bytes.
* ``FEEDBACK`` (2) — "well done" for one robot: its id u16. 7 bytes.
* ``IMITATION`` (3) — the sender's best traversal: reward f32, traversal ticks u32,
  pair count u16, then one byte per decision: ``state | action << 5``. 15 + n bytes; the sim's
  1 KiB payload limit leaves room for 1009 decisions. Longer sequences are cut to their *last*
  pairs (:func:`encode_imitation` ``max_pairs``): the pair n decisions before the arrival gets
  (γλ)ⁿ of the credit, 0.76ⁿ, so the first pairs of a long sequence carry almost nothing.
* ``IMITATION_TIMED`` (4) — the same with how long each decision lasted: two bytes per
  decision, ``state | action << 5`` then the duration in 0.5 s units (capped at 127.5 s), for
  receivers that discount by elapsed time (``discount_time_s``). 504 decisions fit in 1 KiB.

:func:`decode` returns one of the message dataclasses, or raises :class:`MessageError` for a
malformed payload and :class:`ForeignMessage` for one that is not ours (wrong magic or version).
A controller catches both, counts them and drops the message: a bad message never crashes it.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass

MAGIC = 0xD5
VERSION = 1
BEHAVIOUR, FEEDBACK, IMITATION, IMITATION_TIMED = 1, 2, 3, 4
#: IMITATION_TIMED durations are in units of this many seconds (one byte: up to 127.5 s).
DURATION_UNIT_S = 0.5

_HEADER = struct.Struct("<BBBH")
_BEHAVIOUR = struct.Struct("<BBH")
_FEEDBACK = struct.Struct("<H")
_IMITATION = struct.Struct("<fIH")
_BEHAVIOUR_MSG = struct.Struct("<BBBHBBH")      # header + behaviour body, in one go
HEADER_SIZE = _HEADER.size
IMITATION_OVERHEAD = _HEADER.size + _IMITATION.size
MAX_STATE, MAX_ACTION = 31, 2


class MessageError(ValueError):
    """A payload with our magic and version that does not decode."""


class ForeignMessage(ValueError):
    """A payload that is not one of ours (other magic, or a version we do not speak)."""


@dataclass(frozen=True, slots=True)
class Behaviour:
    sender: int
    state: int
    action: int
    decision: int


@dataclass(frozen=True, slots=True)
class Feedback:
    sender: int
    target: int


@dataclass(frozen=True, slots=True)
class Imitation:
    sender: int
    reward: float
    ticks: int
    pairs: tuple[tuple[int, int], ...]
    durations_s: tuple[float, ...] | None = None


Message = Behaviour | Feedback | Imitation

# decode's Behaviour without the frozen dataclass __init__ (one object.__setattr__ per field):
# the same slots set through their descriptors directly, as that __init__ does, for the
# message every robot hears every few ticks.
_new = object.__new__
_SET_BEHAVIOUR = tuple(getattr(Behaviour, name).__set__
                       for name in ("sender", "state", "action", "decision"))


def _behaviour(sender: int, state: int, action: int, decision: int) -> Behaviour:
    """``Behaviour(sender, state, action, decision)``, built faster."""
    msg: Behaviour = _new(Behaviour)
    set_sender, set_state, set_action, set_decision = _SET_BEHAVIOUR
    set_sender(msg, sender)
    set_state(msg, state)
    set_action(msg, action)
    set_decision(msg, decision)
    return msg


def _header(kind: int, sender: int) -> bytes:
    return _HEADER.pack(MAGIC, VERSION, kind, sender & 0xFFFF)


def _check_pair(state: int, action: int) -> None:
    if not (0 <= state <= MAX_STATE and 0 <= action <= MAX_ACTION):
        raise ValueError(f"state {state} / action {action} out of range (0–31 / 0–2)")


def encode_behaviour(sender: int, state: int, action: int, decision: int) -> bytes:
    _check_pair(state, action)
    return _BEHAVIOUR_MSG.pack(MAGIC, VERSION, BEHAVIOUR, sender & 0xFFFF, state, action,
                               decision & 0xFFFF)


def encode_feedback(sender: int, target: int) -> bytes:
    return _header(FEEDBACK, sender) + _FEEDBACK.pack(target & 0xFFFF)


def encode_imitation(sender: int, reward: float, ticks: int,
                     pairs: Sequence[tuple[int, int]], max_pairs: int = 1009,
                     durations_s: Sequence[float] | None = None) -> bytes:
    """The sequence's last ``max_pairs`` decisions (see the module docstring for why the
    last); with ``durations_s`` (one per pair) an ``IMITATION_TIMED`` message."""
    if not math.isfinite(reward):
        raise ValueError(f"imitation reward must be finite; got {reward!r}")
    if durations_s is not None and len(durations_s) != len(pairs):
        raise ValueError(f"{len(durations_s)} durations for {len(pairs)} pairs")
    keep = min(max(max_pairs, 0), len(pairs))
    kept = list(pairs)[len(pairs) - keep:]
    body = bytearray()
    if durations_s is None:
        for s, a in kept:
            _check_pair(s, a)
            body.append(s | (a << 5))
        kind = IMITATION
    else:
        for (s, a), d in zip(kept, list(durations_s)[len(pairs) - keep:], strict=True):
            _check_pair(s, a)
            body.append(s | (a << 5))
            body.append(min(255, max(0, round(d / DURATION_UNIT_S))))
        kind = IMITATION_TIMED
    return (_header(kind, sender) + _IMITATION.pack(reward, min(ticks, 0xFFFFFFFF), len(kept))
            + bytes(body))


def decode(payload: bytes) -> Message:
    if len(payload) == _BEHAVIOUR_MSG.size and payload[2] == BEHAVIOUR:
        # The common message (every robot, every few ticks) in one unpack; same checks.
        magic, version, _, sender, state, action, decision = _BEHAVIOUR_MSG.unpack(payload)
        if magic == MAGIC and version == VERSION and state <= MAX_STATE and action <= MAX_ACTION:
            return _behaviour(sender, state, action, decision)
    if len(payload) < HEADER_SIZE:
        if payload[:1] != bytes([MAGIC]):
            raise ForeignMessage(f"{len(payload)}-byte payload without our magic")
        raise MessageError(f"{len(payload)}-byte payload is shorter than the header")
    magic, version, kind, sender = _HEADER.unpack_from(payload)
    if magic != MAGIC:
        raise ForeignMessage(f"magic 0x{magic:02X}, not 0x{MAGIC:02X}")
    if version != VERSION:
        raise ForeignMessage(f"message version {version}; this controller speaks {VERSION}")
    body = payload[HEADER_SIZE:]
    try:
        if kind == BEHAVIOUR:
            if len(body) != _BEHAVIOUR.size:
                raise MessageError(f"behaviour message body of {len(body)} bytes")
            state, action, decision = _BEHAVIOUR.unpack(body)
            _check_pair(state, action)
            return Behaviour(sender, state, action, decision)
        if kind == FEEDBACK:
            if len(body) != _FEEDBACK.size:
                raise MessageError(f"feedback message body of {len(body)} bytes")
            (target,) = _FEEDBACK.unpack(body)
            return Feedback(sender, target)
        if kind in (IMITATION, IMITATION_TIMED):
            if len(body) < _IMITATION.size:
                raise MessageError(f"imitation message body of {len(body)} bytes")
            reward, ticks, count = _IMITATION.unpack_from(body)
            packed = body[_IMITATION.size:]
            width = 1 if kind == IMITATION else 2
            if len(packed) != count * width:
                raise MessageError(f"imitation message says {count} pairs, carries "
                                   f"{len(packed)} bytes")
            if not math.isfinite(reward):
                raise MessageError("imitation reward is not finite")
            pairs = tuple((b & 0x1F, b >> 5) for b in packed[::width])
            for s, a in pairs:
                _check_pair(s, a)
            durations = (None if kind == IMITATION else
                         tuple(b * DURATION_UNIT_S for b in packed[1::2]))
            return Imitation(sender, float(reward), ticks, pairs, durations)
    except ValueError as exc:
        if isinstance(exc, MessageError):
            raise
        raise MessageError(str(exc)) from None
    raise MessageError(f"unknown message kind {kind}")
