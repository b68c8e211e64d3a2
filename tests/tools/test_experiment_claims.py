"""The claims of PAPER.md judged by ``pshal report``: Holm's correction, the paper's table
values beside ours, the policy composition and "stopping more pronounced with communication"."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from test_report import make_run

from pshal.tools import experiment_report
from pshal.tools import experiment_stats as st


def test_holm_multiplies_the_ith_smallest_p_by_m_minus_i_and_keeps_the_order() -> None:
    adjusted = st.holm([0.01, 0.04, 0.03, 0.005])
    assert adjusted == pytest.approx([0.03, 0.06, 0.06, 0.02])
    assert st.holm([0.5, 0.6]) == pytest.approx([1.0, 1.0])          # capped at 1
    nan_kept = st.holm([math.nan, 0.02])
    assert math.isnan(nan_kept[0]) and nan_kept[1] == pytest.approx(0.02)   # m counts 1


def test_a_claim_significant_alone_may_not_survive_holm() -> None:
    found = [{"test": {"p": p}, "level": 0.05, "expect": True, "reproduced": p < 0.05}
             for p in (0.04, 0.001, 0.03)]
    judged = experiment_report.with_holm(found)
    assert [c["reproduced"] for c in judged] == [True, True, True]
    assert [c["reproduced_holm"] for c in judged] == [False, True, False]


def test_a_claim_expecting_no_difference_holds_when_not_significant_after_holm() -> None:
    found = [{"test": {"p": 0.03}, "level": 0.05, "expect": False, "reproduced": False},
             {"test": {"p": 0.001}, "level": 0.05, "expect": True, "reproduced": True}]
    judged = experiment_report.with_holm(found)
    assert judged[0]["p_holm"] == pytest.approx(0.03) and judged[0]["reproduced_holm"] is False
    assert judged[1]["reproduced_holm"] is True


def test_the_papers_row_agrees_when_ours_is_close_and_not_when_far(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    close = [[int(t) for t in rng.normal(1112.5, 300, 10).clip(300)] for _ in range(5)]
    far = [[int(t) for t in rng.normal(300, 30, 10)] for _ in range(5)]
    make_run(tmp_path / "a", "none", 0, close)
    make_run(tmp_path / "b", "none", 0, far)
    rows_a = experiment_report.agreement_rows(experiment_report.load([str(tmp_path / "a")]), 10)
    rows_b = experiment_report.agreement_rows(experiment_report.load([str(tmp_path / "b")]), 10)
    first = [r for r in rows_a if r["kind"] == "traversal" and r["index"] == 0]
    assert first[0]["agrees"] is True and first[0]["paper"] == 1112.5
    assert next(r for r in rows_b if r["kind"] == "traversal")["agrees"] is False
    ratio = next(r for r in rows_b if r["kind"].startswith("T_g"))
    # five robots of 300-tick traversals: arrivals every 60 ticks, T_i / 5 = 60
    assert ratio["ours"] == pytest.approx(1.0, abs=0.25)


def policy_tables(direct: float, wall: float, tables: int, rng: np.random.Generator
                  ) -> np.ndarray:
    """Q-tables whose best action is direct in a share ``direct`` of the states, wall in
    ``wall``, stop otherwise (a little noise per table, so tests have spread)."""
    q = np.zeros((tables, 32, 3))
    for t in range(tables):
        n_direct = round(32 * direct) + int(rng.integers(-1, 2))
        n_wall = round(32 * wall) + int(rng.integers(-1, 2))
        for s in range(32):
            best = 2 if s < n_direct else 1 if s < n_direct + n_wall else 0
            q[t, s, best] = 1.0
    return q


def test_policies_dominated_by_direct_with_wall_following_are_reproduced(tmp_path: Path
                                                                        ) -> None:
    rng = np.random.default_rng(0)
    for k in range(3):
        make_run(tmp_path, "none", k, [[500] * 20] * 5, q=policy_tables(0.6, 0.3, 5, rng))
    claims = {c["claim"]: c for c in experiment_report.claims(
        experiment_report.load([str(tmp_path)]), 10)}
    assert claims["none: direct approach dominates: above wall-following"]["reproduced"]
    assert claims["none: direct approach dominates: above stop"]["reproduced"]
    share = claims["none: a significant share of wall-following (above 10 % of visited "
                   "states)"]
    assert share["reproduced"] and share["mean_a"] == pytest.approx(0.3, abs=0.05)


def test_a_uniform_policy_does_not_reproduce_direct_dominance(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    for k in range(3):
        make_run(tmp_path, "none", k, [[500] * 20] * 5, q=policy_tables(0.34, 0.33, 5, rng))
    claims = {c["claim"]: c for c in experiment_report.claims(
        experiment_report.load([str(tmp_path)]), 10)}
    assert claims["none: direct approach dominates: above wall-following"]["reproduced"] \
        is False


def test_stopping_more_pronounced_with_communication(tmp_path: Path) -> None:
    visible = st.STATE_SETS["robot visible"]
    for k in range(3):
        calm = np.zeros((5, 32, 3))
        calm[:, :, 2] = 1.0
        stopping = calm.copy()
        for r in range(5):
            stopping[r, visible[: 10 + r], 0] = 2.0      # stop is best in many robot states
        make_run(tmp_path, "none", k, [[500] * 20] * 5, q=calm)
        make_run(tmp_path, "ebe", k, [[500] * 20] * 5, q=stopping)
    claims = {c["claim"]: c for c in experiment_report.claims(
        experiment_report.load([str(tmp_path)]), 10)}
    c = claims["ebe: stopping more pronounced than none (stop-rate over the states with a "
               "robot visible)"]
    assert c["reproduced"] is True and c["mean_b"] == 0.0


BEACONS = [{"name": "source", "id": 1, "x": -3.4, "y": 0.0},
           {"name": "sink", "id": 2, "x": 3.4, "y": 0.0}]


@pytest.mark.parametrize("row, lane", [(5, "wall lanes"), (30, "centre line"),
                                       (15, "elsewhere")])
def test_lane_shares_say_where_the_robots_drove_away_from_the_beacons(
        tmp_path: Path, row: int, lane: str) -> None:
    from pshal.tools.experiment_store import save_array

    d = make_run(tmp_path, "none", 0, [[500] * 3],
                 controller_options={"beacons": BEACONS, "wall_distance_m": 0.55})
    occ = np.zeros((60, 80), dtype=np.int64)
    occ[row, 20:60] = 10            # y = row·0.1 + 0.05 − 3: −2.45 (the lane), 0.05, −1.45
    occ[30, 2:5] = 1000             # at the source's arrival zone: not counted
    save_array(d / "occupancy.npy", occ)
    (run,) = experiment_report.load([str(tmp_path)])["none"]
    shares = st.lane_shares(run)
    assert shares is not None and shares[lane] == pytest.approx(1.0)
    assert sum(shares.values()) == pytest.approx(1.0)


def test_markdown_report_has_every_claim_with_the_papers_number(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from pshal.tools.cli import main

    rng = np.random.default_rng(5)
    for k in range(2):
        for cond in ("none", "imitation"):
            make_run(tmp_path, cond, k, [[int(t) for t in rng.integers(400, 1200, 30)]
                                         for _ in range(5)])
    assert main(["report", str(tmp_path), "--markdown"]) == 0
    out = capsys.readouterr().out
    claim_rows = [line for line in out.splitlines() if line.startswith("| none:")
                  or line.startswith("| imitation:")]
    result = experiment_report.analyse(experiment_report.load([str(tmp_path)]), 10)
    assert len(claim_rows) == len(result["claims"])
    faster = next(r for r in claim_rows if "faster than none at traversal 25" in r)
    assert "609.9 vs 843.9, significant at 95 %" in faster
    assert "### Table 1 — no communication" in out and "### Table 3 — imitation" in out
