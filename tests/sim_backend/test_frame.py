"""The simulator's packed recording frame: decoded by the codec its layout names, refused
with a one-line error when its size or version is not what its head says."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from pshal.hal.errors import LogError
from pshal.hal.frames import Frame, frame_codec
from pshal.sim_backend.frame import CODEC, PACKED_HEAD, block_offsets, packed_offsets

UPOSE = (0.0, 0.0, 0.0, 0.0, 0.0, 0.5)


def _layout() -> dict[str, object]:
    return {"count": 2, "codec": "sim", "laser": [(-1.0, 1.0, 2.0, 8.0)] * 2,
            "blobfinder": [(80, 60)] * 2, "version": 3, "fiducial_upose": UPOSE}


def _packed() -> bytes:
    """Two robots, two beams, one blob, three fiducial items, written from the layout's
    facts (a 40-byte head "=qdqiiii", then 8-byte aligned blocks), not by the codec."""
    ranges = np.array([[1.0, 2.0], [3.0, 4.0]], "<f4")
    motion = np.array([0.0, 0.5, -1.0, 1.0, 1.5, 2.0,      # odometry
                       0.1, 0.0, 0.2, 0.0, -0.0, 0.0,     # velocity
                       0.0, 1.0])                         # stall
    truth = np.array([[0.25, 0.5, 1.0], [2.0, -1.0, 0.0]])
    blobs = np.array([[1, 3, 0xFF0000, 12, 40, 30, 38, 42, 28, 32]], np.int64)
    items = np.array([[0, 7], [0, -1], [1, 2]], np.int64)
    xy = np.array([[1.0, 0.5], [2.0, -0.25], [3.0, 0.0]])
    return b"".join((struct.pack("=qdqiiii", 3, 0.5, 7, 2, 2, 1, 3), motion.tobytes(),
                     truth.tobytes(), ranges.tobytes(), bytes([1, 0, 0, 2]) + bytes(4),
                     blobs.tobytes(), np.array([1.25]).tobytes(), items.tobytes(),
                     xy.tobytes()))


def test_the_layouts_codec_is_found_by_its_name() -> None:
    assert frame_codec("sim") is CODEC
    assert frame_codec("pshal.sim_backend.frame:CODEC") is CODEC


def test_an_unknown_codec_is_a_log_error_naming_the_known_ones() -> None:
    with pytest.raises(LogError, match="unknown recording frame codec 'nope'; known: sim"):
        frame_codec("nope")


def test_a_packed_frame_decodes_to_every_robots_samples() -> None:
    frame = CODEC.decode(_layout(), _packed())
    pose = (1.0, 0.5, 0.0, 0.0, 0.0, 0.0)
    assert frame == Frame(
        3, 0.5, [(0.25, 0.5, 1.0), (2.0, -1.0, 0.0)], [(0.0, 0.5, -1.0), (1.0, 1.5, 2.0)],
        [(0.1, 0.0, 0.2), (0.0, -0.0, 0.0)], [False, True],
        frame.ranges, frame.intensity, 2, 7,
        [[], [(3, 0xFF0000, 12, 40, 30, 38, 42, 28, 32, 1.25)]],
        [[(7, pose, UPOSE), (-1, (2.0, -0.25, 0.0, 0.0, 0.0, 0.0), UPOSE)],
         [(2, (3.0, 0.0, 0.0, 0.0, 0.0, 0.0), UPOSE)]])
    assert bytes(frame.ranges or b"") == np.array([1.0, 2.0, 3.0, 4.0], "<f4").tobytes()
    assert bytes(frame.intensity or b"") == bytes([1, 0, 0, 2])


def test_the_offsets_table_is_the_head_then_eight_byte_aligned_blocks() -> None:
    at = packed_offsets(2, 3, 1, 1)
    assert at.motion == PACKED_HEAD.size == 40
    assert tuple(at) == block_offsets(2, 3, 1, 1)
    assert (at.truth, at.ranges, at.intensity, at.blob_rows) == (152, 200, 224, 232)
    assert all(offset % 8 == 0 for offset in at)


def test_an_unknown_frame_layout_version_is_a_log_error() -> None:
    with pytest.raises(LogError, match="layout version 9"):
        CODEC.decode({**_layout(), "version": 9}, _packed())


@pytest.mark.parametrize("cut", [1, 8, 20])
def test_a_packed_frame_cut_short_is_a_log_error_naming_its_size(cut: int) -> None:
    frame = _packed()
    with pytest.raises(LogError, match=f"{len(frame) - cut} bytes"):
        CODEC.decode(_layout(), frame[:-cut])


def test_a_packed_frame_shorter_than_its_head_is_a_log_error() -> None:
    with pytest.raises(LogError, match="shorter than its head"):
        CODEC.decode(_layout(), b"\0" * 12)
