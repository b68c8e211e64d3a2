"""``pshal hil --bus``: the simulated Pioneers behind their fake devices, driven by one robot
process each (``pshal fleet run``) talking over the real fleet bus on this computer.

The rig (:class:`tools.hil.HilRig`, built with a ``bus`` section) serves the world at real
time in a thread while the fleet's supervisor runs every robot of the rig's fleet file in its
own process: each builds the real p2os, sicklms200, acts and laserbeacon drivers on the fakes'
ptys and port, and a ``zenohbus`` comms device from the bus section, so the robots' messages
travel as authenticated envelopes between processes, delivered by each robot's own odometry.
The key is a random one for the run, in the environment (:data:`KEY_ENV`), never written.
"""

from __future__ import annotations

import os
import secrets
import threading
from collections.abc import Sequence
from typing import Any

from pshal.tools import fleet_supervisor as sup

#: The environment variable the rig's fleet file names as the bus key.
KEY_ENV = "PSHAL_HIL_FLEET_KEY"

#: The generated fleet file's bus section: multicast scouting on localhost, the key from the
#: environment.
BUS = {"key_env": KEY_ENV, "multicast": True}


def ensure_key() -> None:
    """A random key for this run in the environment, unless one is there already (the robot
    processes inherit it)."""
    if len(os.environ.get(KEY_ENV, "")) < 16:
        os.environ[KEY_ENV] = secrets.token_hex(32)


def child_args(controller: str, overrides: Sequence[str], options_file: str | None,
               seed: int, duration_s: float, rate_hz: float) -> list[str]:
    """Each robot process's options: the controller, its options (the same --options file
    and --set KEY=VALUE as given), the seed, the duration and the rate."""
    out = ["--controller", controller, "--seed", str(seed), "--duration", str(duration_s),
           "--rate", str(rate_hz)]
    if options_file:
        out += ["--options", options_file]
    for item in overrides:
        out += ["--set", item]
    return out


def run_fleet_on_rig(rig: Any, controller: str, overrides: Sequence[str] = (),
                     options_file: str | None = None, *, seed: int, duration_s: float,
                     rate_hz: float, console: Any, live: bool
                     ) -> tuple[list[sup.RobotProcess], KeyboardInterrupt | None]:
    """Serve the rig's world while one process per robot drives it; the processes (their
    summaries read) and the interrupt that ended the run early, if any."""
    assert rig.robot_file_path is not None
    ensure_key()
    stop = threading.Event()
    served = threading.Thread(target=rig.serve, kwargs={"stop": stop}, name="hil-serve",
                              daemon=True)
    served.start()
    names = [e.robot for e in rig.endpoints]
    try:
        robots = sup.start(str(rig.robot_file_path), names,
                           child_args(controller, overrides, options_file, seed,
                                      duration_s, rate_hz), None)
        interrupt = sup.supervise(robots, console, live=live,
                                  title=f"pshal hil --bus: {len(names)} robot processes, "
                                        f"controller {controller}")
    finally:
        stop.set()
        served.join(10.0)
    return robots, interrupt


#: The HIL fleet's table: (title, where in a robot's summary).
COLUMNS: tuple[tuple[str, Sequence[str]], ...] = (
    ("traversals", ("controller", "traversals")),
    ("feedback sent", ("controller", "feedback sent")),
    ("feedback got", ("controller", "feedback got")),
    ("bus sent", ("bus", "sent")),
    ("delivered", ("bus", "delivered")),
    ("out of range", ("bus", "out_of_range")),
    ("refused", ("bus", "refused")),
)


def figures(rp: sup.RobotProcess) -> dict[str, Any]:
    """One robot's figures from its summary: those of :data:`COLUMNS`."""
    summary = rp.summary or {}
    bus = dict(summary.get("bus") or {})
    bus["refused"] = sum(int(bus.get(k, 0)) for k in ("malformed", "unauthenticated",
                                                       "replayed", "stale"))
    parts = {"controller": summary.get("controller") or {}, "bus": bus}
    return {title: parts[where[0]].get(where[1]) for title, where in COLUMNS}


def table(robots: Sequence[sup.RobotProcess]) -> Any:
    from rich.table import Table

    t = Table(title="robot processes over the fleet bus")
    t.add_column("robot")
    t.add_column("process")
    for title, _ in COLUMNS:
        t.add_column(title, justify="right")
    for rp in robots:
        values = figures(rp)
        t.add_row(rp.name, rp.ended or "running",
                  *("–" if values[title] is None else str(values[title])
                    for title, _ in COLUMNS))
    return t
