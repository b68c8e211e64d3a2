"""``pshal fake DEVICE …``: start a fake device that speaks the real bytes, for tests and
hardware-free demos. Each device module adds its own sub-parser."""

from __future__ import annotations

import importlib
from typing import Any

FAKE_MODULES = ("pshal.tools.fake_p2os", "pshal.tools.fake_sick", "pshal.tools.fake_acts")


def register(sub: Any) -> None:
    p = sub.add_parser("fake", help="start a fake P2OS robot, SICK LMS200 or ACTS server")
    fakes = p.add_subparsers(dest="device", metavar="DEVICE", required=True)
    for name in FAKE_MODULES:
        importlib.import_module(name).add_parser(fakes)
