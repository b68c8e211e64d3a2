"""Stage 4.x world files (``.world``) in pshal: read, translated to pshal's world, run.

    world = load_stage_world("cave.world", seed=3)
    print(world.warnings)                    # what pshal does not simulate, one line each
    spec = parse_world(world.node)           # pshal's validated WorldSpec

:mod:`.syntax` reads the file (tokens, ``include``, ``define``), :mod:`.builtins` holds
pshal's own versions of Stage's standard include files, :mod:`.colors` X11's colour names,
:mod:`.mapping` the translation to pshal's world (and what it refuses). ``docs/stage-worlds.md``
in pshal's repository says what is supported, what differs from Stage, and how each of
Stage's own example worlds fares.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import structlog

from pshal.hal.config import ConfigNode

log = structlog.get_logger(__name__)


@dataclass(frozen=True)
class StageWorld:
    """A translated Stage world: ``node`` is pshal's world (what :func:`parse_world`
    validates), ``world`` the same as plain data (what ``pshal world convert`` writes),
    ``warnings`` one line per thing not simulated, ``files`` every file read."""

    node: ConfigNode
    world: dict[str, object]
    warnings: tuple[str, ...]
    files: tuple[str, ...]


def load_stage_world(path: str | Path, *, seed: int = 0, quiet: bool = False) -> StageWorld:
    """Read the Stage world file at ``path`` and translate it; each warning is also logged
    (unless ``quiet``). A malformed file raises :class:`.syntax.StageSyntaxError`
    (file:line:column); a missing file or bitmap, or a bad value, a
    :class:`~hal.errors.PshalError` naming it."""
    from pshal.sim_backend.stage.mapping import map_world
    from pshal.sim_backend.stage.syntax import parse_file

    wf = parse_file(path)
    mapped = map_world(wf, seed=seed)
    world = dict(mapped.world)
    if mapped.controller is not None:
        world["controller"] = mapped.controller
    if mapped.quit_time_s > 0:
        world["quit_time"] = mapped.quit_time_s
    if not quiet:
        for w in mapped.warnings:
            log.warning("stage world: not simulated", detail=w)
    return StageWorld(ConfigNode(world, str(path)), world, tuple(mapped.warnings),
                      tuple(wf.files))


__all__ = ["StageWorld", "load_stage_world"]
