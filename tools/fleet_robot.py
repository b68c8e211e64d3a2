"""One robot of a fleet in its own process (``pshal fleet run FLEET --only NAME``).

The robot is the fleet file's, every layer applied; when the fleet has a ``bus`` section and
the robot no ``comms:0`` of its own, a ``zenohbus`` comms device is added from that section
(the robot's ``id`` as its sender id, its ``position2d:0`` odometry as its pose estimate), so
the same file runs the robot on the base station or on the robot's own computer and it joins
the same bus either way. The controller's random stream is ``robot_rng(seed, id)``, exactly
the stream the robot draws in a whole-fleet ``pshal run --robot``.

With ``status_every_s`` the process prints a status line, one JSON object, every so often
(``{"status": {...}}``) and ends with ``{"summary": {...}}``: what the supervisor reads. A
fleet stop from the bus holds the robot (its comms device's ``check()`` fails: the fault
policy stops the base); a fleet resume naming the robot lets it go on (``resume: operator``:
the operator's resume as well).
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

from pshal.hal.config import ConfigNode, load_yaml
from pshal.hal.errors import PshalError
from pshal.hal.robotfile import BUS_KEYS, DeviceEntry, Fleet, RobotSpec, load_fleet

#: The controller rate when neither --rate nor the file gives one (Hz), as pshal run's.
DEFAULT_RATE_HZ = 10.0


def pick(fleet: Fleet, name: str) -> RobotSpec:
    """The robot called ``name``, or a :class:`PshalError` listing the fleet's robots."""
    for spec in fleet.robots:
        if spec.name == name:
            return spec
    raise PshalError(f"--only {name}: {fleet.source} has no robot {name!r}; its robots: "
                     + ", ".join(r.name for r in fleet.robots))


def with_bus_comms(fleet: Fleet, spec: RobotSpec) -> RobotSpec:
    """``spec`` with a ``comms:0`` on the fleet bus, when the fleet has a bus, the robot has a
    ``position2d:0`` (its pose estimate) and no ``comms:0`` of its own."""
    if fleet.bus is None or "comms:0" in spec.addresses or "position2d:0" not in spec.addresses:
        return spec
    bus = load_yaml(fleet.source).child("bus")
    options = {k: v for k, v in bus.value.items() if k in BUS_KEYS}
    # key_file is relative to the fleet file: the node's source is the fleet file.
    node = ConfigNode({"driver": "zenohbus", "id": spec.id, "pose": "position2d:0",
                       **options}, fleet.source, bus.path)
    return replace(spec, devices=(*spec.devices, DeviceEntry(("comms:0",), "zenohbus", node)))


def comms_driver(backend: Any) -> Any:
    """The robot's zenohbus driver, or None."""
    from pshal.drivers.zenohbus.driver import ZenohComms

    for driver in backend.drivers:
        if isinstance(driver, ZenohComms):
            return driver
    return None


def status(backend: Any, controller: Any, t0: float) -> dict[str, Any]:
    """The robot's state now, for the supervisor's table."""
    robot = backend.robots[0]
    health = backend.health()[0]
    links = {a: bool(getattr(robot.device(a), "connected", True)) for a in robot.addresses}
    battery = None
    if robot.has("power:0"):
        sample = robot.power().latest()
        battery = None if sample is None else sample.volts
    own = dict(controller.summary()) if hasattr(controller, "summary") else {}
    comms = comms_driver(backend)
    return {"robot": robot.name, "t_s": round(time.monotonic() - t0, 3), "state": health.state,
            "links": links, "battery_v": battery, "traversals": own.get("traversals"),
            "last_error": health.last_error, "faults": health.faults,
            "bus": comms.counts() if comms is not None else None}


def _jsonable(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    try:
        return float(value)
    except (TypeError, ValueError):
        return str(value)


def emit(record: Mapping[str, Any]) -> None:
    sys.stdout.write(json.dumps(_jsonable(record)) + "\n")
    sys.stdout.flush()


def run_one(fleet_path: str, name: str, controller_name: str, options: Mapping[str, Any], *,
            seed: int, duration_s: float, rate_hz: float | None,
            status_every_s: float | None) -> int:
    """Run robot ``name`` of the fleet file until ``duration_s`` or a stop signal; the exit
    status (0, or 1 when the robot was given up)."""
    from pshal.hal.backend import running
    from pshal.hal.hardware import build_fleet
    from pshal.hal.runner import FixedRateRunner
    from pshal.tools import session

    fleet = load_fleet(fleet_path)
    spec = with_bus_comms(fleet, pick(fleet, name))
    one = replace(fleet, robots=(spec,))
    backend = build_fleet(one)
    rate = rate_hz if rate_hz is not None else one.rate_hz() or DEFAULT_RATE_HZ
    robot_options = {**backend.context(), "dt_s": 1.0 / rate, **spec.options, **options}
    (controller,) = session.build_controllers(backend.robots, controller_name, seed,
                                              [robot_options], seeds=[spec.seed],
                                              ids=[spec.id])
    comms = comms_driver(backend)
    t0 = time.monotonic()
    next_status = [0.0]

    def on_tick(now: float) -> bool:
        # A resume over the bus also resumes a robot held for the operator (motors off);
        # one that is not held just goes on once the stop's hold ends.
        if comms is not None and comms.take_resume() and backend.health()[0].state == "held":
            backend.resume(spec.name)
        if status_every_s is not None and now >= next_status[0]:
            next_status[0] = now + status_every_s
            emit({"status": status(backend, controller, t0)})
        return False

    interrupt: BaseException | None = None
    gave_up: str | None = None
    with session.stop_on_signals():
        try:
            with running(backend):
                runner = FixedRateRunner(backend, [controller], rate_hz=rate, on_tick=on_tick)
                try:
                    ticks = runner.run(duration_s=duration_s)
                except KeyboardInterrupt as exc:
                    interrupt, ticks = exc, -1
                except PshalError as exc:
                    if backend.health()[0].state != "given_up":
                        raise
                    gave_up, ticks = str(exc), -1
        finally:
            final = status(backend, controller, t0)
    own = dict(controller.summary()) if hasattr(controller, "summary") else {}
    emit({"summary": {**final, "controller": own, "ticks": ticks,
                      "overruns": runner.overruns, "seed": seed,
                      "interrupted": interrupt is not None, "gave_up": gave_up}})
    if interrupt is not None:
        raise interrupt
    return 1 if gave_up is not None else 0


def fleet_names(fleet_path: str | Path) -> list[str]:
    return [spec.name for spec in load_fleet(fleet_path).robots]
