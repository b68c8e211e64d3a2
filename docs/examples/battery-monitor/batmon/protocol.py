"""The monitor's line protocol, pure: bytes in, values out, no I/O.

The host asks ``V?`` and the monitor answers ``V=<volts>`` (two decimals), each line ended
by CR LF::

    >>> request()
    b'V?\r\n'
    >>> decode_reply(b"V=12.34\r\n")
    12.34
"""

from __future__ import annotations

from pshal.hal.errors import DeviceError


class ProtocolError(DeviceError):
    """A line that is not a voltage reply."""


def request() -> bytes:
    return b"V?\r\n"


def encode_reply(volts: float) -> bytes:
    return f"V={volts:.2f}\r\n".encode("ascii")


def decode_reply(line: bytes) -> float:
    text = line.strip()
    if not text.startswith(b"V="):
        raise ProtocolError(f"not a voltage reply: {line!r}")
    try:
        return float(text[2:])
    except ValueError:
        raise ProtocolError(f"not a voltage reply: {line!r}") from None
