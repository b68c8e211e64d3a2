"""The recorder's hand-over to its writer process: batches, and frames sent beside them."""

from __future__ import annotations

import marshal
from fractions import Fraction

import pytest

from pshal.hal.errors import LogError
from pshal.hal.logwriter import OP_FRAME, OP_TICK, decode_batch, encode_batch, frames_follow


def test_a_batch_round_trips_and_tells_whether_its_frames_follow() -> None:
    ops = [(OP_TICK, 0.1), (OP_FRAME, 100_000_000, 12)]
    with_frames, without = encode_batch(ops, True), encode_batch(ops)
    assert frames_follow(with_frames) and not frames_follow(without)
    assert decode_batch(with_frames) == ops == decode_batch(without)


def test_a_batch_marshal_cannot_take_is_pickled_and_round_trips() -> None:
    ops = [(OP_TICK, Fraction(1, 10))]
    data = encode_batch(ops, True)
    assert data[:1] == b"P" and frames_follow(data)
    assert decode_batch(data) == ops


def test_an_unknown_batch_encoding_is_a_log_error() -> None:
    with pytest.raises(LogError, match="unknown batch encoding"):
        decode_batch(b"x" + marshal.dumps([]))
