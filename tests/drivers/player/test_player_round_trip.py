"""The round trip (issue 18): ``transport`` through ``driver: player`` against ``pshal serve``
of the default world reaches the in-process run's traversal count, within 10 %, for the same
simulated duration and seed. Slow (about a minute); ``benchmarks/bench_player_round_trip.py``
prints the same comparison for longer runs."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parents[3] / "benchmarks"))
import bench_player_round_trip as round_trip


@pytest.mark.slow
def test_transport_over_player_in_lockstep_matches_the_in_process_run() -> None:
    local, remote = round_trip.round_trip(600.0, seed=0)
    assert local >= 15                       # enough traversals for 10 % to mean something
    assert abs(remote - local) <= 0.1 * local, (local, remote)
