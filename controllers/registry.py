"""Built-in controllers by name: ``name → "module:factory"`` (imported only when used).

A factory has the signature of :data:`hal.controller.ControllerFactory`:
``factory(robot, rng, options) -> Controller``.

Besides these names, ``pshal run --controller`` takes ``package.module:factory`` (importable
from the current folder) and the names other packages register in the ``pshal.controllers``
entry-point group::

    [project.entry-points."pshal.controllers"]
    mine = "mypkg.mine:make"

Everything here is plain data, so ``pshal run --help`` can list the controllers and the devices
each needs without importing any of them (nor numpy).
"""

from __future__ import annotations

CONTROLLERS: dict[str, str] = {
    "wander": "pshal.controllers.wander:make_wander",
    "transport": "pshal.controllers.transport:make_transport",
}

#: The controller ``pshal run`` runs when none is named: the paper's.
DEFAULT = "transport"

#: The entry-point group through which other packages add controllers (name → factory).
ENTRY_POINT_GROUP = "pshal.controllers"

#: What each built-in controller does, in a few words (for ``pshal run --help``).
ABOUT: dict[str, str] = {
    "wander": "drive forward, turn away from the nearest obstacle",
    "transport": "the paper's task: carry between two beacons, learning when to stop, "
                 "follow a wall or go straight",
}

#: The devices each built-in controller asks its robot for (Player interface names).
DEVICES: dict[str, tuple[str, ...]] = {
    "wander": ("position2d", "laser"),
    "transport": ("position2d", "laser", "fiducial", "blobfinder",
                  "comms (only with condition ebe or imitation)"),
}


def plugins() -> dict[str, str]:
    """Controllers other installed packages register: entry-point name → ``"module:factory"``,
    read from the packages' metadata (nothing is imported). A name a built-in already has is
    left out: the built-in wins, so an installed package cannot change what ``transport``
    means."""
    from importlib.metadata import entry_points

    return {ep.name: ep.value for ep in entry_points(group=ENTRY_POINT_GROUP)
            if ep.name not in CONTROLLERS}


def known() -> dict[str, str]:
    """Every controller name ``--controller`` takes → ``"module:factory"``: the built-ins,
    then the entry points."""
    return {**CONTROLLERS, **plugins()}
