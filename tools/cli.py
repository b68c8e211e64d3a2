"""The ``pshal`` command. Each subcommand lives in its own module with a
``register(subparsers)`` function that adds its parser and sets ``func`` to a callable
``func(args) -> int`` (the exit status)."""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from pshal.hal.errors import PshalError
from pshal.tools import logsetup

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
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="pshal",
        description="Player/Stage-compatible robots in Python: simulate, drive, record, replay.",
    )
    parser.add_argument("--log-format", choices=("console", "json"), default=None,
                        help="log renderer (default: console on a terminal, json otherwise)")
    parser.add_argument("--log-level", default="warning",
                        choices=("debug", "info", "warning", "error"))
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logsetup.configure(args.log_format, args.log_level)
    try:
        status: int = args.func(args)
    except PshalError as exc:
        print(f"pshal {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"pshal {args.command}: interrupted; robots stopped", file=sys.stderr)
        return 130
    return status


if __name__ == "__main__":
    sys.exit(main())
