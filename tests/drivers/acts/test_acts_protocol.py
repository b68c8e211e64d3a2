"""ACTS packets, byte for byte against /work/shared/protocols/acts.md §5."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pshal.drivers.acts import protocol as a
from pshal.hal.interfaces.blobfinder import Blob, BlobfinderData

V10, V12, V20 = a.Version.V1_0, a.Version.V1_2, a.Version.V2_0
EXAMPLE = a.ActsBlob(channel=0, area=100, x=80, y=60, left=75, right=85, top=55, bottom=65)


def hx(text: str) -> bytes:
    return bytes.fromhex(text)


# -- numbers -------------------------------------------------------------------------------------

def test_each_digit_byte_is_the_digit_plus_one() -> None:
    assert a.encode_number(100, 4) == hx("01 01 02 25")  # 100 = digits 0, 0, 1, 36


def test_digits_decode_most_significant_first() -> None:
    assert a.decode_number(hx("02 11")) == 80  # 1·64 + 16


def test_a_zero_byte_is_not_a_digit() -> None:
    with pytest.raises(a.ProtocolError, match="0x00"):
        a.decode_number(hx("00 11"))


def test_a_value_too_big_for_its_digits_is_refused() -> None:
    with pytest.raises(ValueError, match="0..4095"):
        a.encode_number(4096, 2)


# -- the worked example, 1.2/2.0 -----------------------------------------------------------------

def test_v12_header_of_one_blob_on_channel_0() -> None:
    header = a.encode_packet([EXAMPLE], V12)[:128]
    assert header == hx("01 01 01 02") + hx("01 02 01 01") * 31


def test_v12_blob_record_is_the_documented_16_bytes() -> None:
    assert a.encode_blob(EXAMPLE, V12) == hx("01 01 02 25 02 11 01 3D 02 0C 02 16 01 38 02 02")


def test_v12_packet_is_header_then_record() -> None:
    packet = a.encode_packet([EXAMPLE], V12)
    assert len(packet) == 128 + 16


def test_v12_documented_bytes_decode_to_the_blob() -> None:
    packet = (hx("01 01 01 02") + hx("01 02 01 01") * 31
              + hx("01 01 02 25 02 11 01 3D 02 0C 02 16 01 38 02 02"))
    assert a.decode_packet(packet, V12) == (EXAMPLE,)


def test_v20_uses_the_v12_layout() -> None:
    assert a.encode_packet([EXAMPLE], V20) == a.encode_packet([EXAMPLE], V12)


# -- the worked example, 1.0 ---------------------------------------------------------------------

def test_v10_header_of_one_blob_on_channel_0() -> None:
    assert a.encode_packet([EXAMPLE], V10)[:64] == hx("01 02") + hx("02 01") * 31


def test_v10_blob_record_is_the_documented_10_bytes() -> None:
    assert a.encode_blob(EXAMPLE, V10) == hx("01 01 02 25 51 3D 4C 56 38 42")


def test_v10_documented_bytes_decode_to_the_blob() -> None:
    packet = hx("01 02") + hx("02 01") * 31 + hx("01 01 02 25 51 3D 4C 56 38 42")
    assert a.decode_packet(packet, V10) == (EXAMPLE,)


def test_v10_coordinates_above_254_do_not_fit() -> None:
    with pytest.raises(ValueError, match="0..254"):
        a.encode_blob(a.ActsBlob(0, 1, 300, 0, 0, 0, 0, 0), V10)


# -- structure -----------------------------------------------------------------------------------

def test_empty_packet_is_only_the_header() -> None:
    assert a.encode_packet([], V12) == hx("01 01 01 01") * 32


def test_blobs_come_back_channel_by_channel() -> None:
    b3 = a.ActsBlob(3, 10, 1, 1, 0, 2, 0, 2)
    b1 = a.ActsBlob(1, 20, 5, 5, 4, 6, 4, 6)
    assert a.decode_packet(a.encode_packet([b3, b1], V12), V12) == (b1, b3)


def test_header_whose_index_points_past_the_blobs_is_rejected() -> None:
    header = bytearray(a.encode_packet([EXAMPLE], V12)[:128])
    header[4:8] = hx("01 03 01 02")  # channel 1: index 2, num 1 — only 2 blobs in all
    with pytest.raises(a.ProtocolError, match="channel 1"):
        a.decode_header(bytes(header), V12)


def test_packet_shorter_than_its_header_announces_is_rejected() -> None:
    with pytest.raises(a.ProtocolError, match="announces 1 blobs"):
        a.decode_packet(a.encode_packet([EXAMPLE], V12)[:-1], V12)


def test_more_than_ten_blobs_on_a_channel_are_refused() -> None:
    with pytest.raises(ValueError, match="10"):
        a.encode_packet([EXAMPLE] * 11, V12)


def test_version_text_must_be_known() -> None:
    with pytest.raises(ValueError, match=r"1\.0, 1\.2, 2\.0"):
        a.Version.parse("3.0")


# -- blobfinder mapping --------------------------------------------------------------------------

def test_to_blobfinder_takes_colour_from_the_channel_and_size_from_config() -> None:
    data = a.to_blobfinder([EXAMPLE], [0x00FF00], 160, 120, 2.5)
    assert data == BlobfinderData(2.5, 160, 120, (Blob(0, 0x00FF00, 100, 80, 60, 75, 85, 55,
                                                       65, 0.0),))


def test_channel_without_a_configured_colour_is_red_as_in_player() -> None:
    blob = a.ActsBlob(5, 1, 1, 1, 1, 1, 1, 1)
    assert a.to_blobfinder([blob], [0x00FF00], 160, 120, 0.0).blobs[0].color == 0xFF0000


def test_from_blobfinder_puts_each_blob_on_its_colours_channel() -> None:
    data = BlobfinderData(0.0, 160, 120, (Blob(7, 0xFFFF00, 9, 1, 2, 0, 3, 0, 4),))
    assert a.from_blobfinder(data, [0xFF0000, 0xFFFF00], V12)[0].channel == 1


# -- properties ----------------------------------------------------------------------------------

def blobs_for(version: a.Version) -> st.SearchStrategy[list[a.ActsBlob]]:
    c = st.integers(0, version.max_coordinate)
    blob = st.builds(a.ActsBlob, st.integers(0, a.CHANNELS - 1), st.integers(0, (1 << 24) - 1),
                     c, c, c, c, c, c)
    return st.lists(blob, max_size=40).filter(
        lambda bs: all(sum(b.channel == ch for b in bs) <= 10 for ch in range(a.CHANNELS)))


@settings(max_examples=40)
@given(blobs_for(V12))
def test_v12_packets_round_trip(blobs: list[a.ActsBlob]) -> None:
    expected = tuple(sorted(blobs, key=lambda b: b.channel))  # stable: order kept per channel
    assert a.decode_packet(a.encode_packet(blobs, V12), V12) == expected


@settings(max_examples=40)
@given(blobs_for(V10))
def test_v10_packets_round_trip(blobs: list[a.ActsBlob]) -> None:
    expected = tuple(sorted(blobs, key=lambda b: b.channel))
    assert a.decode_packet(a.encode_packet(blobs, V10), V10) == expected


@given(st.integers(0, (1 << 24) - 1))
def test_numbers_round_trip_and_never_contain_a_zero_byte(value: int) -> None:
    raw = a.encode_number(value, 4)
    assert 0 not in raw and a.decode_number(raw) == value
