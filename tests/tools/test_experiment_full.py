"""The full reproduction (3 conditions × 5 runs × 200 traversals): slow, not in the default
suite. Run with ``pytest -m slow tests/tools/test_experiment_full.py`` (about 7 minutes on the
2-core development machine when it is otherwise idle).

One experiment is run for the whole module. The tests check what docs/reproduction.md says of
it: that it fits the issue's time budget, and which of PAPER.md's claims reproduce with the
defaults. The claims that do not reproduce are strict xfails, so that a change that makes one
reproduce shows up as a failure to be looked at (and the docs updated), not silently."""

from __future__ import annotations

import argparse
import time
from typing import Any

import pytest

from pshal.tools import cmd_experiment, experiment_report

pytestmark = [pytest.mark.slow, pytest.mark.timeout(3 * 3600)]

BUDGET_S = 600.0       # the issue: the whole reproduction in ≤ 10 minutes on this machine


@pytest.fixture(scope="module")
def experiment(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    out = tmp_path_factory.mktemp("full") / "out"
    parser = argparse.ArgumentParser()
    cmd_experiment.register(parser.add_subparsers())
    # The first reading (docs/reproduction.md, "The first reading"): `paper` is now the default.
    args = parser.parse_args(["experiment", "--config", "state-change",
                              "--condition", "all", "--runs", "5",
                              "--traversals", "200", "--jobs", "2", "--out", str(out),
                              "--no-progress"])
    wall0 = time.perf_counter()
    status = cmd_experiment.run(args)
    wall = time.perf_counter() - wall0
    result = experiment_report.analyse(experiment_report.load([str(out)]), block=10)
    return {"status": status, "wall_s": wall, "result": result,
            "claims": {c["claim"]: c for c in result["claims"]}}


def test_the_whole_reproduction_fits_in_ten_minutes(experiment: dict[str, Any]) -> None:
    # 1: some runs stalled (EBE freezes); they are reported, not an error of the tool
    assert experiment["status"] in (0, 1)
    assert experiment["wall_s"] <= BUDGET_S, experiment["wall_s"]


def test_learning_lowers_traversal_time_without_communication(
        experiment: dict[str, Any]) -> None:
    claim = experiment["claims"]["none: traversal time at 200 < initial random policy"]
    assert claim["reproduced"], claim


@pytest.mark.parametrize("name", [
    *(f"imitation: faster than none at traversal {k}" for k in (25, 50, 75)),
    *(f"imitation: reaches traversal {k} sooner than none (log-rank)" for k in (25, 50, 75)),
])
def test_imitation_converges_faster_than_no_communication(experiment: dict[str, Any],
                                                          name: str) -> None:
    claim = experiment["claims"][name]
    assert claim["reproduced"], claim


@pytest.mark.xfail(strict=True, reason="with PAPER.md's defaults learning reaches 0.81 of the "
                   "random baseline, not the paper's 0.47 (docs/reproduction.md, point 1)")
def test_final_to_initial_ratio_is_near_the_papers(experiment: dict[str, Any]) -> None:
    claim = experiment["claims"]["none: traversal time at 200 < initial random policy"]
    assert 0.3 < claim["ratio_final_initial"] < 0.65, claim


@pytest.mark.xfail(strict=True, reason="expressed behaviour evaluation freezes groups with "
                   "PAPER.md's defaults (docs/reproduction.md, point 2)")
@pytest.mark.parametrize("k", [25, 50])
def test_ebe_robots_reach_k_traversals_sooner(experiment: dict[str, Any], k: int) -> None:
    claim = experiment["claims"][f"ebe: reaches traversal {k} sooner than none (log-rank)"]
    assert claim["reproduced"], claim


@pytest.mark.xfail(strict=True, reason="the stop-rate pattern does not appear "
                   "(docs/reproduction.md)")
def test_yellow_stop_rate_is_below_robot_visible_without_yellow(
        experiment: dict[str, Any]) -> None:
    claim = experiment["claims"]["none: stop-rate yellow < robot, no yellow"]
    assert claim["reproduced"], claim
