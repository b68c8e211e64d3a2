"""``batmon``: a battery monitor on a serial port, providing ``power``.

    power:0: {driver: batmon, port: /dev/ttyUSB0, rate_hz: 2}

Options: port (required), baud (9600), rate_hz (2: requests a second), timeout_s (0.5: wait
for each reply), reconnect_s (1.0). A reply that does not come in time loses the link: the
next ``check()`` raises :class:`~hal.errors.DisconnectedError` once and the driver reopens
the port every ``reconnect_s`` (the link base does that).
"""

from __future__ import annotations

import contextlib
from collections.abc import Mapping, Sequence
from typing import Any

import serial

from batmon import protocol
from pshal.drivers.link import LinkDevice, LinkDriver
from pshal.hal.clock import Clock
from pshal.hal.config import ConfigNode
from pshal.hal.errors import DeviceError, DeviceTimeout, DisconnectedError
from pshal.hal.hardware import driver_options
from pshal.hal.interfaces.power import PowerData

OPTIONS = ("port", "baud", "rate_hz", "timeout_s", "reconnect_s")


class BatteryPower(LinkDevice):
    """The ``power`` device: ``latest()``, ``connected`` and ``age_s()`` from the base."""

    def latest(self) -> PowerData | None:
        data: PowerData | None = self._driver.sample(self.address)
        return data


class BatteryMonitorDriver(LinkDriver):
    PROVIDES = ("power",)
    NAME = "batmon"

    def __init__(self, addresses: Sequence[str], options: ConfigNode,
                 devices: Mapping[str, Any], clock: Clock) -> None:
        driver_options(options, OPTIONS)
        super().__init__(addresses, clock,
                         reconnect_s=options.number("reconnect_s", 1.0, positive=True))
        self.port = options.string("port")
        self.baud = options.integer("baud", 9600, min=1)
        self.period_s = 1.0 / options.number("rate_hz", 2.0, positive=True)
        self.timeout_s = options.number("timeout_s", 0.5, positive=True)
        self.devices = {a: BatteryPower(self, a) for a in self.addresses}
        self._serial: Any = None
        self._counts["replies"] = 0

    # -- lifecycle: the order this device needs ---------------------------------------------
    def configure(self) -> None:
        self._connect(first=True)      # open + handshake, or DeviceError naming the port

    def activate(self) -> None:
        self._start_reader()

    def deactivate(self) -> None:
        self._stop_reader(timeout_s=2 * self.timeout_s + 1.0)

    def close(self) -> None:
        self.deactivate()
        self._disconnect()

    # -- the template methods ---------------------------------------------------------------
    def _open(self) -> None:
        try:
            self._serial = serial.serial_for_url(self.port, baudrate=self.baud,
                                                 timeout=self.timeout_s)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise DeviceError(f"{self.port}: cannot open port: {exc}") from None

    def _handshake(self, first: bool) -> None:
        self._poll()                   # the monitor answers a first request

    def _poll(self) -> None:
        try:
            self._serial.reset_input_buffer()
            self._serial.write(protocol.request())
            line = self._serial.readline()
        except (serial.SerialException, OSError) as exc:
            raise DisconnectedError(f"{self.port}: {exc}") from None
        if not line.endswith(b"\n"):
            raise DeviceTimeout(f"{self.port}: no reply within {self.timeout_s:g} s")
        volts = protocol.decode_reply(line)   # a ProtocolError loses the link too
        self._counts["replies"] += 1
        sample = PowerData(self._clock.now(), volts)
        for address in self.addresses:
            self._publish(address, sample)
        self._stop.wait(self.period_s)

    def _close(self) -> None:
        port, self._serial = self._serial, None
        if port is not None:
            with contextlib.suppress(serial.SerialException, OSError):
                port.close()
