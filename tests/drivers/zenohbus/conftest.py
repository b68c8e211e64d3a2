"""The fleet bus tests' fixtures: the key in the environment, a prefix of the test's own,
child processes killed at the end."""

from __future__ import annotations

import uuid
from collections.abc import Iterator

import pytest
from zenohbus_support import KEY, KEY_ENV, Processes


@pytest.fixture
def fleet_key(monkeypatch: pytest.MonkeyPatch) -> str:
    monkeypatch.setenv(KEY_ENV, KEY)
    return KEY


@pytest.fixture
def prefix() -> str:
    """A key-expression prefix of this test alone (tests never hear each other)."""
    return f"pshal/test/{uuid.uuid4().hex[:12]}"


@pytest.fixture
def processes() -> Iterator[Processes]:
    procs = Processes()
    try:
        yield procs
    finally:
        procs.kill_all()

