"""SICK LMS200 telegrams, byte for byte against /work/shared/protocols/sicklms200.md."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pshal.drivers.sicklms200 import protocol as p


def hx(text: str) -> bytes:
    return bytes.fromhex(text)


# -- CRC and framing (§4.3) --------------------------------------------------------------------

def test_crc_of_the_worked_example_is_0x0835() -> None:
    assert p.crc16(hx("02 00 02 00 20 25")) == 0x0835


def test_crc_of_nothing_is_zero() -> None:
    assert p.crc16(b"") == 0


def test_crc_mixes_in_the_previous_byte() -> None:
    # Same multiset of bytes, different order → different CRC (the word is prev<<8 | cur).
    assert p.crc16(hx("02 00 20 25")) != p.crc16(hx("02 00 25 20"))


# -- every request in the table of §4.4 ----------------------------------------------------------

REQUESTS = [
    (p.stop_streaming(), "02 00 02 00 20 25 35 08"),
    (p.start_streaming(), "02 00 02 00 20 24 34 08"),
    (p.start_partial_streaming(1, 181), "02 00 06 00 20 27 01 00 B5 00 12 09"),
    (p.set_baud(38400), "02 00 02 00 20 40 50 08"),
    (p.set_baud(19200), "02 00 02 00 20 41 51 08"),
    (p.set_baud(9600), "02 00 02 00 20 42 52 08"),
    (p.set_baud(500000), "02 00 02 00 20 48 58 08"),
    (p.installation_mode(), "02 00 0A 00 20 00 53 49 43 4B 5F 4C 4D 53 BE C5"),
    (p.request_type(), "02 00 01 00 3A 1E 12"),
    (p.request_status(), "02 00 01 00 31 15 12"),
    (p.request_config(), "02 00 01 00 74 50 12"),
    (p.set_variant(180, 50), "02 00 05 00 3B B4 00 32 00 3B 1F"),
    (p.set_variant(180, 100), "02 00 05 00 3B B4 00 64 00 97 49"),
    (p.set_variant(100, 25), "02 00 05 00 3B 64 00 19 00 E7 72"),
    (p.request_measured_values(), "02 00 02 00 30 01 31 18"),
]


@pytest.mark.parametrize(("telegram", "wire"), REQUESTS, ids=[w for _, w in REQUESTS])
def test_request_encodes_to_the_documented_bytes(telegram: p.Telegram, wire: str) -> None:
    assert p.encode_telegram(telegram) == hx(wire)


@pytest.mark.parametrize(("telegram", "wire"), REQUESTS, ids=[w for _, w in REQUESTS])
def test_documented_request_bytes_decode_to_the_request(telegram: p.Telegram, wire: str
                                                        ) -> None:
    assert p.decode_telegram(hx(wire)) == telegram


def test_mode_change_reply_is_the_documented_bytes() -> None:
    assert p.encode_telegram(p.mode_reply(True)) == hx("02 80 03 00 A0 00 10 16 0A")


def test_documented_mode_reply_decodes_as_success_with_status_0x10() -> None:
    t = p.decode_telegram(hx("02 80 03 00 A0 00 10 16 0A"))
    assert (t.command, t.status, p.decode_mode_reply(t)) == (0xA0, 0x10, True)


def test_reply_length_counts_the_status_byte() -> None:
    raw = p.encode_telegram(p.mode_reply(True))
    assert raw[2] | raw[3] << 8 == 3  # A0 00 + status


def test_decode_rejects_a_bad_crc() -> None:
    with pytest.raises(p.ProtocolError, match="CRC"):
        p.decode_telegram(hx("02 00 02 00 20 25 35 09"))


def test_decode_rejects_a_length_that_does_not_match() -> None:
    with pytest.raises(p.ProtocolError, match="LEN"):
        p.decode_telegram(hx("02 00 03 00 20 25 35 08"))


def test_set_baud_rejects_a_rate_the_lms_does_not_have() -> None:
    with pytest.raises(ValueError, match="115200"):
        p.set_baud(115200)


def test_set_variant_rejects_180_degrees_at_quarter_degree() -> None:
    with pytest.raises(ValueError, match="variant"):
        p.set_variant(180, 25)


# -- replies -------------------------------------------------------------------------------------

def test_type_reply_round_trips_the_type_string() -> None:
    raw = p.encode_telegram(p.type_reply("LMS200;30106"))
    assert p.decode_type_reply(p.decode_telegram(raw)) == "LMS200;30106"


def test_status_reply_carries_angle_and_resolution_at_payload_bytes_107_to_110() -> None:
    t = p.status_reply(100, 25)
    assert t.payload[107:111] == hx("64 00 19 00")
    assert p.decode_status_reply(t) == p.LmsStatus(100, 25)


def test_variant_reply_first_data_byte_zero_means_rejected() -> None:
    assert p.decode_variant_reply(p.variant_reply(False, 180, 50)) is False
    assert p.decode_variant_reply(p.variant_reply(True, 180, 50)) is True


def test_config_patch_sets_units_and_intensity_at_payload_bytes_6_and_7() -> None:
    cfg = p.LmsConfig.default(p.Units.CM, intensity=False).with_(units=p.Units.MM,
                                                                  intensity=True)
    payload = p.write_config(cfg).payload
    assert (payload[0], payload[6], payload[7]) == (0x77, 0x01, 0x01)


def test_not_acknowledged_reply_raises_naming_0x92() -> None:
    with pytest.raises(p.ProtocolError, match="0x92"):
        p.decode_mode_reply(p.reply(bytes([p.NOT_ACKNOWLEDGED])))


def test_reply_of_the_wrong_type_raises_naming_both_codes() -> None:
    with pytest.raises(p.ProtocolError, match="0xBA.*0xA0"):
        p.decode_type_reply(p.mode_reply(True))


# -- scans (§4.5) ----------------------------------------------------------------------------------

SCAN_EXAMPLE = "02 80 0A 00 B0 03 40 E8 03 C4 09 40 1F 10 DF D4"


def test_scan_example_encodes_to_the_documented_bytes() -> None:
    assert p.encode_telegram(p.encode_scan([1000, 2500, 8000], units=p.Units.MM)) == hx(
        SCAN_EXAMPLE)


def test_scan_example_decodes_to_mm_ranges() -> None:
    scan = p.decode_scan(p.decode_telegram(hx(SCAN_EXAMPLE)))
    assert scan.units is p.Units.MM
    assert scan.ranges_mm.tolist() == [1000, 2500, 8000]
    assert scan.intensity.tolist() == [0, 0, 0]


def test_scan_in_cm_units_multiplies_by_ten() -> None:
    # count word 0x0002: two values, units bits 00 = cm
    t = p.reply(hx("B0 02 00 64 00 2C 01"))
    assert p.decode_scan(t).ranges_mm.tolist() == [1000, 3000]


def test_scan_range_is_the_low_13_bits_and_the_top_3_are_intensity() -> None:
    # 0xE3E8 = 111 0001111101000b → intensity 7, range 1000; 0x23E8 → intensity 1
    t = p.reply(hx("B0 02 40 E8 E3 E8 23"))
    scan = p.decode_scan(t)
    assert scan.ranges_mm.tolist() == [1000, 1000]
    assert scan.intensity.tolist() == [7, 1]


def test_scan_encoder_puts_intensity_in_the_top_bits() -> None:
    t = p.encode_scan([1000, 1000], [7, 1], p.Units.MM)
    assert t.data[2:] == hx("E8 E3 E8 23")


def test_scan_whose_count_disagrees_with_its_length_is_rejected() -> None:
    with pytest.raises(p.ProtocolError, match="announces 3 values"):
        p.decode_scan(p.reply(hx("B0 03 40 E8 03 C4 09")))


def test_scan_with_unit_bits_11_is_rejected() -> None:
    with pytest.raises(p.ProtocolError, match="units"):
        p.decode_scan(p.reply(hx("B0 01 C0 E8 03")))


# -- properties ----------------------------------------------------------------------------------

payloads = st.binary(min_size=1, max_size=300)
statuses = st.integers(0, 255)


@given(payloads, statuses)
def test_reply_telegrams_round_trip(payload: bytes, status: int) -> None:
    t = p.reply(payload, status)
    assert p.decode_telegram(p.encode_telegram(t)) == t


@given(payloads)
def test_request_telegrams_round_trip(payload: bytes) -> None:
    t = p.request(payload)
    assert p.decode_telegram(p.encode_telegram(t)) == t


@given(st.lists(st.integers(0, p.RANGE_MASK), min_size=1, max_size=401),
       st.data(), st.sampled_from(list(p.Units)))
def test_scans_round_trip_in_every_unit(counts: list[int], data: st.DataObject, units: p.Units
                                        ) -> None:
    bits = data.draw(st.lists(st.integers(0, 7), min_size=len(counts), max_size=len(counts)))
    mm = np.array(counts) * units.mm
    scan = p.decode_scan(p.decode_telegram(p.encode_telegram(p.encode_scan(mm, bits, units))))
    assert scan.ranges_mm.tolist() == mm.tolist()
    assert scan.intensity.tolist() == bits
    assert scan.units is units


# -- the streaming parser ------------------------------------------------------------------------

def replies(draw_payloads: list[bytes]) -> list[p.Telegram]:
    return [p.reply(x) for x in draw_payloads]


def test_parser_splits_back_to_back_telegrams() -> None:
    ts = [p.mode_reply(True), p.type_reply("LMS200;30106"), p.encode_scan([1, 2, 3])]
    parser = p.TelegramParser()
    assert parser.feed(b"".join(p.encode_telegram(t) for t in ts)) == ts


def test_parser_waits_for_a_telegram_split_across_reads() -> None:
    raw = p.encode_telegram(p.encode_scan(np.arange(361)))
    parser = p.TelegramParser()
    got = [t for i in range(0, len(raw), 7) for t in parser.feed(raw[i:i + 7])]
    assert len(got) == 1 and got[0].command == 0xB0


def test_parser_counts_the_ack_byte_before_a_reply() -> None:
    parser = p.TelegramParser()
    parser.feed(bytes([p.ACK]) + p.encode_telegram(p.mode_reply(True)))
    assert (parser.counters.acks, parser.counters.garbage_bytes) == (1, 0)


def test_parser_counts_a_lone_nak() -> None:
    parser = p.TelegramParser()
    parser.feed(bytes([p.NAK]))
    assert parser.counters.naks == 1


def test_parser_rejects_a_bad_crc_and_counts_it() -> None:
    raw = bytearray(p.encode_telegram(p.mode_reply(True)))
    raw[-1] ^= 0xFF
    parser = p.TelegramParser()
    assert parser.feed(bytes(raw)) == []
    assert parser.counters.crc_errors == 1


def test_parser_recovers_the_telegram_after_a_truncated_one() -> None:
    good = p.encode_telegram(p.encode_scan([1000, 2000]))
    truncated = p.encode_telegram(p.encode_scan(np.arange(50)))[:30]
    parser = p.TelegramParser()
    assert parser.feed(truncated + good) == [p.decode_telegram(good)]


def test_parser_ignores_requests_on_the_host_side() -> None:
    parser = p.TelegramParser(replies=True)
    assert parser.feed(p.encode_telegram(p.stop_streaming())) == []


def test_device_side_parser_reads_requests() -> None:
    parser = p.TelegramParser(replies=False)
    assert parser.feed(p.encode_telegram(p.stop_streaming())) == [p.stop_streaming()]


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.binary(max_size=40), st.binary(min_size=1, max_size=60)),
                min_size=1, max_size=8),
       st.binary(max_size=40), st.integers(1, 64))
def test_parser_recovers_every_telegram_from_garbage_interleaved_streams(
        parts: list[tuple[bytes, bytes]], tail: bytes, chunk: int) -> None:
    sent = [p.reply(payload) for _, payload in parts]
    stream = b"".join(g + p.encode_telegram(t) for (g, _), t in zip(parts, sent, strict=True))
    stream += tail
    parser = p.TelegramParser()
    got = [t for i in range(0, len(stream), chunk) for t in parser.feed(stream[i:i + chunk])]
    # Garbage may itself contain a valid telegram by chance (CRC-checked, so vanishingly rare):
    # what was sent must come out, in order, as a subsequence.
    it = iter(got)
    assert all(any(g == s for g in it) for s in sent)


def test_partial_scan_reply_has_its_count_word_at_payload_offset_5() -> None:
    t = p.encode_partial_scan(10, 12, [1000, 2500, 8000])
    assert t.payload[5:7] == hx("03 40")
    partial = p.decode_partial_scan(p.decode_telegram(p.encode_telegram(t)))
    assert (partial.first, partial.last) == (10, 12)
    assert partial.scan.ranges_mm.tolist() == [1000, 2500, 8000]
