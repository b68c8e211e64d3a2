"""The ``pshal`` command. Each subcommand lives in its own module with a
``register(subparsers)`` function that adds its parser and sets ``func`` to a callable
``func(args) -> int`` (the exit status).

A command module imports only what its parser needs at the top (argparse, the value types)
and the rest inside its functions, so ``pshal --help`` and a mistyped option answer at once
instead of after loading numpy, numba and the simulator.
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
from collections.abc import Sequence
from typing import Any, NoReturn

import pshal

#: Modules that each add one subcommand, in the order ``pshal --help`` lists them.
COMMAND_MODULES: tuple[str, ...] = (
    "pshal.tools.cmd_run",
    "pshal.tools.cmd_bench",
    "pshal.tools.cmd_fake",
    "pshal.tools.cmd_hil",
    "pshal.tools.cmd_experiment",
    "pshal.tools.cmd_report",
    "pshal.tools.cmd_replay",
    "pshal.tools.cmd_log",
    "pshal.tools.cmd_world",
    "pshal.tools.cmd_serve",
    "pshal.tools.cmd_sweep",
    "pshal.tools.cmd_fleet",
)

LOG_FORMATS = ("console", "json")
LOG_LEVELS = ("debug", "info", "warning", "error")


class PshalParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line, ``pshal CMD: error: WHAT``, exit 2, and
    whose every subcommand also takes the global options (``pshal run --log-level info``)."""

    def __init__(self, *args: Any, global_options: bool = True, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        # The command's own prog, for the errors main() prints; the innermost parser's wins.
        self.set_defaults(_prog=self.prog)
        if global_options:
            group = self.add_argument_group("global options (also before the command)")
            # SUPPRESS: given after the command, they replace the top level's; else no trace.
            group.add_argument("--log-format", choices=LOG_FORMATS, default=argparse.SUPPRESS,
                               help="log lines as console text or JSON (default: console on a "
                                    "terminal, JSON otherwise)")
            group.add_argument("--log-level", choices=LOG_LEVELS, default=argparse.SUPPRESS,
                               help="the least severe log lines shown (default: warning)")

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def build_parser() -> PshalParser:
    parser = PshalParser(
        prog="pshal",
        description="Player/Stage-compatible robots in Python: simulate, drive real Pioneers, "
                    "record, replay, and run the paper's experiment.",
        epilog="Run 'pshal COMMAND --help' for a command's options.",
    )
    parser.set_defaults(log_format=None, log_level="warning")
    parser.add_argument("--version", action="version", version=f"pshal {pshal.__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True,
                                title="commands")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def _quiet_broken_pipe() -> int:
    """stdout's reader went away (``pshal bench --json | head -2``): end quietly, as Unix
    tools do, and keep Python from complaining while it flushes stdout at exit."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    return 141   # 128 + SIGPIPE, what a shell reports for a tool ended by a closed pipe


def main(argv: Sequence[str] | None = None) -> int:
    try:
        return _main(argv)
    except BrokenPipeError:
        return _quiet_broken_pipe()


def _main(argv: Sequence[str] | None) -> int:
    try:
        args, unknown = build_parser().parse_known_args(argv)
    except SystemExit:
        sys.stdout.flush()   # --help into a closed pipe fails here, not at the exit
        raise
    if unknown:   # named by the command they were given to, not by the top level
        print(f"{args._prog}: error: unrecognized arguments: {' '.join(unknown)} "
              f"(see '{args._prog} --help')", file=sys.stderr)
        return 2
    from pshal.hal.errors import PshalError
    from pshal.tools import logsetup

    logsetup.configure(args.log_format, args.log_level)
    try:
        status: int = args.func(args)
    except PshalError as exc:
        print(f"{args._prog}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        # Ctrl-C, or SIGTERM/SIGHUP turned into the same stop: an interrupt that carries its
        # signal (``signum``) is named and ends with the shell's 128 + that signal.
        signum = getattr(exc, "signum", None)
        if isinstance(signum, int) and signum != signal.SIGINT:
            name = signal.Signals(signum).name
            print(f"{args._prog}: interrupted by {name}; robots stopped", file=sys.stderr)
            return 128 + signum
        print(f"{args._prog}: interrupted; robots stopped", file=sys.stderr)
        return 130
    sys.stdout.flush()   # a closed pipe is found here, while main() can still answer it
    return status


if __name__ == "__main__":
    sys.exit(main())
