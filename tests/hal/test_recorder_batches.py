"""The recorder's hand-over to its writer process: batches, and frames sent beside them."""

from __future__ import annotations

import marshal
import struct
from fractions import Fraction

import numpy as np
import pytest

from pshal.hal import logschema as ls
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


def _frame(truth: object, fiducials: object) -> tuple[object, ...]:
    ranges = np.array([[1.0, 2.0], [3.0, 4.0]], "<f4").tobytes()
    return (3, 0.5, truth, [(0.0, 0.0, 0.0), (1.0, 1.0, 1.0)],
            [(0.1, 0.0, 0.2), (0.0, 0.0, 0.0)], [False, True], ranges, bytes(4), 2, 7,
            None, fiducials)


def test_compact_frames_give_the_same_payloads_as_plain_ones() -> None:
    layout = {"count": 2, "laser": [(-1.0, 1.0, 2.0, 8.0)] * 2, "blobfinder": None}
    truth = [(1.0, 2.0, 0.25), (-3.5, 4.0, -1.0)]
    pose, zero = (1.0, 2.0, 0.0, 0.0, 0.0, 0.5), (0.0,) * 6
    plain = _frame(truth, [[(4, pose, zero)], []])
    compact = _frame(struct.pack("<6d", *truth[0], *truth[1]), [[(4, *pose, *zero)], []])
    assert ls.frame_payloads(layout, compact) == ls.frame_payloads(layout, plain)


def _packed_layout() -> dict[str, object]:
    return {"count": 2, "laser": [(-1.0, 1.0, 2.0, 8.0)] * 2, "blobfinder": [(80, 60)] * 2,
            "version": ls.FRAME_VERSION, "fiducial_upose": (0.0, 0.0, 0.0, 0.0, 0.0, 0.5)}


def _packed_frame() -> bytes:
    ranges = np.array([[1.0, 2.0], [3.0, 4.0]], "<f4")
    motion = np.array([0.0, 0.5, -1.0, 1.0, 1.5, 2.0,      # odometry
                       0.1, 0.0, 0.2, 0.0, -0.0, 0.0,     # velocity
                       0.0, 1.0])                         # stall
    truth = np.array([[0.25, 0.5, 1.0], [2.0, -1.0, 0.0]])
    blobs = np.array([[1, 3, 0xFF0000, 12, 40, 30, 38, 42, 28, 32]], np.int64)
    items = np.array([[0, 7], [0, -1], [1, 2]], np.int64)
    xy = np.array([[1.0, 0.5], [2.0, -0.25], [3.0, 0.0]])
    return b"".join((ls.PACKED_HEAD.pack(3, 0.5, 7, 2, 2, 1, 3), motion.tobytes(),
                     truth.tobytes(), ranges.tobytes(), bytes(8), blobs.tobytes(),
                     np.array([1.25]).tobytes(), items.tobytes(), xy.tobytes()))


def test_a_packed_frame_gives_the_payloads_of_the_same_plain_frame() -> None:
    layout = _packed_layout()
    plain_layout = {k: layout[k] for k in ("count", "laser", "blobfinder")}
    zero = (0.0, 0.0, 0.0, 0.0, 0.0, 0.5)
    plain = (3, 0.5, [(0.25, 0.5, 1.0), (2.0, -1.0, 0.0)], [(0.0, 0.5, -1.0), (1.0, 1.5, 2.0)],
             [(0.1, 0.0, 0.2), (0.0, -0.0, 0.0)], [False, True],
             np.array([[1.0, 2.0], [3.0, 4.0]], "<f4").tobytes(), bytes(4), 2, 7,
             [[], [(3, 0xFF0000, 12, 40, 30, 38, 42, 28, 32, 1.25)]],
             [[(7, (1.0, 0.5, 0.0, 0.0, 0.0, 0.0), zero), (-1, (2.0, -0.25, 0.0, 0.0, 0.0, 0.0),
               zero)], [(2, (3.0, 0.0, 0.0, 0.0, 0.0, 0.0), zero)]])
    assert ls.frame_payloads(layout, _packed_frame()) == ls.frame_payloads(plain_layout, plain)


def test_an_unknown_frame_layout_version_is_a_log_error() -> None:
    with pytest.raises(LogError, match="layout version 9"):
        ls.frame_payloads({**_packed_layout(), "version": 9}, _packed_frame())


@pytest.mark.parametrize("cut", [1, 8, 20])
def test_a_packed_frame_cut_short_is_a_log_error_naming_its_size(cut: int) -> None:
    frame = _packed_frame()
    with pytest.raises(LogError, match=f"{len(frame) - cut} bytes"):
        ls.frame_payloads(_packed_layout(), frame[:-cut])


def test_a_packed_frame_shorter_than_its_head_is_a_log_error() -> None:
    with pytest.raises(LogError, match="shorter than its head"):
        ls.frame_payloads(_packed_layout(), b"\0" * 12)
