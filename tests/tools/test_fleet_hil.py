"""``pshal hil --bus``: nine simulated Pioneers behind fake P2OS/SICK/ACTS devices, each
driven by its own robot process running the transport task with EBE, talking over the real
fleet bus on localhost, for ten minutes (of real time: the world steps at real time)."""

from __future__ import annotations

from pathlib import Path

import pytest
from rich.console import Console

from pshal.tools.fleet_hil import BUS, figures, run_fleet_on_rig
from pshal.tools.hil import HilRig

NINE = Path(__file__).parents[2] / "docs" / "fleet" / "nine-pioneers.yaml"


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_nine_robot_processes_traverse_and_back_up_feedback_over_the_bus() -> None:
    with HilRig(NINE, seed=0, robots=9, bus=BUS) as rig:
        robots, interrupt = run_fleet_on_rig(
            rig, "transport", ["condition=ebe"], seed=0, duration_s=600.0, rate_hz=10.0,
            console=Console(stderr=True), live=False)
    assert interrupt is None
    rows = {rp.name: figures(rp) for rp in robots}
    print(rows)
    assert all(rp.proc.returncode == 0 and not rp.crashed for rp in robots)
    assert all(r["traversals"] >= 1 for r in rows.values()), rows
    assert all(r["delivered"] > 0 for r in rows.values()), rows
    assert sum(r["feedback got"] for r in rows.values()) > 0, rows
    assert all(r["refused"] == 0 for r in rows.values()), rows
