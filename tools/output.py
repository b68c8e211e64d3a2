"""Consoles for what the commands print: tables go to stdout, progress and errors to stderr.

Rich falls back to 80 columns when stdout is not a terminal (CI logs, pipes); the per-robot
tables need more, so a piped console is at least 120 columns wide.
"""

from __future__ import annotations

from rich.console import Console


def stdout_console() -> Console:
    return Console(width=max(Console().width, 120))


def stderr_console() -> Console:
    return Console(stderr=True, width=max(Console(stderr=True).width, 120))
