"""power (Player interface 2): a robot's battery.

Data: the battery voltage (V) and, where the robot knows it, the charge as a percentage and
whether it is charging (``player_power_data_t``: ``volts``, ``percent``, ``charging``; the
fields a robot does not report are ``None``). A Pioneer's P2OS reports the voltage in every
SIP, in tenths of a volt (12.1 V fully charged, 11 V low, the firmware's alarm below 11.5 V).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

from pshal.hal.interfaces.codec import BOOL, NUMBER, json_codec, json_schema
from pshal.hal.interfaces.codec import num as _num
from pshal.hal.interfaces.spec import Device, InterfaceSpec


@dataclass(frozen=True, slots=True)
class PowerData:
    """``player_power_data_t`` plus its timestamp (s, producing clock)."""

    timestamp: float
    volts: float
    percent: float | None = None
    charging: bool | None = None


@runtime_checkable
class Power(Device, Protocol):
    """What a controller may call on a power device."""

    address: str

    def latest(self) -> PowerData | None:
        """The newest sample, or ``None`` before the first one. Never blocks."""
        ...


# -- in a log -------------------------------------------------------------------------------

def encode_power(s: PowerData) -> dict[str, Any]:
    """JSON; a field the robot does not report is left out (no nulls in the schema)."""
    d: dict[str, Any] = {"t": s.timestamp, "volts": s.volts}
    if s.percent is not None:
        d["percent"] = s.percent
    if s.charging is not None:
        d["charging"] = bool(s.charging)
    return d


def decode_power(d: Mapping[str, Any]) -> PowerData:
    percent = d.get("percent")
    charging = d.get("charging")
    return PowerData(_num(d["t"]), _num(d["volts"]),
                     None if percent is None else float(percent),
                     None if charging is None else bool(charging))


SPEC = InterfaceSpec(
    name="power", code=2, data=PowerData, protocol=Power,
    codec=json_codec(encode_power, decode_power),
    schema=json_schema(
        "pshal.PowerData", "power: battery voltage (V), charge (%) and charging where the "
        "robot reports them; t = timestamp (s)",
        {"t": NUMBER, "volts": NUMBER, "percent": NUMBER, "charging": BOOL},
        ("t", "volts")),
)
