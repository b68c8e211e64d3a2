"""Player's wire framing: the banner, the 40-byte XDR message header and XDR's array rules.

Pure: bytes in, values out, no I/O (``docs/player.md``; the facts are
``../shared/protocols/player.md`` §1.1–§1.8, from Player's ``libplayerinterface``).

After the 32-byte banner every message, both ways, is a 40-byte big-endian header
(:class:`Header`) and ``header.size`` bytes of XDR body. XDR widens every scalar to at least
four bytes (a ``uint8`` is four bytes on the wire), and an array that has a ``<name>_count``
member is written *count, count, elements*: the member, then XDR's own length prefix. Byte
arrays (``uint8``, ``char``) are packed one byte each and zero-padded to a multiple of four.

    >>> Header(interf=4, index=0, type=DATA, subtype=1, timestamp=1.5, size=52).pack()[:12]
    b'\\x00\\x00\\x00\\x00\\x00\\x00\\x00\\x00\\x00\\x00\\x00\\x04'
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any, TypeVar

from pshal.hal.errors import PshalError

#: Player's TCP port (``PLAYERTCP_DEFAULT_PORT``).
DEFAULT_PORT = 6665
#: The banner is exactly this long (``PLAYER_IDENT_STRLEN``).
BANNER_SIZE = 32
#: What we say we are: a Player 3.x server.
VERSION = "3.1.1-dev"
#: ``PLAYER_MAX_MESSAGE_SIZE`` (a message's decoded size) and XDR's four times that.
MAX_MESSAGE_SIZE = 8 * 1024 * 1024
MAX_XDR_MESSAGE_SIZE = 4 * MAX_MESSAGE_SIZE
#: ``PLAYER_MAX_DRIVER_STRING_LEN``.
MAX_DRIVER_STRING = 64

# Message types (``PLAYER_MSGTYPE_*``).
DATA, CMD, REQ, RESP_ACK, SYNCH, RESP_NACK = 1, 2, 3, 4, 5, 6
MESSAGE_TYPES = {DATA: "DATA", CMD: "CMD", REQ: "REQ", RESP_ACK: "ACK", SYNCH: "SYNCH",
                 RESP_NACK: "NACK"}
#: The universal request subtype: "do you support (type, subtype)?".
CAPABILITIES_REQ = 255

HEADER = struct.Struct(">IIIIIIdII")
HEADER_SIZE = HEADER.size   # 40 (PLAYERXDR_MSGHDR_SIZE)


class XdrError(PshalError):
    """Bytes that are not what the layout says: too short, a count over its maximum, bytes
    left over, a field out of its range."""


@dataclass(frozen=True, slots=True)
class Header:
    """``player_msghdr_t``: the device address (host, robot, interf, index), the message's
    type and subtype, its timestamp (s since the epoch), seq and the XDR body's size."""

    interf: int
    index: int
    type: int
    subtype: int
    timestamp: float = 0.0
    size: int = 0
    host: int = 0
    robot: int = 0
    seq: int = 0

    def pack(self) -> bytes:
        return HEADER.pack(self.host, self.robot, self.interf, self.index, self.type,
                           self.subtype, self.timestamp, self.seq, self.size)

    def reply(self, type: int, timestamp: float, size: int = 0) -> Header:
        """The header of the answer to this request: the same address and subtype."""
        return replace(self, type=type, timestamp=timestamp, size=size, seq=0)

    @property
    def key(self) -> tuple[int, int, int, int]:
        """(interf, index, type, subtype): what replace rules and replies match on."""
        return (self.interf, self.index, self.type, self.subtype)


def unpack_header(data: bytes | bytearray | memoryview, offset: int = 0) -> Header:
    """The header at ``offset``; :class:`XdrError` if a u8/u16 field carries more than its
    C type holds (the stream is garbage: a peer closes it)."""
    if len(data) - offset < HEADER_SIZE:
        raise XdrError(f"message header: {len(data) - offset} bytes, expected {HEADER_SIZE}")
    host, robot, interf, index, mtype, subtype, ts, seq, size = HEADER.unpack_from(data, offset)
    if interf > 0xFFFF or index > 0xFFFF or mtype > 0xFF or subtype > 0xFF:
        raise XdrError(f"message header: interf {interf}, index {index}, type {mtype}, "
                       f"subtype {subtype} do not fit Player's u16/u16/u8/u8")
    return Header(interf, index, mtype, subtype, ts, size, host, robot, seq)


def message(header: Header, body: bytes = b"") -> bytes:
    """A whole message: the header with ``size`` set to the body's length, then the body."""
    return replace(header, size=len(body)).pack() + body


def banner(version: str = VERSION) -> bytes:
    """The 32 bytes a server sends on accept: ``"Player v." + version``, zero-padded."""
    text = ("Player v." + version).encode("ascii")[:BANNER_SIZE]
    return text.ljust(BANNER_SIZE, b"\0")


# -- bodies -----------------------------------------------------------------------------------

T = TypeVar("T")


def pad4(n: int) -> int:
    """``n`` rounded up to a multiple of four (XDR's unit)."""
    return (n + 3) & ~3


class Writer:
    """An XDR body being written: scalars, fixed structs, and arrays with their count."""

    __slots__ = ("parts",)

    def __init__(self) -> None:
        self.parts: list[bytes] = []

    def u32(self, *values: int) -> Writer:
        self.parts.append(struct.pack(f">{len(values)}I", *values))
        return self

    def i32(self, *values: int) -> Writer:
        self.parts.append(struct.pack(f">{len(values)}i", *values))
        return self

    def f32(self, *values: float) -> Writer:
        self.parts.append(struct.pack(f">{len(values)}f", *values))
        return self

    def f64(self, *values: float) -> Writer:
        self.parts.append(struct.pack(f">{len(values)}d", *values))
        return self

    def raw(self, data: bytes) -> Writer:
        self.parts.append(data)
        return self

    def counted_bytes(self, data: bytes) -> Writer:
        """A ``uint8``/``char`` array with its count member: count, length, bytes, padding."""
        n = len(data)
        self.parts.append(struct.pack(">II", n, n) + data + b"\0" * (pad4(n) - n))
        return self

    def counted(self, fmt: str, values: Sequence[Any]) -> Writer:
        """An array of scalars (``fmt`` one struct code: ``f``, ``d``, ``I``) with its count
        member: count, count, elements."""
        n = len(values)
        self.parts.append(struct.pack(f">II{n}{fmt}", n, n, *values))
        return self

    def counted_items(self, items: Sequence[T], write: Callable[[Writer, T], object]
                      ) -> Writer:
        """An array of structs with its count member: count, count, each item."""
        n = len(items)
        self.u32(n, n)
        for item in items:
            write(self, item)
        return self

    def bytes(self) -> bytes:
        return b"".join(self.parts)


class Reader:
    """An XDR body being read; every read checks there are bytes enough (:class:`XdrError`),
    :meth:`end` that none are left over."""

    __slots__ = ("data", "pos", "what")

    def __init__(self, data: bytes | memoryview, what: str) -> None:
        self.data = bytes(data)
        self.pos = 0
        self.what = what

    def _take(self, fmt: str, size: int) -> tuple[Any, ...]:
        if self.pos + size > len(self.data):
            raise XdrError(f"{self.what}: {len(self.data)} bytes is too short (needs at least "
                           f"{self.pos + size})")
        values = struct.unpack_from(fmt, self.data, self.pos)
        self.pos += size
        return values

    def u32(self) -> int:
        return int(self._take(">I", 4)[0])

    def i32(self) -> int:
        return int(self._take(">i", 4)[0])

    def u8(self) -> int:
        """A ``uint8`` (four bytes on the wire; more than 255 is an error)."""
        value = self.u32()
        if value > 0xFF:
            raise XdrError(f"{self.what}: {value} in a uint8 field")
        return value

    def f32(self) -> float:
        return float(self._take(">f", 4)[0])

    def f64(self) -> float:
        return float(self._take(">d", 8)[0])

    def f64s(self, n: int) -> tuple[float, ...]:
        return tuple(float(v) for v in self._take(f">{n}d", 8 * n))

    def count(self, maximum: int | None = None) -> int:
        """An array's count member and XDR's length after it: the two must agree (encoders
        write them equal) and not pass ``maximum``."""
        first = self.u32()
        second = self.u32()
        if second != first:
            raise XdrError(f"{self.what}: array count {first} but XDR length {second}")
        if maximum is not None and first > maximum:
            raise XdrError(f"{self.what}: {first} elements, at most {maximum}")
        if first > len(self.data) - self.pos:   # every element is at least one byte
            raise XdrError(f"{self.what}: {first} elements in {len(self.data) - self.pos} "
                           "bytes")
        return first

    def counted(self, fmt: str, size: int, maximum: int | None = None) -> tuple[Any, ...]:
        n = self.count(maximum)
        return self._take(f">{n}{fmt}", size * n)

    def counted_bytes(self, maximum: int | None = None) -> bytes:
        n = self.count(maximum)
        (data,) = self._take(f"{pad4(n)}s", pad4(n))
        return bytes(data[:n])

    def end(self) -> None:
        if self.pos != len(self.data):
            raise XdrError(f"{self.what}: {len(self.data) - self.pos} bytes left over after "
                           f"{self.pos}")


def read_all(data: bytes | memoryview, what: str, read: Callable[[Reader], T]) -> T:
    """``read`` the whole body ``data``: nothing may be left over."""
    reader = Reader(data, what)
    value = read(reader)
    reader.end()
    return value
