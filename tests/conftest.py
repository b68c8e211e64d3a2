"""Shared test configuration."""

import signal
from collections.abc import Iterator

import pytest
import structlog

# A shell starts a background job with SIGINT ignored, and a child inherits an ignored signal
# across exec: the Ctrl-C tests' child processes would then never see their SIGINT. A handler
# (unlike SIG_IGN) is reset to the default at exec, so the children start as from a terminal.
if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


@pytest.fixture(autouse=True)
def _reset_logging() -> Iterator[None]:
    """Every test starts from structlog's defaults: a command run in-process (``cli.main``)
    configures logging for the whole process (a warning-level filter, a renderer), which
    would otherwise hide the info lines a later test captures."""
    yield
    structlog.reset_defaults()
