"""ACTS (ActivMedia Color Tracking System) blob packets, versions 1.0 and 1.2/2.0. Pure.

The client writes one byte ``'0'`` and ACTS answers one packet (``acts.md`` §5)::

    header: 32 channels × (index, num)            1.2/2.0: 2 + 2 digits; 1.0: 1 + 1 digit
    blobs:  Σnum records, channel by channel      1.2/2.0: 16 bytes; 1.0: 10 bytes

Every number is base-64 digits, most significant first, each byte = digit + 1 (never 0). A
1.2/2.0 record is area (4 digits) then x, y, left, right, top, bottom (2 digits each); a 1.0
record is area (4 digits) then the six coordinates as one byte each (value + 1). ``index`` is
the offset (in blobs) of the channel's first blob. ACTS sends no image size: it comes from the
configuration.

    >>> encode_number(100, 4).hex(" ")
    '01 01 02 25'
    >>> decode_number(bytes.fromhex("02 11"))
    80
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from enum import Enum

from pshal.hal.errors import DeviceError
from pshal.hal.interfaces.blobfinder import Blob, BlobfinderData

CHANNELS = 32
MAX_BLOBS_PER_CHANNEL = 10
DEFAULT_PORT = 5001
DEFAULT_WIDTH = 160
DEFAULT_HEIGHT = 120
#: ARIA's largest packet.
MAX_PACKET = 5300
#: The request bytes.
REQUEST_PACKET = b"0"
REQUEST_QUIT = b"1"
#: Player's colour for a channel the configuration does not name.
DEFAULT_COLOR = 0xFF0000


class Version(Enum):
    """Wire format. 2.0 uses the 1.2 layout."""

    V1_0 = "1.0"
    V1_2 = "1.2"
    V2_0 = "2.0"

    @classmethod
    def parse(cls, text: str) -> Version:
        for v in cls:
            if v.value == text:
                return v
        raise ValueError(f"ACTS version must be one of 1.0, 1.2, 2.0; got {text!r}")

    @property
    def header_digits(self) -> int:
        """Digits per header field (index and num)."""
        return 1 if self is Version.V1_0 else 2

    @property
    def header_size(self) -> int:
        return CHANNELS * 2 * self.header_digits

    @property
    def blob_size(self) -> int:
        return 10 if self is Version.V1_0 else 16

    @property
    def max_coordinate(self) -> int:
        """Largest x/y/bounding-box value the record can carry (1.0: one byte − 1)."""
        return 254 if self is Version.V1_0 else (1 << 12) - 1


class ProtocolError(DeviceError):
    """Bytes that are not a valid ACTS packet."""


@dataclass(frozen=True, slots=True)
class ActsBlob:
    """One blob as ACTS reports it: its channel (colour class), area and pixel box."""

    channel: int
    area: int
    x: int
    y: int
    left: int
    right: int
    top: int
    bottom: int


# -- numbers -----------------------------------------------------------------------------------

def encode_number(value: int, digits: int) -> bytes:
    """``value`` as ``digits`` base-64 digits, most significant first, each + 1."""
    if not 0 <= value < 1 << (6 * digits):
        raise ValueError(f"ACTS field of {digits} digit(s) holds 0..{(1 << 6 * digits) - 1}; "
                         f"got {value}")
    return bytes(((value >> (6 * (digits - 1 - i))) & 0x3F) + 1 for i in range(digits))


def decode_number(data: bytes | bytearray | memoryview) -> int:
    """Base-64 digits (each byte = digit + 1) → the number."""
    value = 0
    for c in bytes(data):
        if not 1 <= c <= 64:
            raise ProtocolError(f"ACTS digit byte 0x{c:02X} is not in 0x01..0x40")
        value = (value << 6) | (c - 1)
    return value


def _encode_byte(value: int) -> bytes:
    if not 0 <= value <= 254:
        raise ValueError(f"ACTS 1.0 coordinate holds 0..254; got {value}")
    return bytes([value + 1])


def _decode_byte(c: int) -> int:
    if c == 0:
        raise ProtocolError("ACTS 1.0 coordinate byte 0x00 (bytes are value + 1, never 0)")
    return c - 1


# -- packets -----------------------------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class Header:
    """Per channel: (index of its first blob, number of blobs)."""

    entries: tuple[tuple[int, int], ...]

    @property
    def total(self) -> int:
        return sum(num for _, num in self.entries)


def encode_header(counts: Sequence[int], version: Version) -> bytes:
    """The header for channels with ``counts[ch]`` blobs each (blobs stored channel by
    channel, so each index is the sum of the earlier counts)."""
    if len(counts) != CHANNELS:
        raise ValueError(f"ACTS has {CHANNELS} channels; got {len(counts)} counts")
    out = bytearray()
    index = 0
    d = version.header_digits
    for num in counts:
        out += encode_number(index, d) + encode_number(num, d)
        index += num
    return bytes(out)


def decode_header(data: bytes | bytearray | memoryview, version: Version) -> Header:
    if len(data) != version.header_size:
        raise ProtocolError(f"ACTS {version.value} header is {version.header_size} bytes; "
                            f"got {len(data)}")
    d = version.header_digits
    entries = []
    for ch in range(CHANNELS):
        at = ch * 2 * d
        entries.append((decode_number(data[at:at + d]), decode_number(data[at + d:at + 2 * d])))
    header = Header(tuple(entries))
    for ch, (index, num) in enumerate(header.entries):
        if index + num > header.total:
            raise ProtocolError(
                f"ACTS channel {ch}: blobs {index}..{index + num - 1} lie beyond the "
                f"{header.total} in the packet"
            )
    return header


def encode_blob(blob: ActsBlob, version: Version) -> bytes:
    coords = (blob.x, blob.y, blob.left, blob.right, blob.top, blob.bottom)
    if version is Version.V1_0:
        return encode_number(blob.area, 4) + b"".join(_encode_byte(v) for v in coords)
    return encode_number(blob.area, 4) + b"".join(encode_number(v, 2) for v in coords)


def decode_blob(data: bytes | bytearray | memoryview, channel: int, version: Version
                ) -> ActsBlob:
    data = bytes(data)
    if len(data) != version.blob_size:
        raise ProtocolError(f"ACTS {version.value} blob record is {version.blob_size} bytes; "
                            f"got {len(data)}")
    area = decode_number(data[:4])
    if version is Version.V1_0:
        coords = [_decode_byte(c) for c in data[4:10]]
    else:
        coords = [decode_number(data[i:i + 2]) for i in range(4, 16, 2)]
    return ActsBlob(channel, area, *coords)


def packet_size(header: Header, version: Version) -> int:
    """Header plus blob records."""
    return version.header_size + header.total * version.blob_size


def encode_packet(blobs: Iterable[ActsBlob], version: Version) -> bytes:
    """A reply packet. Blobs are grouped by channel (stable order within a channel); more than
    10 on one channel raise, as ACTS never sends them."""
    by_channel: list[list[ActsBlob]] = [[] for _ in range(CHANNELS)]
    for blob in blobs:
        if not 0 <= blob.channel < CHANNELS:
            raise ValueError(f"ACTS channel must be 0..{CHANNELS - 1}; got {blob.channel}")
        by_channel[blob.channel].append(blob)
    counts = [len(b) for b in by_channel]
    if max(counts) > MAX_BLOBS_PER_CHANNEL:
        raise ValueError(f"ACTS sends at most {MAX_BLOBS_PER_CHANNEL} blobs per channel")
    body = b"".join(encode_blob(b, version) for group in by_channel for b in group)
    return encode_header(counts, version) + body


def decode_packet(data: bytes | bytearray | memoryview, version: Version
                  ) -> tuple[ActsBlob, ...]:
    """A whole reply packet → its blobs, channel by channel."""
    data = bytes(data)
    header = decode_header(data[:version.header_size], version)
    if len(data) != packet_size(header, version):
        raise ProtocolError(f"ACTS packet announces {header.total} blobs "
                            f"({packet_size(header, version)} bytes); got {len(data)} bytes")
    return decode_blobs(header, data[version.header_size:], version)


def identify_version(data: bytes | bytearray | memoryview) -> Version | None:
    """The wire format ``data`` is exactly one reply packet of — ``V1_0``, or ``V1_2`` for
    1.2 and 2.0 (the same bytes: they cannot be told apart) — or None. Stricter than
    :func:`decode_packet`: each channel's index must be the count of the blobs before it and
    no channel may hold more than 10, as ACTS sends them."""
    data = bytes(data)
    for version in (Version.V1_2, Version.V1_0):
        size = version.header_size
        if len(data) < size:
            continue
        try:
            header = decode_header(data[:size], version)
            if len(data) != packet_size(header, version):
                continue
            first = 0
            for index, num in header.entries:
                if index != first or num > MAX_BLOBS_PER_CHANNEL:
                    break
                first += num
            else:
                decode_blobs(header, data[size:], version)
                return version
        except ProtocolError:
            continue
    return None


def same_wire_format(one: Version, other: Version) -> bool:
    """1.2 and 2.0 send the same bytes; 1.0 its own."""
    return (one is Version.V1_0) == (other is Version.V1_0)


def decode_blobs(header: Header, body: bytes, version: Version) -> tuple[ActsBlob, ...]:
    size = version.blob_size
    out: list[ActsBlob] = []
    for ch, (index, num) in enumerate(header.entries):
        for k in range(index, index + num):
            out.append(decode_blob(body[k * size:(k + 1) * size], ch, version))
    return tuple(out)


# -- blobfinder ----------------------------------------------------------------------------------

def to_blobfinder(blobs: Iterable[ActsBlob], colors: Sequence[int], width: int, height: int,
                  timestamp: float) -> BlobfinderData:
    """ACTS blobs → ``player_blobfinder_data_t``: colour from ``colors[channel]`` (Player's
    0xFF0000 for channels beyond the list), ``id`` = channel, range 0 (ACTS does not know it),
    image size from the configuration."""
    out = tuple(
        Blob(
            id=b.channel,
            color=colors[b.channel] if b.channel < len(colors) else DEFAULT_COLOR,
            area=b.area, x=b.x, y=b.y, left=b.left, right=b.right, top=b.top, bottom=b.bottom,
            range=0.0,
        )
        for b in blobs
    )
    return BlobfinderData(timestamp=timestamp, width=width, height=height, blobs=out)


def from_blobfinder(data: BlobfinderData, colors: Sequence[int], version: Version
                    ) -> tuple[ActsBlob, ...]:
    """The fake's direction: a blobfinder sample → ACTS blobs. A blob's channel is the index
    of its colour in ``colors``, else its ``id`` if that is a channel number; others, blobs
    past 10 on a channel, and coordinates the version cannot carry are dropped/clipped."""
    index = {c: i for i, c in enumerate(colors)}
    top = version.max_coordinate
    per_channel = [0] * CHANNELS
    out: list[ActsBlob] = []
    for blob in data.blobs:
        ch = index.get(blob.color, blob.id if 0 <= blob.id < CHANNELS else -1)
        if ch < 0 or per_channel[ch] >= MAX_BLOBS_PER_CHANNEL:
            continue
        per_channel[ch] += 1

        def clip(v: int) -> int:
            return min(max(int(v), 0), top)

        out.append(ActsBlob(ch, min(max(int(blob.area), 0), (1 << 24) - 1), clip(blob.x),
                            clip(blob.y), clip(blob.left), clip(blob.right), clip(blob.top),
                            clip(blob.bottom)))
    return tuple(out)
