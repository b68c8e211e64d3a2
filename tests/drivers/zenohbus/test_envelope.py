"""The envelope: its bytes as docs/fleet.md lays them out, the tag, and the replay guard."""

from __future__ import annotations

import hashlib
import hmac
import struct

import pytest

from pshal.drivers.zenohbus.envelope import (
    MALFORMED,
    REPLAYED,
    STALE,
    UNAUTHENTICATED,
    Envelope,
    FleetKey,
    Kind,
    Rejected,
    ReplayGuard,
    decode,
    encode,
)
from pshal.hal.geometry import Pose2d

SECRET = b"sixteen byte key and a bit"
KEY = FleetKey(SECRET)


def envelope(seq: int = 5, t: float = 1000.0, payload: bytes = b"hi") -> Envelope:
    return Envelope(Kind.COMMS, 3, seq, t, Pose2d(1.5, -0.25, 0.5), payload)


def test_an_envelope_is_the_documented_bytes_and_a_hmac_sha256_tag() -> None:
    data = encode(envelope(), KEY)
    body = struct.pack("<3sBBIQddddH", b"PSF", 1, 0, 3, 5, 1000.0, 1.5, -0.25, 0.5, 2) + b"hi"
    assert data == body + hmac.new(SECRET, body, hashlib.sha256).digest()


def test_decode_gives_back_what_was_encoded() -> None:
    assert decode(encode(envelope(), KEY), KEY) == envelope()


@pytest.mark.parametrize("flip", [0, 10, 40, 60])
def test_a_flipped_bit_anywhere_fails_the_tag(flip: int) -> None:
    data = bytearray(encode(envelope(), KEY))
    data[flip] ^= 1
    with pytest.raises(Rejected) as why:
        decode(bytes(data), KEY)
    assert why.value.reason == UNAUTHENTICATED


def test_an_envelope_tagged_with_another_key_is_unauthenticated() -> None:
    data = encode(envelope(), FleetKey(b"another key, also 16 bytes"))
    with pytest.raises(Rejected) as why:
        decode(data, KEY)
    assert why.value.reason == UNAUTHENTICATED


@pytest.mark.parametrize("data", [b"", b"PSF", bytes(60)])
def test_too_short_is_malformed(data: bytes) -> None:
    with pytest.raises(Rejected) as why:
        decode(data, KEY)
    assert why.value.reason == MALFORMED


def test_an_authentic_envelope_of_another_version_is_malformed() -> None:
    body = struct.pack("<3sBBIQddddH", b"PSF", 2, 0, 3, 5, 1000.0, 0, 0, 0, 0)
    with pytest.raises(Rejected) as why:
        decode(body + KEY.tag(body), KEY)
    assert why.value.reason == MALFORMED


def test_an_authentic_envelope_whose_length_lies_is_malformed() -> None:
    body = struct.pack("<3sBBIQddddH", b"PSF", 1, 0, 3, 5, 1000.0, 0, 0, 0, 9) + b"abc"
    with pytest.raises(Rejected) as why:
        decode(body + KEY.tag(body), KEY)
    assert why.value.reason == MALFORMED


def test_the_guard_refuses_a_sequence_number_seen_before() -> None:
    guard = ReplayGuard(window_s=2.0)
    guard.check(envelope(seq=5), now_s=1000.5)
    for seq in (5, 4):
        with pytest.raises(Rejected) as why:
            guard.check(envelope(seq=seq), now_s=1000.5)
        assert why.value.reason == REPLAYED
    guard.check(envelope(seq=6), now_s=1000.5)


def test_the_guard_refuses_a_message_outside_the_time_window() -> None:
    guard = ReplayGuard(window_s=2.0)
    with pytest.raises(Rejected) as why:
        guard.check(envelope(seq=7, t=1000.0), now_s=1002.5)
    assert why.value.reason == STALE
    guard.check(envelope(seq=7, t=1000.0), now_s=1001.9)


def test_the_guard_keeps_each_senders_sequence_apart() -> None:
    guard = ReplayGuard()
    guard.check(envelope(seq=9), now_s=1000.0)
    other = Envelope(Kind.COMMS, 4, 1, 1000.0, Pose2d(), b"")
    guard.check(other, now_s=1000.0)


def test_a_key_never_shows_in_its_repr() -> None:
    assert "sixteen" not in repr(KEY) and "sixteen" not in str(KEY)


def test_a_short_key_is_refused() -> None:
    with pytest.raises(ValueError, match="16 bytes"):
        FleetKey(b"short")
