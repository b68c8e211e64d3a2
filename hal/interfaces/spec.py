"""What an interface is, declared once (Player's ``.def`` files in Python).

Each ``hal/interfaces/<name>.py`` ends with ``SPEC = InterfaceSpec(...)``: its name and Player
code, its sample type and device protocol, how a sample travels in a log (``codec`` and
``schema``), its commands and its requests. ``pshal.hal.interfaces.SPECS`` gathers them; the
robot's accessors, the log's schemas and codecs, the recorder's wrappers, replay's devices and
the HIL proxies are all built from it, so a new interface is one ``hal/`` file plus the
backends that provide it.

Example, an interface with a sample, one command and one request::

    SPEC = InterfaceSpec(
        name="power", code=2, data=PowerData, protocol=Power,
        codec=Codec(encode_power, decode_power), schema=json_schema("pshal.PowerData", ...),
    )

Every device, whatever its interface, also answers :class:`Device`'s two questions: is its
link up (``connected``) and how old is its latest sample (``age_s()``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable


@runtime_checkable
class Device(Protocol):
    """What every device answers, whatever its interface."""

    address: str

    @property
    def connected(self) -> bool:
        """The link to the device is up (always ``True`` in the simulator and in a replay)."""
        ...

    def age_s(self) -> float | None:
        """Seconds since the latest sample was produced, by the producing clock (the
        simulator's or the log's time, the wall clock for hardware); ``None`` before the first
        sample."""
        ...


class AlwaysConnected:
    """The generic half of :class:`Device` for a backend whose devices never drop out (the
    simulator, a replay): ``connected`` is always ``True``; ``age_s()`` is the producing
    clock's time (``_producer_now()``, which the class provides) minus the latest sample's
    timestamp, ``None`` before the first sample. The class provides ``latest()``."""

    __slots__ = ()

    def latest(self) -> Any:  # pragma: no cover - provided by the device
        raise NotImplementedError

    def _producer_now(self) -> float:  # pragma: no cover - provided by the device
        raise NotImplementedError

    @property
    def connected(self) -> bool:
        return True

    def age_s(self) -> float | None:
        sample = self.latest()
        return None if sample is None else float(self._producer_now() - sample.timestamp)


@dataclass(frozen=True, slots=True)
class Schema:
    """A log channel's schema: its name, the schema's encoding (``jsonschema``, ``ros2msg``,
    ``pshal-struct``), the messages' encoding (``json``, ``cdr``, ``pshal-struct``) and the
    schema text stored in the file."""

    name: str
    encoding: str
    message_encoding: str
    data: bytes


@dataclass(frozen=True, slots=True)
class Codec:
    """A sample ↔ message bytes, exact: ``decode(encode(s)) == s`` bit for bit."""

    encode: Callable[[Any], bytes]
    decode: Callable[[bytes], Any]


@dataclass(frozen=True, slots=True)
class CommandSpec:
    """One command: the device method a controller calls, its arguments, the one validation
    every backend uses, and how it is logged.

    ``check(*args, where=...)`` validates the method's arguments (raising
    :class:`~pshal.hal.errors.CommandError` naming ``where``) and returns the argument tuple
    the log records; ``encode``/``decode`` turn that tuple into the channel's JSON and back.
    """

    name: str                                   # the log's name: /r0/position2d:0/<name>
    method: str                                 # the device's method: set_cmd_vel
    args: tuple[tuple[str, str], ...]           # (argument, type) as the method takes them
    check: Callable[..., tuple[Any, ...]]
    schema: Schema
    encode: Callable[[tuple[Any, ...]], dict[str, Any]]
    decode: Callable[[Mapping[str, Any]], tuple[Any, ...]]


@dataclass(frozen=True, slots=True)
class RequestSpec:
    """A request answered once, whose answer the recorder notes in the robot's metadata
    (``<address>.<name>``) and replay serves back: ``encode`` → JSON-ready, ``decode`` ←.
    ``default`` is the answer a replay gives when the log has none (``None``: a
    :class:`~pshal.hal.errors.DeviceError`)."""

    name: str                                   # the device's method: geometry, pose
    encode: Callable[[Any], Any]
    decode: Callable[[Any], Any]
    default: Callable[[], Any] | None = None


@dataclass(frozen=True, slots=True)
class InterfaceSpec:
    """One interface, declared once. ``code`` is Player's interface number (``None``: Player
    has none); ``codec``/``schema`` are ``None`` for an interface whose samples are not
    polled (comms: messages are received, logged by its own path)."""

    name: str
    code: int | None
    data: type | None
    protocol: type
    codec: Codec | None
    schema: Schema | None
    commands: tuple[CommandSpec, ...] = ()
    requests: tuple[RequestSpec, ...] = ()
    doc: str = field(default="", compare=False)

    def command(self, name: str) -> CommandSpec:
        for command in self.commands:
            if command.name == name:
                return command
        raise KeyError(f"{self.name} has no command {name!r}")


__all__ = [
    "AlwaysConnected", "Codec", "CommandSpec", "Device", "InterfaceSpec", "RequestSpec",
    "Schema",
]
