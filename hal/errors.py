"""Errors a user can act on. Each names what was wrong and where.

The ``pshal`` command prints these as one clear message instead of a traceback; anything
else escaping is a bug in pshal.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any


class PshalError(Exception):
    """Base class of every error pshal raises for a user's mistake or a device's fault."""


class ConfigError(PshalError):
    """A world, robot or controller file is malformed.

    The message names the file, the key path (``robots[2].pose``), the bad value and what was
    expected, e.g. ``world.yaml: robots[2].pose: got [1, 2]; expected [x, y, yaw_deg]``.
    """

    def __init__(
        self,
        source: str,
        key_path: Sequence[str | int] | str,
        value: Any,
        expected: str,
    ) -> None:
        self.source = source
        self.key_path = key_path if isinstance(key_path, str) else format_key_path(key_path)
        self.value = value
        self.expected = expected
        where = f"{source}: {self.key_path}" if self.key_path else source
        super().__init__(f"{where}: got {value!r}; expected {expected}")


def format_key_path(parts: Sequence[str | int]) -> str:
    """``["robots", 2, "pose"]`` → ``"robots[2].pose"``."""
    out = ""
    for part in parts:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else part
    return out


class UnknownInterfaceError(PshalError):
    """A robot was asked for a device address it does not provide."""

    def __init__(self, robot: str, address: str, available: Sequence[str]) -> None:
        self.robot = robot
        self.address = address
        super().__init__(
            f"robot {robot!r} has no device {address!r}; it provides: "
            + (", ".join(sorted(available)) or "nothing")
        )


class CommandError(PshalError):
    """A command was refused before it reached a device (NaN, infinite, wrong type)."""


class DeviceError(PshalError):
    """A device failed: it did not answer, the link dropped, or it reported a fault."""


class DeviceTimeout(DeviceError):
    """A device did not answer in time; the message names the port or address."""


class DisconnectedError(DeviceError):
    """The link to a device is down; commands are not sent until it returns."""


class GaveUpError(DisconnectedError):
    """A driver stopped trying to reconnect: its link stayed down for ``tries`` reconnects in a
    row (the driver's ``max_reconnects``). The device stays down until the driver is closed and
    configured again; ``device`` names it (``"sicklms200 laser:0"``), ``where`` its port."""

    def __init__(self, device: str, where: str, tries: int, cause: str = "") -> None:
        self.device = device
        self.where = where
        self.tries = tries
        self.cause = cause
        last = f"; last error: {cause}" if cause else ""
        super().__init__(
            f"{device} on {where}: gave up after {tries} failed reconnect"
            f"{'' if tries == 1 else 's'}{last}"
        )


class ControllerError(PshalError):
    """A controller raised; the robots were stopped. ``robot`` names whose controller it was."""

    def __init__(self, robot: str, time_s: float, cause: BaseException) -> None:
        self.robot = robot
        self.time_s = time_s
        super().__init__(
            f"controller of robot {robot!r} raised at t={time_s:.1f} s: "
            f"{type(cause).__name__}: {cause}; all robots were stopped"
        )


class LogError(PshalError):
    """A recorded log is not usable (not MCAP, truncated, or lacks pshal's channels)."""
