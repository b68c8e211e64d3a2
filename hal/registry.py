"""Lazy registries of backends and of drivers (python-can's pattern).

A name maps to ``"module:Class"``; the module is imported only when the name is used, so a
simulation never imports serial drivers. There are two tables, because the two kinds are built
differently and a name of one kind is a mistake where the other is meant:

- **backends** provide whole robots (``SimBackend.from_file``, ``ReplayBackend``): ``sim``,
  ``replay``; third-party ones in the ``pshal.backends`` entry-point group;
- **drivers** provide devices on one robot, named by a robot file's ``driver:`` key and built
  as ``DriverClass(addresses, options, devices, clock)`` (:mod:`hal.hardware`): ``p2os``,
  ``sicklms200``, ``acts``, ``laserbeacon``, ``player``; third-party ones in ``pshal.drivers``::

    [project.entry-points."pshal.drivers"]
    mybase = "mybot.driver:MyBaseDriver"

An entry point of the same name as a built-in replaces it.
"""

from __future__ import annotations

import difflib
import importlib
from importlib.metadata import entry_points
from typing import Any

from pshal.hal.errors import PshalError

#: Built-in backends. Values are import paths, never imported here.
BACKENDS: dict[str, str] = {
    "sim": "pshal.sim_backend.world:SimBackend",
    "replay": "pshal.drivers.replay:ReplayBackend",
}

#: Built-in drivers (a robot file's ``driver:``). Values are import paths, never imported here.
DRIVERS: dict[str, str] = {
    "p2os": "pshal.drivers.p2os.driver:P2osDriver",
    "sicklms200": "pshal.drivers.sicklms200.driver:SickLms200Driver",
    "acts": "pshal.drivers.acts.driver:ActsDriver",
    "laserbeacon": "pshal.drivers.laserbeacon:LaserBeaconFiducial",
    "player": "pshal.drivers.player.driver:PlayerDriver",
    "zenohbus": "pshal.drivers.zenohbus.driver:ZenohComms",
}

BACKEND_GROUP = "pshal.backends"
DRIVER_GROUP = "pshal.drivers"
#: The backends' group, under its old name.
ENTRY_POINT_GROUP = BACKEND_GROUP


class UnknownBackendError(PshalError):
    """A name no registry knows, or a malformed ``module:Class``."""


class UnknownDriverError(UnknownBackendError):
    """A name that is not a driver; ``backend`` says when it is a backend's name instead."""

    def __init__(self, message: str, *, known: list[str], backend: bool) -> None:
        super().__init__(message)
        self.known = known
        self.backend = backend


def _table(builtin: dict[str, str], group: str) -> dict[str, str]:
    table = dict(builtin)
    for ep in entry_points(group=group):
        table[ep.name] = ep.value
    return table


def backends() -> dict[str, str]:
    """Every backend's name → import path: built-ins, then entry points (which may override)."""
    return _table(BACKENDS, BACKEND_GROUP)


def drivers() -> dict[str, str]:
    """Every driver's name → import path: built-ins, then entry points (which may override)."""
    return _table(DRIVERS, DRIVER_GROUP)


def available() -> dict[str, str]:
    """Every known name of either kind → import path (drivers, then backends)."""
    return {**drivers(), **backends()}


def resolve(target: str) -> Any:
    """Import ``"module:attr"`` and return the attribute."""
    module_name, sep, attr = target.split("[")[0].strip().partition(":")
    if not sep or not module_name or not attr:
        raise UnknownBackendError(f"{target!r} is not of the form 'module:Class'")
    module = importlib.import_module(module_name)
    try:
        return getattr(module, attr)
    except AttributeError:
        raise UnknownBackendError(f"module {module_name!r} has no {attr!r}") from None


def load_backend(name: str) -> Any:
    """The backend class registered as ``name``, importing its module now."""
    table = backends()
    if name not in table:
        hint = " (a driver: name it in a robot file's devices)" if name in drivers() else ""
        raise UnknownBackendError(f"unknown backend {name!r}{hint}; known: "
                                  f"{', '.join(sorted(table))}")
    return resolve(table[name])


def load_driver(name: str) -> Any:
    """The driver class registered as ``name``, importing its module now; a backend's name or
    an unknown one is an :class:`UnknownDriverError` listing the drivers."""
    table = drivers()
    if name not in table:
        known = sorted(table)
        is_backend = name in backends()
        if is_backend:
            why = f"{name!r} is a backend, not a driver"
        else:
            close = difflib.get_close_matches(name, known, n=1)
            why = f"unknown driver {name!r}" + (f" (did you mean {close[0]!r}?)"
                                                if close else "")
        raise UnknownDriverError(f"{why}; drivers: {', '.join(known)}", known=known,
                                 backend=is_backend)
    return resolve(table[name])


def load(name: str) -> Any:
    """The class registered as ``name`` in either table (a driver's name first)."""
    table = available()
    if name not in table:
        raise UnknownBackendError(
            f"unknown backend or driver {name!r}; known: {', '.join(sorted(table))}"
        )
    return resolve(table[name])
