"""``pshal log info FILE``, ``pshal log recover IN OUT`` and ``pshal log views IN OUT``.

``info`` lists a log's channels (topic, schema, message count, first and last time), its time
span and its metadata; a file that was never finished (a killed recording) is scanned and only
its complete chunks are counted. ``recover`` salvages every complete chunk of a truncated file
into a valid, indexed MCAP file and says how many messages it saved. ``views`` copies a log
adding Foxglove views (scans, poses, transforms) of every logged sample, for a recording made
with the views off or at a low rate.
"""

from __future__ import annotations

import argparse
from typing import Any

from rich.console import Console
from rich.table import Table

from pshal.hal.logfile import log_info, recover
from pshal.hal.recorder import add_views


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser("log", help="inspect or repair an MCAP log",
                                   description=__doc__,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    actions = parser.add_subparsers(dest="log_action", metavar="ACTION", required=True)
    info = actions.add_parser("info", help="channels, counts, time span and metadata")
    info.add_argument("file", help="an MCAP file")
    info.set_defaults(func=run_info)
    rec = actions.add_parser("recover", help="salvage a truncated log into a valid one")
    rec.add_argument("input", help="the damaged MCAP file")
    rec.add_argument("output", help="where to write the recovered file")
    rec.set_defaults(func=run_recover)
    views = actions.add_parser("views", help="copy a log, adding Foxglove views of every sample")
    views.add_argument("input", help="a pshal log")
    views.add_argument("output", help="where to write the copy")
    views.add_argument("--hz", type=float, default=None,
                       help="at most this many views per second and device (default: all)")
    views.set_defaults(func=run_views)


def _seconds(ns: int | None) -> str:
    return "–" if ns is None else f"{ns / 1e9:.3f}"


def run_info(args: argparse.Namespace, console: Console | None = None) -> int:
    console = console or Console()
    info = log_info(args.file)
    size = info.path.stat().st_size
    console.print(f"[bold]{info.path}[/bold]  {size / 1e6:.2f} MB, {info.chunks} chunks, "
                  f"written by {info.library or 'unknown'} (profile {info.profile or 'none'!r})")
    if not info.finished:
        console.print("[yellow]unfinished: the file has no summary (the recording was killed?); "
                      "only complete chunks are counted. Salvage it with "
                      f"'pshal log recover {info.path} OUT.mcap'.[/yellow]")
    if not info.is_pshal:
        console.print("[yellow]not a pshal log: no 'pshal.run' metadata[/yellow]")
    start, end = info.start_ns, info.end_ns
    span = 0.0 if start is None or end is None else (end - start) / 1e9
    console.print(f"{info.messages} messages on {len(info.channels)} channels, "
                  f"{_seconds(start)} – {_seconds(end)} s ({span:.3f} s)")
    table = Table(title="channels")
    for column, justify in (("topic", "left"), ("schema", "left"), ("encoding", "left"),
                            ("messages", "right"), ("first (s)", "right"),
                            ("last (s)", "right")):
        table.add_column(column, justify=justify, overflow="fold")  # type: ignore[arg-type]
    for c in info.channels:
        table.add_row(c.topic, c.schema, c.encoding, str(c.count), _seconds(c.start_ns),
                      _seconds(c.end_ns))
    console.print(table)
    if info.metadata:
        meta = Table(title="metadata")
        meta.add_column("record")
        meta.add_column("key")
        meta.add_column("value", overflow="fold")
        for name, values in info.metadata.items():
            for i, (key, value) in enumerate(values.items()):
                meta.add_row(name if i == 0 else "", key,
                             value if len(value) <= 200 else value[:200] + "…")
        console.print(meta)
    return 0


def run_recover(args: argparse.Namespace, console: Console | None = None) -> int:
    console = console or Console()
    report = recover(args.input, args.output)
    console.print(f"{args.output}: {report}")
    return 0


def run_views(args: argparse.Namespace, console: Console | None = None) -> int:
    console = console or Console()
    written = add_views(args.input, args.output, foxglove_hz=args.hz)
    console.print(f"{args.output}: a copy of {args.input} with {written} Foxglove view messages")
    return 0
