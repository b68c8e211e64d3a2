"""The fleet bus: one Zenoh session per process, carrying authenticated envelopes
(:mod:`.envelope`) on two key expressions under a prefix (``pshal/fleet`` by default):
``<prefix>/comms`` (robots' broadcasts) and ``<prefix>/control`` (the operator's stop and
resume).

The session follows the fleet file's ``bus`` section (:class:`~hal.robotfile.BusSettings`):
``mode`` peer (no router needed), client or router; ``connect`` / ``listen`` endpoints for
networks without multicast; ``multicast`` scouting on or off. The key is read from
``key_file`` or ``key_env`` by :func:`load_key` and is never logged.

Every received envelope is verified and checked against replays on Zenoh's own thread; the
accepted ones go to the ``on_envelope`` callback, the refused ones are only counted
(:meth:`FleetBus.counts`): nothing a process on the bus sends can raise in a robot.
"""

from __future__ import annotations

import json
import os
import threading
import time
from collections import Counter
from collections.abc import Callable
from typing import Any

import zenoh

from pshal.drivers.zenohbus.envelope import (
    Envelope,
    FleetKey,
    Kind,
    Rejected,
    ReplayGuard,
    decode,
    encode,
)
from pshal.hal.errors import DeviceError, PshalError
from pshal.hal.geometry import Pose2d
from pshal.hal.robotfile import BusSettings

DEFAULT_PREFIX = "pshal/fleet"


def load_key(settings: BusSettings, where: str) -> FleetKey:
    """The fleet's key from ``settings.key_file`` (its bytes, surrounding whitespace removed)
    or ``settings.key_env``; a :class:`PshalError` naming the file or variable (never the key)
    if it is missing or shorter than 16 bytes."""
    if settings.key_file is not None:
        try:
            raw = settings.key_file.read_bytes().strip()
        except OSError as exc:
            raise PshalError(f"{where}: bus key_file {settings.key_file}: cannot read it "
                             f"({exc.strerror})") from None
        what = f"key_file {settings.key_file}"
    else:
        assert settings.key_env is not None
        value = os.environ.get(settings.key_env)
        if value is None:
            raise PshalError(f"{where}: bus key_env {settings.key_env}: the environment "
                             "variable is not set (it holds the fleet's key)")
        raw = value.strip().encode()
        what = f"key_env {settings.key_env}"
    if len(raw) < 16:
        raise PshalError(f"{where}: bus {what}: the key has {len(raw)} bytes; at least 16")
    return FleetKey(raw)


def zenoh_config(settings: BusSettings) -> zenoh.Config:
    """A Zenoh session's configuration from the ``bus`` section."""
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps(settings.mode))
    config.insert_json5("scouting/multicast/enabled", json.dumps(settings.multicast))
    if settings.connect:
        config.insert_json5("connect/endpoints", json.dumps(list(settings.connect)))
    if settings.listen:
        config.insert_json5("listen/endpoints", json.dumps(list(settings.listen)))
    return config


class FleetBus:
    """One process's place on the bus, as ``sender`` (a robot id, or
    :data:`~.envelope.OPERATOR_ID`). ``on_envelope(env, received_s)`` gets every accepted
    envelope but the process's own, on Zenoh's thread; ``received_s`` is the receiver's wall
    time."""

    def __init__(self, settings: BusSettings, key: FleetKey, sender: int, *,
                 on_envelope: Callable[[Envelope, float], None] | None = None,
                 prefix: str = DEFAULT_PREFIX, window_s: float = 2.0) -> None:
        self.settings = settings
        self.sender = sender
        self.prefix = prefix
        self._key = key
        self._on_envelope = on_envelope
        self._guard = ReplayGuard(window_s)
        self._lock = threading.Lock()
        self._counts: Counter[str] = Counter()
        # The first sequence number: wall time in µs, so a restart still counts upwards.
        self._seq = time.time_ns() // 1000
        self._session: zenoh.Session | None = None
        self._publishers: dict[Kind, zenoh.Publisher] = {}
        self._subscriber: zenoh.Subscriber | None = None

    @property
    def is_open(self) -> bool:
        return self._session is not None

    def open(self) -> None:
        """Open the session, declare the publishers and the subscriber."""
        if self._session is not None:
            return
        try:
            session = zenoh.open(zenoh_config(self.settings))
        except zenoh.ZError as exc:
            raise DeviceError(f"fleet bus ({self.settings.mode}, connect "
                              f"{list(self.settings.connect)}, listen "
                              f"{list(self.settings.listen)}): {exc}") from None
        self._session = session
        self._publishers = {
            Kind.COMMS: session.declare_publisher(f"{self.prefix}/comms"),
            Kind.STOP: session.declare_publisher(f"{self.prefix}/control"),
        }
        self._publishers[Kind.RESUME] = self._publishers[Kind.STOP]
        self._subscriber = session.declare_subscriber(f"{self.prefix}/*", self._received)

    def close(self) -> None:
        session, self._session = self._session, None
        if session is None:
            return
        if self._subscriber is not None:
            self._subscriber.undeclare()
            self._subscriber = None
        for publisher in set(self._publishers.values()):
            publisher.undeclare()
        self._publishers = {}
        session.close()

    def publish(self, kind: Kind, pose: Pose2d, payload: bytes = b"") -> None:
        """Send one envelope (stamped with the next sequence number and the wall time)."""
        if self._session is None:
            raise DeviceError("fleet bus: not open")
        with self._lock:
            self._seq += 1
            env = Envelope(kind, self.sender, self._seq, time.time(), pose, bytes(payload))
            self._counts["sent"] += 1
        self._publishers[kind].put(encode(env, self._key))

    def wait_for_listeners(self, kind: Kind, timeout_s: float) -> bool:
        """Wait until some other process subscribes to ``kind``'s key expression (a fresh
        session learns the others' subscriptions in a few milliseconds); whether one does."""
        publisher = self._publishers[kind]
        end = time.monotonic() + timeout_s
        while not _matching(publisher):
            if time.monotonic() >= end:
                return False
            time.sleep(0.005)
        return True

    def counts(self) -> dict[str, int]:
        """``sent``, ``accepted`` and each refusal (``malformed``, ``unauthenticated``,
        ``replayed``, ``stale``) so far, and ``own`` (this process's echoes, ignored)."""
        with self._lock:
            return {name: self._counts[name] for name in (
                "sent", "accepted", "own", "malformed", "unauthenticated", "replayed",
                "stale")}

    def _received(self, sample: zenoh.Sample) -> None:
        now = time.time()
        try:
            env = decode(sample.payload.to_bytes(), self._key)
            if env.sender == self.sender:
                with self._lock:
                    self._counts["own"] += 1
                return
            with self._lock:
                self._guard.check(env, now)
                self._counts["accepted"] += 1
        except Rejected as why:
            with self._lock:
                self._counts[why.reason] += 1
            return
        if self._on_envelope is not None:
            self._on_envelope(env, now)


def _matching(publisher: zenoh.Publisher) -> bool:
    # A MatchingStatus at run time, typed ``bool`` in the package's stubs.
    status: Any = publisher.matching_status
    return bool(status.matching)
