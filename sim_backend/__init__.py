"""The Stage-like simulator backend: pymunk bodies and contacts, numpy sensors.

    from pshal.sim_backend import SimBackend, default_world_path
    backend = SimBackend.from_file(None, seed=0)      # the paper's arena, five Pioneers

Modules: :mod:`.worldfile` (world files → specs), :mod:`.physics` (pymunk), :mod:`.odometry`,
:mod:`.comms`, :mod:`.devices` (hal devices over per-tick arrays), :mod:`.sensing` (glue to the
:mod:`.sensors` kernels), :mod:`.world` (:class:`SimBackend`), :mod:`.bench` (generated worlds).
Names below are imported lazily, so ``import sim_backend.sensors`` does not load pymunk.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from pshal.sim_backend.bench import generated_world
    from pshal.sim_backend.world import SimBackend, SimWorld
    from pshal.sim_backend.worldfile import Beacon, default_world_path, load_world

_LAZY = {
    "SimBackend": "pshal.sim_backend.world",
    "SimWorld": "pshal.sim_backend.world",
    "Beacon": "pshal.sim_backend.worldfile",
    "default_world_path": "pshal.sim_backend.worldfile",
    "load_world": "pshal.sim_backend.worldfile",
    "generated_world": "pshal.sim_backend.bench",
}

__all__ = ["Beacon", "SimBackend", "SimWorld", "default_world_path", "generated_world",
           "load_world"]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'pshal.sim_backend' has no attribute {name!r}")
