"""``pshal report`` on hand-made run directories with known numbers."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pshal.tools import argtypes, experiment_figures, experiment_report
from pshal.tools import experiment_stats as st
from pshal.tools.cli import main
from pshal.tools.experiment_store import ArrivalLog, atomic_write_json, save_array, save_qtables


def make_run(root: Path, condition: str, run: int, times: list[list[int]],
             q: np.ndarray | None = None, ticks: int | None = None,
             **config: object) -> Path:
    """A run directory whose robot r has traversal times ``times[r]`` (ticks); ``config``:
    more of its config.json (``traversals`` asked for, ``world``, ``controller_options``)."""
    d = root / condition / f"run_{run:02d}"
    atomic_write_json(d / "config.json", {"condition": condition, "run": run, **config})
    log = ArrivalLog(d / "arrivals.jsonl")
    events = []
    for r, ts in enumerate(times):
        tick = 0
        for k, t in enumerate(ts, start=1):
            tick += t
            events.append((tick, r, k, t))
    for tick, r, k, t in sorted(events):
        log.write({"robot": r, "index": k, "target": "sink", "ticks": t, "tick": tick,
                   "reward": 1 + 250 / t})
    log.close()
    robots = len(times)
    if q is None:
        q = np.zeros((robots, 32, 3))
    save_qtables(d / "qtables.npz", q, np.ones((robots, 32, 3), dtype=np.int64))
    save_array(d / "occupancy.npy", np.ones((60, 80), dtype=np.int64))
    summary = {"complete": True, "wall_s": 1.0, "sim_s": 10.0, "arena_size": [8.0, 6.0],
               "traversals": [len(ts) for ts in times]}
    if ticks is not None:
        summary["ticks"] = ticks
    atomic_write_json(d / "summary.json", summary)
    return d


def test_block_rows_pool_robots_and_runs(tmp_path: Path) -> None:
    make_run(tmp_path, "none", 0, [[100, 200, 300, 400], [500, 600, 700, 800]])
    make_run(tmp_path, "none", 1, [[900, 1000, 1100, 1200], [1300, 1400, 1500, 1600]])
    runs = experiment_report.load([str(tmp_path)])["none"]
    pooled, per_run = st.traversal_block(runs, 0, 2)     # row 0: traversals 1–2
    assert sorted(pooled.tolist()) == [100, 200, 500, 600, 900, 1000, 1300, 1400]
    assert per_run.tolist() == [350.0, 1150.0]
    pooled, _ = st.traversal_block(runs, 4, 2)           # row 4: traversals 3–4
    assert pooled.mean() == pytest.approx((300 + 400 + 700 + 800 + 1100 + 1200 + 1500
                                           + 1600) / 8)


def test_target_times_are_intervals_between_any_arrivals(tmp_path: Path) -> None:
    # robot 0 arrives at 100, 300; robot 1 at 150, 400 → intervals 50, 150, 100
    make_run(tmp_path, "none", 0, [[100, 200], [150, 250]])
    (run,) = experiment_report.load([str(tmp_path)])["none"]
    assert run.target_times.tolist() == [50.0, 150.0, 100.0]


def test_block_bounds_row_zero_is_the_first_block() -> None:
    assert st.block_bounds(0, 10) == (1, 10)
    assert st.block_bounds(25, 10) == (16, 25)


def test_welch_is_one_sided_in_the_stated_direction() -> None:
    rng = np.random.default_rng(0)
    low, high = rng.normal(500, 50, 40), rng.normal(1000, 50, 40)
    assert st.welch(low, high, "less").p < 1e-6
    assert st.welch(high, low, "less").p > 0.99


def test_stop_rate_counts_visited_states_whose_best_action_is_stop(tmp_path: Path) -> None:
    q = np.zeros((1, 32, 3))
    q[0, :, 2] = 1.0                     # direct best everywhere …
    yellow = st.STATE_SETS["yellow"]
    q[0, yellow[:4], 0] = 2.0            # … except 4 of the 16 yellow states: stop
    make_run(tmp_path, "none", 0, [[100, 200]], q=q)
    runs = experiment_report.load([str(tmp_path)])["none"]
    rates = st.stop_rates(runs)
    assert rates["yellow"].tolist() == [0.25]
    assert rates["robot, no yellow"].tolist() == [0.0]
    comp = st.composition(runs)
    assert comp["stop"] == pytest.approx(4 / 32) and comp["direct"] == pytest.approx(28 / 32)


def test_state_sets_follow_the_bit_definitions() -> None:
    assert len(st.STATE_SETS["yellow"]) == 16
    assert len(st.STATE_SETS["robot, no yellow"]) == 12
    assert 4 in st.STATE_SETS["red, no yellow"] and 20 not in st.STATE_SETS["red, no yellow"]


def test_report_json_contains_tables_and_claims(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    rng = np.random.default_rng(1)
    for k in range(3):
        slow_then_fast = [list(rng.integers(900, 1100, 10)) + list(rng.integers(400, 500, 10))
                          for _ in range(5)]
        make_run(tmp_path, "none", k, [[int(t) for t in ts] for ts in slow_then_fast])
    assert main(["report", str(tmp_path), "--block", "5", "--json",
                 "--plots", str(tmp_path / "figs")]) == 0
    result = json.loads(capsys.readouterr().out)
    rows = result["conditions"]["none"]["rows"]
    assert rows[0]["t_i"] == 0 and rows[0]["paper_T_i"] == pytest.approx(1112.5)
    claim = next(c for c in result["claims"] if "traversal time at 20" in c["claim"])
    assert claim["reproduced"] is True and claim["ratio_final_initial"] < 0.5
    for name in ("fig3_target_time.png", "fig3_traversal_time.png", "heatmap.png"):
        assert (tmp_path / "figs" / name).stat().st_size > 1000


def one_error_line(err: str) -> str:
    """The one line a refused command prints (and nothing else: no traceback)."""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err and lines[0].count("error:") == 1
    return lines[0]


def test_report_without_runs_is_a_one_line_error(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["report", str(tmp_path)]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert line.startswith("pshal report: error: no results of pshal experiment under")


def test_report_of_a_missing_folder_names_it(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["report", str(tmp_path / "nope")]) == 2
    assert "nope' does not exist" in one_error_line(capsys.readouterr().err)


def test_a_damaged_run_file_is_an_error_naming_it(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    d = make_run(tmp_path, "none", 0, [[100, 200]])
    (d / "summary.json").write_text("{ torn")
    assert main(["report", str(tmp_path)]) == 2
    assert "summary.json: not a run's file" in one_error_line(capsys.readouterr().err)


@pytest.mark.parametrize("bad", argtypes.bad_examples(argtypes.positive_int))
def test_a_bad_block_is_refused_naming_option_and_value(tmp_path: Path, bad: str,
                                                        capsys: pytest.CaptureFixture[str]
                                                        ) -> None:
    make_run(tmp_path, "none", 0, [[100, 200]])
    with pytest.raises(SystemExit) as exit_:
        main(["report", str(tmp_path), "--block", bad])
    assert exit_.value.code == 2
    line = one_error_line(capsys.readouterr().err)
    assert "--block" in line and repr(bad) in line


def test_plots_into_a_folder_that_cannot_be_made_is_an_error(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    make_run(tmp_path, "none", 0, [[100, 200]])
    assert main(["report", str(tmp_path), "--plots", "/proc/nope"]) == 2
    assert "--plots: cannot make the folder '/proc/nope'" in one_error_line(
        capsys.readouterr().err)


def test_plots_onto_a_file_is_an_error(tmp_path: Path,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    make_run(tmp_path, "none", 0, [[100, 200]])
    (tmp_path / "figs").write_text("not a folder")
    assert main(["report", str(tmp_path), "--plots", str(tmp_path / "figs")]) == 2
    assert "is a file, not a folder" in one_error_line(capsys.readouterr().err)


def test_plots_overwrite_earlier_figures_only_with_force(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    make_run(tmp_path / "res", "none", 0, [[100, 200, 300]] * 2)
    figs = tmp_path / "figs"
    figs.mkdir()
    (figs / "heatmap.png").write_bytes(b"an earlier figure")
    argv = ["report", str(tmp_path / "res"), "--block", "1", "--plots", str(figs)]
    assert main(argv) == 2
    assert "pass --force" in one_error_line(capsys.readouterr().err)
    assert (figs / "heatmap.png").read_bytes() == b"an earlier figure"
    assert main([*argv, "--force"]) == 0
    assert (figs / "heatmap.png").read_bytes().startswith(b"\x89PNG")


def test_report_tables_keep_whole_numbers_when_not_on_a_terminal(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # long traversals: a mean of 1 234 567.5 ticks must print whole, never as "123…"
    make_run(tmp_path, "none", 0, [[1_234_567, 1_234_568]] * 5)
    assert main(["report", str(tmp_path), "--block", "2"]) == 0
    out = capsys.readouterr().out
    assert "1234567.5" in out and "…" not in out


def test_a_claim_on_survivors_only_is_tested_but_not_judged(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)

    def times(n: int, mean: float) -> list[int]:
        return [int(t) for t in rng.normal(mean, 10.0, n)]

    for k in range(3):
        make_run(tmp_path, "none", k, [times(50, 1000), times(50, 1000)])
    # ebe: fast while it lasts, but in runs 1 and 2 one robot froze after 30 traversals,
    # so only the survivors reach traversal 50
    make_run(tmp_path, "ebe", 0, [times(50, 300), times(50, 300)])
    make_run(tmp_path, "ebe", 1, [times(30, 300), times(50, 300)])
    make_run(tmp_path, "ebe", 2, [times(30, 300), times(50, 300)])
    data = experiment_report.load([str(tmp_path)])
    by_claim = {c["claim"]: c for c in experiment_report.claims(data, block=5)}
    early = by_claim["ebe: faster than none at traversal 25"]
    assert early["significant"] and early["reproduced"] and not early["survivors_only"]
    late = by_claim["ebe: faster than none at traversal 50"]
    assert late["significant"] and late["reproduced"] is None and late["survivors_only"]
    assert "4 of 6 got there" in late["samples"]


def test_time_to_k_traversals_counts_the_robots_that_never_got_there(tmp_path: Path) -> None:
    # none: six robots make 25 traversals by tick 20 000. ebe A: all six by 10 000. ebe B: three
    # by 10 000, three froze after 5 and their runs ended at 30 000 — survivors are fast, the
    # group is not: by 20 000 half of B has not arrived 25 times and all of none has.
    for k in range(3):
        make_run(tmp_path / "none", "none", k, [[800] * 25] * 2, ticks=20_000)
    for k in range(3):
        make_run(tmp_path / "fast", "ebe", k, [[400] * 25] * 2, ticks=10_000)
        make_run(tmp_path / "frozen", "ebe", k, [[400] * 25, [400] * 5], ticks=30_000)
    base = experiment_report.load([str(tmp_path / "none")])["none"]
    fast = experiment_report.load([str(tmp_path / "fast")])["ebe"]
    frozen = experiment_report.load([str(tmp_path / "frozen")])["ebe"]
    t = st.time_to_traversals(frozen, 25)
    assert t.reached.tolist() == [10_000.0] * 3 and t.censored.tolist() == [30_000.0] * 3
    assert experiment_report._sooner_claim("ebe", fast, base, 25)["reproduced"] is True
    claim = experiment_report._sooner_claim("ebe", frozen, base, 25)
    assert claim["reproduced"] is False and claim["test"]["p"] > 0.5
    assert "3 vs 0 censored" in claim["samples"]
    # the block means of the survivors alone would have said the opposite
    survivors = st.traversal_block(frozen, 25, 5)[0]
    assert survivors.mean() < st.traversal_block(base, 25, 5)[0].mean()


# -- the figures' data ----------------------------------------------------------------------

def test_a_run_counts_in_figure_3_only_where_all_its_robots_got_there(tmp_path: Path) -> None:
    # robot 1 stopped after 10 traversals, robot 0 went on to 30: the run ends at 10
    make_run(tmp_path, "none", 0, [[100] * 30, [300] * 10])
    (run,) = experiment_report.load([str(tmp_path)])["none"]
    c = st.curve([run], "traversal", block=5, step=5)
    assert c.x.tolist() == [5.0, 10.0]
    assert c.mean.tolist() == [200.0, 200.0]          # both robots, never robot 0 alone


def test_figure_3_is_solid_where_every_run_counts_and_cut_below_two_runs(
        tmp_path: Path) -> None:
    for k, n in enumerate((30, 20, 10)):
        make_run(tmp_path, "none", k, [[100 * (k + 1)] * n] * 2)
    runs = experiment_report.load([str(tmp_path)])["none"]
    c = st.curve(runs, "traversal", block=5, step=5)
    assert c.x.tolist() == [5.0, 10.0, 15.0, 20.0]    # at 25 and 30 only one run is left
    assert c.runs.tolist() == [3, 3, 2, 2]
    assert c.every_run.tolist() == [True, True, False, False]
    assert c.mean.tolist() == [200.0, 200.0, 150.0, 150.0]
    assert np.all(np.isfinite(c.half))


def test_figure_3_stops_at_the_traversals_the_runs_were_asked_for(tmp_path: Path) -> None:
    make_run(tmp_path, "none", 0, [[100] * 20] * 2, traversals=10)
    runs = experiment_report.load([str(tmp_path)])["none"]
    assert st.requested_horizon(runs, "traversal") == 10
    assert st.requested_horizon(runs, "target") == 20      # 10 traversals × 2 robots
    c = st.curve(runs, "traversal", 5, 5, st.requested_horizon(runs, "traversal"))
    assert c.x.tolist() == [5.0, 10.0]


def test_one_run_alone_draws_its_line_without_a_band(tmp_path: Path) -> None:
    make_run(tmp_path, "none", 0, [[100] * 10] * 2)
    c = st.curve(experiment_report.load([str(tmp_path)])["none"], "traversal", 5, 5)
    assert c.x.tolist() == [5.0, 10.0] and np.all(np.isnan(c.half))


def test_the_legend_says_how_many_runs_each_part_averages(tmp_path: Path) -> None:
    for k, n in enumerate((30, 20, 10)):
        make_run(tmp_path, "ebe", k, [[100] * n] * 2)
    runs = experiment_report.load([str(tmp_path)])["ebe"]
    label = experiment_figures.legend_label("ebe", st.curve(runs, "traversal", 5, 5))
    assert label == "expressed behaviour evaluation (EBE) (3 runs; dashed: only 2 of 3)"
    whole = st.curve(runs[:1], "traversal", 5, 5)
    assert experiment_figures.legend_label("none", whole) == "no communication (1 run)"


def test_legend_names_are_plain_words_not_condition_keys() -> None:
    assert [experiment_figures.name(c) for c in ("none", "ebe", "imitation")] == [
        "no communication", "expressed behaviour evaluation (EBE)", "imitation"]


def test_the_papers_table_rows_are_the_reference_points() -> None:
    x, y = experiment_figures.paper_points("none", "traversal", block=10)
    assert x == [10.0, 25.0, 50.0, 75.0, 100.0, 150.0, 200.0]   # row 0: the first block
    assert y[0] == pytest.approx(1112.5) and y[-1] == pytest.approx(524.8)
    x, y = experiment_figures.paper_points("imitation", "target", block=10)
    assert x[0] == 50.0 and y[0] == pytest.approx(237.3)


def test_the_heat_map_outlines_the_arena_and_beacons_the_run_used(tmp_path: Path) -> None:
    beacons = [{"name": "source", "id": 1, "x": -5.0, "y": 1.0},
               {"name": "sink", "id": 2, "x": 5.0, "y": -1.0}]
    make_run(tmp_path, "none", 0, [[100]], controller_options={"beacons": beacons,
                                                               "arena_size": [12.0, 4.0]})
    arena = experiment_figures.arena_of(experiment_report.load([str(tmp_path)])["none"])
    assert arena.beacons == (experiment_figures.Beacon("source", -5.0, 1.0),
                             experiment_figures.Beacon("sink", 5.0, -1.0))
    assert arena.size == (8.0, 6.0)      # make_run's summary says the paper's arena


def test_without_recorded_beacons_the_heat_map_uses_the_world_file(tmp_path: Path) -> None:
    make_run(tmp_path, "none", 0, [[100]])       # no world named: the paper's arena
    arena = experiment_figures.arena_of(experiment_report.load([str(tmp_path)])["none"])
    assert {(b.name, b.x, b.y) for b in arena.beacons} == {("source", -3.4, 0.0),
                                                          ("sink", 3.4, 0.0)}
    assert arena.size == (8.0, 6.0)
