"""Shared test configuration."""

from collections.abc import Iterator

import pytest
import structlog


@pytest.fixture(autouse=True)
def _reset_logging() -> Iterator[None]:
    """Every test starts from structlog's defaults: a command run in-process (``cli.main``)
    configures logging for the whole process (a warning-level filter, a renderer), which
    would otherwise hide the info lines a later test captures."""
    yield
    structlog.reset_defaults()
