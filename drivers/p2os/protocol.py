"""The P2OS serial protocol, pure: bytes in, typed values out, no I/O.

Facts from ``/work/shared/protocols/p2os.md`` (§3.2–3.7). A packet in either direction is::

    0xFA 0xFB | COUNT | DATA[0 .. N-1] | CHK_HI CHK_LO        COUNT = N + 2

DATA[0] is the command number (client → robot) or the packet type (robot → client). Integers
inside DATA are little-endian; the checksum (:func:`checksum`) is appended big-endian.

    >>> encode_packet(bytes([Command.VEL, ARGINT, 0xC8, 0x00])).hex(" ")
    'fa fb 06 0b 3b c8 00 d3 3b'
    >>> vel(-200) == bytes.fromhex("FAFB060B1BC800D31B")
    True

:class:`PacketParser` turns an arbitrary byte stream into the DATA of every valid packet,
resynchronising on garbage and counting each kind of error.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable
from dataclasses import dataclass, field
from enum import IntEnum

from pshal.hal.errors import DeviceError

HEADER = b"\xfa\xfb"
#: Largest COUNT the robot accepts (P2OS ignores longer packets), so N ≤ 198 data bytes.
MAX_COUNT = 200
MAX_DATA = MAX_COUNT - 2
#: Smallest sensible COUNT: one data byte (the command or packet type) plus the checksum.
MIN_COUNT = 3

#: Argument type bytes (§3.3).
ARGINT = 0x3B
ARGNINT = 0x1B
ARGSTR = 0x2B

#: Standard SIP packet types: 0x3S with S the motor status; Player accepts 0x30–0x34.
SIP_TYPES = frozenset(range(0x30, 0x35))
SIP_STOPPED = 0x32
SIP_MOVING = 0x33


class ProtocolError(DeviceError):
    """Bytes that are not a valid P2OS packet, SIP or argument; the message says which."""


class Command(IntEnum):
    """Client → robot command numbers (§3.4). Some numbers mean two things, told apart by the
    connection state: 0 SYNC0/PULSE, 1 SYNC1/OPEN, 2 SYNC2/CLOSE."""

    SYNC0 = 0
    SYNC1 = 1
    SYNC2 = 2
    POLLING = 3
    ENABLE = 4
    SETA = 5
    SETV = 6
    SETO = 7
    MOVE = 8
    ROTATE = 9
    SETRV = 10
    VEL = 11
    HEAD = 12
    DHEAD = 13
    SAY = 15
    JOYINFO = 17
    CONFIG = 18
    ENCODER = 19
    RVEL = 21
    DCHEAD = 22
    SETRA = 23
    SONAR = 28
    STOP = 29
    DIGOUT = 30
    VEL2 = 32
    GRIPPER = 33
    GRIPPERVAL = 36
    GRIPPERPACREQUEST = 37
    IOREQUEST = 40
    PTUPOS = 41
    TTY2 = 42
    GETAUX = 43
    BUMP_STALL = 44
    JOYDRIVE = 47
    HOSTBAUD = 50
    E_STOP = 55
    E_STALL = 56
    GYRO = 58
    TTY3 = 66
    GETAUX2 = 67
    ROTKP = 82
    ROTKV = 83
    ROTKI = 84
    TRANSKP = 85
    TRANSKV = 86
    TRANSKI = 87
    SOUND = 90
    PLAYLIST = 91

    # Same numbers, used once the connection is open.
    PULSE = 0
    OPEN = 1
    CLOSE = 2


# -- framing ---------------------------------------------------------------------------------


def checksum(data: bytes) -> int:
    """The P2OS checksum of DATA (§3.2): the 16-bit sum of big-endian byte pairs, and for an
    odd length the last byte XORed into the low byte.

    >>> hex(checksum(bytes.fromhex("0B3BC800")))
    '0xd33b'
    """
    c = 0
    n = len(data)
    for i in range(0, n - 1, 2):
        c = (c + (data[i] << 8 | data[i + 1])) & 0xFFFF
    if n % 2:
        c ^= data[-1]
    return c


def encode_packet(data: bytes) -> bytes:
    """Frame DATA as a packet: header, COUNT, DATA, checksum (big-endian)."""
    if not 1 <= len(data) <= MAX_DATA:
        raise ProtocolError(
            f"P2OS packet data must be 1..{MAX_DATA} bytes; got {len(data)}")
    return HEADER + bytes([len(data) + 2]) + bytes(data) + checksum(data).to_bytes(2, "big")


def decode_packet(packet: bytes) -> bytes:
    """The DATA of one complete packet; :class:`ProtocolError` names what is wrong."""
    if len(packet) < MIN_COUNT + 3:
        raise ProtocolError(f"P2OS packet too short ({len(packet)} bytes): {packet.hex(' ')}")
    if packet[:2] != HEADER:
        raise ProtocolError(f"P2OS packet must start with FA FB; got {packet[:2].hex(' ')}")
    count = packet[2]
    if not MIN_COUNT <= count <= MAX_COUNT:
        raise ProtocolError(f"P2OS packet COUNT {count} outside {MIN_COUNT}..{MAX_COUNT}")
    if len(packet) != count + 3:
        raise ProtocolError(
            f"P2OS packet COUNT {count} needs {count + 3} bytes; got {len(packet)}")
    data = packet[3:-2]
    got = int.from_bytes(packet[-2:], "big")
    want = checksum(data)
    if got != want:
        raise ProtocolError(f"P2OS packet checksum {got:#06x}; computed {want:#06x}")
    return bytes(data)


# -- arguments and commands ------------------------------------------------------------------


def int_arg(value: int) -> bytes:
    """A signed integer argument: ARGINT/ARGNINT, then |value| as 2 bytes little-endian."""
    if not -0xFFFF <= value <= 0xFFFF:
        raise ProtocolError(f"P2OS integer argument must fit in 16 bits; got {value}")
    kind = ARGINT if value >= 0 else ARGNINT
    return bytes([kind]) + abs(value).to_bytes(2, "little")


def str_arg(text: str | bytes) -> bytes:
    """A string argument: ARGSTR, the length byte, then the characters (Player's form: no NUL;
    ARIA appends one, which a robot ignores)."""
    raw = text.encode("latin-1") if isinstance(text, str) else bytes(text)
    if len(raw) > MAX_DATA - 3:
        raise ProtocolError(f"P2OS string argument longer than {MAX_DATA - 3} bytes")
    return bytes([ARGSTR, len(raw)]) + raw


def command(number: int, arg: int | str | bytes | None = None) -> bytes:
    """The packet for a command with no argument, an integer or a string argument."""
    if not 0 <= number <= 255:
        raise ProtocolError(f"P2OS command number must be 0..255; got {number}")
    if arg is None:
        data = bytes([number])
    elif isinstance(arg, int) and not isinstance(arg, bool):
        data = bytes([number]) + int_arg(arg)
    elif isinstance(arg, str | bytes):
        data = bytes([number]) + str_arg(arg)
    else:
        raise ProtocolError(f"P2OS argument must be int, str or bytes; got {arg!r}")
    return encode_packet(data)


def sync0() -> bytes:
    return command(Command.SYNC0)


def sync1() -> bytes:
    return command(Command.SYNC1)


def sync2() -> bytes:
    return command(Command.SYNC2)


def open_() -> bytes:
    """OPEN: start the robot's servers; SIPs stream from now on."""
    return command(Command.OPEN)


def close() -> bytes:
    """CLOSE: close the connection; the robot stops."""
    return command(Command.CLOSE)


def pulse() -> bytes:
    """PULSE: keep-alive for the robot's watchdog."""
    return command(Command.PULSE)


def enable(on: bool) -> bytes:
    """ENABLE 1 (motor power on) or 0 (off)."""
    return command(Command.ENABLE, 1 if on else 0)


def stop() -> bytes:
    """STOP: stop moving; motors stay enabled."""
    return command(Command.STOP)


def vel(speed_mm_s: int) -> bytes:
    """VEL: translational velocity, mm/s (signed)."""
    return command(Command.VEL, speed_mm_s)


def rvel(turn_deg_s: int) -> bytes:
    """RVEL: rotational velocity, deg/s (+ = counter-clockwise)."""
    return command(Command.RVEL, turn_deg_s)


def vel2(right: int, left: int) -> bytes:
    """VEL2: wheel speeds in units of Vel2Divisor mm/s as signed bytes, right first; the type
    byte is always ARGINT (§3.3)."""
    for side, v in (("right", right), ("left", left)):
        if not -128 <= v <= 127:
            raise ProtocolError(f"VEL2 {side} wheel speed must be a signed byte; got {v}")
    return encode_packet(bytes([Command.VEL2, ARGINT, right & 0xFF, left & 0xFF]))


def seto() -> bytes:
    """SETO: reset the odometry origin, as Player sends it (type byte, no value)."""
    return encode_packet(bytes([Command.SETO, ARGINT]))


def sonar(on: bool) -> bytes:
    return command(Command.SONAR, 1 if on else 0)


def setv(max_mm_s: int) -> bytes:
    """SETV: the robot's top translational speed, mm/s."""
    return command(Command.SETV, max_mm_s)


def setrv(max_deg_s: int) -> bytes:
    """SETRV: the robot's top rotational speed, deg/s."""
    return command(Command.SETRV, max_deg_s)


def seta(mm_s2: int) -> bytes:
    """SETA: translational acceleration (> 0) or deceleration (< 0), mm/s²."""
    return command(Command.SETA, mm_s2)


def setra(deg_s2: int) -> bytes:
    """SETRA: rotational acceleration (> 0) or deceleration (< 0), deg/s²."""
    return command(Command.SETRA, deg_s2)


def head(heading_deg: int) -> bytes:
    return command(Command.HEAD, heading_deg)


def config(request: int = 1) -> bytes:
    return command(Command.CONFIG, request)


@dataclass(frozen=True, slots=True)
class DecodedCommand:
    """A client → robot packet as the robot sees it. ``arg`` is ``None`` (no argument or a
    bare type byte), an ``int``, ``bytes`` (a string argument), or ``(right, left)`` for VEL2."""

    number: int
    arg: int | bytes | tuple[int, int] | None


def decode_command(data: bytes) -> DecodedCommand:
    """Parse the DATA of a command packet (the robot's side of :func:`command`)."""
    if not data:
        raise ProtocolError("P2OS command packet has no data")
    number, rest = data[0], data[1:]
    if number == Command.VEL2 and len(rest) == 3 and rest[0] == ARGINT:
        right, left = struct.unpack("<bb", rest[1:3])
        return DecodedCommand(number, (right, left))
    if len(rest) == 0 or (len(rest) == 1 and rest[0] in (ARGINT, ARGNINT)):
        return DecodedCommand(number, None)
    kind = rest[0]
    if kind in (ARGINT, ARGNINT) and len(rest) == 3:
        magnitude = int.from_bytes(rest[1:3], "little")
        return DecodedCommand(number, magnitude if kind == ARGINT else -magnitude)
    if kind == ARGSTR and len(rest) >= 2 and rest[1] <= len(rest) - 2:
        return DecodedCommand(number, bytes(rest[2:2 + rest[1]]))
    raise ProtocolError(f"P2OS command {number}: malformed argument {rest.hex(' ')}")


# -- SYNC2 reply -----------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class RobotId:
    """The three NUL-terminated strings of the SYNC2 reply (§3.5)."""

    name: str
    robot_class: str
    subclass: str


def encode_sync2_reply(robot: RobotId) -> bytes:
    """The DATA of the robot's SYNC2 reply: 0x02 then name, class, subclass, each NUL-ended."""
    parts = [s.encode("latin-1") for s in (robot.name, robot.robot_class, robot.subclass)]
    if any(b"\x00" in p for p in parts):
        raise ProtocolError(f"SYNC2 strings must not contain NUL: {robot!r}")
    return bytes([Command.SYNC2]) + b"".join(p + b"\x00" for p in parts)


def decode_sync2_reply(data: bytes) -> RobotId:
    if not data or data[0] != Command.SYNC2:
        raise ProtocolError(f"not a SYNC2 reply: {bytes(data[:8]).hex(' ')}")
    fields = bytes(data[1:]).split(b"\x00")
    if len(fields) < 4:
        raise ProtocolError(
            f"SYNC2 reply needs name, class and subclass NUL-terminated; got {data[1:]!r}")
    name, robot_class, subclass = (f.decode("latin-1") for f in fields[:3])
    return RobotId(name, robot_class, subclass)


# -- SIP -------------------------------------------------------------------------------------

_SIP_HEAD = struct.Struct("<BHHhhhBBBhHBB")  # type … sonar count: 20 bytes
_SIP_SONAR = struct.Struct("<BH")
_SIP_TAIL = struct.Struct("<HBBB")  # timer/grip, analog, digin, digout


@dataclass(frozen=True, slots=True)
class Sip:
    """A standard Server Information Packet in raw robot units (§3.7); convert with the
    robot's parameters (:mod:`drivers.p2os.params`, :mod:`drivers.p2os.kinematics`).

    ``xpos``/``ypos`` are the raw 16-bit words (only the 15 low bits count and they wrap);
    ``sonars`` are ``(sonar number, raw range)`` pairs; ``extra`` holds the bytes newer firmware
    appends after DIGOUT. ``timer`` is the word at 20+3k (older manuals: timer; later: gripper
    state in the low byte and ANPORT in the high byte — kept raw, not interpreted).
    """

    status: int = SIP_STOPPED
    xpos: int = 0
    ypos: int = 0
    thpos: int = 0
    lvel: int = 0
    rvel: int = 0
    battery: int = 0
    stall_lo: int = 0
    stall_hi: int = 0
    control: int = 0
    flags: int = 0
    compass: int = 0
    sonars: tuple[tuple[int, int], ...] = ()
    timer: int = 0
    analog: int = 0
    digin: int = 0
    digout: int = 0
    extra: bytes = field(default=b"")

    @property
    def left_stall(self) -> bool:
        return bool(self.stall_lo & 1)

    @property
    def right_stall(self) -> bool:
        return bool(self.stall_hi & 1)

    @property
    def stall(self) -> bool:
        """Either wheel stalled (Player: lwstall || rwstall)."""
        return self.left_stall or self.right_stall

    @property
    def motors_enabled(self) -> bool:
        return bool(self.flags & 1)

    @property
    def moving(self) -> bool:
        return self.status == SIP_MOVING


def encode_sip(sip: Sip) -> bytes:
    """The DATA of a standard SIP (frame it with :func:`encode_packet`)."""
    if sip.status not in SIP_TYPES:
        raise ProtocolError(f"SIP type must be 0x30..0x34; got {sip.status:#x}")
    try:
        head = _SIP_HEAD.pack(sip.status, sip.xpos, sip.ypos, sip.thpos, sip.lvel, sip.rvel,
                              sip.battery, sip.stall_lo, sip.stall_hi, sip.control, sip.flags,
                              sip.compass, len(sip.sonars))
        sonars = b"".join(_SIP_SONAR.pack(n, r) for n, r in sip.sonars)
        tail = _SIP_TAIL.pack(sip.timer, sip.analog, sip.digin, sip.digout)
    except struct.error as exc:
        raise ProtocolError(f"SIP field out of range: {exc}") from None
    data = head + sonars + tail + bytes(sip.extra)
    if len(data) > MAX_DATA:
        raise ProtocolError(f"SIP of {len(data)} bytes exceeds {MAX_DATA}")
    return data


def decode_sip(data: bytes) -> Sip:
    """Parse the DATA of a standard SIP; :class:`ProtocolError` if it is not one."""
    if not data or data[0] not in SIP_TYPES:
        raise ProtocolError(f"not a standard SIP (type {data[:1].hex() or 'none'})")
    if len(data) < _SIP_HEAD.size + _SIP_TAIL.size:
        raise ProtocolError(f"SIP too short: {len(data)} bytes")
    (status, xpos, ypos, thpos, lvel, rvel, battery, stall_lo, stall_hi, control, flags,
     compass, k) = _SIP_HEAD.unpack_from(data, 0)
    end_sonars = _SIP_HEAD.size + k * _SIP_SONAR.size
    if len(data) < end_sonars + _SIP_TAIL.size:
        raise ProtocolError(f"SIP with {k} sonar readings needs "
                            f"{end_sonars + _SIP_TAIL.size} bytes; got {len(data)}")
    sonars = tuple(_SIP_SONAR.unpack_from(data, _SIP_HEAD.size + i * _SIP_SONAR.size)
                   for i in range(k))
    timer, analog, digin, digout = _SIP_TAIL.unpack_from(data, end_sonars)
    extra = bytes(data[end_sonars + _SIP_TAIL.size:])
    return Sip(status, xpos, ypos, thpos, lvel, rvel, battery, stall_lo, stall_hi, control,
               flags, compass, sonars, timer, analog, digin, digout, extra)


# -- streaming parser ------------------------------------------------------------------------


@dataclass(slots=True)
class ParserStats:
    """What a :class:`PacketParser` has seen. Every byte fed is in exactly one of: a valid
    packet (``packet_bytes``), ``garbage_bytes`` (skipped while resynchronising, including
    the bytes of rejected packets), or still pending in the buffer."""

    packets: int = 0
    packet_bytes: int = 0
    garbage_bytes: int = 0
    bad_checksums: int = 0
    #: A header whose packet was cut short: another header started inside it, or the stream
    #: went idle (:meth:`PacketParser.flush`) before it was complete.
    truncated: int = 0
    #: A header followed by a COUNT outside ``MIN_COUNT..MAX_COUNT`` (oversize or undersize).
    bad_length: int = 0


class PacketParser:
    """Feed arbitrary chunks; get back the DATA of every complete, valid packet, in order.

    A rejected candidate (bad COUNT, bad checksum) gives up only its first byte, so a valid
    packet hidden behind a false header in garbage is still found.

        >>> p = PacketParser()
        >>> p.feed(b"\\x00\\x13" + sync0()[:4]) + p.feed(sync0()[4:])
        [b'\\x00']
        >>> p.stats.garbage_bytes
        2
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self.stats = ParserStats()

    @property
    def pending(self) -> int:
        """Bytes held back waiting for the rest of a packet."""
        return len(self._buf)

    def feed(self, chunk: bytes) -> list[bytes]:
        self._buf += chunk
        return self._drain(final=False)

    def feed_all(self, chunks: Iterable[bytes]) -> list[bytes]:
        out: list[bytes] = []
        for chunk in chunks:
            out += self.feed(chunk)
        return out

    def flush(self) -> list[bytes]:
        """The stream went idle (or ended): an incomplete packet will not be completed, so
        count it as truncated and look for packets behind its header."""
        return self._drain(final=True)

    def reset(self) -> None:
        """Forget buffered bytes (the link was reopened); they count as garbage."""
        self.stats.garbage_bytes += len(self._buf)
        self._buf.clear()

    def _skip(self, n: int) -> None:
        del self._buf[:n]
        self.stats.garbage_bytes += n

    def _drain(self, final: bool) -> list[bytes]:
        out: list[bytes] = []
        buf = self._buf
        stats = self.stats
        while True:
            start = buf.find(HEADER)
            if start < 0:
                # Keep a trailing 0xFA: it may be the first half of a header.
                keep = 1 if buf and buf[-1] == HEADER[0] and not final else 0
                self._skip(len(buf) - keep)
                return out
            if start:
                self._skip(start)
            if len(buf) < 3:
                if final:
                    stats.truncated += 1
                    self._skip(len(buf))
                return out
            count = buf[2]
            if not MIN_COUNT <= count <= MAX_COUNT:
                stats.bad_length += 1
                self._skip(1)
                continue
            total = count + 3
            if len(buf) < total:
                if not final:
                    return out
                stats.truncated += 1
                self._skip(1)
                continue
            data = bytes(buf[3:total - 2])
            if int.from_bytes(buf[total - 2:total], "big") != checksum(data):
                if buf.find(HEADER, 3, total) >= 0:
                    stats.truncated += 1
                else:
                    stats.bad_checksums += 1
                self._skip(1)
                continue
            del buf[:total]
            stats.packets += 1
            stats.packet_bytes += total
            out.append(data)
