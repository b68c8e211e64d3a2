"""``pshal world convert FILE.world OUT.yaml``: a Stage world file as pshal's YAML world.

The Stage world is read as ``pshal run FILE.world`` reads it (its includes, defines,
bitmap floorplans; a warning on stderr for each thing pshal does not simulate), checked as a
pshal world, and written to OUT: a new file unless ``--force``, never the input.
"""

from __future__ import annotations

import argparse
from typing import Any

from pshal.hal.errors import PshalError
from pshal.tools.argtypes import seed
from pshal.tools.files import check_output

DESCRIPTION = """\
Work with world files.

  convert  translate a Stage world file (.world) into pshal's YAML world: the same robots,
           sensors, walls (a bitmap floorplan's dark pixels merged into rectangles) and
           beacons; a warning for each thing pshal does not simulate"""


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser("world", help="convert a Stage world file to pshal's YAML",
                                   description=DESCRIPTION,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    actions = parser.add_subparsers(dest="world_action", metavar="ACTION", required=True)
    conv = actions.add_parser(
        "convert", help="translate a Stage .world into pshal's YAML world",
        description="Read the Stage world file IN (its includes resolved next to it, then "
                    "along PSHAL_STAGE_PATH, then among pshal's own standard include files) "
                    "and write the same world as pshal's YAML to OUT. IN is only read.")
    conv.add_argument("input", metavar="IN", help="a Stage world file (.world)")
    conv.add_argument("output", metavar="OUT",
                      help="the YAML world to write: not IN, and a new file unless --force")
    conv.add_argument("--force", action="store_true", help="replace OUT if it exists")
    conv.add_argument("--seed", type=seed, default=0,
                      help="seed of the colours a world asks to be random (default 0)")
    conv.set_defaults(func=run_convert)


def run_convert(args: argparse.Namespace) -> int:
    from pathlib import Path

    import yaml
    from rich.markup import escape

    from pshal.sim_backend.stage import load_stage_world
    from pshal.sim_backend.worldfile import is_stage_world, parse_world
    from pshal.tools.output import stdout_console

    if not is_stage_world(args.input):
        raise PshalError(f"IN: {args.input!r} is not a Stage world file (.world)")
    out = check_output(args.output, force=args.force, inputs=[args.input], option="OUT")
    stage = load_stage_world(args.input, seed=args.seed)
    spec = parse_world(stage.node)     # what OUT will load as, checked before it is written
    header = [f"# pshal world converted from the Stage world {args.input}",
              f"# by 'pshal world convert' (files read: {', '.join(stage.files)})"]
    if stage.warnings:
        header.append("# not simulated:")
        header += [f"#   {w}" for w in stage.warnings]
    text = "\n".join(header) + "\n" + yaml.safe_dump(stage.world, sort_keys=False,
                                                     default_flow_style=None, width=100)
    Path(out).write_text(text, encoding="utf-8")
    stdout_console().print(
        f"{escape(str(out))}: {len(spec.robots)} robots, {len(spec.walls)} walls, "
        f"{len(spec.beacons)} beacons from {escape(args.input)}"
        + (f" ({len(stage.warnings)} things not simulated, listed in its header)"
           if stage.warnings else ""))
    return 0
