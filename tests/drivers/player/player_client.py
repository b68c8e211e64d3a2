"""A Player client for the tests, written from ``/work/shared/protocols/player.md`` alone.

It imports nothing of pshal: the header is player.md §1.2's ``>IIIIIIdII``, the bodies are
packed here by hand from §1.5–§1.9, so a mistake in pshal's codec cannot hide behind the same
mistake in the client. It speaks over a real TCP socket, as libplayerc does (§1.10).
"""

from __future__ import annotations

import socket
import struct
import time
from dataclasses import dataclass

HEADER = struct.Struct(">IIIIIIdII")   # host robot interf index type subtype ts seq size
DATA, CMD, REQ, ACK, SYNCH, NACK = 1, 2, 3, 4, 5, 6
PLAYER, POSITION2D, LASER, SONAR, BLOBFINDER, FIDUCIAL = 1, 4, 6, 5, 7, 10
SIMULATION, OPAQUE, RANGER, PTZ = 31, 51, 62, 8
REQ_DEVLIST, REQ_DRIVERINFO, REQ_DEV, REQ_DATA, REQ_DATAMODE = 1, 2, 3, 4, 5
REQ_ADD_REPLACE_RULE = 10
PUSH, PULL = 1, 2


@dataclass
class Msg:
    host: int
    robot: int
    interf: int
    index: int
    type: int
    subtype: int
    timestamp: float
    seq: int
    size: int
    body: bytes

    @property
    def kind(self) -> tuple[int, int, int, int]:
        return (self.interf, self.index, self.type, self.subtype)


def xdr_bytes(data: bytes) -> bytes:
    """count member, XDR length, bytes, zero padding to four (player.md §1.8)."""
    n = len(data)
    return struct.pack(">II", n, n) + data + b"\0" * (-n % 4)


class PlayerClient:
    def __init__(self, port: int, host: str = "127.0.0.1", timeout_s: float = 5.0) -> None:
        self.sock = socket.create_connection((host, port), timeout=timeout_s)
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.port = port
        self.banner = self._exactly(32)
        self.pending: list[Msg] = []     # data that arrived while waiting for a reply

    def close(self) -> None:
        self.sock.close()

    def __enter__(self) -> PlayerClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- bytes --------------------------------------------------------------------------------
    def _exactly(self, n: int) -> bytes:
        out = bytearray()
        while len(out) < n:
            chunk = self.sock.recv(n - len(out))
            if not chunk:
                raise ConnectionError(f"closed after {len(out)} of {n} bytes")
            out += chunk
        return bytes(out)

    def send(self, interf: int, index: int, mtype: int, subtype: int, body: bytes = b"",
             robot: int | None = None) -> None:
        head = HEADER.pack(0, self.port if robot is None else robot, interf, index, mtype,
                           subtype, time.time(), 0, len(body))
        self.sock.sendall(head + body)

    def read(self) -> Msg:
        fields = HEADER.unpack(self._exactly(HEADER.size))
        return Msg(*fields, self._exactly(fields[-1]))

    def next(self) -> Msg:
        """The next message: one kept while waiting for a reply, else off the socket."""
        return self.pending.pop(0) if self.pending else self.read()

    # -- requests -----------------------------------------------------------------------------
    def request(self, interf: int, index: int, subtype: int, body: bytes = b"") -> Msg:
        """Send a REQ; the ACK or NACK that matches it (interf, index, subtype), keeping any
        data that comes first (libplayerc does the same, player.md §1.7)."""
        self.send(interf, index, REQ, subtype, body)
        while True:
            m = self.read()
            if m.type in (ACK, NACK) and (m.interf, m.index, m.subtype) == (interf, index,
                                                                            subtype):
                return m
            self.pending.append(m)

    def subscribe(self, interf: int, index: int, access: int = 1) -> Msg:
        body = struct.pack(">IIIIIII", 0, 0, interf, index, access, 0, 0)  # §1.6, 28 bytes
        return self.request(PLAYER, 0, REQ_DEV, body)

    def datamode(self, mode: int) -> Msg:
        return self.request(PLAYER, 0, REQ_DATAMODE, struct.pack(">I", mode))

    def pull_frame(self) -> list[Msg]:
        """PULL: REQ DATA, then every message up to and including the SYNCH, in wire order
        (the ACK of the request first)."""
        self.send(PLAYER, 0, REQ, REQ_DATA)
        out = []
        while True:
            m = self.read()
            out.append(m)
            if m.type == SYNCH:
                return out

    def cmd_vel(self, index: int, vx: float, vy: float, va: float, state: int = 1) -> None:
        self.send(POSITION2D, index, CMD, 1, struct.pack(">dddI", vx, vy, va, state))

    def data_until(self, interf: int, index: int, subtype: int, timeout_s: float = 5.0
                   ) -> Msg:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            m = self.next()
            if m.type == DATA and (m.interf, m.index, m.subtype) == (interf, index, subtype):
                return m
        raise TimeoutError(f"no DATA {interf}:{index} subtype {subtype} in {timeout_s} s")


# -- bodies, from player.md ---------------------------------------------------------------------

def position2d(body: bytes) -> tuple[float, float, float, float, float, float, int]:
    """DATA STATE: px py pa vx vy va (doubles) stall (u8 in 4) — 52 bytes (§1.9)."""
    assert len(body) == 52, len(body)
    return struct.unpack(">6dI", body)


def laser(body: bytes) -> tuple[tuple[float, float, float, float], list[float], bytes, int]:
    """player_laser_data_t (§1.9): 4 floats, count+count+floats, count+len+bytes+pad, id."""
    head = struct.unpack_from(">4f", body, 0)
    n, n2 = struct.unpack_from(">II", body, 16)
    assert n == n2
    ranges = list(struct.unpack_from(f">{n}f", body, 24))
    off = 24 + 4 * n
    m, m2 = struct.unpack_from(">II", body, off)
    assert m == m2
    intensity = body[off + 8: off + 8 + m]
    off += 8 + m + (-m % 4)
    (scan_id,) = struct.unpack_from(">I", body, off)
    assert off + 4 == len(body)
    return head, ranges, intensity, scan_id


def ranger_doubles(body: bytes) -> list[float]:
    """player_ranger_data_range_t: ranges_count, count, doubles (062_ranger.def)."""
    n, n2 = struct.unpack_from(">II", body, 0)
    assert n == n2 and len(body) == 8 + 8 * n
    return list(struct.unpack_from(f">{n}d", body, 8))
