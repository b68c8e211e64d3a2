"""Generated benchmark worlds: the paper's density at any robot count."""

from __future__ import annotations

import pytest

from pshal.sim_backend.bench import generated_world
from pshal.sim_backend.world import SimBackend
from pshal.sim_backend.worldfile import parse_world


@pytest.mark.parametrize("n", [1, 5, 50, 500])
def test_generated_world_is_valid_with_n_robots(n: int) -> None:
    spec = parse_world(generated_world(n, seed=0))
    assert len(spec.robots) == n
    assert {b.name for b in spec.beacons} == {"source", "sink"}


def test_500_robots_get_an_80_by_60_m_arena() -> None:
    assert parse_world(generated_world(500)).arena_size == pytest.approx((80.0, 60.0))


def test_small_worlds_are_never_smaller_than_the_papers_arena() -> None:
    length, width = parse_world(generated_world(2)).arena_size
    assert length >= 8.0 and width >= 6.0


def test_generated_world_depends_only_on_its_seed() -> None:
    assert generated_world(20, seed=1).value == generated_world(20, seed=1).value
    assert generated_world(20, seed=1).value != generated_world(20, seed=2).value


def test_generated_world_runs() -> None:
    backend = SimBackend.from_config(generated_world(50, seed=0), seed=0)
    backend.step()
    assert backend.truth_poses().shape == (50, 3)
    assert all(r.laser().latest() is not None for r in backend.robots)


def test_zero_robots_is_refused() -> None:
    with pytest.raises(ValueError, match="at least 1"):
        generated_world(0)
