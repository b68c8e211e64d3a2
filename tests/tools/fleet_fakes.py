"""Fake P2OS robots on TCP for the fleet tests: ``n`` of them, each on its own port."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from pshal.drivers.p2os.fake import FakeP2osRobot


@contextmanager
def serve_fakes(n: int, watchdog_s: float = 1.0) -> Iterator[list[FakeP2osRobot]]:
    """``n`` running fakes named ``fake0``…, each with its ``tcp_port``; stopped afterwards."""
    robots = [FakeP2osRobot(name=f"fake{i}", watchdog_s=watchdog_s) for i in range(n)]
    for fake in robots:
        fake.tcp_port = fake.serve_tcp(0)  # type: ignore[attr-defined]
        fake.start()
    try:
        yield robots
    finally:
        for fake in robots:
            fake.stop()
