"""The recorder's hand-over to its writer process: batches, frames sent beside them, and the
frame records."""

from __future__ import annotations

import marshal
from dataclasses import astuple
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from hal import logschema as ls
from hal.errors import LogError
from hal.interfaces import Blob
from hal.logwriter import (
    OP_FRAME,
    OP_TICK,
    FrameEncoder,
    FrameSink,
    decode_batch,
    encode_batch,
    frames_follow,
    record_values,
)
from hal.recorder import Recorder, Views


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


def _frame(blobs: list[tuple[Blob, ...]], stall: list[object] | None = None,
           odometry: list[tuple[object, ...]] | None = None) -> tuple[object, ...]:
    ranges = np.array([[1.0, 2.0], [3.0, 4.0]], "<f4")
    return (3, 0.5, np.array([(1.0, 2.0, 0.25), (-3.5, 4.0, -1.0)]),
            odometry or [(0.0, 0.0, 0.0), (1.0, 1.0, 1.0)],
            [(0.1, 0.0, 0.2), (0.0, 0.0, 0.0)], stall or [False, True], ranges,
            np.zeros((2, 2), np.uint8), 7, blobs, [(), ()])


def _blob(area: int) -> Blob:
    return Blob(1, 0x00FF00, area, 3, 4, 1, 5, 2, 6, 1.25)


def test_a_frame_record_carries_the_rows_only_of_robots_whose_blob_tuple_changed() -> None:
    encoder = FrameEncoder(2)
    kept = (_blob(9),)
    first, _ = record_values(b"".join(encoder.encode(_frame([kept, (_blob(7),)]))[0]))
    again, _ = record_values(b"".join(encoder.encode(_frame([kept, (_blob(7),)]))[0]))
    assert first[10] == ([0, 1], [(astuple(kept[0]),), (astuple(_blob(7)),)])
    assert again[10] == ([1], [(astuple(_blob(7)),)])    # equal but a new tuple: sent again


def test_a_frame_record_with_values_marshal_cannot_take_is_pickled() -> None:
    odometry = [(Fraction(1, 2), 0.0, 0.0), (1.0, 1.0, 1.0)]
    record = b"".join(FrameEncoder(2).encode(_frame([(), ()], odometry=odometry))[0])
    assert record[:1] == b"p"
    assert record_values(record)[0][4] == odometry


def test_a_numpy_scalar_in_a_frame_fails_the_writer_instead_of_logging_its_bytes(
        tmp_path: Path) -> None:
    rec = Recorder(tmp_path / "log.mcap", {}, writer="inline", foxglove=False)
    rec.direct()
    topic, address = ls.sample_topic("r0", "position2d:0"), "position2d:0"
    devices = {1: (topic, ls.SAMPLE_SCHEMAS["position2d"], {}, Views(rec, "r0", {}),
                   "position2d", address)}
    sink = FrameSink(rec, {"count": 2}, [{"position2d": 1}, {}], devices)
    record = b"".join(FrameEncoder(2).encode(_frame([(), ()], [np.bool_(False), True]))[0])
    try:
        with pytest.raises(LogError, match="numpy scalar"):
            sink.write_record(record, None)
    finally:
        rec.close()
