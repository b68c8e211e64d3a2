"""SICK LMS200 RS-232 telegrams: framing, CRC, requests, replies and scans. Pure: bytes in,
typed values out, no I/O.

A telegram (``/work/shared/protocols/sicklms200.md`` §4.2)::

    STX(0x02) | ADR | LEN_L LEN_H | CMD | DATA… | [STATUS] | CRC_L CRC_H

``ADR`` is the LMS address (0x00) on requests and 0x80 + address on replies; only replies
carry the ``STATUS`` byte, and their ``LEN`` counts it. The CRC (§4.3) covers STX through the
last data/status byte. After each request the LMS answers one byte, ACK 0x06 or NAK 0x15,
before its reply telegram.

    >>> encode_telegram(stop_streaming()).hex(" ")
    '02 00 02 00 20 25 35 08'
    >>> decode_telegram(bytes.fromhex("02 80 03 00 A0 00 10 16 0A")).command == 0xA0
    True
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np
import numpy.typing as npt

from pshal.hal.errors import DeviceError

STX = 0x02
ACK = 0x06
NAK = 0x15
HOST_ADDRESS = 0x00
REPLY_ADDRESS_BIT = 0x80
REPLY_BIT = 0x80
#: Reply code of a telegram the LMS did not accept ("not acknowledged" telegram).
NOT_ACKNOWLEDGED = 0x92
#: Reply code of the power-on / reset message.
POWER_ON = 0x91
#: Largest LEN we accept: 401 values (the longest scan) + headers, with room to spare.
#: Anything longer is garbage that happens to start with STX.
MAX_LENGTH = 1024
DEFAULT_STATUS = 0x10
RANGE_MASK = 0x1FFF
INTENSITY_SHIFT = 13
COUNT_MASK = 0x03FF
UNIT_SHIFT = 14


class Command(IntEnum):
    """Request codes (the reply code is ``request | 0x80``)."""

    RESET = 0x10
    MODE = 0x20
    MEASURED_VALUES = 0x30
    STATUS = 0x31
    TYPE = 0x3A
    VARIANT = 0x3B
    GET_CONFIG = 0x74
    SET_CONFIG = 0x77


class Reply(IntEnum):
    MODE = 0xA0
    SCAN = 0xB0
    STATUS = 0xB1
    PARTIAL_SCAN = 0xB7
    TYPE = 0xBA
    VARIANT = 0xBB
    GET_CONFIG = 0xF4
    SET_CONFIG = 0xF7


class Mode(IntEnum):
    """Operating-mode bytes that follow ``0x20``."""

    INSTALLATION = 0x00
    CONTINUOUS_ALL = 0x24
    ON_REQUEST = 0x25
    CONTINUOUS_PARTIAL = 0x27
    BAUD_38400 = 0x40
    BAUD_19200 = 0x41
    BAUD_9600 = 0x42
    BAUD_500000 = 0x48


BAUD_MODES: dict[int, Mode] = {
    38400: Mode.BAUD_38400,
    19200: Mode.BAUD_19200,
    9600: Mode.BAUD_9600,
    500000: Mode.BAUD_500000,
}
MODE_BAUDS: dict[int, int] = {int(mode): baud for baud, mode in BAUD_MODES.items()}


class Units(IntEnum):
    """Range units: the scan count word's bits 14–15 and the config's units byte."""

    CM = 0
    MM = 1
    DM = 2  # 10 cm

    @property
    def mm(self) -> int:
        """Millimetres per count."""
        return {Units.CM: 10, Units.MM: 1, Units.DM: 100}[self]

    @property
    def max_range_m(self) -> float:
        """The range Player reports as ``max_range`` in these units (8 m, 80 m, 150 m)."""
        return {Units.CM: 80.0, Units.MM: 8.0, Units.DM: 150.0}[self]


class ProtocolError(DeviceError):
    """Bytes that are not a valid LMS telegram or reply."""


# -- CRC ---------------------------------------------------------------------------------------

def crc16(data: bytes | bytearray | memoryview) -> int:
    """The LMS CRC16 (§4.3): generator 0x8005, init 0, each step XORs the 16-bit word
    (previous byte << 8 | current byte).

    >>> hex(crc16(bytes.fromhex("02 00 02 00 20 25")))
    '0x835'
    """
    crc = 0
    prev = 0
    for b in bytes(data):
        crc = (((crc & 0x7FFF) << 1) ^ 0x8005) if crc & 0x8000 else (crc << 1) & 0xFFFF
        crc ^= (prev << 8) | b
        prev = b
    return crc


# -- telegrams -----------------------------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class Telegram:
    """One telegram. ``payload`` is CMD followed by DATA; ``status`` is present on replies
    (address with bit 0x80) and ``None`` on requests."""

    address: int
    payload: bytes
    status: int | None = None

    @property
    def command(self) -> int:
        return self.payload[0]

    @property
    def data(self) -> bytes:
        return self.payload[1:]

    @property
    def is_reply(self) -> bool:
        return bool(self.address & REPLY_ADDRESS_BIT)


def request(payload: bytes, address: int = HOST_ADDRESS) -> Telegram:
    """A host → LMS telegram carrying ``payload`` (CMD + DATA)."""
    return Telegram(address, bytes(payload))


def reply(payload: bytes, status: int = DEFAULT_STATUS, address: int = HOST_ADDRESS
          ) -> Telegram:
    """An LMS → host telegram (address 0x80 + LMS address) carrying ``payload`` and status."""
    return Telegram(REPLY_ADDRESS_BIT | address, bytes(payload), status)


def encode_telegram(telegram: Telegram) -> bytes:
    """The bytes of ``telegram``, CRC included."""
    if not telegram.payload:
        raise ValueError("an LMS telegram needs at least a command byte")
    body = telegram.payload
    if telegram.is_reply:
        if telegram.status is None:
            raise ValueError("an LMS reply telegram needs a status byte")
        body = body + bytes([telegram.status])
    elif telegram.status is not None:
        raise ValueError("host requests carry no status byte (address has no 0x80 bit)")
    if len(body) > MAX_LENGTH:
        raise ValueError(f"telegram of {len(body)} bytes exceeds {MAX_LENGTH}")
    head = bytes([STX, telegram.address, len(body) & 0xFF, len(body) >> 8]) + body
    crc = crc16(head)
    return head + bytes([crc & 0xFF, crc >> 8])


def decode_telegram(raw: bytes) -> Telegram:
    """Parse exactly one telegram; raise :class:`ProtocolError` on any framing or CRC fault."""
    if len(raw) < 7:
        raise ProtocolError(f"LMS telegram too short: {len(raw)} bytes")
    if raw[0] != STX:
        raise ProtocolError(f"LMS telegram starts with 0x{raw[0]:02X}, not STX 0x02")
    length = raw[2] | (raw[3] << 8)
    if len(raw) != 4 + length + 2:
        raise ProtocolError(f"LMS telegram LEN {length} does not match its {len(raw)} bytes")
    crc = raw[-2] | (raw[-1] << 8)
    if crc16(raw[:-2]) != crc:
        raise ProtocolError(f"LMS telegram CRC 0x{crc:04X} != computed 0x{crc16(raw[:-2]):04X}")
    return _split(raw[1], bytes(raw[4:-2]))


def _split(address: int, body: bytes) -> Telegram:
    if address & REPLY_ADDRESS_BIT:
        if len(body) < 2:
            raise ProtocolError("LMS reply telegram without command and status")
        return Telegram(address, body[:-1], body[-1])
    return Telegram(address, body)


@dataclass
class ParserCounters:
    """What a :class:`TelegramParser` has seen so far."""

    telegrams: int = 0
    crc_errors: int = 0
    garbage_bytes: int = 0
    acks: int = 0
    naks: int = 0


@dataclass
class TelegramParser:
    """Split a byte stream into telegrams, resynchronising on garbage.

    ``replies=True`` (the driver's side) accepts only telegrams whose address has the 0x80 bit
    (replies, with status); ``replies=False`` (the fake LMS's side) only requests. Bytes outside
    telegrams are skipped and counted; a lone 0x06 / 0x15 there is counted as ACK / NAK. A
    candidate whose CRC fails is counted and the search resumes one byte after its STX, so a
    truncated telegram never swallows the one that follows it.
    """

    replies: bool = True
    max_length: int = MAX_LENGTH
    counters: ParserCounters = field(default_factory=ParserCounters)
    _buf: bytearray = field(default_factory=bytearray, repr=False)

    def feed(self, data: bytes) -> list[Telegram]:
        """Add ``data``; return every complete telegram found, in order."""
        self._buf += data
        out: list[Telegram] = []
        buf = self._buf
        pos = 0
        while True:
            stx = buf.find(STX, pos)
            if stx < 0:
                self._skip(pos, len(buf))
                pos = len(buf)
                break
            self._skip(pos, stx)
            pos = stx
            state = self._candidate(stx)
            if state is _INCOMPLETE:
                # A garbage STX with a plausible LEN must not hold back a good telegram that
                # is already complete behind it.
                later = self._next_valid(stx + 1)
                if later < 0:
                    break
                self._skip(stx, later)
                pos = later
                continue
            if state is _INVALID:
                self._skip(stx, stx + 1)
                pos = stx + 1
                continue
            assert isinstance(state, Telegram)
            out.append(state)
            self.counters.telegrams += 1
            pos = stx + 4 + (buf[stx + 2] | (buf[stx + 3] << 8)) + 2
        del buf[:pos]
        return out

    def reset(self) -> None:
        """Forget buffered bytes (after a reconnect or a baud change)."""
        self._buf.clear()

    def _candidate(self, stx: int, count_crc: bool = True) -> Telegram | object:
        """The telegram starting at ``stx``, or ``_INCOMPLETE`` / ``_INVALID``."""
        buf = self._buf
        if len(buf) - stx < 4:
            return _INCOMPLETE
        address = buf[stx + 1]
        length = buf[stx + 2] | (buf[stx + 3] << 8)
        if bool(address & REPLY_ADDRESS_BIT) != self.replies:
            return _INVALID
        if not (2 if self.replies else 1) <= length <= self.max_length:
            return _INVALID
        end = stx + 4 + length + 2
        if len(buf) < end:
            return _INCOMPLETE
        if crc16(buf[stx:end - 2]) != (buf[end - 2] | (buf[end - 1] << 8)):
            if count_crc:
                self.counters.crc_errors += 1
            return _INVALID
        return _split(address, bytes(buf[stx + 4:end - 2]))

    def _next_valid(self, start: int) -> int:
        buf = self._buf
        i = buf.find(STX, start)
        while i >= 0:
            if isinstance(self._candidate(i, count_crc=False), Telegram):
                return i
            i = buf.find(STX, i + 1)
        return -1

    def _skip(self, start: int, end: int) -> None:
        if end <= start:
            return
        if end - start == 1 and self._buf[start] in (ACK, NAK):
            # The handshake byte the LMS sends alone before its reply telegram.
            if self._buf[start] == ACK:
                self.counters.acks += 1
            else:
                self.counters.naks += 1
            return
        self.counters.garbage_bytes += end - start


_INCOMPLETE = object()
_INVALID = object()


# -- requests (host → LMS), in Player's order -------------------------------------------------

def mode(mode_byte: int, data: bytes = b"") -> Telegram:
    """``0x20`` operating-mode change."""
    return request(bytes([Command.MODE, mode_byte]) + data)


def stop_streaming() -> Telegram:
    """Mode 0x25: measured values on request only (stops continuous output)."""
    return mode(Mode.ON_REQUEST)


def start_streaming() -> Telegram:
    """Mode 0x24: continuous output of all values."""
    return mode(Mode.CONTINUOUS_ALL)


def start_partial_streaming(first: int, last: int) -> Telegram:
    """Mode 0x27: continuous output of values ``first..last`` (1-based, inclusive)."""
    if not 1 <= first <= last <= 0xFFFF:
        raise ValueError(f"partial scan needs 1 <= first <= last; got {first}, {last}")
    return mode(Mode.CONTINUOUS_PARTIAL, first.to_bytes(2, "little") + last.to_bytes(2, "little"))


def set_baud(baud: int) -> Telegram:
    """Switch the LMS's line speed (9600, 19200, 38400 or 500000)."""
    if baud not in BAUD_MODES:
        raise ValueError(f"the LMS200 supports {sorted(BAUD_MODES)} baud; got {baud}")
    return mode(BAUD_MODES[baud])


def installation_mode(password: bytes = b"SICK_LMS") -> Telegram:
    """Mode 0x00 with the 8-byte password ("SICK_" + first three letters of the type)."""
    if len(password) != 8:
        raise ValueError(f"installation password must be 8 bytes; got {password!r}")
    return mode(Mode.INSTALLATION, password)


def request_type() -> Telegram:
    return request(bytes([Command.TYPE]))


def request_status() -> Telegram:
    return request(bytes([Command.STATUS]))


def request_config() -> Telegram:
    return request(bytes([Command.GET_CONFIG]))


def write_config(config: LmsConfig) -> Telegram:
    """``0x77``: the configuration block read with 0x74, as patched by :meth:`LmsConfig.with_`."""
    return request(bytes([Command.SET_CONFIG]) + config.raw)


def set_variant(angle_deg: int, resolution_centideg: int) -> Telegram:
    """``0x3B``: scan angle (100 or 180 °) and resolution (25, 50, 100 × 0.01 °)."""
    if (angle_deg, resolution_centideg) not in VARIANTS:
        raise ValueError(
            f"LMS200 variant {angle_deg}°/{resolution_centideg / 100}° is not one of "
            + ", ".join(f"{a}°/{r / 100}°" for a, r in VARIANTS)
        )
    return request(bytes([Command.VARIANT]) + angle_deg.to_bytes(2, "little")
                   + resolution_centideg.to_bytes(2, "little"))


def request_measured_values() -> Telegram:
    """``0x30 0x01``: one scan of all values."""
    return request(bytes([Command.MEASURED_VALUES, 0x01]))


#: (angle °, resolution 0.01 °) → values per scan.
VARIANTS: dict[tuple[int, int], int] = {
    (180, 50): 361,
    (180, 100): 181,
    (100, 25): 401,
    (100, 50): 201,
    (100, 100): 101,
}


# -- replies (LMS → host) ----------------------------------------------------------------------

def _expect(telegram: Telegram, code: int, minimum_data: int = 0) -> bytes:
    if telegram.command == NOT_ACKNOWLEDGED:
        raise ProtocolError(f"LMS refused the request (reply 0x92, data {telegram.data.hex()})")
    if telegram.command != code:
        raise ProtocolError(f"expected LMS reply 0x{code:02X}, got 0x{telegram.command:02X}")
    if len(telegram.data) < minimum_data:
        raise ProtocolError(
            f"LMS reply 0x{code:02X} has {len(telegram.data)} data bytes; expected {minimum_data}+"
        )
    return telegram.data


def mode_reply(success: bool = True, status: int = DEFAULT_STATUS) -> Telegram:
    return reply(bytes([Reply.MODE, 0x00 if success else 0x01]), status)


def decode_mode_reply(telegram: Telegram) -> bool:
    """``0xA0``: True when the mode change was accepted (first data byte 0)."""
    return _expect(telegram, Reply.MODE, 1)[0] == 0x00


def type_reply(type_string: str, status: int = DEFAULT_STATUS) -> Telegram:
    return reply(bytes([Reply.TYPE]) + type_string.encode("ascii"), status)


def decode_type_reply(telegram: Telegram) -> str:
    """``0xBA``: the ASCII type string, e.g. ``"LMS200;30106"``."""
    return _expect(telegram, Reply.TYPE).split(b"\0", 1)[0].decode("ascii", "replace")


#: Offsets in the 0xB1 payload (CMD at 0) where Player reads scan angle and resolution.
STATUS_ANGLE_OFFSET = 107
STATUS_RESOLUTION_OFFSET = 109
STATUS_DATA_LENGTH = 152


@dataclass(frozen=True, slots=True)
class LmsStatus:
    """The part of the 0xB1 status reply Player uses."""

    angle_deg: int
    resolution_centideg: int


def status_reply(angle_deg: int, resolution_centideg: int, status: int = DEFAULT_STATUS
                 ) -> Telegram:
    payload = bytearray(1 + STATUS_DATA_LENGTH)
    payload[0] = Reply.STATUS
    payload[STATUS_ANGLE_OFFSET:STATUS_ANGLE_OFFSET + 2] = angle_deg.to_bytes(2, "little")
    payload[STATUS_RESOLUTION_OFFSET:STATUS_RESOLUTION_OFFSET + 2] = (
        resolution_centideg.to_bytes(2, "little"))
    return reply(bytes(payload), status)


def decode_status_reply(telegram: Telegram) -> LmsStatus:
    """``0xB1``: scan angle at payload bytes 107–108, resolution at 109–110 (LE)."""
    _expect(telegram, Reply.STATUS, STATUS_RESOLUTION_OFFSET + 1)
    p = telegram.payload
    return LmsStatus(
        p[STATUS_ANGLE_OFFSET] | (p[STATUS_ANGLE_OFFSET + 1] << 8),
        p[STATUS_RESOLUTION_OFFSET] | (p[STATUS_RESOLUTION_OFFSET + 1] << 8),
    )


def variant_reply(accepted: bool, angle_deg: int, resolution_centideg: int,
                  status: int = DEFAULT_STATUS) -> Telegram:
    return reply(bytes([Reply.VARIANT, 1 if accepted else 0])
                 + angle_deg.to_bytes(2, "little") + resolution_centideg.to_bytes(2, "little"),
                 status)


def decode_variant_reply(telegram: Telegram) -> bool:
    """``0xBB``: True when the variant was accepted (first data byte non-zero)."""
    return _expect(telegram, Reply.VARIANT, 1)[0] != 0


#: Offsets in the 0xF4 payload (CMD at 0) that Player patches before writing it back (0x77).
CONFIG_AVAILABILITY_OFFSET = 5
CONFIG_INTENSITY_OFFSET = 6
CONFIG_UNITS_OFFSET = 7
CONFIG_DATA_LENGTH = 32


@dataclass(frozen=True, slots=True)
class LmsConfig:
    """The configuration block of 0xF4 / 0x77 (``raw`` = the data after the command byte)."""

    raw: bytes

    @classmethod
    def default(cls, units: Units = Units.CM, intensity: bool = False) -> LmsConfig:
        raw = bytearray(CONFIG_DATA_LENGTH)
        raw[CONFIG_INTENSITY_OFFSET - 1] = 1 if intensity else 0
        raw[CONFIG_UNITS_OFFSET - 1] = int(units)
        return cls(bytes(raw))

    @property
    def availability(self) -> int:
        return self.raw[CONFIG_AVAILABILITY_OFFSET - 1]

    @property
    def intensity(self) -> bool:
        """Reflector bits in the top 3 bits of each value."""
        return self.raw[CONFIG_INTENSITY_OFFSET - 1] != 0

    @property
    def units(self) -> Units:
        try:
            return Units(self.raw[CONFIG_UNITS_OFFSET - 1])
        except ValueError:
            raise ProtocolError(
                f"LMS config units byte {self.raw[CONFIG_UNITS_OFFSET - 1]} is not 0, 1 or 2"
            ) from None

    def with_(self, *, units: Units, intensity: bool) -> LmsConfig:
        raw = bytearray(self.raw)
        raw[CONFIG_INTENSITY_OFFSET - 1] = 1 if intensity else 0
        raw[CONFIG_UNITS_OFFSET - 1] = int(units)
        return LmsConfig(bytes(raw))


def config_reply(config: LmsConfig, status: int = DEFAULT_STATUS) -> Telegram:
    return reply(bytes([Reply.GET_CONFIG]) + config.raw, status)


def decode_config_reply(telegram: Telegram) -> LmsConfig:
    """``0xF4``: the configuration block."""
    return LmsConfig(_expect(telegram, Reply.GET_CONFIG, CONFIG_UNITS_OFFSET))


def decode_config_request(telegram: Telegram) -> LmsConfig:
    """``0x77`` as the LMS sees it."""
    if telegram.command != Command.SET_CONFIG or len(telegram.data) < CONFIG_UNITS_OFFSET:
        raise ProtocolError("not an LMS write-config (0x77) request")
    return LmsConfig(telegram.data)


def set_config_reply(accepted: bool, config: LmsConfig, status: int = DEFAULT_STATUS
                     ) -> Telegram:
    return reply(bytes([Reply.SET_CONFIG, 1 if accepted else 0]) + config.raw, status)


def decode_set_config_reply(telegram: Telegram) -> bool:
    """``0xF7``: True when the configuration was accepted (first data byte non-zero)."""
    return _expect(telegram, Reply.SET_CONFIG, 1)[0] != 0


# -- scans ---------------------------------------------------------------------------------------

@dataclass(frozen=True, slots=True, eq=False)
class Scan:
    """A decoded 0xB0 reply: ranges in millimetres and the 3 reflector bits per value."""

    units: Units
    ranges_mm: npt.NDArray[np.uint32]
    intensity: npt.NDArray[np.uint8]
    status: int = DEFAULT_STATUS

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Scan):
            return NotImplemented
        return (self.units == other.units and self.status == other.status
                and np.array_equal(self.ranges_mm, other.ranges_mm)
                and np.array_equal(self.intensity, other.intensity))

    __hash__ = None  # type: ignore[assignment]


def encode_scan(ranges_mm: npt.ArrayLike, intensity: npt.ArrayLike | None = None,
                units: Units = Units.MM, status: int = DEFAULT_STATUS) -> Telegram:
    """A 0xB0 reply for ``ranges_mm`` (rounded to ``units``, clipped to the 13-bit range) with
    ``intensity`` (0–7) in the top 3 bits of each value."""
    mm = np.asarray(ranges_mm, dtype=np.float64)
    if mm.ndim != 1 or mm.size > COUNT_MASK:
        raise ValueError(f"a scan is a 1-D array of at most {COUNT_MASK} ranges")
    counts = np.clip(np.rint(mm / units.mm), 0, RANGE_MASK).astype(np.uint16)
    if intensity is not None:
        bits = np.asarray(intensity, dtype=np.int64)
        if bits.shape != mm.shape or bits.min(initial=0) < 0 or bits.max(initial=0) > 7:
            raise ValueError("intensity must be one value 0..7 per range")
        counts |= (bits.astype(np.uint16) << INTENSITY_SHIFT).astype(np.uint16)
    count_word = mm.size | (int(units) << UNIT_SHIFT)
    payload = (bytes([Reply.SCAN]) + count_word.to_bytes(2, "little")
               + counts.astype("<u2").tobytes())
    return reply(payload, status)


def decode_scan(telegram: Telegram) -> Scan:
    """A 0xB0 reply → ranges (mm) and reflector bits. The count word gives the number of
    values (bits 0–9) and the units (bits 14–15); each value's low 13 bits are the range."""
    data = _expect(telegram, Reply.SCAN, 2)
    word = data[0] | (data[1] << 8)
    count = word & COUNT_MASK
    try:
        units = Units(word >> UNIT_SHIFT)
    except ValueError:
        raise ProtocolError(f"LMS scan units bits {word >> UNIT_SHIFT:#b} are not cm/mm/10 cm"
                            ) from None
    if len(data) != 2 + 2 * count:
        raise ProtocolError(
            f"LMS scan announces {count} values but carries {(len(data) - 2) / 2:g}"
        )
    values = np.frombuffer(data, dtype="<u2", count=count, offset=2)
    ranges = (values & RANGE_MASK).astype(np.uint32) * np.uint32(units.mm)
    intensity = (values >> INTENSITY_SHIFT).astype(np.uint8)
    status = telegram.status if telegram.status is not None else DEFAULT_STATUS
    return Scan(units, ranges, intensity, status)


@dataclass(frozen=True, slots=True, eq=False)
class PartialScan:
    """A decoded 0xB7 reply (mode 0x27): values ``first..last`` (1-based) of the full scan."""

    first: int
    last: int
    scan: Scan


def encode_partial_scan(first: int, last: int, ranges_mm: npt.ArrayLike,
                        intensity: npt.ArrayLike | None = None, units: Units = Units.MM,
                        status: int = DEFAULT_STATUS) -> Telegram:
    """A 0xB7 reply: first u16, last u16, then the count word and values as in 0xB0."""
    full = encode_scan(ranges_mm, intensity, units, status)
    head = bytes([Reply.PARTIAL_SCAN]) + first.to_bytes(2, "little") + last.to_bytes(2, "little")
    return reply(head + full.data, status)


def decode_partial_scan(telegram: Telegram) -> PartialScan:
    """``0xB7``: first/last value numbers, then the count word at payload offset 5."""
    data = _expect(telegram, Reply.PARTIAL_SCAN, 6)
    first, last = data[0] | (data[1] << 8), data[2] | (data[3] << 8)
    inner = decode_scan(Telegram(telegram.address, bytes([Reply.SCAN]) + data[4:],
                                 telegram.status))
    return PartialScan(first, last, inner)
