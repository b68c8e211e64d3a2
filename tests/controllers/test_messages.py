"""Message encoding: compact, versioned, and every bad payload is a clear, catchable error."""

from __future__ import annotations

import pytest

from pshal.controllers import messages as m


def test_behaviour_round_trips_in_nine_bytes() -> None:
    payload = m.encode_behaviour(3, 21, 2, 700)
    assert len(payload) == 9
    assert m.decode(payload) == m.Behaviour(3, 21, 2, 700)


def test_feedback_carries_only_the_evaluated_robots_id() -> None:
    payload = m.encode_feedback(1, 4)
    assert len(payload) == 7
    assert m.decode(payload) == m.Feedback(1, 4)


def test_imitation_round_trips_with_one_byte_per_decision() -> None:
    pairs = [(0, 2), (31, 1), (17, 0)]
    payload = m.encode_imitation(2, 1.5, 300, pairs)
    assert len(payload) == m.IMITATION_OVERHEAD + 3
    msg = m.decode(payload)
    assert isinstance(msg, m.Imitation)
    assert msg.pairs == tuple(pairs) and msg.ticks == 300
    assert msg.reward == pytest.approx(1.5)


def test_long_imitation_keeps_the_last_pairs_and_fits_a_kibibyte() -> None:
    pairs = [(i % 32, i % 3) for i in range(5000)]
    payload = m.encode_imitation(2, 1.2, 900, pairs)
    assert len(payload) <= 1024
    msg = m.decode(payload)
    assert isinstance(msg, m.Imitation)
    assert msg.pairs[-1] == pairs[-1] and len(msg.pairs) == 1009
    short = m.decode(m.encode_imitation(2, 1.2, 900, pairs, max_pairs=10))
    assert isinstance(short, m.Imitation) and short.pairs == tuple(pairs[-10:])


@pytest.mark.parametrize("payload", [b"", b"hello", b"\x00\x01\x01\x00\x00"])
def test_foreign_payloads_are_reported_as_foreign(payload: bytes) -> None:
    with pytest.raises(m.ForeignMessage):
        m.decode(payload)


def test_other_version_is_foreign() -> None:
    payload = bytearray(m.encode_feedback(1, 2))
    payload[1] = 9
    with pytest.raises(m.ForeignMessage, match="version 9"):
        m.decode(bytes(payload))


@pytest.mark.parametrize("payload", [
    bytes([m.MAGIC, m.VERSION]),                                   # truncated header
    m.encode_behaviour(1, 2, 0, 0)[:-1],                           # truncated body
    m.encode_feedback(1, 2) + b"x",                                # trailing bytes
    bytes([m.MAGIC, m.VERSION, 77, 0, 0]),                         # unknown kind
    m.encode_imitation(1, 1.0, 10, [(1, 1), (2, 2)])[:-1],         # count disagrees
    bytes([m.MAGIC, m.VERSION, m.BEHAVIOUR, 1, 0, 40, 0, 0, 0]),   # state out of range
])
def test_malformed_payloads_raise_message_error(payload: bytes) -> None:
    with pytest.raises(m.MessageError):
        m.decode(payload)


def test_encoding_refuses_out_of_range_values() -> None:
    with pytest.raises(ValueError):
        m.encode_behaviour(1, 32, 0, 0)
    with pytest.raises(ValueError):
        m.encode_imitation(1, float("nan"), 10, [])


def test_timed_imitation_carries_durations_in_half_seconds() -> None:
    payload = m.encode_imitation(2, 1.5, 300, [(0, 2), (9, 0)], durations_s=[3.2, 200.0])
    assert len(payload) == m.IMITATION_OVERHEAD + 4
    msg = m.decode(payload)
    assert isinstance(msg, m.Imitation)
    assert msg.pairs == ((0, 2), (9, 0))
    assert msg.durations_s == (3.0, 127.5)         # rounded to 0.5 s, capped at 127.5 s


def test_timed_imitation_keeps_the_last_pairs_with_their_durations() -> None:
    pairs = [(i % 32, i % 3) for i in range(600)]
    payload = m.encode_imitation(1, 1.2, 900, pairs, max_pairs=504,
                                 durations_s=[float(i % 100) for i in range(600)])
    assert len(payload) <= 1024
    msg = m.decode(payload)
    assert isinstance(msg, m.Imitation) and msg.durations_s is not None
    assert msg.pairs[0] == pairs[96] and msg.durations_s[0] == 96.0


def test_a_decoded_behaviour_is_an_ordinary_frozen_behaviour() -> None:
    import dataclasses

    got = m.decode(m.encode_behaviour(3, 17, 2, 300))
    made = m.Behaviour(3, 17, 2, 300)
    assert type(got) is m.Behaviour and got == made and hash(got) == hash(made)
    assert dataclasses.astuple(got) == (3, 17, 2, 300)
    with pytest.raises(dataclasses.FrozenInstanceError):
        got.state = 1  # type: ignore[misc]
