"""The robot file and the fleet file: one format, read into typed, frozen values.

``docs/robot-files.md`` is the user's guide, with a complete annotated example of each; this
docstring is the contract.

**A robot file** describes one robot::

    name: p1                      # default "robot"
    id: 0                         # default 0 (in a fleet: the robot's place in the list)
    rate_hz: 10                   # the controller rate (Hz); --rate wins
    seed: 7                       # the robot's own random stream; default: from the run seed
    pose: [-2.0, -1.5, 0]         # start pose in the arena: x, y (m), yaw (deg)
    options: {speed: 0.3}         # controller options for this robot
    devices:                      # interface address → the driver entry providing it
      position2d:0: {driver: p2os, port: /dev/ttyS0, provides: [sonar:0, bumper:0, power:0]}
      laser:0:      {driver: sicklms200, port: /dev/ttyS1, baud: 38400}
    faults: {resume: auto, max_reconnects: 10, required: true}
    arena: {size: [8, 6], beacons: [{name: source, id: 1, x: -3.4, y: 0.0}]}

**A fleet file** has ``robots:``, a list whose entries are robots inline (the keys above but
``arena``) or ``{file: pioneer.yaml, …}``, a robot file (path relative to the fleet file) whose
keys the entry may change: ``name``, ``id``, ``pose``, ``seed``, ``rate_hz``, ``options`` and
``faults`` key by key, and ``devices`` address by address (an address given with ``driver:``
is a new entry; without, its keys change the file's, e.g. ``{position2d:0: {port:
/dev/ttyUSB3}}``). Beside ``robots``: ``arena`` (every robot's), ``rate_hz``, ``options`` and
``faults`` (each robot's defaults), and the sections later commands use, parsed and checked
now — ``bus`` (the fleet bus, :class:`BusSettings`), ``serve`` (Player server ports,
:class:`ServeSettings`), ``record`` (where robots record, :class:`RecordSettings`). A robot
file may have them too (it is a fleet of one); a file a fleet refers to may not, except
``arena``, which the fleet's replaces (files with different arenas need one in the fleet).

**Precedence**, lowest first: the referenced robot file, the fleet file's top level, the
fleet's entry, the command line (``--options`` then ``--set``; ``--rate``; ``--seed`` only
derives the seeds a file does not give). What is written closer to the run wins.

Every key is checked by :class:`~hal.config.ConfigNode`: an error names the file, the key path,
the value and what was expected, with "did you mean" for a misspelt key.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pshal.hal.config import _MISSING, ConfigNode, load_yaml
from pshal.hal.errors import ConfigError, PshalError, format_key_path
from pshal.hal.geometry import Pose2d
from pshal.hal.robot import format_address, parse_address

# -- the values ---------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class ArenaBeacon:
    """A fixed post the controllers know: name, fiducial id, position (m)."""

    name: str
    id: int
    x: float
    y: float


@dataclass(frozen=True, slots=True)
class Arena:
    """A file's ``arena``: its size (m, centred on the origin) and known beacons."""

    size: tuple[float, float] | None = None
    beacons: tuple[ArenaBeacon, ...] = ()

    def context(self) -> dict[str, Any]:
        """The controller options this arena gives: ``beacons`` (a list of ``{name, id, x,
        y}``, as the simulator gives them) and ``arena_size``, each only when the file has it."""
        out: dict[str, Any] = {}
        if self.beacons:
            out["beacons"] = [{"name": b.name, "id": b.id, "x": b.x, "y": b.y}
                              for b in self.beacons]
        if self.size is not None:
            out["arena_size"] = self.size
        return out


@dataclass(frozen=True)
class DeviceEntry:
    """One entry of ``devices``: the driver named ``driver`` provides ``addresses`` — the key
    first (the primary address), then ``provides`` — built from ``options`` (the entry's node,
    ``driver`` and ``provides`` included, so the driver's errors name the file and key)."""

    addresses: tuple[str, ...]
    driver: str
    options: ConfigNode = field(repr=False)

    @property
    def address(self) -> str:
        return self.addresses[0]


@dataclass(frozen=True, slots=True)
class FaultPolicy:
    """What happens when one of a robot's devices fails (the fault policy's, issue 16):
    ``resume`` ``auto`` (the robot goes on once the device is back) or ``operator`` (it comes
    back with motors off until resumed); ``max_reconnects`` failed reconnects before the robot
    is given up (None: never); ``required``: the run does not start without this robot (by
    default a robot that fails to start is reported and left out while the others run);
    ``stall_s``: a device whose latest sample is older than this holds the robot as a lost
    link does (None: only the drivers' own timeouts)."""

    resume: str = "auto"
    max_reconnects: int | None = None
    required: bool = False
    stall_s: float | None = None


@dataclass(frozen=True)
class RobotSpec:
    """One robot as the files describe it, every layer applied (see the precedence)."""

    name: str
    id: int
    devices: tuple[DeviceEntry, ...]
    pose: Pose2d | None = None          # start pose in the arena (None: odometry's own zero)
    seed: int | None = None             # None: derived from the run seed
    options: Mapping[str, Any] = field(default_factory=dict)   # controller options
    rate_hz: float | None = None        # None: the command's default
    faults: FaultPolicy | None = None   # None: the file says nothing (the command's default)
    source: str = ""                    # the robot file, or the fleet file for an inline robot

    @property
    def addresses(self) -> tuple[str, ...]:
        return tuple(a for entry in self.devices for a in entry.addresses)


@dataclass(frozen=True, slots=True)
class BusSettings:
    """The fleet bus (a Zenoh session, issue 17): ``mode`` ``peer`` (no router needed),
    ``client`` or ``router``; ``connect`` and ``listen`` Zenoh endpoints (``tcp/10.0.0.2:7447``)
    for networks without multicast; ``multicast`` scouting on or off; ``radius_m``, the comms
    range. The key that authenticates messages is **never in the file**: ``key_file`` (a path,
    relative to the file naming it) or ``key_env`` (an environment variable), exactly one."""

    key_file: Path | None
    key_env: str | None
    mode: str = "peer"
    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    multicast: bool = True
    radius_m: float = 2.0


@dataclass(frozen=True, slots=True)
class ServeSettings:
    """Player server ports (``pshal serve``, issue 18): ``host`` to listen on, ``port`` (the
    first robot's), ``ports`` ``per_robot`` (robot *i* on ``port + i``, as Stage's Player plugin
    is usually set up) or ``shared`` (every robot on ``port``, told apart by device index)."""

    host: str = "0.0.0.0"
    port: int = 6665
    ports: str = "per_robot"


@dataclass(frozen=True, slots=True)
class RecordSettings:
    """Where robots record (issue 14): ``path``, an MCAP file; ``{robot}`` stands for the
    robot's name (needed when several robots record), relative to the file naming it."""

    path: str


@dataclass(frozen=True)
class Fleet:
    """A loaded robot or fleet file: its robots (in file order) and the fleet-wide sections."""

    source: str
    robots: tuple[RobotSpec, ...]
    arena: Arena = Arena()
    is_fleet: bool = False              # ``robots:`` in the file (else a robot file)
    bus: BusSettings | None = None
    serve: ServeSettings | None = None
    record: RecordSettings | None = None

    def sections(self) -> tuple[str, ...]:
        """The sections for later commands the file has: ``bus``, ``serve``, ``record`` and
        ``faults`` (on any robot or the fleet), in that order."""
        named = [name for name in ("bus", "serve", "record") if getattr(self, name) is not None]
        if any(r.faults is not None for r in self.robots):
            named.append("faults")
        return tuple(named)

    def rate_hz(self) -> float | None:
        """The one controller rate of every robot (None: no file gives one). Robots of
        different rates cannot share one runner: a :class:`PshalError` naming them."""
        rates = {r.rate_hz for r in self.robots if r.rate_hz is not None}
        if len(rates) > 1:
            said = ", ".join(f"{r.name} {r.rate_hz:g} Hz" for r in self.robots
                             if r.rate_hz is not None)
            raise PshalError(f"{self.source}: the robots' rate_hz differ ({said}); one run "
                             "steps every controller at one rate: give --rate or one rate_hz")
        return rates.pop() if rates else None


# -- the keys ------------------------------------------------------------------------------------

#: A robot's own keys: in a robot file, an inline fleet entry, and changed by a fleet entry.
ROBOT_KEYS = frozenset({"name", "id", "devices", "pose", "seed", "options", "rate_hz", "faults"})
#: What a fleet's top level gives every robot (as defaults under each robot's own).
FLEET_DEFAULT_KEYS = frozenset({"rate_hz", "options", "faults"})
#: Sections for the fleet as a whole.
SECTION_KEYS = frozenset({"arena", "bus", "serve", "record"})
ARENA_KEYS = frozenset({"size", "beacons"})
BEACON_KEYS = frozenset({"name", "id", "x", "y"})
FAULT_KEYS = frozenset({"resume", "max_reconnects", "required", "stall_s"})
BUS_KEYS = frozenset({"mode", "connect", "listen", "multicast", "radius_m", "key_file",
                      "key_env"})
SERVE_KEYS = frozenset({"host", "port", "ports"})
RECORD_KEYS = frozenset({"path"})
_ARTICLE = {"name": "a", "id": "an", "seed": "a"}
_ENV_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


# -- layering: a node over another, each key's errors naming the file it came from ---------------

#: How deep a robot's layers merge: devices address by address then key by key, options and
#: faults key by key; any other key is replaced whole.
ROBOT_DEPTHS: Mapping[str, int] = {"devices": 2, "options": 1, "faults": 1}


def overlay(base: ConfigNode, top: ConfigNode) -> ConfigNode:
    """A robot's node ``top`` over ``base`` (:data:`ROBOT_DEPTHS`); each key's errors name
    the file and key path it came from."""
    return _Overlay(base, top, ROBOT_DEPTHS)


class _Overlay(ConfigNode):
    """``top``'s keys over ``base``'s. A key of one layer only is that layer's node (its
    errors name that file and key path); a key of both is ``top``'s, or, for the keys of
    ``deep``, the two merged again one level down (``deep[key]`` levels in all)."""

    def __init__(self, base: ConfigNode, top: ConfigNode, deep: Mapping[str, int] | int
                 ) -> None:
        self._base, self._top, self._deep = base, top, deep
        merged = {**base._mapping(), **top._mapping()}
        for key in merged:
            node = self._child(str(key))
            merged[key] = node.value
        super().__init__(merged, top.source, top.path)

    def _depth(self, key: str) -> int:
        return self._deep if isinstance(self._deep, int) else self._deep.get(key, 0)

    def _child(self, key: str) -> ConfigNode:
        in_base, in_top = self._base.has(key), self._top.has(key)
        if in_base and in_top and self._depth(key) > 0:
            base, top = self._base.child(key), self._top.child(key)
            if isinstance(base.value, Mapping) and isinstance(top.value, Mapping) and not (
                    top.has("driver") and top.value.get("driver") != base.value.get("driver")):
                return _Overlay(base, top, self._depth(key) - 1)
        return (self._top if in_top or not in_base else self._base).child(key)

    def child(self, key: str, default: Any = _MISSING) -> ConfigNode:
        if self._base.has(key) or self._top.has(key):
            return self._child(key)
        return self._top.child(key, default)

    def error(self, value: Any, expected: str, key: str | int | None = None) -> ConfigError:
        if isinstance(key, str) and not self._top.has(key) and self._base.has(key):
            return self._base.error(value, expected, key)
        return self._top.error(value, expected, key)


# -- parsing -------------------------------------------------------------------------------------

def parse_arena(node: ConfigNode) -> Arena:
    """An ``arena`` section; errors name the file and key."""
    node.check_keys(ARENA_KEYS)
    size: tuple[float, float] | None = None
    if node.has("size"):
        length, width = node.vector("size", 2, positive=True,
                                    what="[x_length, y_width] in metres")
        size = (length, width)
    beacons: list[ArenaBeacon] = []
    for entry in node.sequence("beacons", []):
        entry.check_keys(BEACON_KEYS)
        beacon = ArenaBeacon(entry.string("name"), entry.integer("id", min=0),
                             entry.number("x"), entry.number("y"))
        for other in beacons:
            if other.name == beacon.name:
                raise entry.error(beacon.name, "a name no other beacon has", "name")
            if other.id == beacon.id:
                raise entry.error(beacon.id, f"an id no other beacon has ({other.name!r} "
                                  f"has {other.id})", "id")
        if size is not None:
            for key, value, extent in (("x", beacon.x, size[0]), ("y", beacon.y, size[1])):
                if abs(value) > extent / 2.0:
                    raise entry.error(value, f"a position inside the {size[0]:g} × "
                                      f"{size[1]:g} m arena (|{key}| <= {extent / 2.0:g}, "
                                      "centred on the origin)", key)
        beacons.append(beacon)
    return Arena(size, tuple(beacons))


def _where(node: ConfigNode) -> str:
    return f"{node.source}: {format_key_path(node.path)}"


def parse_devices(node: ConfigNode) -> tuple[DeviceEntry, ...]:
    """A ``devices`` mapping: each key an address, each entry a driver and, in ``provides``,
    the other addresses it provides. Two entries providing one address: an error naming both."""
    entries: list[DeviceEntry] = []
    claimed: dict[str, ConfigNode] = {}   # address → the node that claims it

    def claim(address: str, where: ConfigNode) -> str:
        try:
            interface, index = parse_address(address)
        except PshalError:
            raise where.error(address, "a device address like 'laser:0'") from None
        canonical = format_address(interface, index)
        if canonical in claimed:
            first = _where(claimed[canonical])
            raise where.error(address, f"an address no other entry provides ({first} "
                              f"provides {canonical} too)")
        claimed[canonical] = where
        return canonical

    for key in node.key_list():
        entry = node.child(key)
        addresses = [claim(key, _KeyNode(node, key))]
        driver = entry.string("driver")
        for item in entry.sequence("provides", []):
            if not isinstance(item.value, str):
                raise item.error(item.value, "a device address like 'sonar:0'")
            addresses.append(claim(item.value, item))
        entries.append(DeviceEntry(tuple(addresses), driver, entry))
    return tuple(entries)


class _KeyNode(ConfigNode):
    """A mapping's key as a node, so that an error about the key names its path."""

    def __init__(self, parent: ConfigNode, key: str) -> None:
        super().__init__(key, parent.source, (*parent.path, key))
        self._parent = parent

    def error(self, value: Any, expected: str, key: str | int | None = None) -> ConfigError:
        return self._parent.error(value, expected, self.path[-1] if key is None else key)


def parse_faults(node: ConfigNode) -> FaultPolicy:
    node.check_keys(FAULT_KEYS)
    limit = node.child("max_reconnects", None)
    stall = node.child("stall_s", None)
    return FaultPolicy(
        resume=node.string("resume", "auto", choices=("auto", "operator")),
        max_reconnects=None if limit.value is None else node.integer("max_reconnects", min=0),
        required=node.boolean("required", False),
        stall_s=None if stall.value is None else node.number("stall_s", positive=True))


def parse_bus(node: ConfigNode, base: Path) -> BusSettings:
    """The ``bus`` section; a literal ``key`` is refused, saying where a key goes."""
    if node.has("key"):
        raise ConfigError(node.source, (*node.path, "key"), "<hidden>",
                          "no key in the file: a fleet file is shared and recorded, so the "
                          "key goes in a file of its own (key_file: PATH) or an environment "
                          "variable (key_env: NAME)")
    node.check_keys(BUS_KEYS)
    given = [k for k in ("key_file", "key_env") if node.has(k)]
    if len(given) != 1:
        raise node.error(given or "<none>", "exactly one of key_file (a file holding the "
                         "fleet's key) or key_env (an environment variable holding it)")
    key_file = key_env = None
    if node.has("key_file"):
        key_file = base / node.string("key_file")
    else:
        key_env = node.string("key_env")
        if not _ENV_NAME.fullmatch(key_env):
            raise node.error(key_env, "an environment variable's name (letters, digits, _)",
                             "key_env")

    def endpoints(key: str) -> tuple[str, ...]:
        out = []
        for item in node.sequence(key, []):
            text = item.value
            if not isinstance(text, str) or not re.fullmatch(r"[a-z0-9]+/\S+", text):
                raise item.error(text, "a Zenoh endpoint like 'tcp/10.0.0.2:7447'")
            out.append(text)
        return tuple(out)

    return BusSettings(
        key_file=key_file, key_env=key_env,
        mode=node.string("mode", "peer", choices=("peer", "client", "router")),
        connect=endpoints("connect"), listen=endpoints("listen"),
        multicast=node.boolean("multicast", True),
        radius_m=node.number("radius_m", 2.0, positive=True))


def parse_serve(node: ConfigNode) -> ServeSettings:
    node.check_keys(SERVE_KEYS)
    return ServeSettings(host=node.string("host", "0.0.0.0"),
                         port=node.integer("port", 6665, min=1, max=65535),
                         ports=node.string("ports", "per_robot",
                                           choices=("per_robot", "shared")))


def parse_record(node: ConfigNode, base: Path, robots: int) -> RecordSettings:
    node.check_keys(RECORD_KEYS)
    path = node.string("path")
    if not path.endswith(".mcap"):
        raise node.error(path, "an MCAP file's path (….mcap)", "path")
    if robots > 1 and "{robot}" not in path:
        raise node.error(path, "a path with {robot} (the robot's name): each robot of the "
                         "fleet records its own log", "path")
    try:
        path.format(robot="r")
    except (KeyError, IndexError, ValueError):
        raise node.error(path, "a path whose only {…} is {robot}", "path") from None
    return RecordSettings(str(base / path))


def _options(node: ConfigNode) -> dict[str, Any]:
    child = node.child("options", {})
    if not isinstance(child.value, Mapping):
        raise child.error(child.value, "a mapping of controller options")
    return {str(k): v for k, v in child.value.items()}


def _rate(node: ConfigNode) -> float | None:
    return node.number("rate_hz", positive=True) if node.has("rate_hz") else None


def parse_robot(node: ConfigNode, arena: Arena, index: int, default_name: str,
                source: str = "") -> RobotSpec:
    """One robot from its node, every layer merged already (see :func:`overlay`)."""
    devices = parse_devices(node.child("devices"))
    name = node.string("name", default_name)
    pose = None
    if node.has("pose"):
        x, y, yaw_deg = node.vector("pose", 3, what="[x, y, yaw_deg]: where the robot starts "
                                    "in the arena (m, m, degrees)")
        where = node.child("pose")
        if not any("position2d:0" in e.addresses for e in devices):
            raise where.error(where.value, "a pose only for a robot with position2d:0 (the "
                              "pose sets its odometry)")
        if arena.size is not None and (abs(x) > arena.size[0] / 2.0
                                       or abs(y) > arena.size[1] / 2.0):
            raise where.error(where.value, f"a place inside the {arena.size[0]:g} × "
                              f"{arena.size[1]:g} m arena (centred on the origin)")
        pose = Pose2d(x, y, math.radians(yaw_deg))
    seed = node.integer("seed", min=0) if node.has("seed") else None
    return RobotSpec(name=name, id=node.integer("id", index, min=0), devices=devices,
                     pose=pose, seed=seed, options=_options(node), rate_hz=_rate(node),
                     faults=(parse_faults(node.child("faults"))
                             if node.has("faults") else None),
                     source=source or node.source)


def load_fleet(path: str | Path) -> Fleet:
    """Read a robot file or a fleet file (``robots: [...]``) into a :class:`Fleet`, checking
    every key; nothing is built and no port is opened."""
    path = Path(path)
    root = load_yaml(path)
    base = path.parent
    if not root.has("robots"):
        root.check_keys(ROBOT_KEYS | SECTION_KEYS)
        arena = parse_arena(root.child("arena", {}))
        robots: tuple[RobotSpec, ...] = (parse_robot(root, arena, 0, "robot"),)
    else:
        root.check_keys({"robots"} | FLEET_DEFAULT_KEYS | SECTION_KEYS)
        robots, arena = _fleet_robots(root, base)
    fleet = Fleet(
        source=str(path), robots=robots, arena=arena, is_fleet=root.has("robots"),
        bus=parse_bus(root.child("bus"), base) if root.has("bus") else None,
        serve=parse_serve(root.child("serve")) if root.has("serve") else None,
        record=(parse_record(root.child("record"), base, len(robots))
                if root.has("record") else None))
    return fleet


def _fleet_robots(root: ConfigNode, base: Path) -> tuple[tuple[RobotSpec, ...], Arena]:
    entries = root.sequence("robots")
    if not entries:
        raise root.child("robots").error([], "a list of at least one robot")
    # Each entry over the robot file it names (if any); the arena is read first, since the
    # robots' poses are checked against it.
    nodes: list[tuple[ConfigNode, str]] = []
    defaults = ConfigNode({k: root.value[k] for k in FLEET_DEFAULT_KEYS if root.has(k)},
                          root.source, root.path)
    arena_node: ConfigNode | None = root.child("arena") if root.has("arena") else None
    for entry in entries:
        if not isinstance(entry.value, Mapping):
            raise entry.error(entry.value, "a robot: a mapping with devices, or file: PATH")
        if not entry.has("file"):
            entry.check_keys(ROBOT_KEYS)
            nodes.append((overlay(defaults, entry), root.source))
            continue
        entry.check_keys(ROBOT_KEYS | {"file"})
        name = entry.string("file")
        target = base / name
        if not target.is_file():
            raise entry.error(name, f"a robot file, relative to the fleet file ({target} is "
                              "not a file)", "file")
        robot_root = load_yaml(target)
        if robot_root.has("robots"):
            raise entry.error(name, "a robot file (this one is a fleet: it lists robots)",
                              "file")
        for section in ("bus", "serve", "record"):
            if robot_root.has(section):
                raise robot_root.error(section, f"{section} in the fleet file "
                                       f"({root.source}), not in a robot file it lists",
                                       section)
        robot_root.check_keys(ROBOT_KEYS | {"arena"})
        if arena_node is None and robot_root.has("arena"):
            arena_node = robot_root.child("arena")
        elif (robot_root.has("arena") and not root.has("arena")
              and arena_node is not None and arena_node.value != robot_root.get("arena")):
            raise robot_root.error("arena", f"the arena of {_where(arena_node)}, or an arena "
                                   f"in the fleet file ({root.source}) for every robot",
                                   "arena")
        own = {k: v for k, v in entry.value.items() if k != "file"}
        bare = ConfigNode({k: v for k, v in robot_root.value.items() if k != "arena"},
                          robot_root.source, robot_root.path)
        # The file, under the fleet's defaults, under the entry.
        nodes.append((overlay(overlay(bare, defaults), ConfigNode(own, entry.source,
                                                                   entry.path)), str(target)))
    arena = parse_arena(arena_node if arena_node is not None else root.child("arena", {}))
    robots: list[RobotSpec] = []
    for i, (node, source) in enumerate(nodes):
        robot = parse_robot(node, arena, i, f"robot{i}", source)
        for other_i, other in enumerate(robots):
            for key, value, theirs in (("name", robot.name, other.name),
                                       ("id", robot.id, other.id),
                                       ("seed", robot.seed, other.seed)):
                if value is not None and value == theirs:
                    raise node.error(value, f"{_ARTICLE[key]} {key} no other robot of the "
                                     f"fleet has (robots[{other_i}] has it too: give each "
                                     "entry its own)", key)
        robots.append(robot)
    return tuple(robots), arena


def merge_options(*layers: Mapping[str, Any]) -> dict[str, Any]:
    """Controller options, lowest layer first, key by key (a later layer's key wins)."""
    out: dict[str, Any] = {}
    for layer in layers:
        out.update(layer)
    return out
