"""Logging is configured once, here, by the command (structlog's "applications configure").

Console rendering on a terminal, JSON lines otherwise or with ``--log-format json``. Library
modules only call ``structlog.get_logger(__name__)`` and bind ``robot=`` to their lines.
"""

from __future__ import annotations

import logging
import sys

import structlog


def _stderr_logger(*_args: object) -> structlog.PrintLogger:
    return structlog.PrintLogger(file=sys.stderr)


def configure(fmt: str | None = None, level: str = "warning") -> None:
    if fmt is None:
        fmt = "console" if sys.stderr.isatty() else "json"
    renderer: structlog.types.Processor
    if fmt == "json":
        renderer = structlog.processors.JSONRenderer()
    else:
        renderer = structlog.dev.ConsoleRenderer(colors=sys.stderr.isatty())
    structlog.configure(
        processors=[
            structlog.contextvars.merge_contextvars,
            structlog.processors.add_log_level,
            structlog.processors.TimeStamper(fmt="iso", utc=True),
            structlog.processors.StackInfoRenderer(),
            structlog.processors.format_exc_info,
            renderer,
        ],
        wrapper_class=structlog.make_filtering_bound_logger(
            getattr(logging, level.upper(), logging.WARNING)
        ),
        # Look sys.stderr up at each call, not once: tests and tools swap it.
        logger_factory=_stderr_logger,
        cache_logger_on_first_use=False,
    )
