"""The command line's conventions, over every subcommand at once: each numeric option refuses
the values its type refuses with one line naming the option and the value (exit 2, no
traceback); every command says what it does in plain words; ``pshal --help`` loads nothing
heavy; output that is not a terminal is never wrapped, and a terminal gets its real width."""

from __future__ import annotations

import argparse
import fcntl
import io
import os
import pty
import struct
import subprocess
import sys
import termios
from collections.abc import Iterator

import pytest

from pshal.tools import output
from pshal.tools.argtypes import Number, bad_examples
from pshal.tools.cli import build_parser, main


def _commands(parser: argparse.ArgumentParser, path: tuple[str, ...] = ()
              ) -> Iterator[tuple[tuple[str, ...], argparse.ArgumentParser]]:
    """Every (sub)command's words and parser: ``("log", "info")`` and its parser, …"""
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            seen: set[int] = set()
            for name, sub in action.choices.items():
                if id(sub) not in seen:
                    seen.add(id(sub))
                    yield from _commands(sub, (*path, name))


def _options() -> list[tuple[tuple[str, ...], str, argparse.Action]]:
    found = []
    for path, parser in _commands(build_parser()):
        for action in parser._actions:
            if action.option_strings and action.type is not None and path:
                found.append((path, action.option_strings[-1], action))
    return found


OPTIONS = _options()
BAD_VALUES = [(path, opt, value) for path, opt, action in OPTIONS
              for value in bad_examples(action.type)]  # type: ignore[arg-type]


def test_the_commands_have_options_to_check() -> None:
    commands = {path[0] for path, _, _ in BAD_VALUES}
    assert {"run", "bench", "experiment", "replay", "log", "fake", "hil"} <= commands


def test_every_numeric_option_has_a_checked_type() -> None:
    plain = [f"pshal {' '.join(path)} {opt}" for path, opt, action in OPTIONS
             if action.type in (int, float)]
    assert plain == [], "give these a type from pshal.tools.argtypes"


@pytest.mark.parametrize(("path", "option", "value"), BAD_VALUES,
                         ids=[f"{' '.join(p)} {o}={v}" for p, o, v in BAD_VALUES])
def test_a_bad_value_is_one_line_naming_the_option_and_the_value(
        path: tuple[str, ...], option: str, value: str,
        capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        main([*path, f"{option}={value}"])
    err = capsys.readouterr().err
    assert exit_.value.code == 2
    assert err.count("\n") == 1 and err.endswith("\n"), err
    assert err.startswith(f"pshal {' '.join(path)}: error: ")
    assert option in err and repr(value) in err
    assert "Traceback" not in err


def test_a_numeric_type_accepts_its_own_bounds() -> None:
    assert Number(int, low=1, high=3)("3") == 3
    assert Number(float, low=0.0)("0") == 0.0
    with pytest.raises(argparse.ArgumentTypeError, match="> 0, got '0'"):
        Number(float, low=0.0, low_open=True)("0")


@pytest.mark.parametrize("path", [p for p, _ in _commands(build_parser()) if p],
                         ids=lambda p: " ".join(p))
def test_every_command_describes_itself_in_plain_words(path: tuple[str, ...]) -> None:
    parser = dict(_commands(build_parser()))[path]
    assert parser.description, f"pshal {' '.join(path)} has no description"
    text = parser.format_help()
    assert "``" not in text
    for internal in ("pshal.", "hal.", "controllers.registry", "sim_backend.", "tools."):
        assert internal not in text, f"{internal!r} in pshal {' '.join(path)} --help"


def test_global_options_work_after_the_command_too() -> None:
    args = build_parser().parse_args(["log", "info", "x.mcap", "--log-level", "debug"])
    assert args.log_level == "debug"
    assert build_parser().parse_args(["log", "info", "x.mcap"]).log_level == "warning"


def test_an_unknown_option_is_named_by_the_command_it_was_given_to(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["log", "info", "x.mcap", "--colour", "red"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("pshal log info: error: unrecognized arguments: --colour red")
    assert err.count("\n") == 1


def test_an_interrupt_carrying_sigterm_is_named_and_ends_with_143(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    import signal

    from pshal.tools import cmd_log

    class Terminated(KeyboardInterrupt):
        signum = signal.SIGTERM

    def interrupted(args: argparse.Namespace) -> int:
        raise Terminated

    monkeypatch.setattr(cmd_log, "run_info", interrupted)
    assert main(["log", "info", "x.mcap"]) == 128 + signal.SIGTERM
    assert capsys.readouterr().err == ("pshal log info: interrupted by SIGTERM; robots "
                                       "stopped\n")


def test_version_is_the_installed_distributions(capsys: pytest.CaptureFixture[str]) -> None:
    from importlib.metadata import version

    with pytest.raises(SystemExit):
        main(["--version"])
    assert capsys.readouterr().out.strip() == f"pshal {version('pshal')}"


def test_help_loads_nothing_heavy() -> None:
    heavy = ("numpy", "scipy", "rich", "numba", "pymunk", "matplotlib", "structlog", "mcap",
             "serial", "yaml")
    code = ("import sys\nfrom pshal.tools.cli import build_parser\nbuild_parser()\n"
            f"print(' '.join(m for m in {heavy!r} if m in sys.modules))")
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            check=True).stdout.split()
    assert loaded == []


def test_help_into_a_closed_pipe_ends_quietly() -> None:
    read, write = os.pipe()
    os.close(read)
    proc = subprocess.run([sys.executable, "-m", "pshal", "--help"], stdout=write,
                          stderr=subprocess.PIPE, text=True)
    os.close(write)
    assert proc.stderr == ""
    assert proc.returncode in (0, 141)


def test_output_off_a_terminal_is_never_wrapped(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("COLUMNS", "80")
    buffer = io.StringIO()
    monkeypatch.setattr(sys, "stdout", buffer)
    line = "replayed " + "/a/long/temporary/path" * 20 + ": all commands match bit for bit"
    output.stdout_console().print(line)
    assert buffer.getvalue() == line + "\n"


def test_a_table_off_a_terminal_keeps_its_numbers_whole(monkeypatch: pytest.MonkeyPatch) -> None:
    from rich.table import Table

    monkeypatch.setenv("COLUMNS", "40")
    buffer = io.StringIO()
    monkeypatch.setattr(sys, "stdout", buffer)
    table = Table()
    for k in range(12):
        table.add_column(f"column {k}")
    table.add_row(*(f"{1083.25 + k:.2f}" for k in range(12)))
    output.stdout_console().print(table)
    assert all(f"{1083.25 + k:.2f}" in buffer.getvalue() for k in range(12))
    assert "…" not in buffer.getvalue()


def test_a_terminal_gets_its_real_width(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("COLUMNS", raising=False)
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 57, 0, 0))
    with os.fdopen(slave, "w") as terminal:
        monkeypatch.setattr(sys, "stdout", terminal)
        assert output.stdout_console().width == 57
    os.close(master)
