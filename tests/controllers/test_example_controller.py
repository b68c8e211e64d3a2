"""The example in docs/writing-a-controller.md works as the page says: built by its factory,
it drives ahead when the way is clear, turns on the spot when blocked, counts its stops and
refuses a misspelt option; and it is the code of docs/examples/my-controller."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from controller_fakes import FakeLaser, FakePosition2d, scan

from pshal.hal.errors import ConfigError
from pshal.hal.robot import Robot

REPO = Path(__file__).resolve().parents[2]
DOC = REPO / "docs" / "writing-a-controller.md"
EXAMPLE = REPO / "docs" / "examples" / "my-controller" / "mypkg" / "mine.py"


def doc_example() -> str:
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)
    (code,) = [b for b in blocks if "def make(robot: Robot" in b]
    return code


def build(options: dict[str, Any] | None = None) -> tuple[Any, FakePosition2d, FakeLaser]:
    namespace: dict[str, Any] = {}
    exec(compile(doc_example(), str(DOC), "exec"), namespace)
    position, laser = FakePosition2d(), FakeLaser()
    robot = Robot("r0", 0, {"position2d:0": position, "laser:0": laser})
    controller = namespace["make"](robot, np.random.default_rng(0), options or {})
    return controller, position, laser


def test_it_drives_ahead_when_the_way_is_clear() -> None:
    controller, position, _ = build({"speed": 0.2})
    controller.step(0.1)
    assert position.commands == [(0.2, 0.0)]


def test_it_turns_on_the_spot_when_blocked_and_counts_the_stop() -> None:
    controller, position, laser = build()
    laser.sample = scan(np.full(181, 0.3))
    controller.step(0.1)
    controller.step(0.2)
    vx, va = position.commands[-1]
    assert vx == 0.0 and abs(va) == pytest.approx(0.8)
    assert controller.summary() == {"stops": 1}


def test_it_refuses_a_misspelt_option() -> None:
    with pytest.raises(ConfigError, match="did you mean 'stop_m'"):
        build({"stp_m": 1.0})


def test_the_page_shows_the_example_folders_code() -> None:
    def body(code: str) -> list[str]:
        # The code lines from the first import on, without comments, docstrings or blanks.
        lines = code[code.index("from collections.abc"):].splitlines()
        out = [ln.split("  #")[0].rstrip() for ln in lines
               if ln.strip() and not ln.strip().startswith(("#", '"""'))]
        return [ln for ln in out if not ln.strip().endswith('"""')]

    assert body(doc_example()) == body(EXAMPLE.read_text())
