"""Replay a pshal log as a backend (Player's ``readlog``).

    backend = ReplayBackend("run.mcap")                  # every robot, lockstep
    controllers = [make_wander(r, rng, {}) for r, rng in zip(backend.robots, rngs)]
    with running(backend):
        LockstepRunner(backend, controllers, on_tick=lambda now: backend.finished).run()
    print(compare_commands(backend.logged_commands, backend.commands))   # None: identical

The backend serves each recorded robot's samples through the same HAL interfaces, advancing on
the log's timestamps: one :meth:`~ReplayBackend.step` per recorded tick (``/pshal/tick``;
for a log without ticks, one per distinct observation time). A sample becomes visible at the
tick at which the recorder observed it, so a controller sees at every step exactly what the
recorded controller saw, and with the same seed it commands the same thing bit for bit.

Clock modes: ``speed=None`` — lockstep, as fast as the controller goes (default);
``speed=1.0`` — real time; ``speed=x`` — x times real time. The clock a controller sees is
always the log's time.

Commands a controller gives during a replay go nowhere: they are captured in
:attr:`~ReplayBackend.commands` beside the recorded ones (:attr:`~ReplayBackend.logged_commands`,
read up to the current tick) for :func:`compare_commands`.
"""

from __future__ import annotations

import math
import struct
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import structlog
from mcap.records import Channel, Message

from pshal.hal import logschema as ls
from pshal.hal.errors import DeviceError, LogError
from pshal.hal.interfaces import SPECS, CommsMessage
from pshal.hal.interfaces.spec import CommandSpec, InterfaceSpec, RequestSpec
from pshal.hal.logfile import PshalLog, RobotInfo, open_log
from pshal.hal.robot import Robot, parse_address

log = structlog.get_logger(__name__)

Command = ls.Command


class ReplayClock:
    """The log's time at the current tick (s)."""

    def __init__(self) -> None:
        self.t = 0.0

    def now(self) -> float:
        return self.t


class _Device:
    """A replayed device: the sample the recorder had observed by the current tick."""

    def __init__(self, backend: ReplayBackend, robot: RobotInfo, address: str) -> None:
        self._backend = backend
        self._robot = robot
        self.address = address
        self._where = f"robot {robot.name!r} {address}"
        self.sample: Any = None

    @property
    def connected(self) -> bool:
        """A replayed device never drops out."""
        return True

    def age_s(self) -> float | None:
        """The log's time now minus the latest sample's timestamp (s); ``None`` before it."""
        sample = self.sample
        return None if sample is None else self._backend.clock.now() - sample.timestamp

    def latest(self) -> Any:
        return self.sample

    def _capture(self, command: str, args: tuple[Any, ...]) -> None:
        self._backend.commands.append(
            Command(self._backend.clock.now(), self._robot.name, self.address, command, args))


def _replayed_command(command: CommandSpec) -> Callable[..., None]:
    """A replay device's method for ``command``: validated by the spec's check (as every
    backend does), then captured as the tuple the recorder logs."""
    name, check = command.name, command.check

    def call(self: _Device, *args: Any) -> None:
        self._capture(name, check(*args, where=self._where))

    call.__name__ = command.method
    return call


def _replayed_request(request: RequestSpec) -> Callable[[_Device], Any]:
    """A replay device's method for ``request``: the answer the recorder noted in the robot's
    metadata, the spec's default if it has one, else a DeviceError."""
    name, decode, default = request.name, request.decode, request.default

    def call(self: _Device) -> Any:
        recorded = self._robot.extra.get(f"{self.address}.{name}")
        if recorded is not None:
            return decode(recorded)
        if default is not None:
            return default()
        raise DeviceError(f"robot {self._robot.name!r}: the log has no {name} of "
                          f"{self.address}")

    call.__name__ = name
    return call


def replay_class(spec: InterfaceSpec) -> type[_Device]:
    """The replay device of ``spec``'s interface: recorded samples, captured commands,
    recorded request answers."""
    namespace: dict[str, Any] = {"__doc__": f"A replayed {spec.name}."}
    for command in spec.commands:
        namespace[command.method] = _replayed_command(command)
    for request in spec.requests:
        namespace[request.name] = _replayed_request(request)
    return type(f"Replay_{spec.name}", (_Device,), namespace)


_GENERIC: dict[str, type[_Device]] = {name: replay_class(spec) for name, spec in SPECS.items()}
_GenericPosition2d: Any = _GENERIC["position2d"]
_GenericComms: Any = _GENERIC["comms"]


class ReplayPosition2d(_GenericPosition2d):
    """The generic position2d and REQ_RESET_ODOM, which the recorder logs as SET_ODOM."""

    def reset_odometry(self) -> None:
        self._capture("set_odometry", (0.0, 0.0, 0.0))


class ReplayComms(_GenericComms):
    """The generic comms, whose recorded messages arrive in an inbox."""

    def __init__(self, backend: ReplayBackend, robot: RobotInfo, address: str) -> None:
        super().__init__(backend, robot, address)
        self.inbox: list[CommsMessage] = []
        self._dropped = 0
        self._last_message: float | None = None

    @property
    def robot_id(self) -> int:
        return int(self._robot.extra.get(f"{self.address}.robot_id", self._robot.id))

    @property
    def dropped(self) -> int:
        return self._dropped

    def age_s(self) -> float | None:
        """Since the latest message received (log time), ``None`` before one."""
        last = self._last_message
        return None if last is None else self._backend.clock.now() - last

    def receive(self) -> tuple[CommsMessage, ...]:
        out, self.inbox = tuple(self.inbox), []
        return out


#: Interface → replay device: the generic one of its spec, but for the two that add to it.
_DEVICES: dict[str, type[_Device]] = _GENERIC | {
    "position2d": ReplayPosition2d,
    "comms": ReplayComms,
}


@dataclass(frozen=True)
class Divergence:
    """The first command of ``robot`` that differs: ``expected`` (logged) vs ``got``
    (replayed); either is ``None`` when one run gave fewer commands."""

    robot: str
    index: int
    expected: Command | None
    got: Command | None

    @property
    def t(self) -> float:
        """When the runs part: the earlier of the two commands' times (s)."""
        return min(c.t for c in (self.expected, self.got) if c is not None)

    def __str__(self) -> str:
        return (f"robot {self.robot!r}, command #{self.index} at t={self.t!r} s: expected "
                f"{self.expected or 'no command'}, got {self.got or 'no command'}")


def _same(a: Any, b: Any) -> bool:
    """Bit-for-bit equality (0.0 and -0.0 differ; NaN equals the same NaN)."""
    if isinstance(a, float) and isinstance(b, float):
        return struct.pack("<d", a) == struct.pack("<d", b)
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return type(a) is type(b) and bool(a == b)


def same_command(a: Command, b: Command) -> bool:
    return (a.robot == b.robot and a.address == b.address and a.command == b.command
            and _same(a.t, b.t) and _same(a.args, b.args))


def compare_commands(expected: Sequence[Command], got: Sequence[Command]
                     ) -> Divergence | None:
    """The earliest divergence between two command streams, robot by robot; ``None`` if
    every robot's commands match bit for bit (time, device, command and arguments)."""
    def by_robot(commands: Sequence[Command]) -> dict[str, list[Command]]:
        out: dict[str, list[Command]] = {}
        for c in commands:
            out.setdefault(c.robot, []).append(c)
        return out

    want, have = by_robot(expected), by_robot(got)
    found: list[Divergence] = []
    for robot in sorted(set(want) | set(have)):
        a, b = want.get(robot, []), have.get(robot, [])
        for i in range(max(len(a), len(b))):
            x = a[i] if i < len(a) else None
            y = b[i] if i < len(b) else None
            if x is None or y is None or not same_command(x, y):
                found.append(Divergence(robot, i, x, y))
                break
    return min(found, key=lambda d: d.t) if found else None


class ReplayBackend:
    """A recorded run served as a :class:`hal.backend.SteppedBackend`.

    ``robot`` selects recorded robots by name: one name or several (default: all); they
    are replayed in their recorded order. ``speed`` is ``None`` for lockstep or a positive
    factor of real time.
    """

    def __init__(self, path: str | Path, robot: str | Sequence[str] | None = None,
                 speed: float | None = None) -> None:
        if speed is not None and not (math.isfinite(speed) and speed > 0):
            raise ValueError(f"replay speed must be a positive factor; got {speed!r}")
        self.path = Path(path)
        self.log: PshalLog = open_log(self.path)
        infos = self.log.robots
        if not infos:
            self.log.close()
            raise LogError(f"log {str(self.path)!r} records no robots")
        if robot is not None:
            wanted = [robot] if isinstance(robot, str) else list(robot)
            missing = [name for name in wanted if name not in {r.name for r in infos}]
            if missing:
                known = ", ".join(r.name for r in self.log.robots)
                self.log.close()
                what = ", ".join(repr(name) for name in missing)
                noun = "robot" if len(missing) == 1 else "robots"
                raise LogError(f"log {str(self.path)!r} has no {noun} {what}; it has: {known}")
            infos = [r for r in infos if r.name in wanted]
        self.infos = infos
        self.speed = speed
        self._clock = ReplayClock()
        self.commands: list[Command] = []
        """Commands given during the replay (captured, never sent)."""
        self.logged_commands: list[Command] = []
        """The recorded commands of the replayed robots, read up to the current tick."""
        self.logged_decisions: list[dict[str, Any]] = []
        self.ticks = 0
        self._has_ticks = self.log.count(ls.TICK_TOPIC) > 0
        self.tick_count: int | None = self.log.count(ls.TICK_TOPIC) if self._has_ticks else None
        self._devices: dict[tuple[str, str], _Device] = {}
        self._robots: list[Robot] = []
        for info in infos:
            devices: dict[str, _Device] = {}
            for address in info.addresses:
                interface, _ = parse_address(address, f"log {self.path}")
                device = _DEVICES.get(interface, _Device)(self, info, address)
                devices[address] = device
                self._devices[(info.name, address)] = device
            self._robots.append(Robot(info.name, info.id, devices))
        self._handlers = self._build_handlers()
        self._messages: Iterator[tuple[Channel, Message]] = self.log.messages()
        self._peeked: tuple[Channel, Message] | None = None
        self._exhausted = False
        self._state = "unconfigured"
        self._wall0: float | None = None
        self._sample_time: float | None = None
        self._log0 = 0.0
        self._offset_ns = int(self.log.run.get("time_offset_ns", "0"))
        """What the recording added to every message time (Unix-epoch stamps of a real run)."""
        everyone = [r.name for r in self.log.robots]
        self._places = [everyone.index(info.name) for info in infos]
        self._all = (True,) * len(infos)
        self._stepped = self._all
        backend_meta = self.log.metadata.get("pshal.backend", {})
        self._dt_s = float(ls.loads(backend_meta["dt_s"])) if backend_meta.get(
            "dt_s", "null") != "null" else 0.1

    # -- Backend protocol -------------------------------------------------------------------
    @property
    def robots(self) -> list[Robot]:
        return self._robots

    @property
    def clock(self) -> ReplayClock:
        return self._clock

    @property
    def dt_s(self) -> float:
        """The recorded run's tick length (s), if it was recorded; else 0.1 s."""
        return self._dt_s

    @property
    def finished(self) -> bool:
        """No tick is left in the log."""
        return self._peek() is None

    @property
    def seed(self) -> int | None:
        raw = self.log.run.get("seed")
        return None if raw is None else int(ls.loads(raw))

    def configure(self) -> None:
        if self._state == "closed":
            raise LogError(f"replay of {str(self.path)!r} is closed")
        if self._state == "unconfigured":
            # what the recorder saw before the first tick (e.g. samples right after configure)
            while (self._has_ticks and (item := self._peek()) is not None
                   and not self._is_tick(item[0])):
                self._apply(*self._take())
            self._state = "configured"

    def activate(self) -> None:
        self.configure()

    def deactivate(self) -> None:
        pass

    def close(self) -> None:
        if self._state != "closed":
            self._state = "closed"
            self.log.close()

    def check(self) -> None:
        pass

    def robots_to_step(self) -> tuple[bool, ...]:
        """Per replayed robot, whether the recorded run stepped its controller at this tick
        (a fault policy held it, :mod:`hal.hardware`): a replay steps the same ones."""
        return self._stepped

    def step(self) -> None:
        """Advance to the next recorded tick and show what was observed at it."""
        self.configure()
        first = self._peek()
        if first is None:
            raise LogError(f"replay of {str(self.path)!r} has ended after {self.ticks} ticks")
        if self._has_ticks:
            channel, message = self._take()
            if self._is_tick(channel):
                tick = ls.loads(message.data)
                self._clock.t = float(tick["t"])
                stepped = tick.get("stepped")
                self._stepped = (self._all if stepped is None
                                 else tuple(bool(stepped[i]) for i in self._places))
            else:
                self._apply(channel, message)
            while (item := self._peek()) is not None and not self._is_tick(item[0]):
                self._apply(*self._take())
        else:
            target = first[1].publish_time
            self._clock.t = (target - self._offset_ns) / 1e9
            self._sample_time = None
            while (item := self._peek()) is not None and item[1].publish_time <= target:
                self._apply(*self._take())
            # ns lose the last bits of a float time; a sample observed at its own timestamp
            # carries the exact value
            if (self._sample_time is not None
                    and ls.to_ns(self._sample_time) + self._offset_ns == target):
                self._clock.t = self._sample_time
        self.ticks += 1
        self._pace()

    # -- internals --------------------------------------------------------------------------
    def _pace(self) -> None:
        if self.speed is None:
            return
        now_wall = time.monotonic()
        if self._wall0 is None:
            self._wall0, self._log0 = now_wall, self._clock.t
            return
        due = self._wall0 + (self._clock.t - self._log0) / self.speed
        if due > now_wall:
            time.sleep(due - now_wall)

    def _peek(self) -> tuple[Channel, Message] | None:
        if self._peeked is None and not self._exhausted:
            self._peeked = next(self._messages, None)
            if self._peeked is None:
                self._exhausted = True
        return self._peeked

    def _take(self) -> tuple[Channel, Message]:
        item = self._peek()
        assert item is not None
        self._peeked = None
        return item

    @staticmethod
    def _is_tick(channel: Channel) -> bool:
        return channel.topic == ls.TICK_TOPIC

    def _apply(self, channel: Channel, message: Message) -> None:
        handler = self._handlers.get(channel.topic)
        if handler is not None:
            try:
                handler(message)
            except (KeyError, ValueError, TypeError, IndexError, struct.error) as exc:
                raise LogError(f"log {str(self.path)!r}: bad message on {channel.topic} at "
                               f"{message.log_time / 1e9:.3f} s: {exc!r}") from None

    def _build_handlers(self) -> dict[str, Callable[[Message], None]]:
        handlers: dict[str, Callable[[Message], None]] = {}
        for (name, address), device in self._devices.items():
            interface, _ = parse_address(address)
            topic = ls.sample_topic(name, address)
            if interface == "comms":
                handlers[topic] = self._comms_handler(device)
            elif interface in ls.DECODERS:
                decode = ls.DECODERS[interface]

                def show(message: Message, device: _Device = device,
                         decode: Callable[[bytes], Any] = decode) -> None:
                    sample = device.sample = decode(message.data)
                    self._sample_time = sample.timestamp

                handlers[topic] = show
            for command in ls.COMMANDS:
                handlers[ls.command_topic(name, address, command)] = self._command_handler(
                    name, address, command)
        for info in self.infos:
            handlers[ls.decision_topic(info.name)] = self._decision_handler
        return handlers

    def _comms_handler(self, device: _Device) -> Callable[[Message], None]:
        assert isinstance(device, ReplayComms)

        def receive(message: Message) -> None:
            msg, dropped = ls.decode_comms(ls.loads(message.data))
            device.inbox.append(msg)
            device._dropped = dropped
            device._last_message = msg.timestamp

        return receive

    def _command_handler(self, robot: str, address: str, command: str
                         ) -> Callable[[Message], None]:
        def logged(message: Message) -> None:
            args = ls.decode_command(command, ls.loads(message.data))
            self.logged_commands.append(
                Command(self._command_time(message), robot, address, command, args))

        return logged

    def _command_time(self, message: Message) -> float:
        # commands are logged at the tick time; the tick's float is exact, ns are not
        t = self._clock.t
        ns = message.log_time - self._offset_ns
        return t if ls.to_ns(t) == ns else ns / 1e9

    def _decision_handler(self, message: Message) -> None:
        self.logged_decisions.append(ls.loads(message.data))

    def drain(self) -> None:
        """Read the rest of the log (recorded commands after the last replayed tick)."""
        while self._peek() is not None:
            self._apply(*self._take())
