"""Player ``.cfg`` files: which robot's devices a server offers, at which addresses.

``pshal serve --cfg FILE`` reads the file Stage's Player plugin would read (STAGE.md §2.8)::

    driver ( name "stage" provides ["simulation:0"] plugin "stageplugin"
             worldfile "simple.world" )
    driver ( name "stage" provides ["6665:position2d:0" "6665:ranger:0"] model "r0" )
    driver ( name "stage" provides ["6666:position2d:0" "6666:ranger:0"] model "r1" )
    driver ( name "rangertolaser" requires ["6665:ranger:0"] provides ["6665:laser:0"] )

Each ``stage`` driver with a ``model`` serves that robot (by name) at the addresses it
provides; the one providing ``simulation`` serves the simulation interface and names the world
(``worldfile``, relative to the .cfg, used when ``pshal serve`` is given no world). A
``rangertolaser`` serves the ranger it requires as a laser too. An address is Player's
``[key:][host:][port:]interface:index``; without a port it is the default port (``--port``).
Any other driver, an interface the robot does not have, or an address given twice is a
:class:`~hal.errors.ConfigError` naming the file and line.

The syntax is Player's: ``#`` comments, double-quoted strings, ``[ … ]`` tuples, entities
``name ( key value … )``.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pshal.drivers.player.codec import INTERFACES
from pshal.drivers.player.server import Served, device_table
from pshal.hal.errors import ConfigError
from pshal.hal.robot import Robot

_TOKEN = re.compile(r'\s+|#[^\n]*|"(?P<str>[^"\n]*)"|(?P<punct>[()\[\]])|(?P<word>[^\s()\[\]"#]+)')


@dataclass
class CfgEntity:
    """One ``type ( … )`` block: its properties (a value or a list) and where it starts."""

    type: str
    line: int
    props: dict[str, Any] = field(default_factory=dict)

    def text(self, key: str, source: str) -> str:
        value = self.props.get(key)
        if not isinstance(value, str):
            raise ConfigError(source, f"line {self.line}: {self.type}.{key}", value,
                              "a quoted string")
        return value

    def texts(self, key: str, source: str) -> list[str]:
        value = self.props.get(key, [])
        if isinstance(value, str):
            value = [value]
        if not all(isinstance(v, str) for v in value):
            raise ConfigError(source, f"line {self.line}: {self.type}.{key}", value,
                              'a list of quoted addresses ["6665:position2d:0" …]')
        return list(value)


def parse_cfg(text: str, source: str) -> list[CfgEntity]:
    """The top-level entities of a .cfg (nested ones are flattened into their parent's
    properties as lists of entities; a Stage .cfg has none)."""
    tokens: list[tuple[str, str, int]] = []   # (kind, text, line)
    pos, line = 0, 1
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if m is None:   # an unterminated string
            raise ConfigError(source, f"line {line}", text[pos:pos + 20], "a closed string")
        if m.group("str") is not None:
            tokens.append(("str", m.group("str"), line))
        elif m.group("punct"):
            tokens.append(("punct", m.group("punct"), line))
        elif m.group("word"):
            tokens.append(("word", m.group("word"), line))
        line += m.group(0).count("\n")
        pos = m.end()

    entities: list[CfgEntity] = []
    i = 0

    def value(i: int) -> tuple[Any, int]:
        kind, tok, ln = tokens[i]
        if kind == "punct" and tok == "[":
            out: list[Any] = []
            i += 1
            while i < len(tokens) and tokens[i][1] != "]":
                v, i = value(i)
                out.append(v)
            if i >= len(tokens):
                raise ConfigError(source, f"line {ln}", "[", "a tuple closed with ]")
            return out, i + 1
        if kind == "punct":
            raise ConfigError(source, f"line {ln}", tok, "a value")
        return tok, i + 1

    def entity(i: int) -> tuple[CfgEntity, int]:
        kind, name, ln = tokens[i]
        ent = CfgEntity(name, ln)
        i += 2                               # the name and "("
        while i < len(tokens) and tokens[i][1] != ")":
            kind, key, kln = tokens[i]
            if kind != "word":
                raise ConfigError(source, f"line {kln}", key, "a property name")
            if i + 1 < len(tokens) and tokens[i + 1][1] == "(":
                child, i = entity(i)
                ent.props.setdefault(child.type, []).append(child)
                continue
            if i + 1 >= len(tokens):
                raise ConfigError(source, f"line {kln}", key, f"a value for {key}")
            ent.props[key], i = value(i + 1)
        if i >= len(tokens):
            raise ConfigError(source, f"line {ln}", name, f"{name} ( … ) closed with )")
        return ent, i + 1

    while i < len(tokens):
        kind, tok, ln = tokens[i]
        if kind == "word" and i + 1 < len(tokens) and tokens[i + 1][1] == "(":
            ent, i = entity(i)
            entities.append(ent)
        elif kind == "word" and i + 1 < len(tokens):
            _, i = value(i + 1)             # a top-level property (e.g. "paused 1")
        else:
            raise ConfigError(source, f"line {ln}", tok, "driver ( … ) blocks")
    return entities


@dataclass(frozen=True, slots=True)
class CfgAddress:
    port: int
    interface: str
    index: int


def parse_address(text: str, default_port: int, source: str, line: int) -> CfgAddress:
    """``"6665:position2d:0"``, ``"position2d:0"``, ``"localhost:6665:laser:1"``."""
    parts = text.split(":")
    where = f"line {line}: address"
    if len(parts) < 2 or not parts[-1].isdigit():
        raise ConfigError(source, where, text, "[port:]interface:index, e.g. 6665:position2d:0")
    interface, index = parts[-2], int(parts[-1])
    if interface not in INTERFACES or interface == "player":
        raise ConfigError(source, where, text, "an interface pshal serves: " + ", ".join(
            n for n in INTERFACES if n != "player"))
    port = default_port
    if len(parts) >= 3 and parts[-3].isdigit():
        port = int(parts[-3])
    if not 0 < port < 65536:
        raise ConfigError(source, where, text, "a port 1-65535")
    return CfgAddress(port, interface, index)


@dataclass(frozen=True)
class CfgLayout:
    """What a .cfg says: the devices to serve and the world file it names (or None)."""

    served: tuple[Served, ...]
    worldfile: Path | None


def read_cfg(path: str | Path, robots: Sequence[Robot] | None, default_port: int) -> CfgLayout:
    """Read ``path``; with ``robots`` (the world's), also build what to serve."""
    source = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(source, "", str(path), f"a readable Player .cfg ({exc.strerror})"
                          ) from None
    entities = parse_cfg(text, source)
    drivers = [e for e in entities if e.type == "driver"]
    worldfile: Path | None = None
    for d in drivers:
        if "worldfile" in d.props:
            worldfile = Path(path).parent / d.text("worldfile", source)
    if robots is None:
        return CfgLayout((), worldfile)
    by_name = {r.name: r for r in robots}
    served: dict[tuple[int, str, int], Served] = {}

    def add(s: Served, line: int) -> None:
        key = (s.port, s.interface, s.index)
        if key in served:
            raise ConfigError(source, f"line {line}: provides", f"{s.port}:{s.interface}:"
                              f"{s.index}", "each address once")
        served[key] = s

    later = []
    for d in drivers:
        name = d.text("name", source)
        if name == "rangertolaser":
            later.append(d)
            continue
        if name != "stage":
            raise ConfigError(source, f"line {d.line}: driver.name", name,
                              '"stage" or "rangertolaser" (the drivers pshal serve stands in '
                              "for)")
        model = d.props.get("model")
        for text_addr in d.texts("provides", source):
            a = parse_address(text_addr, default_port, source, d.line)
            if a.interface == "simulation":
                add(Served(a.port, "simulation", a.index, None, None, "stage"), d.line)
                continue
            if not isinstance(model, str):
                raise ConfigError(source, f"line {d.line}: driver.model", model,
                                  "the name of a robot in the world, quoted")
            robot = by_name.get(model)
            if robot is None:
                raise ConfigError(source, f"line {d.line}: driver.model", model,
                                  "a robot of the world: " + ", ".join(by_name))
            table = device_table(robot)
            if a.interface not in table:
                raise ConfigError(source, f"line {d.line}: provides", text_addr,
                                  f"an interface robot {model!r} has: " + ", ".join(table))
            add(Served(a.port, a.interface, a.index, robot, table[a.interface], "stage"),
                d.line)
    for d in later:
        required = [parse_address(t, default_port, source, d.line)
                    for t in d.texts("requires", source)]
        if len(required) != 1 or required[0].interface != "ranger":
            raise ConfigError(source, f"line {d.line}: requires", d.props.get("requires"),
                              'one ranger address, e.g. ["6665:ranger:0"]')
        r = required[0]
        source_dev = served.get((r.port, "ranger", r.index))
        if source_dev is None:
            raise ConfigError(source, f"line {d.line}: requires", f"{r.port}:ranger:{r.index}",
                              "a ranger a stage driver provides")
        for text_addr in d.texts("provides", source):
            a = parse_address(text_addr, default_port, source, d.line)
            if a.interface != "laser":
                raise ConfigError(source, f"line {d.line}: provides", text_addr,
                                  "a laser address")
            add(Served(a.port, "laser", a.index, source_dev.robot, source_dev.device,
                       "rangertolaser"), d.line)
    if not served:
        raise ConfigError(source, "", "no devices", 'driver ( name "stage" provides [...] '
                          'model "r0" ) blocks')
    return CfgLayout(tuple(served.values()), worldfile)
