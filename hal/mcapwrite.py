"""A lean MCAP writer for the recorder's hot path.

``mcap.writer.Writer`` spends 7–25 µs of Python per message (a dataclass, a dozen small
writes, index bookkeeping); a recorded simulation writes ~60 messages per tick, which alone
cost more than the simulation. This writer packs each message record with one ``struct`` call
into the open chunk (≈1 µs) and uses :mod:`mcap.records` for every other record, so the file
layout is exactly what the mcap library writes: Header, then chunks (zstd, CRC of the
uncompressed data) each followed by its message indexes, metadata records between chunks,
DataEnd, and a summary (schemas, channels, statistics, chunk and metadata indexes, summary
offsets) with a CRC-checked footer. The tests read every file back with ``mcap.reader``.

Schema and channel records go into the chunk where they are first used, so a linear reader
of a truncated file meets them before their messages.

With ``background=True`` (the default) a closed chunk is compressed and written by a worker
thread (zstd and file writes release the GIL), so the caller's thread only packs records;
records reach the stream in the order they were given, and :meth:`flush` returns only once
everything given so far is in the OS.
"""

from __future__ import annotations

import queue
import struct
import threading
import zlib
from collections.abc import Callable
from typing import IO, Any

import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

MAGIC = b"\x89MCAP0\r\n"
_MESSAGE = struct.Struct("<BQHIQQ")          # opcode, length, channel, sequence, log, publish
_CHUNK_HEAD = struct.Struct("<BQQQQI")       # opcode, length, start, end, size, crc
_MESSAGE_OVERHEAD = _MESSAGE.size            # 31 bytes
_pack_message = _MESSAGE.pack
_U64 = struct.Struct("<Q")


class FastWriter:
    """Write an MCAP file to ``stream`` (not closed by :meth:`finish`)."""

    def __init__(self, stream: IO[bytes], *, profile: str, library: str,
                 chunk_size: int = 1 << 20, zstd_level: int = 1,
                 background: bool = True, time_offset_ns: int = 0) -> None:
        """``time_offset_ns`` is added to every message's log and publish time (a wall-time
        recording's Unix-epoch stamps)."""
        self._stream = stream
        self._time_offset = int(time_offset_ns)
        self._attachment_indexes: list[AttachmentIndex] = []
        self._chunk_size = chunk_size
        self._compressor = zstandard.ZstdCompressor(level=zstd_level)
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._counts: dict[int, int] = {}
        self._message_count = 0
        self._start = 0
        self._end = 0
        self._metadata_count = 0
        self._offset = 0
        self._reset_chunk()
        self._out(MAGIC)
        rb = RecordBuilder()
        Header(profile=profile, library=library).write(rb)
        self._out(rb.end())
        self._error: BaseException | None = None
        self._jobs: queue.Queue[Callable[[], None] | None] | None = None
        self._worker: threading.Thread | None = None
        if background:
            self._jobs = queue.Queue()
            self._worker = threading.Thread(target=self._work, name="pshal-mcap-writer",
                                            daemon=True)
            self._worker.start()

    # -- the worker -------------------------------------------------------------------------
    def _work(self) -> None:
        assert self._jobs is not None
        while True:
            job = self._jobs.get()
            try:
                if job is None:
                    return
                if self._error is None:
                    job()
            except BaseException as exc:  # handed to the caller's thread by _check
                self._error = exc
            finally:
                self._jobs.task_done()

    def _run(self, job: Callable[[], None]) -> None:
        """Do ``job`` (which writes to the stream) in order with every earlier one."""
        self._check()
        if self._jobs is None:
            try:
                job()
            except BaseException as exc:
                self._error = exc
                raise
        else:
            self._jobs.put(job)

    def _drain(self) -> None:
        if self._jobs is not None:
            self._jobs.join()
        self._check()

    def _check(self) -> None:
        if self._error is not None:   # sticky: every later call fails the same way
            raise self._error

    def _out(self, data: bytes) -> None:
        self._stream.write(data)
        self._offset += len(data)

    def _reset_chunk(self) -> None:
        self._parts: list[bytes] = []
        self._size = 0
        self._index: dict[int, list[int]] = {}
        self._chunk_messages = 0
        self._chunk_start = 0
        self._chunk_end = 0

    # -- records ----------------------------------------------------------------------------
    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas.append(schema)
        self._chunk_record(schema)
        return schema.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: dict[str, str] | None = None) -> int:
        channel = Channel(id=len(self._channels) + 1, topic=topic,
                          message_encoding=message_encoding, schema_id=schema_id,
                          metadata=dict(metadata or {}))
        self._channels.append(channel)
        self._chunk_record(channel)
        return channel.id

    def _chunk_record(self, record: Schema | Channel) -> None:
        rb = RecordBuilder()
        record.write(rb)
        data = rb.end()
        self._parts.append(data)
        self._size += len(data)

    def add_message(self, channel_id: int, log_time: int, data: bytes,
                    publish_time: int) -> None:
        """Append one message to the open chunk (cut when it exceeds ``chunk_size``)."""
        if self._time_offset:
            log_time += self._time_offset
            publish_time += self._time_offset
        n = len(data)
        size = self._size
        self._parts += (_pack_message(5, 22 + n, channel_id, 0, log_time, publish_time), data)
        index = self._index.get(channel_id)
        if index is None:
            self._index[channel_id] = [log_time, size]
        else:
            index += (log_time, size)
        size += _MESSAGE_OVERHEAD + n
        self._size = size
        self._added(log_time, 1)

    def add_messages(self, log_time: int, publish_time: int,
                     messages: list[tuple[int, bytes]]) -> None:
        """Append ``messages`` ((channel id, data) pairs) that share their times, in order:
        what :meth:`add_message` does for each, in one call (the chunk is cut after them)."""
        if not messages:
            return
        if self._time_offset:
            log_time += self._time_offset
            publish_time += self._time_offset
        parts, index, size = self._parts, self._index, self._size
        add = parts.append
        for channel_id, data in messages:
            n = len(data)
            add(_pack_message(5, 22 + n, channel_id, 0, log_time, publish_time))
            add(data)
            entry = index.get(channel_id)
            if entry is None:
                index[channel_id] = [log_time, size]
            else:
                entry += (log_time, size)
            size += _MESSAGE_OVERHEAD + n
        self._size = size
        self._added(log_time, len(messages))

    def _added(self, log_time: int, count: int) -> None:
        """``count`` messages at ``log_time`` went into the open chunk (its size already
        counted): widen the chunk's time span, cut it if it is full."""
        if self._chunk_messages:
            if log_time < self._chunk_start:
                self._chunk_start = log_time
            elif log_time > self._chunk_end:
                self._chunk_end = log_time
        else:
            self._chunk_start = self._chunk_end = log_time
        self._chunk_messages += count
        if self._size > self._chunk_size:
            self._finish_chunk()

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        rb = RecordBuilder()
        Metadata(name=name, metadata=dict(data)).write(rb)
        record = rb.end()

        def write() -> None:
            self._metadata_indexes.append(MetadataIndex(offset=self._offset,
                                                        length=len(record), name=name))
            self._metadata_count += 1
            self._out(record)

        self._run(write)

    def add_attachment(self, name: str, media_type: str, data: bytes, log_time: int,
                       create_time: int) -> None:
        """An attachment record (a file stored in the log), indexed in the summary."""
        rb = RecordBuilder()
        Attachment(log_time=log_time, create_time=create_time, name=name,
                   media_type=media_type, data=data).write(rb)
        record = rb.end()

        def write() -> None:
            self._attachment_indexes.append(AttachmentIndex(
                offset=self._offset, length=len(record), log_time=log_time,
                create_time=create_time, data_size=len(data), name=name,
                media_type=media_type))
            self._out(record)

        self._run(write)

    def _finish_chunk(self) -> None:
        if self._chunk_messages == 0:
            return
        raw = b"".join(self._parts)
        index, start, end = self._index, self._chunk_start, self._chunk_end
        count = self._chunk_messages
        self._reset_chunk()
        self._run(lambda: self._write_chunk(raw, index, start, end, count))

    def _write_chunk(self, raw: bytes, index: dict[int, list[int]], chunk_start: int,
                     chunk_end: int, count: int) -> None:
        compressed = self._compressor.compress(raw)
        crc = zlib.crc32(raw)
        body_len = 8 + 8 + 8 + 4 + 4 + 4 + 8 + len(compressed)   # see Chunk.write
        start_offset = self._offset
        self._out(_CHUNK_HEAD.pack(Opcode.CHUNK, body_len, chunk_start, chunk_end, len(raw),
                                   crc)
                  + struct.pack("<I", 4) + b"zstd" + _U64.pack(len(compressed)))
        self._out(compressed)
        chunk_length = self._offset - start_offset
        index_start = self._offset
        offsets: dict[int, int] = {}
        pieces = []
        position = index_start
        for channel_id, flat in index.items():
            entries = len(flat) // 2
            record = (struct.pack("<BQHI", Opcode.MESSAGE_INDEX, 2 + 4 + 16 * entries,
                                  channel_id, 16 * entries)
                      + struct.pack(f"<{len(flat)}Q", *flat))
            offsets[channel_id] = position
            position += len(record)
            pieces.append(record)
            self._counts[channel_id] = self._counts.get(channel_id, 0) + entries
        self._out(b"".join(pieces))
        if self._message_count == 0:
            self._start, self._end = chunk_start, chunk_end
        else:
            self._start = min(self._start, chunk_start)
            self._end = max(self._end, chunk_end)
        self._message_count += count
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=chunk_start, message_end_time=chunk_end,
            chunk_start_offset=start_offset, chunk_length=chunk_length,
            message_index_offsets=offsets, message_index_length=position - index_start,
            compression="zstd", compressed_size=len(compressed), uncompressed_size=len(raw)))

    def flush(self) -> None:
        """Close the open chunk (if it has messages) and flush the stream to the OS."""
        self._finish_chunk()
        self._drain()
        self._stream.flush()

    def finish(self) -> None:
        """Write the last chunk, the summary and the footer; stop the worker."""
        self._finish_chunk()
        self._drain()
        if self._jobs is not None and self._worker is not None:
            self._jobs.put(None)
            self._worker.join()
            self._jobs = None
        rb = RecordBuilder()
        DataEnd(0).write(rb)
        self._out(rb.end())
        summary_start = self._offset
        summary = RecordBuilder()
        groups: list[SummaryOffset] = []

        def group(opcode: Opcode, records: list[Any]) -> None:
            if not records:
                return
            begin = summary.count
            for record in records:
                record.write(summary)
            groups.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + begin,
                                        group_length=summary.count - begin))

        group(Opcode.SCHEMA, self._schemas)
        group(Opcode.CHANNEL, self._channels)
        group(Opcode.STATISTICS, [Statistics(
            attachment_count=len(self._attachment_indexes), channel_count=len(self._channels),
            channel_message_counts=dict(self._counts), chunk_count=len(self._chunk_indexes),
            message_count=self._message_count, message_end_time=self._end,
            message_start_time=self._start, metadata_count=self._metadata_count,
            schema_count=len(self._schemas))])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.ATTACHMENT_INDEX, self._attachment_indexes)
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        summary_offset_start = summary_start + summary.count
        for offset in groups:
            offset.write(summary)
        data = summary.end()
        crc = zlib.crc32(data)
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start,
                                     summary_offset_start), crc)
        self._out(data)
        rb = RecordBuilder()
        Footer(summary_start=summary_start, summary_offset_start=summary_offset_start,
               summary_crc=crc).write(rb)
        self._out(rb.end())
        self._out(MAGIC)
        self._stream.flush()
