"""``pshal sweep``: points, a real Dask LocalCluster, resume, a killed worker, and the same
results for a point whichever way it is run."""

from __future__ import annotations

import csv
import os
import signal
import threading
import time
from pathlib import Path

import pytest
import yaml

from pshal.tools import cli, sweep
from pshal.tools.experiment_store import find_runs

pytestmark = pytest.mark.timeout(120)

# Short runs on a two-robot world: a run is a second or two of simulation.
RUN_ARGS = ("--condition", "none", "--runs", "2", "--traversals", "2", "--no-progress")


@pytest.fixture(scope="module")
def two_robots(tmp_path_factory: pytest.TempPathFactory) -> str:
    from pshal.sim_backend.worldfile import default_world_path

    data = yaml.safe_load(default_world_path().read_text())
    data["robots"] = data["robots"][:2]
    path = tmp_path_factory.mktemp("world") / "two.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


def results_of(root: Path) -> dict[str, tuple[bytes, bytes]]:
    """Every finished run under ``root``: its arrival log and Q-tables, byte for byte, by
    point values / condition / run (independent of the folder layout)."""
    out = {}
    for r in find_runs(root):
        if not r.complete:
            continue
        opts = r.config["controller_options"]
        name = f"gamma={opts['gamma']},tau={opts['tau']}/{r.condition}/{r.path.name}"
        out[name] = ((r.path / "arrivals.jsonl").read_bytes(),
                     (r.path / "qtables.npz").read_bytes())
    return out


def status(argv: list[str]) -> int | str | None:
    """The exit status of ``pshal ARGV`` (argparse's errors exit through SystemExit)."""
    try:
        return cli.main(argv)
    except SystemExit as exc:
        return exc.code


def table(path: Path) -> list[dict[str, str]]:
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def test_a_grid_is_every_combination_the_last_axis_fastest() -> None:
    points = sweep.grid_points([("gamma", [0.9, 0.95]), ("tau", [0.1, 0.3])])
    assert [dict(p.values) for p in points] == [
        {"gamma": 0.9, "tau": 0.1}, {"gamma": 0.9, "tau": 0.3},
        {"gamma": 0.95, "tau": 0.1}, {"gamma": 0.95, "tau": 0.3}]
    assert len({p.id for p in points}) == 4


def test_random_points_are_seeded_and_inside_their_ranges() -> None:
    axes = [("target_bit", ["current", "either"])]
    ranges = [("tau", (0.05, 0.5))]
    a = sweep.random_points(20, axes, ranges, seed=3)
    assert a == sweep.random_points(20, axes, ranges, seed=3)
    assert a != sweep.random_points(20, axes, ranges, seed=4)
    assert all(0.05 <= p.values["tau"] <= 0.5 for p in a)
    assert {p.values["target_bit"] for p in a} == {"current", "either"}


def test_random_points_are_distinct_and_no_more_than_the_space_holds() -> None:
    axes = [("a", [0, 1]), ("b", [0, 1, 2])]
    points = sweep.random_points(10, axes, [], seed=0)
    assert len(points) == 6 and len({p.id for p in points}) == 6


def test_a_points_name_depends_only_on_its_values() -> None:
    assert sweep.Point({"a": 1, "b": 2}).id == sweep.Point({"b": 2, "a": 1}).id
    assert sweep.Point({"a": 1}).id != sweep.Point({"a": 2}).id


@pytest.mark.parametrize("argv, words", [
    (("--grid", "gamma"), "--grid"),
    (("--grid", "gamma=0.9", "--space", "tau=0.5:0.1", "--random", "2"), "--space"),
    (("--grid", "gamma=0.9", "--space", "tau=0.1:0.5"), "--random"),
    (("--grid", "gamma=2.0"), "gamma"),
    (("--grid", "gamm=0.9"), "did you mean"),
    (("--grid", "gamma=0.9", "--workers", "0"), "--workers"),
    (("--grid", "gamma=0.9", "--scheduler", "nonsense"), "--scheduler"),
    (("--grid", "gamma=0.9", "--scheduler", "tcp://host:99999"), "--scheduler"),
])
def test_bad_sweep_arguments_are_one_line_exit_2(tmp_path: Path, argv: tuple[str, ...],
                                                 words: str,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    assert status(["sweep", *argv, "--out", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and "\n" not in err and "Traceback" not in err
    assert not (tmp_path / "s").exists()


def test_a_2x2_grid_on_a_local_cluster_of_2_workers_then_resumed(
        tmp_path: Path, two_robots: str, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "sw"
    argv = ["sweep", two_robots, "--grid", "gamma=0.9,0.95", "tau=0.1,0.3", *RUN_ARGS,
            "--workers", "2", "--out", str(out)]
    assert cli.main(argv) == 0
    rows = table(out / "results.csv")
    assert len(rows) == 8                            # 4 points × 1 condition × 2 runs
    assert {(r["gamma"], r["tau"]) for r in rows} == {
        ("0.9", "0.1"), ("0.9", "0.3"), ("0.95", "0.1"), ("0.95", "0.3")}
    assert all(r["complete"] == "True" and r["min_traversals"] == "2" for r in rows)
    assert len({r["seed"] for r in rows if r["run"] == "0"}) == 1   # run k: one seed
    claims = table(out / "claims.csv")
    assert {c["point"] for c in claims} == {r["point"] for r in rows}
    assert all(c["reproduced_holm"] in ("yes", "no", "not judged") for c in claims)
    assert (out / "sweep_claims.png").stat().st_size > 0
    before = {p: p.stat().st_mtime_ns for p in out.rglob("summary.json")}
    assert len(before) == 8
    capsys.readouterr()
    assert cli.main(argv) == 0                       # again: nothing re-run
    assert "8 finished run(s) kept, 0 to run" in capsys.readouterr().err
    assert {p: p.stat().st_mtime_ns for p in out.rglob("summary.json")} == before


def test_a_scheduler_that_does_not_answer_is_one_line_exit_2(
        tmp_path: Path, two_robots: str, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    import socket

    monkeypatch.setattr(sweep, "CONNECT_TIMEOUT_S", 1.0)

    with socket.socket() as s:          # a port nobody listens on (bound, never listening)
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        assert cli.main(["sweep", two_robots, "--grid", "gamma=0.9", *RUN_ARGS,
                         "--scheduler", f"tcp://127.0.0.1:{port}",
                         "--out", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err.strip()
    assert "--scheduler: cannot reach the Dask scheduler" in err and "\n" not in err


def test_a_sweep_with_other_settings_in_the_same_folder_is_refused(
        tmp_path: Path, two_robots: str, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "sw"
    base = ["sweep", two_robots, "--grid", "gamma=0.9", *RUN_ARGS, "--scheduler", "inline",
            "--out", str(out)]
    assert cli.main(base) == 0
    assert cli.main([*base, "--traversals", "4"]) == 2
    assert "traversals" in capsys.readouterr().err


def test_a_point_is_the_same_by_experiment_inline_sweep_and_dask(tmp_path: Path,
                                                                 two_robots: str) -> None:
    common = [two_robots, *RUN_ARGS, "--seed", "4"]
    assert cli.main(["experiment", *common, "--jobs", "2", "--set", "gamma=0.9",
                     "--set", "tau=0.3", "--out", str(tmp_path / "exp")]) == 0
    grid = ["--grid", "gamma=0.9", "tau=0.3"]
    assert cli.main(["sweep", *common, *grid, "--scheduler", "inline",
                     "--out", str(tmp_path / "inline")]) == 0
    assert cli.main(["sweep", *common, *grid, "--workers", "2",
                     "--out", str(tmp_path / "dask")]) == 0
    exp = results_of(tmp_path / "exp")
    assert len(exp) == 2
    assert results_of(tmp_path / "inline") == exp
    assert results_of(tmp_path / "dask") == exp


def test_a_worker_killed_mid_sweep_costs_only_its_run(tmp_path: Path, two_robots: str
                                                       ) -> None:
    from distributed import Client, LocalCluster

    grid = ["--grid", "gamma=0.9,0.95", "tau=0.3"]
    args = [two_robots, *RUN_ARGS[:4], "--traversals", "4", "--no-progress", "--seed", "2"]
    assert cli.main(["sweep", *args, *grid, "--scheduler", "inline",
                     "--out", str(tmp_path / "calm")]) == 0
    out = tmp_path / "killed"
    killed: list[Path] = []
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        pids = client.run(os.getpid)

        def kill_one_mid_run() -> None:
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline:
                started = [p.parent for p in out.rglob("arrivals.jsonl")
                           if p.stat().st_size > 0 and not (p.parent / "summary.json").exists()]
                if started:
                    killed.extend(started)
                    os.kill(next(iter(pids.values())), signal.SIGKILL)
                    return
                time.sleep(0.02)

        killer = threading.Thread(target=kill_one_mid_run)
        killer.start()
        assert cli.main(["sweep", *args, *grid, "--scheduler", cluster.scheduler_address,
                         "--out", str(out)]) == 0
        killer.join()
    assert killed, "no run was caught mid-way"
    assert all((k / "summary.json").exists() for k in killed)
    calm = results_of(tmp_path / "calm")
    assert len(calm) == 4
    assert results_of(out) == calm
