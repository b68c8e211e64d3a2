"""``pshal bench`` on the command line: bad values refused where parsed, a closed pipe ends
quietly, and the figures are made even from the shortest measurement."""

from __future__ import annotations

import argparse
import subprocess
import sys

import pytest

from pshal.tools import argtypes
from pshal.tools.cli import build_parser, main


def bench_parser() -> argparse.ArgumentParser:
    sub = next(a for a in build_parser()._actions
               if isinstance(a, argparse._SubParsersAction))
    parser: argparse.ArgumentParser = sub.choices["bench"]
    return parser


def numeric_options() -> list[tuple[str, str]]:
    return [(a.option_strings[0], bad) for a in bench_parser()._actions if a.option_strings
            for bad in argtypes.bad_examples(a.type)]  # type: ignore[arg-type]


def test_every_numeric_option_has_a_checked_type() -> None:
    assert {o for o, _ in numeric_options()} == {"--robots", "--seconds", "--seed"}


@pytest.mark.parametrize(("option", "bad"), numeric_options())
def test_a_bad_number_is_one_line_naming_option_and_value(
        option: str, bad: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["bench", option, bad])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert option in err and repr(bad) in err


def test_a_bad_robot_count_among_good_ones_is_refused(capsys: pytest.CaptureFixture[str]
                                                      ) -> None:
    with pytest.raises(SystemExit):
        main(["bench", "--robots", "5", "0", "50"])
    assert "argument --robots: must be an integer ≥ 1, got '0'" in capsys.readouterr().err


def test_the_shortest_measurement_still_makes_at_least_one_tick() -> None:
    from pshal.tools.cmd_bench import measure

    r = measure(5, 1e-9)
    assert r["ticks"] >= 1 and r["us_per_tick"] > 0 and r["ticks_per_s"] > 0


def test_json_into_a_closed_pipe_ends_quietly() -> None:
    proc = subprocess.Popen([sys.executable, "-m", "pshal", "bench", "--robots", "5",
                             "--seconds", "0.2", "--json"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()              # the reader is gone before bench prints (head -c 0)
    err = proc.stderr.read().decode()
    proc.wait(timeout=60)
    assert "Traceback" not in err and "Exception" not in err and "Error" not in err
    assert proc.returncode != 0      # ended by the closed pipe, as Unix tools are


def test_json_through_head_ends_quietly() -> None:
    result = subprocess.run(
        f"{sys.executable} -m pshal bench --robots 5 5 --seconds 0.2 --json | head -c 10",
        shell=True, capture_output=True, text=True, timeout=60)
    assert result.stdout == "[\n  {\n    \""[:10]
    assert "Traceback" not in result.stderr and "Exception" not in result.stderr
