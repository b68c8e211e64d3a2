"""``pshal experiment`` on a tiny world (one robot, two traversals): files, determinism,
resume. The full reproduction is ``tests/tools/test_experiment_full.py`` (slow)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest
import yaml

from pshal.hal.errors import PshalError
from pshal.tools import cmd_experiment
from pshal.tools.experiment_run import RunSpec, run_one, run_seed
from pshal.tools.experiment_store import find_runs, read_arrivals


@pytest.fixture
def tiny_world(tmp_path: Path) -> str:
    from pshal.sim_backend.worldfile import default_world_path

    data = yaml.safe_load(default_world_path().read_text())
    data["robots"] = [{"name": "r0", "pose": [-2.6, 0.0, 0]}]
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


def spec(out: Path, world: str, **kw: object) -> RunSpec:
    args = dict(out_dir=str(out), condition="none", run=0, seed=run_seed(0, 0), traversals=2,
                world=world, options={"policy": "direct"})
    args.update(kw)
    return RunSpec(**args)  # type: ignore[arg-type]


def test_a_run_writes_arrivals_qtables_occupancy_and_summary(tmp_path: Path,
                                                             tiny_world: str) -> None:
    out = tmp_path / "run"
    summary = run_one(spec(out, tiny_world))
    arrivals = read_arrivals(out / "arrivals.jsonl")
    assert summary["complete"] and summary["traversals"] == [2]
    assert [a["index"] for a in arrivals] == [1, 2]
    assert all(a["ticks"] > 0 and a["reward"] == pytest.approx(1 + 250 / a["ticks"], abs=1e-5)
               for a in arrivals)
    for name in ("config.json", "qtables.npz", "occupancy.npy", "summary.json"):
        assert (out / name).exists(), name
    (run,) = find_runs(out)
    q = run.qtables()
    assert q is not None and q[0].shape == (1, 32, 3)
    occ = run.occupancy()
    assert occ is not None and occ.sum() == summary["ticks"] // 5


def test_a_run_is_the_same_for_the_same_seed(tmp_path: Path, tiny_world: str) -> None:
    a = run_one(spec(tmp_path / "a", tiny_world, options={}, traversals=1))
    b = run_one(spec(tmp_path / "b", tiny_world, options={}, traversals=1))
    assert read_arrivals(tmp_path / "a" / "arrivals.jsonl") == read_arrivals(
        tmp_path / "b" / "arrivals.jsonl")
    assert a["ticks"] == b["ticks"]


def test_run_seeds_differ_by_run_and_match_across_conditions() -> None:
    assert run_seed(0, 0) != run_seed(0, 1)
    assert run_seed(0, 1) != run_seed(1, 0)
    assert run_seed(3, 2) == run_seed(3, 2)


def test_tick_limit_ends_a_stuck_run_and_marks_it_incomplete(tmp_path: Path,
                                                             tiny_world: str) -> None:
    summary = run_one(spec(tmp_path / "r", tiny_world, options={"policy": "stop"},
                           max_ticks=50))
    assert not summary["complete"] and summary["ticks"] == 50


def parse(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers()
    cmd_experiment.register(sub)
    return parser.parse_args(["experiment", *argv])


def test_command_runs_resumes_and_refuses_to_overwrite(tmp_path: Path, tiny_world: str,
                                                       capsys: pytest.CaptureFixture[str]
                                                       ) -> None:
    out = tmp_path / "exp"
    argv = ("--runs", "1", "--traversals", "1", "--jobs", "1", "--world", tiny_world,
            "--out", str(out), "--no-progress", "--set", "policy=direct")
    assert cmd_experiment.run(parse(*argv)) == 0
    summary = out / "none" / "run_00" / "summary.json"
    first = read_arrivals(out / "none" / "run_00" / "arrivals.jsonl")
    assert json.loads(summary.read_text())["complete"]
    assert "simulated" in capsys.readouterr().out
    with pytest.raises(PshalError, match="--resume"):
        cmd_experiment.run(parse(*argv))
    # an interrupted run (no summary) is restarted, and reproduces the same arrivals
    summary.unlink()
    assert cmd_experiment.run(parse(*argv, "--resume")) == 0
    assert read_arrivals(out / "none" / "run_00" / "arrivals.jsonl") == first
    mtime = summary.stat().st_mtime_ns
    assert cmd_experiment.run(parse(*argv, "--resume")) == 0   # complete: kept as is
    assert summary.stat().st_mtime_ns == mtime


def test_bad_controller_options_fail_before_any_run(tmp_path: Path) -> None:
    from pshal.hal.errors import ConfigError

    with pytest.raises(ConfigError, match="alpah"):
        cmd_experiment.run(parse("--out", str(tmp_path / "x"), "--set", "alpah=0.2"))
    assert not (tmp_path / "x").exists()


def test_a_robot_that_never_arrives_stalls_the_run(tmp_path: Path, tiny_world: str) -> None:
    summary = run_one(spec(tmp_path / "r", tiny_world, options={"policy": "stop"},
                           max_ticks=1000, stall_ticks=40))
    assert not summary["complete"] and summary["ended"] == "stalled"
    assert summary["ticks"] == 40
    assert summary["stalled"] == {"robot": 0, "since_tick": 0, "at_tick": 40}


def test_the_stall_clock_restarts_at_every_arrival(tmp_path: Path, tiny_world: str) -> None:
    # three direct traversals take far longer than the stall limit in all, but each one less
    summary = run_one(spec(tmp_path / "r", tiny_world, traversals=3, stall_ticks=600))
    assert summary["complete"] and summary["ended"] == "traversals"
    assert summary["stalled"] is None and summary["ticks"] > 600


def test_a_run_without_a_stall_limit_goes_to_the_tick_limit(tmp_path: Path,
                                                            tiny_world: str) -> None:
    summary = run_one(spec(tmp_path / "r", tiny_world, options={"policy": "stop"},
                           max_ticks=60, stall_ticks=0))
    assert summary["ended"] == "tick limit" and summary["ticks"] == 60


def test_record_one_run_of_the_experiment_then_replay_it_bit_for_bit(
        tmp_path: Path, tiny_world: str, capsys: pytest.CaptureFixture[str]) -> None:
    from mcap.reader import make_reader

    from pshal.tools.cli import main

    log = tmp_path / "none1.mcap"
    out = tmp_path / "exp"
    assert main(["experiment", "--runs", "2", "--traversals", "1", "--jobs", "1", "--world",
                 tiny_world, "--out", str(out), "--no-progress", "--record", str(log),
                 "--record-run", "none/1", "--set", "policy=direct"]) == 0
    assert f"recorded none/1 to {log}" in " ".join(capsys.readouterr().out.split())
    with log.open("rb") as f:
        reader = make_reader(f)
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        topics = {c.topic for c in reader.get_summary().channels.values()}
    run = meta["pshal.run"]
    assert json.loads(run["seed"]) == run_seed(0, 1)
    assert run["condition"] == "none" and json.loads(run["run"]) == 1
    assert any(t.endswith("/decisions") for t in topics)
    assert main(["replay", str(log), "--controller", "transport"]) == 0
    assert "match the log bit for bit" in " ".join(capsys.readouterr().out.split())
    assert not list((out / "none" / "run_00").glob("*.mcap"))


@pytest.mark.parametrize(("argv", "named"), [
    (("--record-run", "none/0"), "--record-run"),
    (("--record", "x.mcap", "--record-run", "ebe/0"), "--record-run"),
    (("--record", "x.mcap", "--record-run", "none/7"), "--record-run"),
    (("--record", "x.txt"), "--record"),
])
def test_bad_record_or_stall_options_are_named(tmp_path: Path, argv: tuple[str, ...],
                                               named: str) -> None:
    from pshal.hal.errors import ConfigError

    with pytest.raises(ConfigError, match=named):
        cmd_experiment.run(parse("--out", str(tmp_path / "x"), "--runs", "2", *argv))
    assert not (tmp_path / "x").exists()


def test_workers_stop_when_the_experiment_process_is_killed(tmp_path: Path,
                                                            tiny_world: str) -> None:
    import contextlib
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "exp"
    proc = subprocess.Popen(
        [sys.executable, "-m", "pshal", "experiment", "--runs", "1", "--traversals", "500",
         "--jobs", "1", "--world", tiny_world, "--out", str(out), "--no-progress"],
        start_new_session=True, stderr=subprocess.DEVNULL)
    arrivals = out / "none" / "run_00" / "arrivals.jsonl"
    try:
        deadline = time.monotonic() + 60
        while not (arrivals.exists() and arrivals.read_text().count("\n") >= 2):
            assert time.monotonic() < deadline, "the run never started"
            time.sleep(0.1)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        deadline = time.monotonic() + 30
        while True:              # the session's process group empties: no worker left behind
            try:
                os.killpg(proc.pid, 0)
            except ProcessLookupError:
                break
            assert time.monotonic() < deadline, "a worker outlived the killed experiment"
            time.sleep(0.1)
    finally:
        with contextlib.suppress(ProcessLookupError):      # already gone: nothing to clean
            os.killpg(proc.pid, signal.SIGKILL)
    kept = read_arrivals(arrivals)
    assert len(kept) >= 2 and not (arrivals.parent / "summary.json").exists()


# -- the command line: bad values, outputs, the world ---------------------------------------

def one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err and lines[0].count("error:") == 1
    return lines[0]


def numeric_options() -> list[tuple[str, str]]:
    """(option, bad value) for every numeric option of pshal experiment, from its parser."""
    from pshal.tools import argtypes
    from pshal.tools.cli import build_parser

    sub = next(a for a in build_parser()._actions
               if isinstance(a, argparse._SubParsersAction)).choices["experiment"]
    return [(a.option_strings[0], bad) for a in sub._actions if a.option_strings
            for bad in argtypes.bad_examples(a.type)]  # type: ignore[arg-type]


def test_every_numeric_option_has_a_checked_type() -> None:
    assert {o for o, _ in numeric_options()} == {"--runs", "--traversals", "--jobs", "--seed",
                                                 "--max-ticks", "--stall-ticks"}


@pytest.mark.parametrize(("option", "bad"), numeric_options())
def test_a_bad_number_is_one_line_naming_option_and_value(
        tmp_path: Path, option: str, bad: str, capsys: pytest.CaptureFixture[str]) -> None:
    from pshal.tools.cli import main

    with pytest.raises(SystemExit) as exit_:
        main(["experiment", "--out", str(tmp_path / "x"), option, bad])
    assert exit_.value.code == 2
    line = one_error_line(capsys.readouterr().err)
    assert option in line and repr(bad) in line
    assert not (tmp_path / "x").exists()


def test_bad_speeds_are_refused_where_they_are_parsed(capsys: pytest.CaptureFixture[str]
                                                      ) -> None:
    from pshal.tools.cli import main

    with pytest.raises(SystemExit):
        main(["experiment", "--calibrate", "--speeds", "0.3,-1"])
    assert "--speeds" in one_error_line(capsys.readouterr().err)


@pytest.mark.parametrize(("out", "says"), [
    ("afile", "'afile' is a file, not a folder"),
    ("afile/sub", "'afile' is a file"),
    ("/proc/nope", "cannot make the folder '/proc/nope'"),
])
def test_an_out_folder_that_cannot_be_used_is_refused(
        tmp_path: Path, tiny_world: str, monkeypatch: pytest.MonkeyPatch, out: str, says: str,
        capsys: pytest.CaptureFixture[str]) -> None:
    from pshal.tools.cli import main

    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_text("results? no")
    assert main(["experiment", tiny_world, "--out", out, "--runs", "1"]) == 2
    assert says in one_error_line(capsys.readouterr().err)
    assert (tmp_path / "afile").read_text() == "results? no"


def test_record_onto_an_existing_file_needs_force(tmp_path: Path, tiny_world: str,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    from pshal.tools.cli import main

    log = tmp_path / "old.mcap"
    log.write_bytes(b"an earlier recording")
    argv = ["experiment", tiny_world, "--runs", "1", "--traversals", "1", "--jobs", "1",
            "--out", str(tmp_path / "exp"), "--no-progress", "--record", str(log),
            "--set", "policy=direct"]
    assert main(argv) == 2
    assert "pass --force" in one_error_line(capsys.readouterr().err)
    assert log.read_bytes() == b"an earlier recording"
    assert not (tmp_path / "exp").exists()
    assert main([*argv, "--force"]) == 0
    assert log.read_bytes().startswith(b"\x89MCAP")


def test_the_world_is_positional_and_the_old_option_still_works(tiny_world: str) -> None:
    assert cmd_experiment.world_of(parse(tiny_world)) == tiny_world
    assert cmd_experiment.world_of(parse("--world", tiny_world)) == tiny_world
    assert cmd_experiment.world_of(parse()) is None
    assert "--world" not in " ".join(cmd_experiment_help().split())


def test_the_world_given_twice_is_an_error(tiny_world: str) -> None:
    with pytest.raises(PshalError, match="given twice"):
        cmd_experiment.world_of(parse(tiny_world, "--world", tiny_world))


def cmd_experiment_help() -> str:
    parser = argparse.ArgumentParser(prog="pshal")
    cmd_experiment.register(parser.add_subparsers())
    return str(parser._subparsers._group_actions[0].choices["experiment"]  # type: ignore
               .format_help())


def test_help_is_plain_words() -> None:
    text = cmd_experiment_help()
    assert "``" not in text and "tools." not in text and ":func:" not in text
    assert "Dahl" in text          # the description


def test_the_command_modules_start_without_numpy_rich_or_the_simulator() -> None:
    import subprocess
    import sys

    code = ("import sys\n"
            "import pshal.tools.cmd_experiment, pshal.tools.cmd_report, "
            "pshal.tools.cmd_bench\n"
            "heavy = ('numpy', 'rich', 'scipy', 'matplotlib', 'pymunk', 'structlog', "
            "'pshal.sim_backend.world')\n"
            "print(sorted(m for m in heavy if m in sys.modules))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"


def test_calibrate_measures_each_speed_given(tiny_world: str,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    from pshal.tools.cli import main

    assert main(["experiment", tiny_world, "--calibrate", "--speeds", "0.3,0.4"]) == 0
    out = capsys.readouterr().out
    rows = [line.split()[1] for line in out.splitlines() if line.startswith("│")]
    assert rows == ["0.300", "0.400"] and "closest to 250 ticks" in out


def test_calibrate_on_a_broken_world_names_the_key(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    from pshal.tools.cli import main

    world = tmp_path / "w.yaml"
    world.write_text("robots: 3\n")
    assert main(["experiment", str(world), "--calibrate"]) == 2
    assert "w.yaml: arena" in one_error_line(capsys.readouterr().err)
