"""The recorder's lean MCAP writer writes what the mcap library reads, in order, from either
thread."""

from __future__ import annotations

import io
from typing import Any

import pytest
from mcap.reader import make_reader

from pshal.hal.mcapwrite import FastWriter


def write_sample_file(stream: io.BytesIO | Any, background: bool) -> None:
    w = FastWriter(stream, profile="test", library="pshal-test", chunk_size=300,
                   background=background)
    schema = w.register_schema("pshal.Tick", "jsonschema", b"{}")
    a = w.register_channel("/a", "json", schema, {"robot": "r0"})
    w.add_metadata("first", {"k": "v"})
    b = w.register_channel("/b", "json", schema)
    for i in range(50):
        w.add_message(a, 1000 + i, b'{"i":%d}' % i, 1000 + i)
        if i % 3 == 0:
            w.add_message(b, 2000 - i, b'{"j":%d}' % i, 5)
        if i == 25:
            w.add_metadata("middle", {"i": "25"})
            w.flush()
    w.finish()


def test_the_mcap_library_reads_back_every_message_index_and_metadata_record() -> None:
    buf = io.BytesIO()
    write_sample_file(buf, background=False)
    buf.seek(0)
    reader = make_reader(buf)
    summary = reader.get_summary()
    assert summary is not None and summary.statistics is not None
    stats = summary.statistics
    assert stats.message_count == 50 + 17
    assert stats.channel_message_counts == {1: 50, 2: 17}
    assert (stats.message_start_time, stats.message_end_time) == (1000, 2000)
    assert stats.chunk_count == len(summary.chunk_indexes) > 3
    assert [m.name for m in reader.iter_metadata()] == ["first", "middle"]
    assert reader.get_header().library == "pshal-test"
    b_times = [m.log_time for _, _, m in reader.iter_messages(topics=["/b"])]
    assert b_times == sorted(2000 - i for i in range(0, 50, 3))
    a_payloads = [m.data for _, c, m in reader.iter_messages(topics=["/a"])]
    assert a_payloads == [b'{"i":%d}' % i for i in range(50)]
    assert summary.channels[1].metadata == {"robot": "r0"}


def test_the_background_writer_writes_the_same_bytes() -> None:
    here, there = io.BytesIO(), io.BytesIO()
    write_sample_file(here, background=False)
    write_sample_file(there, background=True)
    assert here.getvalue() == there.getvalue()


class _FailingStream(io.BytesIO):
    def __init__(self, fail_after: int) -> None:
        super().__init__()
        self.fail_after = fail_after

    def write(self, data: Any) -> int:
        if self.tell() + len(data) > self.fail_after:
            raise OSError(28, "No space left on device")
        return super().write(data)


@pytest.mark.parametrize("background", [False, True])
def test_a_write_error_reaches_the_caller_and_stays(background: bool) -> None:
    w = FastWriter(_FailingStream(500), profile="", library="", chunk_size=100,
                   background=background)
    channel = w.register_channel("/a", "json", w.register_schema("x", "jsonschema", b"{}"))
    with pytest.raises(OSError, match="No space"):
        for i in range(100):
            w.add_message(channel, i, b"x" * 50, i)
        w.flush()
    with pytest.raises(OSError, match="No space"):
        w.flush()
