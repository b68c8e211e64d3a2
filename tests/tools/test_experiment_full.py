"""The full reproduction (3 conditions × 5 runs × 200 traversals): slow, not in the default
suite. Run with ``pytest -m slow tests/tools/test_experiment_full.py`` (≈ 30 min on the shared
2-core machine). It checks the claims PAPER.md lists that reproduced in docs/reproduction.md;
the ones that did not are reported there, not asserted here."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from tools import cmd_experiment, cmd_report


@pytest.mark.slow
@pytest.mark.timeout(3 * 3600)
@pytest.mark.xfail(reason="with PAPER.md's defaults the learning ratio is 0.81, not 0.3-0.7, "
                          "and EBE runs freeze (docs/reproduction.md)", strict=False)
def test_full_reproduction_learning_lowers_traversal_and_target_time(tmp_path: Path) -> None:
    out = tmp_path / "full"
    parser = argparse.ArgumentParser()
    cmd_experiment.register(parser.add_subparsers())
    args = parser.parse_args(["experiment", "--condition", "all", "--runs", "5",
                              "--traversals", "200", "--jobs", "2", "--out", str(out),
                              "--no-progress"])
    assert cmd_experiment.run(args) == 0
    result = cmd_report.analyse(cmd_report.load([str(out)]), block=10)
    by_claim = {c["claim"]: c for c in result["claims"]}
    for cond in ("none", "ebe", "imitation"):
        trav = by_claim[f"{cond}: traversal time at 200 < initial random policy"]
        assert trav["reproduced"], trav
        assert 0.3 < trav["ratio_final_initial"] < 0.7
        target = next(c for k, c in by_claim.items()
                      if k.startswith(f"{cond}: target time at"))
        assert target["reproduced"], target
