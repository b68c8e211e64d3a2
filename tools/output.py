"""Consoles for what the commands print: results to stdout, progress and errors to stderr.

A terminal gets its real width (``COLUMNS`` where the shell sets it), so a progress bar fits
its line and redraws in place. Anything else — a pipe, a file, a CI log, a test's capture —
is never wrapped or truncated, whatever ``COLUMNS`` says: one result stays one line for
``grep``, and a table's numbers stay whole. The consoles are made when a command prints, not
at import, so they see the streams of that moment.
"""

from __future__ import annotations

import os
import sys
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from rich.console import Console

#: The width of a console that is not a terminal: wide enough that nothing pshal prints wraps
#: (rich needs a number; tables take only the width their cells need).
UNWRAPPED_WIDTH = 100_000


def console(*, stderr: bool = False) -> Console:
    """A console on stdout (or stderr): a terminal's own width, or no wrapping at all."""
    from rich.console import Console

    stream = sys.stderr if stderr else sys.stdout
    if stream.isatty():
        return Console(file=stream, width=terminal_width(stream.fileno()))
    return Console(file=stream, width=UNWRAPPED_WIDTH, soft_wrap=True)


def terminal_width(fd: int) -> int:
    """``COLUMNS`` where the shell sets it, else the width of the terminal on ``fd`` (rich
    would ask the process's standard streams, which need not be the one printed to)."""
    columns = os.environ.get("COLUMNS", "")
    if columns.isdigit() and int(columns) > 0:
        return int(columns)
    try:
        return os.get_terminal_size(fd).columns or 80
    except OSError:
        return 80


def stdout_console() -> Console:
    return console()


def stderr_console() -> Console:
    return console(stderr=True)
