"""The link base every hardware driver stands on (python-can's ``BusABC`` idea).

A driver talks to one device over one link (a serial port, a TCP socket) and provides one or
more HAL devices from it (P2OS: ``position2d``, ``sonar``, ``bumper``, ``power``). What every
such driver does the same way lives here, once:

* the **reader thread** — :meth:`LinkDriver._start_reader` / :meth:`~LinkDriver._stop_reader`;
  it calls :meth:`~LinkDriver._poll` while the link is up;
* the **reconnect** — a link lost (``_poll`` raises a :class:`~hal.errors.DeviceError`) is
  closed, reported, and reopened every ``reconnect_s`` (open + handshake again) until it
  comes back or the driver is stopped; a failed attempt is logged at debug level and retried.
  With ``max_reconnects=None`` (the default) a driver never gives up: a robot whose cable is
  plugged back in carries on. With ``max_reconnects=N`` the reader thread stops after N
  failed attempts in a row (0: at the loss itself, without trying) and from then on every
  :meth:`~LinkDriver.check` raises :class:`~hal.errors.GaveUpError` naming the device, its
  port (:attr:`~LinkDriver.where`) and the tries; :attr:`~LinkDriver.gave_up` reads True. A
  successful attempt starts the count again. ``max_reconnects`` is a keyword of the
  constructor and a plain attribute (``hal.hardware`` sets it from the robot file's
  ``faults.max_reconnects``); it is read at every failed attempt, so it can be set at any
  time. Closing and configuring the driver again clears a give-up;
* the **error hand-off** — :meth:`~LinkDriver.check` raises, once, the first error the
  thread met since the last call: the :class:`~hal.errors.DisconnectedError` of a lost link,
  or whatever a bug in the thread raised (the thread then stops, closes the link and the
  error says so; it never dies silently);
* the **counters** — ``disconnects``, ``reconnects`` (successful ones) and
  ``failed_reconnects`` (attempts that did not bring the link back) here, a driver adds its
  own names to :attr:`~LinkDriver._counts`; a disconnect is counted together with its error,
  so a counter that shows a drop always comes with the error :meth:`check` raises. Every
  driver reads them through :meth:`~LinkDriver.counts` and the properties
  :attr:`~LinkDriver.disconnects` and :attr:`~LinkDriver.reconnects`;
* the **latest sample per address** — :meth:`~LinkDriver._publish` from the reader thread,
  :meth:`~LinkDriver.sample` and :class:`LinkDevice` for the controller's thread; every
  device reports ``connected`` and ``age_s()``.

A driver implements the template methods and its commands::

    class BatteryMonitor(LinkDriver):
        PROVIDES = ("power",)
        def _open(self) -> None: ...               # open the port
        def _handshake(self, first: bool) -> None: ...  # check the device answers
        def _poll(self) -> None: ...               # read one unit, self._publish(...)
        def _close(self) -> None: ...              # close the port

and its lifecycle (``configure`` / ``activate`` / ``deactivate`` / ``close``) from
:meth:`_connect`, :meth:`_start_reader`, :meth:`_stop_reader` and :meth:`_disconnect`, in the
order its device needs (P2OS starts the thread at configure, the SICK laser at activate).
``docs/writing-a-driver.md`` walks through one.
"""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import structlog

from pshal.hal.clock import Clock
from pshal.hal.errors import (
    ConfigError,
    DeviceError,
    DeviceTimeout,
    DisconnectedError,
    GaveUpError,
    PshalError,
)
from pshal.hal.robot import format_address, parse_address

log = structlog.get_logger(__name__)


class LinkDevice:
    """A device a :class:`LinkDriver` provides: the latest sample at ``address``, whether the
    link is up, and the sample's age. Drivers subclass it to add an interface's commands."""

    def __init__(self, driver: LinkDriver, address: str) -> None:
        self._driver = driver
        self.address = address

    def latest(self) -> Any:
        """The newest sample, or ``None`` before the first one. Never blocks."""
        return self._driver.sample(self.address)

    @property
    def connected(self) -> bool:
        """The link to the device is up (a lost link reads False until it is back)."""
        return self._driver.connected

    def age_s(self) -> float | None:
        """Seconds since the latest sample, by the driver's clock; None before the first."""
        return self._driver.age_s(self.address)


def canonical_addresses(addresses: Sequence[str] | str, provides: Sequence[str],
                        driver: str) -> tuple[str, ...]:
    """``addresses`` canonical (``"sonar"`` → ``"sonar:0"``), each of an interface in
    ``provides``; a bare string (the old one-address contract) is one address."""
    if isinstance(addresses, str):
        addresses = (addresses,)
    out: list[str] = []
    for address in addresses:
        try:
            interface, index = parse_address(address, driver)
        except PshalError:
            raise ConfigError(driver, "provides", address,
                              "an address of " + ", ".join(provides)) from None
        if interface not in provides:
            raise ConfigError(driver, "provides", address,
                              f"an address of an interface the {driver} driver provides: "
                              + ", ".join(provides))
        canonical = format_address(interface, index)
        if canonical in out:
            raise ConfigError(driver, "provides", address, "each address once")
        out.append(canonical)
    if not out:
        raise ConfigError(driver, "provides", [], "at least one address")
    return tuple(out)


class LinkDriver:
    """The reader thread, reconnect, counters, error hand-off and latest samples of a driver
    over one link; see the module docstring. Subclasses set :attr:`PROVIDES` and implement
    :meth:`_open`, :meth:`_handshake`, :meth:`_poll` and :meth:`_close`."""

    #: The interfaces this driver can provide, its primary first.
    PROVIDES: ClassVar[tuple[str, ...]] = ()
    #: The driver's name in thread names and messages.
    NAME: ClassVar[str] = "link"

    def __init__(self, addresses: Sequence[str] | str, clock: Clock, *,
                 reconnect_s: float, max_reconnects: int | None = None) -> None:
        self.addresses = canonical_addresses(addresses, self.PROVIDES, self.NAME)
        #: The primary address (the first): what ``device`` and the log lines name.
        self.address = self.addresses[0]
        self._clock = clock
        self.reconnect_s = reconnect_s
        #: Failed reconnects in a row after which the reader thread gives up (None: never).
        self.max_reconnects = max_reconnects
        self._failed_tries = 0  # failed reconnects since the link was last up
        self._last_failure = ""
        self._gave_up: GaveUpError | None = None
        self._up = False
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._reader_ident: int | None = None
        self._reader_cpu_s = 0.0
        self._lock = threading.Lock()
        self._error: BaseException | None = None
        self._counts: dict[str, int] = {"disconnects": 0, "reconnects": 0,
                                        "failed_reconnects": 0}
        # One slot per address; a dict item is set and read atomically, so the reader thread
        # publishes and the controller's thread reads without a lock.
        self._samples: dict[str, Any] = dict.fromkeys(self.addresses)
        self.devices: Mapping[str, Any] = {}
        #: The driver's logger; a subclass binds where its link goes (port, host).
        self._log = log.bind(driver=self.NAME, address=self.address)

    # -- what a subclass implements -------------------------------------------------------
    def _open(self) -> None:
        """Open the transport; raise :class:`DeviceError` naming it if it cannot."""
        raise NotImplementedError

    def _handshake(self, first: bool) -> None:
        """Bring the device to streaming (``first``: at configure; else after a reconnect);
        raise :class:`DeviceError` (often :class:`DeviceTimeout`) if it does not answer."""

    def _poll(self) -> None:
        """Read one unit (a packet, a scan, a reply) and publish what it carries. Raise a
        :class:`DeviceError` when the link is lost; anything else is a bug."""
        raise NotImplementedError

    def _close(self) -> None:
        """Close the transport (never raises; may be called when it is closed)."""
        raise NotImplementedError

    def _lost_error(self, exc: DeviceError) -> DisconnectedError:
        """The error :meth:`check` raises for a link lost with ``exc``."""
        return exc if type(exc) is DisconnectedError else DisconnectedError(str(exc))

    def _count_loss(self, exc: DeviceError) -> None:
        """Count what lost the link beyond ``disconnects`` (called holding the lock)."""

    def _on_losing_link(self, exc: DeviceError) -> None:
        """On a loss, before the link is closed (reader thread): last words that may still
        get through (P2OS sends zero velocity and STOP). Must not raise."""

    def _on_link_lost(self) -> None:
        """After the link was closed on a loss (reader thread): drop stale state."""

    def _reader_failed(self, exc: BaseException) -> BaseException:
        """The error :meth:`check` raises for a bug in the reader thread (default: itself)."""
        return exc

    def _on_reader_failed(self) -> None:
        """Last words on a link the reader thread is about to close after a bug (P2OS
        stops the robot)."""

    # -- the contract ---------------------------------------------------------------------
    @property
    def device(self) -> Any:
        """The primary address's device — for the one-device contract during the switch to
        :attr:`devices`; new code reads ``devices[address]``."""
        return self.devices[self.address]

    @property
    def connected(self) -> bool:
        return self._up

    @property
    def where(self) -> str:
        """Where the link goes, as messages name it (a port, ``host:port``); a driver
        overrides it."""
        return "?"

    @property
    def disconnects(self) -> int:
        """Links lost since the driver was made."""
        return self._counts["disconnects"]

    @property
    def reconnects(self) -> int:
        """Links brought back by the reader thread since the driver was made."""
        return self._counts["reconnects"]

    @property
    def gave_up(self) -> bool:
        """The reader thread stopped reconnecting after ``max_reconnects`` failed tries."""
        return self._gave_up is not None

    @property
    def thread(self) -> threading.Thread | None:
        """The reader thread (benchmarks read its CPU clock)."""
        return self._thread

    def counts(self) -> dict[str, int]:
        """A snapshot of the counters by name (``disconnects``, ``reconnects`` and the
        driver's own); drivers also give a typed ``counters``."""
        return dict(self._counts)

    def check(self) -> None:
        """Raise (once) the first error the reader thread met since the last call; after the
        thread gave up, raise :class:`~hal.errors.GaveUpError` at every call."""
        with self._lock:
            error, self._error = self._error, None
            if error is None:
                error = self._gave_up
        if error is not None:
            raise error

    def sample(self, address: str) -> Any:
        """The latest sample published at ``address`` (None before the first)."""
        return self._samples.get(address)

    def age_s(self, address: str) -> float | None:
        """Seconds since the latest sample at ``address`` by the driver's clock."""
        sample = self._samples.get(address)
        if sample is None:
            return None
        return max(0.0, self._clock.now() - float(sample.timestamp))

    # -- for subclasses -------------------------------------------------------------------
    def _publish(self, address: str, sample: Any) -> None:
        self._samples[address] = sample

    def _count(self, name: str, n: int = 1) -> None:
        self._counts[name] = self._counts.get(name, 0) + n

    def _set_error(self, error: BaseException) -> None:
        with self._lock:
            if self._error is None:
                self._error = error

    def _connect(self, first: bool) -> None:
        """Open and handshake; the link is up after, or closed again and the error raised."""
        self._open()
        try:
            self._handshake(first)
        except BaseException:
            self._disconnect()
            raise
        self._up = True
        self._failed_tries = 0
        if first:
            self._gave_up = None

    def _disconnect(self) -> None:
        self._up = False
        self._close()

    def _start_reader(self) -> None:
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name=f"{self.NAME} {self.address}",
                                        daemon=True)
        self._thread.start()

    def _stop_reader(self, timeout_s: float) -> None:
        self._stop.set()
        thread, self._thread = self._thread, None
        if thread is not None:
            thread.join(timeout=timeout_s)

    def _pause(self, seconds: float) -> None:
        """Sleep; in the reader thread, wake when stopped (a close must not wait out a
        device's 35 s power-up delay)."""
        if threading.get_ident() == self._reader_ident:
            self._stop.wait(seconds)
        else:
            time.sleep(seconds)

    # -- the reader thread ----------------------------------------------------------------
    def _run(self) -> None:
        self._reader_ident = threading.get_ident()
        t0 = time.thread_time()
        base = self._reader_cpu_s
        try:
            while not self._stop.is_set():
                if not self._up:
                    limit = self.max_reconnects
                    if limit is not None and self._failed_tries >= limit:
                        self._give_up()
                        break
                    self._reconnect()
                else:
                    try:
                        self._poll()
                    except DeviceError as exc:
                        self._link_lost(exc)
                self._reader_cpu_s = base + time.thread_time() - t0
        except BaseException as exc:  # a bug: hand it to check() rather than dying silently
            self._log.error(f"{self.NAME} reader thread failed", error=repr(exc))
            self._set_error(self._reader_failed(exc))
            if self._up:
                try:
                    self._on_reader_failed()
                finally:
                    self._disconnect()
        finally:
            self._reader_cpu_s = base + time.thread_time() - t0

    def _link_lost(self, exc: DeviceError) -> None:
        self._failed_tries = 0
        self._last_failure = ""
        error = self._lost_error(exc)
        with self._lock:
            if self._error is None:
                self._error = error
            self._counts["disconnects"] += 1
            self._count_loss(exc)
        self._log.warning(f"{self.NAME} link lost", error=str(error))
        self._on_losing_link(exc)
        self._disconnect()
        self._on_link_lost()

    def _reconnect(self) -> None:
        if self._stop.wait(self.reconnect_s):
            return
        try:
            self._connect(first=False)
        except DeviceError as exc:
            self._failed_tries += 1
            self._last_failure = str(exc)
            self._counts["failed_reconnects"] += 1
            self._log.debug(f"{self.NAME} reconnect failed", error=str(exc),
                            tries=self._failed_tries)
            return
        self._counts["reconnects"] += 1
        self._log.info(f"{self.NAME} reconnected")

    def _give_up(self) -> None:
        error = GaveUpError(f"{self.NAME} {self.address}", self.where, self._failed_tries,
                            self._last_failure)
        with self._lock:
            self._gave_up = error
        self._log.error(f"{self.NAME} gave up reconnecting", error=str(error))


def connect_tcp(host: str, port: int, timeout_s: float, device: str, where: str
                ) -> socket.socket:
    """A TCP connection to ``device`` (named in errors, e.g. "ACTS") at ``where``: a timeout is
    a :class:`DeviceTimeout`, a refusal or an unknown host a :class:`DisconnectedError`."""
    try:
        return socket.create_connection((host, port), timeout=timeout_s)
    except TimeoutError:
        raise DeviceTimeout(f"{device} at {where} did not accept a connection within "
                            f"{timeout_s:g} s") from None
    except OSError as exc:
        raise DisconnectedError(f"cannot connect to {device} at {where}: "
                                f"{exc.strerror or exc}") from None
