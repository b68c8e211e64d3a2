"""power (Player interface 2): a robot's battery.

Data: the battery voltage (V) and, where the robot knows it, the charge as a percentage and
whether it is charging (``player_power_data_t``: ``volts``, ``percent``, ``charging``; the
fields a robot does not report are ``None``). A Pioneer's P2OS reports the voltage in every
SIP, in tenths of a volt (12.1 V fully charged, 11 V low, the firmware's alarm below 11.5 V).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable


@dataclass(frozen=True, slots=True)
class PowerData:
    """``player_power_data_t`` plus its timestamp (s, producing clock)."""

    timestamp: float
    volts: float
    percent: float | None = None
    charging: bool | None = None


@runtime_checkable
class Power(Protocol):
    """What a controller may call on a power device."""

    address: str

    def latest(self) -> PowerData | None:
        """The newest sample, or ``None`` before the first one. Never blocks."""
        ...
