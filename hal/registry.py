"""A lazy registry of backends and drivers (python-can's pattern).

A name maps to ``"module:Class"``; the module is imported only when the name is used, so a
simulation never imports serial drivers. Third-party packages add entries through the
``pshal.backends`` entry-point group::

    [project.entry-points."pshal.backends"]
    mybot = "mybot.driver:MyBot"
"""

from __future__ import annotations

import importlib
from importlib.metadata import entry_points
from typing import Any

from pshal.hal.errors import PshalError

#: Built-in backends and drivers. Values are import paths, never imported here.
BUILTIN: dict[str, str] = {
    "sim": "pshal.sim_backend.world:SimBackend",
    "p2os": "pshal.drivers.p2os.driver:P2osDriver",
    "sicklms200": "pshal.drivers.sicklms200.driver:SickLms200Driver",
    "acts": "pshal.drivers.acts.driver:ActsDriver",
    "laserbeacon": "pshal.drivers.laserbeacon:LaserBeaconFiducial",
    "replay": "pshal.drivers.replay:ReplayBackend",
}

ENTRY_POINT_GROUP = "pshal.backends"


class UnknownBackendError(PshalError):
    pass


def available() -> dict[str, str]:
    """Every known name → import path: built-ins, then entry points (which may override)."""
    table = dict(BUILTIN)
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        table[ep.name] = ep.value
    return table


def resolve(target: str) -> Any:
    """Import ``"module:attr"`` and return the attribute."""
    module_name, sep, attr = target.partition(":")
    if not sep or not module_name or not attr:
        raise UnknownBackendError(f"{target!r} is not of the form 'module:Class'")
    module = importlib.import_module(module_name)
    try:
        return getattr(module, attr)
    except AttributeError:
        raise UnknownBackendError(f"module {module_name!r} has no {attr!r}") from None


def load(name: str) -> Any:
    """The class registered as ``name``, importing its module now."""
    table = available()
    if name not in table:
        raise UnknownBackendError(
            f"unknown backend or driver {name!r}; known: {', '.join(sorted(table))}"
        )
    return resolve(table[name])
