"""``pshal log info FILE``, ``pshal log recover IN OUT`` and ``pshal log views IN OUT``.

``info`` lists a log's channels, its time span and its metadata (``--json``: as one JSON
object); a file that was never finished is scanned and only its complete chunks are counted.
``recover`` salvages every complete chunk of a truncated file into a valid, indexed one.
``views`` copies a log adding Foxglove views of every logged sample. Neither ever writes its
input: OUT must be another file, new unless ``--force`` is given, and it appears only once
complete.
"""

from __future__ import annotations

import argparse
from typing import Any

from pshal.tools.argtypes import positive_float
from pshal.tools.files import check_output

DESCRIPTION = """\
Inspect or repair an MCAP log.

  info     the log's channels (topic, schema, message count, first and last time), its time
           span and its metadata; a recording that was killed is scanned and only its
           complete chunks are counted
  recover  salvage every complete chunk of a truncated log into a new, valid log
  views    copy a log adding Foxglove views (scans, poses, transforms) of every sample, for a
           recording made with the views off or at a low rate

recover and views read IN and write OUT: OUT must be another file than IN, a new one unless
--force is given, and it appears only when it is complete, so IN is never changed."""


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser("log", help="inspect or repair an MCAP log",
                                   description=DESCRIPTION,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    actions = parser.add_subparsers(dest="log_action", metavar="ACTION", required=True)
    info = actions.add_parser(
        "info", help="channels, counts, time span and metadata",
        description="Show a log's channels (topic, schema, message count, first and last "
                    "time), its time span and its metadata. A recording that was killed is "
                    "scanned: only its complete chunks are counted.")
    info.add_argument("file", metavar="FILE", help="an MCAP log")
    info.add_argument("--json", action="store_true",
                      help="print the information as one JSON object")
    info.set_defaults(func=run_info)
    rec = actions.add_parser(
        "recover", help="salvage a truncated log into a new, valid one",
        description="Read the damaged log IN and write every complete, valid chunk of it to "
                    "the new log OUT. A chunk that was cut or is damaged is dropped whole: "
                    "nothing is invented. IN is only read.")
    rec.add_argument("input", metavar="IN", help="the damaged log to read (never changed)")
    rec.add_argument("output", metavar="OUT",
                     help="the recovered log to write: not IN, and a new file unless --force")
    rec.add_argument("--force", action="store_true", help="replace OUT if it exists")
    rec.set_defaults(func=run_recover)
    views = actions.add_parser(
        "views", help="copy a log, adding Foxglove views of every sample",
        description="Read the log IN and write a copy of it to OUT with Foxglove views "
                    "(scans, poses, transforms) of every logged sample; the copy replays "
                    "exactly like IN. IN is only read.")
    views.add_argument("input", metavar="IN", help="the pshal log to read (never changed)")
    views.add_argument("output", metavar="OUT",
                       help="the copy to write: not IN, and a new file unless --force")
    views.add_argument("--force", action="store_true", help="replace OUT if it exists")
    views.add_argument("--hz", type=positive_float, default=None, metavar="HZ",
                       help="at most this many views per second and device (default: a view "
                            "of every sample)")
    views.set_defaults(func=run_views)


def _seconds(ns: int | None) -> str:
    return "–" if ns is None else f"{ns / 1e9:.3f}"


def _json(info: Any, size: int) -> dict[str, Any]:
    def s(ns: int | None) -> float | None:
        return None if ns is None else ns / 1e9

    start, end = info.start_ns, info.end_ns
    return {
        "path": str(info.path),
        "bytes": size,
        "chunks": info.chunks,
        "library": info.library,
        "profile": info.profile,
        "finished": info.finished,
        "pshal_log": info.is_pshal,
        "messages": info.messages,
        "start_s": s(start),
        "end_s": s(end),
        "span_s": None if start is None or end is None else (end - start) / 1e9,
        "channels": [{"topic": c.topic, "schema": c.schema, "encoding": c.encoding,
                      "messages": c.count, "first_s": s(c.start_ns), "last_s": s(c.end_ns)}
                     for c in info.channels],
        "metadata": info.metadata,
    }


def run_info(args: argparse.Namespace) -> int:
    import json

    from rich.markup import escape
    from rich.table import Table

    from pshal.hal.logfile import log_info
    from pshal.tools.output import stdout_console

    info = log_info(args.file)
    size = info.path.stat().st_size
    console = stdout_console()
    if args.json:
        console.out(json.dumps(_json(info, size), ensure_ascii=False), highlight=False)
        return 0
    path = escape(str(info.path))
    console.print(f"[bold]{path}[/bold]  {size / 1e6:.2f} MB, {info.chunks} chunks, "
                  f"written by {escape(info.library or 'unknown')} "
                  f"(profile {escape(repr(info.profile or 'none'))})")
    if not info.finished:
        console.print("[yellow]unfinished: the file has no summary (the recording was killed?); "
                      "only complete chunks are counted. Salvage it with "
                      f"'pshal log recover {path} OUT.mcap'.[/yellow]")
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
        table.add_row(escape(c.topic), escape(c.schema), escape(c.encoding), str(c.count),
                      _seconds(c.start_ns), _seconds(c.end_ns))
    console.print(table)
    if info.metadata:
        meta = Table(title="metadata (pshal log info --json shows whole values)")
        meta.add_column("record")
        meta.add_column("key")
        meta.add_column("value", overflow="fold")
        for name, values in info.metadata.items():
            for i, (key, value) in enumerate(values.items()):
                shown = value if len(value) <= 200 else value[:200] + "…"
                meta.add_row(escape(name) if i == 0 else "", escape(key), escape(shown))
        console.print(meta)
    return 0


def run_recover(args: argparse.Namespace) -> int:
    from rich.markup import escape

    from pshal.hal.logfile import recover
    from pshal.tools.output import stdout_console

    check_output(args.output, force=args.force, inputs=[args.input], option="OUT")
    report = recover(args.input, args.output)
    stdout_console().print(f"{escape(args.output)}: {report}")
    return 0


def run_views(args: argparse.Namespace) -> int:
    from rich.markup import escape

    from pshal.hal.recorder import add_views
    from pshal.tools.output import stdout_console

    check_output(args.output, force=args.force, inputs=[args.input], option="OUT")
    written = add_views(args.input, args.output, foxglove_hz=args.hz)
    stdout_console().print(f"{escape(args.output)}: a copy of {escape(args.input)} with "
                           f"{written} Foxglove view messages")
    return 0
