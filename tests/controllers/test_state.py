"""The 5-bit input state from synthetic fiducial and blobfinder samples."""

from __future__ import annotations

import numpy as np
import pytest
from controller_fakes import blob

from pshal.controllers import state
from pshal.hal.interfaces.blobfinder import BlobfinderData
from pshal.hal.interfaces.fiducial import FiducialData, FiducialItem

RED, GREEN, YELLOW = 0xFF0000, 0x00FF00, 0xFFFF00


def blobs(*items: object) -> BlobfinderData:
    return BlobfinderData(0.0, 80, 60, tuple(items))  # type: ignore[arg-type]


def test_bits_are_the_papers_inputs_least_significant_first() -> None:
    assert state.encode(True, False, 0) == 1
    assert state.encode(False, True, 0) == 2
    assert state.encode(False, False, state.RED) == 4
    assert state.encode(False, False, state.GREEN) == 8
    assert state.encode(False, False, state.YELLOW) == 16
    assert state.encode(True, True, state.RED | state.YELLOW) == 1 + 2 + 4 + 16


def test_describe_names_the_bits() -> None:
    assert state.describe(17) == "target+yellow"
    assert state.describe(0) == "-"


def test_target_visible_only_for_the_current_targets_id() -> None:
    seen = FiducialData(0.0, (FiducialItem.from_polar(2, 3.0, 0.1),))
    assert state.target_visible(seen, 2)
    assert not state.target_visible(seen, 1)
    unidentified = FiducialData(0.0, (FiducialItem.from_polar(-1, 6.0, 0.0),))
    assert not state.target_visible(unidentified, 2)
    assert not state.target_visible(None, 2)


def test_no_blobs_means_no_robot_visible() -> None:
    assert state.robot_bits(blobs()) == 0
    assert state.robot_bits(None) == 0


def test_closest_robot_by_range_counts_its_markings_only() -> None:
    # Near robot (1 m): red side beside its yellow rear; far robot (3 m): green side.
    sample = blobs(blob(RED, 10, 19, 20, 1.0), blob(YELLOW, 20, 25, 20, 1.2),
                   blob(GREEN, 50, 53, 8, 3.0))
    assert state.robot_bits(sample) == state.RED | state.YELLOW


def test_closest_robot_by_height_when_the_tracker_gives_no_range() -> None:
    # ACTS reports no range: the tallest blobs are the closest robot's.
    sample = blobs(blob(GREEN, 40, 49, 24), blob(YELLOW, 50, 55, 22), blob(RED, 5, 8, 6))
    assert state.robot_bits(sample) == state.GREEN | state.YELLOW


def test_a_far_blob_of_similar_height_but_not_adjacent_is_another_robot() -> None:
    sample = blobs(blob(RED, 10, 19, 20), blob(GREEN, 60, 65, 19))
    assert state.robot_bits(sample) == state.RED


def test_tiny_blobs_and_other_colours_are_ignored() -> None:
    sample = blobs(blob(0x0000FF, 10, 30, 30, 1.0), blob(YELLOW, 40, 40, 2, 0.8))
    assert state.robot_bits(sample, min_area=4) == 0


def test_random_bit_alternates_with_periods_in_bounds() -> None:
    bit = state.RandomBit(np.random.default_rng(5), (1.0, 30.0), (1.0, 30.0))
    values = [bit.update(t * 0.1) for t in range(200_00)]
    switches = [i for i in range(1, len(values)) if values[i] != values[i - 1]]
    periods = np.diff(switches) * 0.1
    assert len(switches) > 50
    assert periods.min() >= 1.0 - 0.1 and periods.max() <= 30.0 + 0.1
    assert values[0] is False
    # on for about half the time (both periods U(1, 30))
    assert np.mean(values) == pytest.approx(0.5, abs=0.1)


def test_random_bit_is_reproducible_for_a_seed() -> None:
    a = state.RandomBit(np.random.default_rng(9))
    b = state.RandomBit(np.random.default_rng(9))
    assert [a.update(t) for t in range(300)] == [b.update(t) for t in range(300)]


def test_one_marking_without_a_range_means_closest_by_height_for_all() -> None:
    # By range the green robot (1 m) would be closest; with the red blob's range missing,
    # the tallest blobs decide: the red robot's.
    sample = blobs(blob(GREEN, 60, 65, 10, 1.0), blob(RED, 10, 19, 20, 0.0),
                   blob(YELLOW, 20, 25, 19, 2.0))
    assert state.robot_bits(sample) == state.RED | state.YELLOW
    nan_range = blobs(blob(GREEN, 60, 65, 10, 1.0), blob(RED, 10, 19, 20, float("nan")))
    assert state.robot_bits(nan_range) == state.RED
