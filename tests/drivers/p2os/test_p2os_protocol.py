"""drivers.p2os.protocol: every worked byte example of p2os.md, round trips, the stream parser."""

from __future__ import annotations

import itertools
from collections.abc import Callable

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pshal.drivers.p2os import protocol as p


def h(text: str) -> bytes:
    return bytes.fromhex(text.replace(" ", ""))


# -- worked examples (p2os.md §3.5, §3.6, §3.7) ----------------------------------------------

WORKED_COMMANDS: list[tuple[str, Callable[[], bytes], str]] = [
    ("SYNC0", p.sync0, "FA FB 03 00 00 00"),
    ("PULSE", p.pulse, "FA FB 03 00 00 00"),
    ("SYNC1", p.sync1, "FA FB 03 01 00 01"),
    ("OPEN", p.open_, "FA FB 03 01 00 01"),
    ("SYNC2", p.sync2, "FA FB 03 02 00 02"),
    ("CLOSE", p.close, "FA FB 03 02 00 02"),
    ("STOP", p.stop, "FA FB 03 1D 00 1D"),
    ("ENABLE 1", lambda: p.enable(True), "FA FB 06 04 3B 01 00 05 3B"),
    ("ENABLE 0", lambda: p.enable(False), "FA FB 06 04 3B 00 00 04 3B"),
    ("SONAR 1", lambda: p.sonar(True), "FA FB 06 1C 3B 01 00 1D 3B"),
    ("VEL +200", lambda: p.vel(200), "FA FB 06 0B 3B C8 00 D3 3B"),
    ("VEL -200", lambda: p.vel(-200), "FA FB 06 0B 1B C8 00 D3 1B"),
    ("RVEL +10", lambda: p.rvel(10), "FA FB 06 15 3B 0A 00 1F 3B"),
    ("RVEL -30", lambda: p.rvel(-30), "FA FB 06 15 1B 1E 00 33 1B"),
    ("HEAD 90", lambda: p.head(90), "FA FB 06 0C 3B 5A 00 66 3B"),
    ("SETV 400", lambda: p.setv(400), "FA FB 06 06 3B 90 01 96 3C"),
    ("CONFIG 1", lambda: p.config(1), "FA FB 06 12 3B 01 00 13 3B"),
    ("VEL2 R=10 L=9", lambda: p.vel2(10, 9), "FA FB 06 20 3B 0A 09 2A 44"),
    ("SETO as Player sends it", p.seto, "FA FB 04 07 3B 07 3B"),
]


@pytest.mark.parametrize(("name", "encode", "expected"), WORKED_COMMANDS,
                         ids=[c[0] for c in WORKED_COMMANDS])
def test_worked_command_packets_are_byte_exact(
        name: str, encode: Callable[[], bytes], expected: str) -> None:
    assert encode() == h(expected)


def test_checksum_of_vel_200_is_pairwise_sum() -> None:
    # 0x0B3B + 0xC800 = 0xD33B
    assert p.checksum(h("0B 3B C8 00")) == 0xD33B


def test_checksum_of_odd_length_xors_last_byte_into_low_byte() -> None:
    assert p.checksum(h("0B 3B C8")) == 0x0B3B ^ 0xC8


SYNC2_REPLY = h("FA FB 18 02 4D 79 52 6F 62 6F 74 00 50 69 6F 6E 65 65 72 00"
                " 70 32 64 78 00 42 DF")


def test_sync2_reply_worked_example_encodes_byte_exact() -> None:
    data = p.encode_sync2_reply(p.RobotId("MyRobot", "Pioneer", "p2dx"))
    assert p.encode_packet(data) == SYNC2_REPLY


def test_sync2_reply_worked_example_decodes_to_name_class_subclass() -> None:
    robot = p.decode_sync2_reply(p.decode_packet(SYNC2_REPLY))
    assert robot == p.RobotId("MyRobot", "Pioneer", "p2dx")


WORKED_SIP = h("FA FB 21 32 E8 03 F4 01 00 04 64 00 78 00 79 00 01 00 04 01 00 2D 02 00 E8 03"
               " 03 D0 07 00 00 80 00 00 BF 2A")
WORKED_SIP_FIELDS = p.Sip(
    status=0x32, xpos=1000, ypos=500, thpos=1024, lvel=100, rvel=120, battery=121,
    stall_lo=0x00, stall_hi=0x01, control=1024, flags=0x0001, compass=45,
    sonars=((0, 1000), (3, 2000)), timer=0, analog=128, digin=0, digout=0)


def test_worked_sip_decodes_to_its_fields() -> None:
    assert p.decode_sip(p.decode_packet(WORKED_SIP)) == WORKED_SIP_FIELDS


def test_worked_sip_encodes_byte_exact() -> None:
    assert p.encode_packet(p.encode_sip(WORKED_SIP_FIELDS)) == WORKED_SIP


def test_worked_sip_checksum_is_bf2a() -> None:
    assert p.checksum(p.decode_packet(WORKED_SIP)) == 0xBF2A


def test_worked_sip_reports_right_wheel_stall_and_motors_enabled() -> None:
    sip = p.decode_sip(p.decode_packet(WORKED_SIP))
    assert (sip.right_stall, sip.left_stall, sip.stall, sip.motors_enabled) == (
        True, False, True, True)


# -- errors ----------------------------------------------------------------------------------


def test_decode_packet_rejects_a_bad_checksum_naming_both_values() -> None:
    bad = WORKED_SIP[:-1] + b"\x00"
    with pytest.raises(p.ProtocolError, match="checksum 0xbf00; computed 0xbf2a"):
        p.decode_packet(bad)


def test_decode_packet_rejects_a_missing_header() -> None:
    with pytest.raises(p.ProtocolError, match="FA FB"):
        p.decode_packet(b"\xfa\xfa" + p.sync0()[2:])


def test_decode_packet_rejects_a_count_that_disagrees_with_the_length() -> None:
    with pytest.raises(p.ProtocolError, match="needs 9 bytes; got 8"):
        p.decode_packet(p.vel(200)[:-1])


def test_encode_packet_refuses_more_than_198_data_bytes() -> None:
    with pytest.raises(p.ProtocolError, match="1..198"):
        p.encode_packet(bytes(199))


def test_int_argument_beyond_16_bits_is_refused() -> None:
    with pytest.raises(p.ProtocolError, match="16 bits"):
        p.vel(70000)


def test_vel2_wheel_speed_must_be_a_signed_byte() -> None:
    with pytest.raises(p.ProtocolError, match="left wheel"):
        p.vel2(0, 128)


def test_decode_sip_rejects_a_sip_shorter_than_its_sonar_count() -> None:
    data = p.encode_sip(WORKED_SIP_FIELDS)
    with pytest.raises(p.ProtocolError, match="2 sonar readings needs 31 bytes; got 30"):
        p.decode_sip(data[:-1])


def test_decode_sip_rejects_other_packet_types() -> None:
    with pytest.raises(p.ProtocolError, match="not a standard SIP"):
        p.decode_sip(b"\x20" + bytes(30))


# -- commands as the robot sees them ---------------------------------------------------------


@pytest.mark.parametrize(("packet", "number", "arg"), [
    (p.vel(-200), p.Command.VEL, -200),
    (p.enable(True), p.Command.ENABLE, 1),
    (p.vel2(-3, 7), p.Command.VEL2, (-3, 7)),
    (p.seto(), p.Command.SETO, None),
    (p.stop(), p.Command.STOP, None),
    (p.command(p.Command.SAY, "ab"), p.Command.SAY, b"ab"),
])
def test_decode_command_recovers_number_and_argument(
        packet: bytes, number: int, arg: int | bytes | tuple[int, int] | None) -> None:
    assert p.decode_command(p.decode_packet(packet)) == p.DecodedCommand(number, arg)


# -- round trips -----------------------------------------------------------------------------


@given(st.binary(min_size=1, max_size=p.MAX_DATA))
def test_decode_packet_inverts_encode_packet(data: bytes) -> None:
    assert p.decode_packet(p.encode_packet(data)) == data


@given(st.integers(-0xFFFF, 0xFFFF), st.integers(0, 255))
def test_decode_command_inverts_an_int_command(value: int, number: int) -> None:
    if number == p.Command.VEL2:
        number = p.Command.VEL
    packet = p.command(number, value)
    assert p.decode_command(p.decode_packet(packet)) == p.DecodedCommand(number, value)


u8 = st.integers(0, 0xFF)
u16 = st.integers(0, 0xFFFF)
i16 = st.integers(-0x8000, 0x7FFF)
sips = st.builds(
    p.Sip, status=st.sampled_from(sorted(p.SIP_TYPES)), xpos=u16, ypos=u16, thpos=i16,
    lvel=i16, rvel=i16, battery=u8, stall_lo=u8, stall_hi=u8, control=i16, flags=u16,
    compass=u8, sonars=st.lists(st.tuples(u8, u16), max_size=16).map(tuple), timer=u16,
    analog=u8, digin=u8, digout=u8, extra=st.binary(max_size=20))


@settings(max_examples=50)
@given(sips)
def test_decode_sip_inverts_encode_sip(sip: p.Sip) -> None:
    assert p.decode_sip(p.decode_packet(p.encode_packet(p.encode_sip(sip)))) == sip


@settings(max_examples=50)
@given(sips)
def test_encode_sip_inverts_decode_sip(sip: p.Sip) -> None:
    data = p.encode_sip(sip)
    assert p.encode_sip(p.decode_sip(data)) == data


# -- the stream parser -----------------------------------------------------------------------

packets = st.lists(st.binary(min_size=1, max_size=40), min_size=1, max_size=8)


def chunked(stream: bytes, cuts: list[int]) -> list[bytes]:
    points = sorted({c % (len(stream) + 1) for c in cuts})
    bounds = [0, *points, len(stream)]
    return [stream[a:b] for a, b in itertools.pairwise(bounds)]


@settings(max_examples=50)
@given(packets, st.lists(st.integers(0, 10_000), max_size=12))
def test_parser_yields_every_packet_however_the_stream_is_chunked(
        datas: list[bytes], cuts: list[int]) -> None:
    stream = b"".join(p.encode_packet(d) for d in datas)
    parser = p.PacketParser()
    assert parser.feed_all(chunked(stream, cuts)) == datas


def is_subsequence(needles: list[bytes], haystack: list[bytes]) -> bool:
    it = iter(haystack)
    return all(any(n == x for x in it) for n in needles)


garbage = st.one_of(
    st.binary(max_size=30),
    # false headers with arbitrary COUNTs, the hard case for resynchronisation
    st.tuples(st.binary(max_size=5), st.integers(0, 255), st.binary(max_size=5)).map(
        lambda t: t[0] + p.HEADER + bytes([t[1]]) + t[2]),
)


@settings(max_examples=100)
@given(packets, st.lists(garbage, min_size=9, max_size=9),
       st.lists(st.integers(0, 10_000), max_size=12))
def test_parser_recovers_every_packet_from_garbage_between_packets(
        datas: list[bytes], junk: list[bytes], cuts: list[int]) -> None:
    stream = junk[0] + b"".join(p.encode_packet(d) + g for d, g in zip(datas, junk[1:],
                                                                      strict=False))
    parser = p.PacketParser()
    out = parser.feed_all(chunked(stream, cuts)) + parser.flush()
    assert is_subsequence(datas, out)


@settings(max_examples=50)
@given(packets, st.lists(st.binary(max_size=30).map(lambda b: b.replace(b"\xfa", b"\x00")),
                         min_size=9, max_size=9))
def test_parser_counts_every_garbage_byte_without_headers(
        datas: list[bytes], junk: list[bytes]) -> None:
    stream = junk[0] + b"".join(p.encode_packet(d) + g for d, g in zip(datas, junk[1:],
                                                                      strict=False))
    parser = p.PacketParser()
    out = parser.feed(stream) + parser.flush()
    assert (out, parser.stats.garbage_bytes) == (datas, sum(len(j) for j in junk[:len(datas) + 1]))


@given(st.binary(max_size=300), st.lists(st.integers(0, 10_000), max_size=12))
def test_parser_accounts_for_every_byte_fed(stream: bytes, cuts: list[int]) -> None:
    parser = p.PacketParser()
    parser.feed_all(chunked(stream, cuts))
    s = parser.stats
    assert s.packet_bytes + s.garbage_bytes + parser.pending == len(stream)


def test_parser_counts_a_bad_checksum_and_keeps_the_next_packet() -> None:
    corrupt = bytearray(p.vel(200))
    corrupt[5] ^= 0x01
    parser = p.PacketParser()
    out = parser.feed(bytes(corrupt) + p.stop())
    assert (out, parser.stats.bad_checksums) == ([p.decode_packet(p.stop())], 1)


def test_parser_counts_a_packet_cut_short_by_the_next_one_as_truncated() -> None:
    parser = p.PacketParser()
    out = parser.feed(WORKED_SIP[:10] + WORKED_SIP)
    assert (out, parser.stats.truncated, parser.stats.bad_checksums) == (
        [p.decode_packet(WORKED_SIP)], 1, 0)


def test_parser_counts_an_incomplete_packet_at_flush_as_truncated() -> None:
    parser = p.PacketParser()
    parser.feed(WORKED_SIP[:10])
    assert (parser.flush(), parser.stats.truncated, parser.pending) == ([], 1, 0)


def test_parser_finds_a_packet_hidden_behind_a_false_header_at_flush() -> None:
    parser = p.PacketParser()
    # FA FB C8 claims 200 bytes; the real packet inside it appears once the stream idles.
    assert parser.feed(b"\xfa\xfb\xc8" + p.stop()) == []
    assert parser.flush() == [p.decode_packet(p.stop())]


def test_parser_counts_an_oversize_count_as_bad_length() -> None:
    parser = p.PacketParser()
    out = parser.feed(b"\xfa\xfb\xff" + p.stop())
    assert (out, parser.stats.bad_length) == ([p.decode_packet(p.stop())], 1)


def test_parser_counts_an_undersize_count_as_bad_length() -> None:
    parser = p.PacketParser()
    out = parser.feed(b"\xfa\xfb\x02\x00\x00" + p.stop())
    assert (out, parser.stats.bad_length) == ([p.decode_packet(p.stop())], 1)


def test_parser_keeps_a_trailing_fa_as_a_possible_header() -> None:
    parser = p.PacketParser()
    stop = p.stop()
    assert parser.feed(b"\x01" + stop[:1]) + parser.feed(stop[1:]) == [p.decode_packet(stop)]
