"""Built-in controllers by name: ``name → "module:factory"`` (imported only when used).

A factory has the signature of :data:`hal.controller.ControllerFactory`:
``factory(robot, rng, options) -> Controller``.
"""

from __future__ import annotations

CONTROLLERS: dict[str, str] = {
    "wander": "pshal.controllers.wander:make_wander",
    "transport": "pshal.controllers.transport:make_transport",
}
