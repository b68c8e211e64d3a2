"""Reading pshal logs: open and check a log, summarise it, and salvage a truncated one.

* :func:`open_log` — a finished pshal log, or a clear :class:`~hal.errors.LogError` saying why
  not (missing, not MCAP, truncated/unfinished, or MCAP without pshal's channels).
* :func:`log_info` — channels, counts, time span and metadata of any MCAP file, from its
  summary or, for a file that was never finished, by scanning its complete chunks.
* :func:`recover` — rewrite every complete, CRC-valid record of a truncated file into a valid,
  indexed MCAP file (like ``mcap recover``). A chunk that was cut, or whose CRC or compressed
  data is wrong, is dropped whole: recovery never invents a message.
* :func:`replacing` — how :func:`recover` and :func:`hal.recorder.add_views` write: into a
  temporary file beside the destination, moved into place only once complete, and never onto
  their own input.
"""

from __future__ import annotations

import io
import os
import secrets
import struct
import zlib
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import SeekingReader, make_reader
from mcap.records import (
    Attachment,
    Channel,
    Chunk,
    Header,
    Message,
    MessageIndex,
    Metadata,
    Schema,
)
from mcap.summary import Summary
from mcap.writer import CompressionType, Writer

from pshal.hal import logschema as ls
from pshal.hal.errors import LogError

MAGIC = b"\x89MCAP0\r\n"
_RECORD = struct.Struct("<BQ")
_MESSAGE_HEAD = struct.Struct("<HIQQ")
_ERRORS = (McapError, struct.error, ValueError, UnicodeDecodeError, zstandard.ZstdError,
           EOFError, IndexError, KeyError, OverflowError)


def _read_magic(path: Path) -> IO[bytes]:
    try:
        f = open(path, "rb")  # noqa: SIM115 - returned to the caller, who closes it
    except FileNotFoundError:
        raise LogError(f"log {str(path)!r} does not exist") from None
    except OSError as exc:
        raise LogError(f"cannot read log {str(path)!r}: {exc.strerror}") from None
    head = f.read(len(MAGIC))
    if head != MAGIC:
        f.close()
        what = "an empty file" if not head else "not an MCAP file (wrong magic bytes)"
        raise LogError(f"{str(path)!r} is {what}; expected an MCAP log written by pshal")
    f.seek(0)
    return f


def _bare(f: IO[bytes]) -> bool:
    """Whether an MCAP file (``f``, its magic bytes checked) holds no complete record."""
    f.seek(len(MAGIC))
    head = f.read(9)
    size = f.seek(0, io.SEEK_END)
    f.seek(0)
    return len(head) < 9 or len(MAGIC) + 9 + int.from_bytes(head[1:], "little") > size


def _bare_error(path: Path) -> LogError:
    return LogError(f"{str(path)!r} has MCAP's magic bytes but no complete record after them "
                    "(the recording stopped before anything was written); there is nothing "
                    "in it to read or recover")


@dataclass
class RobotInfo:
    """What the recorder noted about one robot (metadata ``pshal.robot.<name>``)."""

    name: str
    id: int
    index: int
    count: int | None
    addresses: tuple[str, ...]
    extra: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def from_metadata(cls, data: dict[str, str]) -> RobotInfo:
        extra = {k: ls.loads(v) for k, v in data.items()
                 if k not in ("name", "id", "index", "count", "addresses")}
        return cls(data["name"], int(data["id"]), int(data.get("index", data["id"])),
                   int(data["count"]) if "count" in data else None,
                   tuple(ls.loads(data["addresses"])), extra)


class PshalLog:
    """A finished pshal log opened for reading (see :func:`open_log`). Close it when done."""

    def __init__(self, path: Path, stream: IO[bytes], reader: SeekingReader, summary: Summary,
                 header: Header, metadata: dict[str, dict[str, str]]) -> None:
        self.path = path
        self._stream = stream
        self.reader = reader
        self.summary = summary
        self.header = header
        self.metadata = metadata
        self.channels: dict[int, Channel] = dict(summary.channels)
        self.schemas: dict[int, Schema] = dict(summary.schemas)
        self.topics = {c.topic: c for c in self.channels.values()}
        robots = [RobotInfo.from_metadata(v) for k, v in metadata.items()
                  if k.startswith(ls.ROBOT_METADATA_PREFIX)]
        self.robots: list[RobotInfo] = sorted(robots, key=lambda r: r.index)

    @property
    def run(self) -> dict[str, str]:
        return self.metadata.get(ls.RUN_METADATA, {})

    def count(self, topic: str) -> int:
        stats = self.summary.statistics
        channel = self.topics.get(topic)
        if stats is None or channel is None:
            return 0
        return int(stats.channel_message_counts.get(channel.id, 0))

    def messages(self, topics: list[str] | None = None) -> Iterator[tuple[Channel, Message]]:
        """Messages in file order (= the order the recorder observed them).

        Reads the chunks the index lists and unpacks message records with ``struct``
        directly (about ten times faster than ``mcap.reader``'s generic record parsing)."""
        wanted = None if topics is None else {c.id for c in self.channels.values()
                                                if c.topic in topics}
        channels = self.channels
        stream = self._stream
        decompress = zstandard.ZstdDecompressor().decompress
        unpack_record = _RECORD.unpack_from
        unpack_message = _MESSAGE_HEAD.unpack_from
        try:
            for ci in sorted(self.summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
                stream.seek(ci.chunk_start_offset)
                record = stream.read(ci.chunk_length)
                chunk = Chunk.read(_stream(memoryview(record)[9:]))
                raw = _decompressed(chunk, decompress)
                pos, end = 0, len(raw)
                while pos < end:
                    opcode, length = unpack_record(raw, pos)
                    body = pos + 9
                    pos = body + length
                    if opcode != Opcode.MESSAGE:
                        continue
                    channel_id, sequence, log_time, publish_time = unpack_message(raw, body)
                    if wanted is not None and channel_id not in wanted:
                        continue
                    yield channels[channel_id], Message(channel_id, log_time,
                                                        raw[body + 22:pos], publish_time,
                                                        sequence)
        except _ERRORS as exc:
            raise LogError(f"log {str(self.path)!r} is damaged: {exc}; try "
                           "'pshal log recover'") from None

    def close(self) -> None:
        self._stream.close()

    def __enter__(self) -> PshalLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_log(path: str | Path) -> PshalLog:
    """Open a finished pshal log, or raise :class:`LogError` naming what is wrong with it."""
    p = Path(path)
    stream = _read_magic(p)
    try:
        reader = make_reader(stream)
        assert isinstance(reader, SeekingReader)
        header = reader.get_header()
        summary = reader.get_summary()
        if summary is None or summary.statistics is None:
            raise McapError("no summary section")
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    except (*_ERRORS, OSError) as exc:   # OSError: a file too short to seek to its footer
        bare = _bare(stream)
        stream.close()
        if bare:
            raise _bare_error(p) from None
        why = str(exc) or type(exc).__name__
        raise LogError(f"log {str(p)!r} is truncated or was never finished ({why}); salvage "
                       f"it with 'pshal log recover {p} OUT.mcap'") from None
    schemas = {s.name for s in summary.schemas.values()}
    if ls.RUN_METADATA in metadata and not summary.channels:
        stream.close()
        raise LogError(f"{str(p)!r} is a pshal log with nothing recorded in it (no channels: "
                       "the recording stopped before its first hand-over to the writer)")
    if ls.RUN_METADATA not in metadata or not any(s.startswith("pshal.") for s in schemas):
        stream.close()
        topics = ", ".join(sorted(c.topic for c in summary.channels.values())[:6]) or "none"
        raise LogError(f"{str(p)!r} is an MCAP file but not a pshal log (written by "
                       f"{header.library or 'an unknown library'!r}; channels: {topics}); "
                       "it has no pshal channels to replay")
    return PshalLog(p, stream, reader, summary, header, metadata)


# -- linear scanning of possibly damaged files ------------------------------------------------

@dataclass
class ScanResult:
    """Every complete, valid record of a file, in file order."""

    header: Header | None = None
    records: list[Schema | Channel | Message | Metadata | Attachment] = field(
        default_factory=list)
    chunks: int = 0
    bad_chunks: int = 0
    bytes_total: int = 0
    bytes_used: int = 0
    finished: bool = False       # the data section ended properly (DataEnd seen)


def _body(data: memoryview, pos: int) -> tuple[int, memoryview, int] | None:
    if pos + 9 > len(data):
        return None
    opcode = data[pos]
    length = int.from_bytes(data[pos + 1:pos + 9], "little")
    end = pos + 9 + length
    if end > len(data):
        return None
    return opcode, data[pos + 9:end], end


def _stream(body: memoryview) -> ReadDataStream:
    return ReadDataStream(io.BytesIO(body))


def _parse_simple(opcode: int, body: memoryview
                  ) -> Schema | Channel | Message | Metadata | Attachment | Header | None:
    if opcode == Opcode.SCHEMA:
        return Schema.read(_stream(body))
    if opcode == Opcode.CHANNEL:
        return Channel.read(_stream(body))
    if opcode == Opcode.MESSAGE:
        if len(body) < 22:
            raise ValueError("short message record")
        return Message.read(_stream(body), len(body))
    if opcode == Opcode.METADATA:
        return Metadata.read(_stream(body))
    if opcode == Opcode.ATTACHMENT:
        return Attachment.read(_stream(body))
    if opcode == Opcode.HEADER:
        return Header.read(_stream(body))
    return None


def _decompressed(chunk: Chunk, zstd_decompress: Any) -> bytes:
    """A chunk's records, uncompressed (``zstd_decompress``: a zstandard decompressor's
    ``decompress``, kept by callers that read many chunks)."""
    if chunk.compression == "zstd":
        raw: bytes = zstd_decompress(chunk.data, max_output_size=chunk.uncompressed_size)
        return raw
    if chunk.compression == "":
        return chunk.data
    if chunk.compression == "lz4":
        import lz4.frame

        raw = lz4.frame.decompress(chunk.data)
        return raw
    raise ValueError(f"unsupported chunk compression {chunk.compression!r}")


def _chunk_records(body: memoryview) -> list[Schema | Channel | Message]:
    chunk = Chunk.read(_stream(body))
    raw = _decompressed(chunk, zstandard.ZstdDecompressor().decompress)
    if len(raw) != chunk.uncompressed_size:
        raise ValueError("chunk size mismatch")
    if chunk.uncompressed_crc != 0 and zlib.crc32(raw) != chunk.uncompressed_crc:
        raise ValueError("chunk CRC mismatch")
    inner = memoryview(raw)
    out: list[Schema | Channel | Message] = []
    pos = 0
    while pos < len(inner):
        got = _body(inner, pos)
        if got is None:
            raise ValueError("record cut inside a chunk")
        opcode, rec_body, pos = got
        record = _parse_simple(opcode, rec_body)
        if isinstance(record, (Schema, Channel, Message)):
            out.append(record)
    return out


def scan(path: str | Path) -> ScanResult:
    """Read every complete record of a possibly truncated file; never raises on damage
    (only :class:`LogError` for a file that is not MCAP at all)."""
    p = Path(path)
    with _read_magic(p) as f:
        data = memoryview(f.read())
    result = ScanResult(bytes_total=len(data))
    pos = len(MAGIC)
    while True:
        got = _body(data, pos)
        if got is None:
            break
        opcode, body, end = got
        if opcode == Opcode.DATA_END:
            result.finished = True
            result.bytes_used = end
            break
        try:
            if opcode == Opcode.CHUNK:
                result.chunks += 1
                result.records.extend(_chunk_records(body))
            else:
                record = _parse_simple(opcode, body)
                if isinstance(record, Header):
                    result.header = record
                elif record is not None:
                    result.records.append(record)
        except _ERRORS:
            if opcode == Opcode.CHUNK:
                result.bad_chunks += 1
        pos = end
        result.bytes_used = end
    return result


@dataclass(frozen=True)
class RecoveryReport:
    messages: int
    chunks: int
    bad_chunks: int
    metadata: int
    bytes_salvaged: int
    bytes_total: int
    start_ns: int | None
    end_ns: int | None
    cut: int = 0
    """Messages of the last tick left out: it may have been cut short (some robots'
    commands lost), and a replay of it would report a divergence that never was."""

    def __str__(self) -> str:
        span = ("" if self.start_ns is None or self.end_ns is None else
                f", {self.start_ns / 1e9:.3f}–{self.end_ns / 1e9:.3f} s")
        cut = (f"; the last tick left out ({self.cut} messages), the log ends at its last "
               "complete one" if self.cut else "")
        return (f"saved {self.messages} messages from {self.chunks - self.bad_chunks} of "
                f"{self.chunks} chunks ({self.bytes_salvaged} of {self.bytes_total} bytes"
                f"{span}; {self.metadata} metadata records{cut})")


def recover(src: str | Path, dst: str | Path) -> RecoveryReport:
    """Write every complete record of ``src`` into a valid, indexed MCAP file ``dst``.

    ``dst`` appears only when it is complete (see :func:`replacing`); ``src`` is never
    written, and a ``dst`` that is ``src`` (or a link to it) is a :class:`LogError`."""
    src_p, dst_p = Path(src), Path(dst)
    refuse_input(src_p, dst_p, "recover")
    result = scan(src_p)
    if result.header is None and not result.records:
        raise _bare_error(src_p)
    schema_ids: dict[int, int] = {}
    channel_ids: dict[int, int] = {}
    # A data section that ended properly (only the summary lost) holds whole ticks only.
    records = result.records if result.finished else _complete_ticks(result.records)
    cut = sum(isinstance(r, Message) for r in result.records) - sum(
        isinstance(r, Message) for r in records)
    messages = metadata = 0
    start: int | None = None
    end: int | None = None
    with replacing(dst_p, src_p, "recover") as part, open(part, "wb") as out:
        writer = Writer(out, compression=CompressionType.ZSTD)
        header = result.header
        writer.start(profile=header.profile if header else "",
                     library=header.library if header else "pshal recover")
        for record in records:
            if isinstance(record, Schema):
                if record.id not in schema_ids:
                    schema_ids[record.id] = writer.register_schema(record.name, record.encoding,
                                                                   record.data)
            elif isinstance(record, Channel):
                if record.id not in channel_ids and (record.schema_id == 0
                                                     or record.schema_id in schema_ids):
                    channel_ids[record.id] = writer.register_channel(
                        record.topic, record.message_encoding,
                        schema_ids.get(record.schema_id, 0), dict(record.metadata))
            elif isinstance(record, Message):
                channel = channel_ids.get(record.channel_id)
                if channel is None:
                    continue  # its channel record was lost: the message cannot be decoded
                writer.add_message(channel, record.log_time, record.data, record.publish_time,
                                   record.sequence)
                messages += 1
                start = record.log_time if start is None else min(start, record.log_time)
                end = record.log_time if end is None else max(end, record.log_time)
            elif isinstance(record, Metadata):
                writer.add_metadata(record.name, dict(record.metadata))
                metadata += 1
            elif isinstance(record, Attachment):
                writer.add_attachment(record.create_time, record.log_time, record.name,
                                      record.media_type, record.data)
        writer.finish()
    return RecoveryReport(messages, result.chunks, result.bad_chunks, metadata,
                          result.bytes_used, result.bytes_total, start, end, cut)


def _complete_ticks(records: list[Any]) -> list[Any]:
    """``records`` without the messages from the last tick marker on: a recording writes a
    tick's marker, then what the tick observed and commanded, so every tick before the last
    is whole, and the last may not be. (Schemas, channels, metadata and attachments stay.)"""
    ticks = {r.id for r in records if isinstance(r, Channel) and r.topic == ls.TICK_TOPIC}
    last = max((i for i, r in enumerate(records)
                if isinstance(r, Message) and r.channel_id in ticks), default=None)
    if last is None:
        return records
    return [r for i, r in enumerate(records) if i < last or not isinstance(r, Message)]


# -- writing a log from another one -----------------------------------------------------------

def _same_file(a: Path, b: Path) -> bool:
    if a.exists() and b.exists():
        return os.path.samefile(a, b)
    return a.resolve() == b.resolve()


def refuse_input(src: Path, dst: Path, what: str) -> None:
    """A :class:`LogError` if ``dst`` is the file ``src`` (by any name: ``./x``, a symlink, a
    hard link), which writing would destroy before it is read."""
    if _same_file(src, dst):
        raise LogError(f"{what} would overwrite its input {str(src)!r} (the output "
                       f"{str(dst)!r} is the same file); name another output")


@contextmanager
def replacing(dst: Path, src: Path, what: str) -> Iterator[Path]:
    """A new temporary file beside ``dst`` to write; moved onto ``dst`` (replacing any file
    there) when the block ends normally, deleted if it raises. So a failure midway leaves
    no partial ``dst``, and whatever was at ``dst`` is kept until the new file is whole.

        with replacing(Path("out.mcap"), Path("in.mcap"), "recover") as part:
            part.write_bytes(data)
    """
    refuse_input(src, dst, what)
    if dst.is_dir():
        raise LogError(f"cannot write {str(dst)!r}: it is a directory")
    part = None
    for _ in range(8):
        candidate = dst.with_name(f".{dst.name}.{secrets.token_hex(4)}.part")
        try:
            open(candidate, "xb").close()   # created empty; the caller writes it
        except FileExistsError:
            continue
        except OSError as exc:
            raise LogError(f"cannot write {str(dst)!r}: {exc.strerror}") from None
        part = candidate
        break
    if part is None:  # pragma: no cover - eight random names all taken
        raise LogError(f"cannot write {str(dst)!r}: no free temporary name beside it")
    try:
        yield part
    except BaseException:
        part.unlink(missing_ok=True)
        raise
    try:
        os.replace(part, dst)
    except OSError as exc:
        part.unlink(missing_ok=True)
        raise LogError(f"cannot write {str(dst)!r}: {exc.strerror or exc}") from None


# -- summaries --------------------------------------------------------------------------------

@dataclass
class ChannelInfo:
    topic: str
    schema: str
    encoding: str
    count: int
    start_ns: int | None
    end_ns: int | None


@dataclass
class LogInfo:
    path: Path
    profile: str
    library: str
    finished: bool
    channels: list[ChannelInfo]
    metadata: dict[str, dict[str, str]]
    chunks: int

    @property
    def messages(self) -> int:
        return sum(c.count for c in self.channels)

    @property
    def start_ns(self) -> int | None:
        starts = [c.start_ns for c in self.channels if c.start_ns is not None]
        return min(starts) if starts else None

    @property
    def end_ns(self) -> int | None:
        ends = [c.end_ns for c in self.channels if c.end_ns is not None]
        return max(ends) if ends else None

    @property
    def is_pshal(self) -> bool:
        return ls.RUN_METADATA in self.metadata


def _finished_reader(path: Path) -> tuple[IO[bytes], SeekingReader, Summary] | None:
    stream = _read_magic(path)
    try:
        reader = make_reader(stream)
        assert isinstance(reader, SeekingReader)
        summary = reader.get_summary()
        if summary is not None and summary.statistics is not None:
            return stream, reader, summary
    except (*_ERRORS, OSError):   # OSError: a file too short to seek to its footer
        pass
    stream.close()
    return None


def log_info(path: str | Path) -> LogInfo:
    """Summarise any MCAP file; an unfinished one is scanned (only complete chunks count)."""
    p = Path(path)
    opened = _finished_reader(p)
    if opened is not None:
        stream, reader, summary = opened
        with stream:
            return _info_from_summary(p, reader, summary)
    result = scan(p)
    if result.header is None and not result.records:
        raise _bare_error(p)
    schemas: dict[int, str] = {}
    chans: dict[int, ChannelInfo] = {}
    meta: dict[str, dict[str, str]] = {}
    for record in result.records:
        if isinstance(record, Schema):
            schemas[record.id] = record.name
        elif isinstance(record, Channel):
            chans.setdefault(record.id, ChannelInfo(record.topic,
                                                    schemas.get(record.schema_id, ""),
                                                    record.message_encoding, 0, None, None))
        elif isinstance(record, Message) and record.channel_id in chans:
            c = chans[record.channel_id]
            c.count += 1
            t = record.log_time
            c.start_ns = t if c.start_ns is None else min(c.start_ns, t)
            c.end_ns = t if c.end_ns is None else max(c.end_ns, t)
        elif isinstance(record, Metadata):
            meta[record.name] = dict(record.metadata)
    header = result.header
    return LogInfo(p, header.profile if header else "", header.library if header else "",
                   False, [chans[k] for k in sorted(chans)], meta, result.chunks)


def _info_from_summary(p: Path, reader: SeekingReader, summary: Summary) -> LogInfo:
    try:
        header = reader.get_header()
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    except _ERRORS as exc:
        raise LogError(f"log {str(p)!r} is damaged: {exc}") from None
    spans: dict[int, list[int]] = {}
    try:
        stream = reader._stream
        for ci in summary.chunk_indexes:
            for cid, offset in ci.message_index_offsets.items():
                stream.seek(offset)
                head = stream.read(9)
                if len(head) < 9 or head[0] != Opcode.MESSAGE_INDEX:
                    raise ValueError(f"no message index at byte {offset}")
                body = stream.read(int.from_bytes(head[1:9], "little"))
                times = MessageIndex.read(_stream(memoryview(body))).records
                if times:
                    lo = min(t for t, _ in times)
                    hi = max(t for t, _ in times)
                    span = spans.setdefault(cid, [lo, hi])
                    span[0], span[1] = min(span[0], lo), max(span[1], hi)
    except _ERRORS as exc:
        raise LogError(f"log {str(p)!r} has a damaged index: {exc}") from None
    stats = summary.statistics
    channels = []
    for cid, ch in sorted(summary.channels.items()):
        schema = summary.schemas.get(ch.schema_id)
        span_or_none = spans.get(cid)
        channels.append(ChannelInfo(
            ch.topic, schema.name if schema else "", ch.message_encoding,
            int(stats.channel_message_counts.get(cid, 0)) if stats else 0,
            span_or_none[0] if span_or_none else None,
            span_or_none[1] if span_or_none else None))
    return LogInfo(p, header.profile, header.library, True, channels, metadata,
                   len(summary.chunk_indexes))
