"""Where a recording's messages go: the :class:`LogSink` seam, and the in-process MCAP file.

A :class:`~hal.recorder.Recorder` hands every message to one sink: channels are declared once
(by topic, with a schema name of :mod:`hal.logschema`), then messages are written on them as
bytes with their log and publish times (integer ns). :class:`McapSink` writes an MCAP file in
this process (what ``writer="inline"`` and the writer process itself use); the writer process
(:mod:`hal.logwriter`) is the other way a recorder reaches a file. A live view (a Foxglove
WebSocket server) is one more sink::

    sink = McapSink("run.mcap")
    laser = sink.channel("/r0/laser:0", "pshal.LaserData", {"robot": "r0"})
    sink.write(laser, payload, log_ns=100_000_000, publish_ns=100_000_000)
    sink.metadata("pshal.run", {"seed": "3"})
    sink.attachment("world.yaml", text, "text/plain", log_ns=0)
    sink.flush()                  # a valid MCAP prefix on disk: survives kill -9
    sink.close()                  # summary and index

A sink is used from one thread at a time (the recorder holds a lock around it).
"""

from __future__ import annotations

import os
import time
from collections.abc import Mapping
from datetime import UTC, datetime
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import IO, Any, Protocol

from pshal.hal import logschema as ls
from pshal.hal.errors import LogError
from pshal.hal.mcapwrite import FastWriter


class LogSink(Protocol):
    """What a recording writes to (see the module docstring)."""

    def channel(self, topic: str, schema: str, metadata: Mapping[str, str]) -> int:
        """Declare ``topic`` (once) with the schema named ``schema`` (its encodings and data
        from :func:`hal.logschema.schema_record`); returns its id for :meth:`write`."""
        ...

    def write(self, channel: int, payload: bytes, log_ns: int, publish_ns: int) -> None:
        """One message, already encoded for its channel's schema."""
        ...

    def metadata(self, name: str, data: Mapping[str, str]) -> None:
        """A named record of string pairs (the run's description, each robot's)."""
        ...

    def attachment(self, name: str, data: bytes, media_type: str, log_ns: int) -> None:
        """A file stored beside the messages (the world or robot file, the options)."""
        ...

    def flush(self) -> None:
        """Hand everything written so far on (to the OS, the network)."""
        ...

    def close(self) -> None:
        """Finish (an MCAP file: its summary and index). Safe to call more than once."""
        ...


def pshal_version() -> str:
    try:
        return version("pshal")
    except PackageNotFoundError:  # pragma: no cover - running from a bare checkout
        return "unknown"


def metadata_value(value: Any) -> str:
    """A metadata value as stored: a string as it is, anything else as JSON."""
    return value if isinstance(value, str) else ls.dumps(value).decode()


def run_record(metadata: Mapping[str, Any] | None, time_offset_ns: int) -> dict[str, str]:
    """The run's metadata record (:data:`hal.logschema.RUN_METADATA`): pshal's version, the
    creation time, the JSON library, the time offset, then ``metadata``."""
    run = {"pshal_version": pshal_version(),
           "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
           "json_library": ls.JSON_LIBRARY, "time_offset_ns": str(int(time_offset_ns))}
    run.update({str(k): metadata_value(v) for k, v in (metadata or {}).items()})
    return run


def create_log(path: Path, overwrite: bool) -> IO[bytes]:
    """The log file, opened for writing: created, or (``overwrite``) truncated; a
    :class:`LogError` naming it if it exists (a log is never replaced by accident) or
    cannot be written."""
    try:
        # "xb" creates the file or fails, in one step: no window in which another
        # program's file at the same path could be truncated.
        return open(path, "wb" if overwrite else "xb")
    except FileExistsError:
        if path.is_dir():
            raise LogError(f"cannot write log {str(path)!r}: it is a directory") from None
        raise LogError(f"log {str(path)!r} exists; a recording never replaces a file "
                       "unless told to (overwrite=True; on the command line, --force)"
                       ) from None
    except OSError as exc:
        raise LogError(f"cannot write log {str(path)!r}: {exc.strerror}") from None


class McapSink:
    """An MCAP file written in this process (zstd chunks of ``chunk_size`` bytes; see
    :class:`~hal.mcapwrite.FastWriter` for ``zstd_level``, ``background`` and
    ``time_offset_ns``). The header is on disk at once, so the file is a valid MCAP prefix
    from the start."""

    def __init__(self, path: str | Path, *, overwrite: bool = False, chunk_size: int = 1 << 20,
                 zstd_level: int = -5, background: bool = False, time_offset_ns: int = 0,
                 library: str = "pshal") -> None:
        self.path = Path(path)
        self._file = create_log(self.path, overwrite)
        self.writer = FastWriter(self._file, profile=ls.PROFILE, library=library,
                                 chunk_size=chunk_size, background=background,
                                 zstd_level=zstd_level, time_offset_ns=time_offset_ns)
        self._schemas: dict[str, int] = {}
        self.channels: dict[str, int] = {}
        """Channel id by topic."""
        self.messages = 0
        self.closed = False
        self._file.flush()

    def channel(self, topic: str, schema: str, metadata: Mapping[str, str]) -> int:
        known = self.channels.get(topic)
        if known is not None:
            return known
        schema_encoding, message_encoding, data = ls.schema_record(schema)
        schema_id = self._schemas.get(schema)
        if schema_id is None:
            schema_id = self._schemas[schema] = self.writer.register_schema(
                schema, schema_encoding, data)
        channel = self.channels[topic] = self.writer.register_channel(
            topic, message_encoding, schema_id, dict(metadata))
        return channel

    def write(self, channel: int, payload: bytes, log_ns: int, publish_ns: int) -> None:
        self.writer.add_message(channel, log_ns, payload, publish_ns)
        self.messages += 1

    def write_many(self, log_ns: int, publish_ns: int, messages: list[tuple[int, bytes]]
                   ) -> None:
        """Several (channel, payload) messages that share their times, in one call."""
        self.writer.add_messages(log_ns, publish_ns, messages)
        self.messages += len(messages)

    def metadata(self, name: str, data: Mapping[str, str]) -> None:
        self.writer.add_metadata(name, dict(data))

    def attachment(self, name: str, data: bytes, media_type: str, log_ns: int) -> None:
        self.writer.add_attachment(name, media_type, bytes(data), log_ns, time.time_ns())

    def flush(self) -> None:
        """Cut the open chunk and hand everything to the OS (survives ``kill -9``)."""
        self.writer.flush()

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        try:
            self.writer.finish()
            self._file.flush()
            os.fsync(self._file.fileno())
        finally:
            self._file.close()
