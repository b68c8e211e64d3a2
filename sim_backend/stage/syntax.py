"""Stage 4.x world-file syntax: tokens, entities, ``include`` and ``define``.

The format (Stage's ``worldfile.cc``, restated in ``shared/STAGE.md`` §2.1) is a sequence of
tokens: ``#`` comments to the end of the line, double-quoted strings, numbers, words (a word
may carry indices, ``point[3]``, Stage 2's ``block[0].point[3]``), ``[ … ]`` tuples and
``( … )`` bodies. At the top level::

    include "pioneer.inc"              # the file's text, read in place
    define autorob pioneer2dx ( … )    # a new type: pioneer2dx's defaults, then these
    resolution 0.02                    # a world property: name and value (or [tuple])
    autorob ( name "r0" pose [1 2 0 45] sicklaser ( samples 32 ) )

An entity's body holds properties and child entities. A ``define``'s body is its type's
defaults: an instance has its type's chain of properties from the built-in type outwards,
then its own (the nearest wins), and the chain's children followed by its own.

Includes resolve against the including file's folder, then each folder of
``PSHAL_STAGE_PATH`` (``:``-separated, as Stage's ``STAGEPATH``), then pshal's built-in
standard include files (:mod:`.builtins`). A malformed file raises :class:`StageSyntaxError`
naming the file, line and column.

    world = parse_file("cave.world")
    for e in world.entities:
        print(e.kind, e.base, e.value("pose"), [c.base for c in e.children])
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from pshal.hal.errors import PshalError
from pshal.sim_backend.stage.builtins import BUILTIN_INCLUDES

#: Stage's built-in model types (``typetable.cc``) and the entities inside them.
BASE_TYPES = frozenset({
    "model", "actuator", "blinkenlight", "blobfinder", "bumper", "camera", "fiducial",
    "gripper", "lightindicator", "position", "ranger", "sensor", "block", "window", "gui",
    "laser", "wifi",
})
"""(``laser`` is Stage 2/3's; ``wifi`` Stage's unbuilt radio model, which example worlds use.)"""

#: How many levels of include and define a file may nest (a cycle stops here).
MAX_DEPTH = 32

Scalar = str | float


class StageSyntaxError(PshalError):
    """A world file that is not Stage's syntax: ``FILE:LINE:COL: what``."""

    def __init__(self, where: Where, message: str) -> None:
        self.where = where
        super().__init__(f"{where}: {message}")


@dataclass(frozen=True, slots=True)
class Where:
    """A place in a world file (line and column from 1)."""

    file: str
    line: int
    col: int

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.col}"


@dataclass(frozen=True, slots=True)
class Token:
    kind: str          # "word", "string", "number", "[", "]", "(", ")"
    text: str
    where: Where

    @property
    def scalar(self) -> Scalar:
        if self.kind == "number":
            return float(self.text)
        if self.kind == "string":
            return self.text[1:-1]
        return self.text


@dataclass(frozen=True, slots=True)
class Property:
    """``name value`` or ``name [ values ]``: ``values`` holds the scalar or the tuple's items
    (``tuple`` tells which was written)."""

    name: str
    values: tuple[Scalar, ...]
    tuple: bool
    where: Where


@dataclass
class Entity:
    """One model as the file writes it. ``kind`` is the type written (``autorob``), ``base``
    the built-in type it resolves to (``position``), ``props`` its properties after the
    define chain (nearest wins), ``children`` the chain's children then its own."""

    kind: str
    where: Where
    base: str = ""
    props: dict[str, Property] = field(default_factory=dict)
    children: list[Entity] = field(default_factory=list)
    chain: tuple[str, ...] = ()
    """The define names from the instance's type to the built-in type (``autorob``,
    ``pioneer2dx``, … ``position``)."""

    def has(self, name: str) -> bool:
        return name in self.props

    def value(self, name: str) -> tuple[Scalar, ...] | None:
        p = self.props.get(name)
        return None if p is None else p.values

    def where_of(self, name: str) -> Where:
        p = self.props.get(name)
        return self.where if p is None else p.where

    def walk(self) -> Iterator[Entity]:
        yield self
        for c in self.children:
            yield from c.walk()


@dataclass
class Define:
    name: str
    parent: str
    props: dict[str, Property]
    children: list[Entity]
    where: Where


@dataclass
class WorldFile:
    """A parsed world: top-level properties, entities in file order (types resolved), and
    every file read (the world file first, then its includes; built-ins as ``<builtin …>``)."""

    path: str
    props: dict[str, Property]
    entities: list[Entity]
    files: list[str]
    defines: dict[str, Define]

    def value(self, name: str) -> tuple[Scalar, ...] | None:
        p = self.props.get(name)
        return None if p is None else p.values


# -- tokens ---------------------------------------------------------------------------------

_TOKEN = re.compile(r"""
    (?P<space>[ \t\r\f\v]+)
  | (?P<newline>\n)
  | (?P<comment>\#[^\n]*)
  | (?P<string>"[^"\n]*")
  | (?P<number>[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?(?![A-Za-z_]))
  | (?P<word>[A-Za-z_][A-Za-z0-9_.:\-]*(?:\[\d+\][A-Za-z0-9_.:\-]*)*)
  | (?P<punct>[\[\]()])
""", re.VERBOSE)


def tokenize(text: str, file: str) -> list[Token]:
    """The tokens of ``text`` (comments and white space dropped)."""
    out: list[Token] = []
    line, line_start, pos = 1, 0, 0
    n = len(text)
    while pos < n:
        m = _TOKEN.match(text, pos)
        where = Where(file, line, pos - line_start + 1)
        if m is None:
            ch = text[pos]
            if ch == '"':
                raise StageSyntaxError(where, "a string that does not end on its line")
            raise StageSyntaxError(where, f"unexpected character {ch!r}")
        kind = m.lastgroup
        assert kind is not None
        if kind == "newline":
            line += 1
            line_start = m.end()
        elif kind == "punct":
            out.append(Token(m.group(), m.group(), where))
        elif kind not in ("space", "comment"):
            out.append(Token(kind, m.group(), where))
        pos = m.end()
    return out


# -- parsing --------------------------------------------------------------------------------

class _Parser:
    def __init__(self, search: list[Path]) -> None:
        self.search = search
        self.files: list[str] = []
        self.props: dict[str, Property] = {}
        self.raw: list[Entity] = []
        self.defines: dict[str, Define] = {}

    def parse_file(self, path: Path, depth: int = 0, label: str | None = None,
                   text: str | None = None) -> None:
        name = label or str(path)
        if text is None:
            try:
                text = path.read_text(encoding="utf-8")
            except UnicodeDecodeError:
                text = path.read_text(encoding="latin-1")
        self.files.append(name)
        tokens = tokenize(text, name)
        i = 0
        while i < len(tokens):
            t = tokens[i]
            if t.kind != "word":
                raise StageSyntaxError(t.where, f"expected a property, an entity, include or "
                                       f"define; got {t.text!r}")
            if t.text == "include":
                s = self._expect(tokens, i + 1, "string", t, "a quoted file name after include")
                self._include(s, path.parent, depth)
                i += 2
            elif t.text == "define":
                name_t = self._expect(tokens, i + 1, "word", t, "a type name after define")
                parent_t = self._expect(tokens, i + 2, "word", name_t,
                                        "the parent type after the define's name")
                self._expect(tokens, i + 3, "(", parent_t, "'(' opening the define's body")
                props, children, i = self._body(tokens, i + 4)
                if name_t.text in BASE_TYPES:
                    raise StageSyntaxError(name_t.where, f"define {name_t.text}: a built-in "
                                           "type cannot be redefined")
                self.defines[name_t.text] = Define(name_t.text, parent_t.text, props,
                                                   children, name_t.where)
            elif i + 1 < len(tokens) and tokens[i + 1].kind == "(":
                props, children, i = self._body(tokens, i + 2)
                self.raw.append(Entity(t.text, t.where, props=props, children=children))
            else:
                prop, i = self._property(tokens, i)
                self.props[prop.name] = prop

    def _include(self, s: Token, folder: Path, depth: int) -> None:
        if depth >= MAX_DEPTH:
            raise StageSyntaxError(s.where, f"includes nested deeper than {MAX_DEPTH} "
                                   "(an include cycle?)")
        wanted = str(s.scalar)
        for base in [folder, *self.search]:
            candidate = base / wanted
            if candidate.is_file():
                self.parse_file(candidate, depth + 1)
                return
        builtin = BUILTIN_INCLUDES.get(Path(wanted).name)
        if builtin is not None:
            self.parse_file(folder / wanted, depth + 1, label=f"<builtin {Path(wanted).name}>",
                            text=builtin)
            return
        looked = ", ".join(str(b) for b in [folder, *self.search])
        raise StageSyntaxError(s.where, f"include {wanted!r}: no such file in {looked} (nor "
                               "among the built-in " + ", ".join(sorted(BUILTIN_INCLUDES))
                               + "; add its folder to PSHAL_STAGE_PATH)")

    @staticmethod
    def _expect(tokens: list[Token], i: int, kind: str, after: Token, what: str) -> Token:
        if i >= len(tokens):
            raise StageSyntaxError(after.where, f"expected {what}; the file ends")
        t = tokens[i]
        if t.kind != kind:
            raise StageSyntaxError(t.where, f"expected {what}; got {t.text!r}")
        return t

    def _body(self, tokens: list[Token], i: int
              ) -> tuple[dict[str, Property], list[Entity], int]:
        """Properties and children up to the matching ')'; returns the index after it."""
        open_at = tokens[i - 1]
        props: dict[str, Property] = {}
        children: list[Entity] = []
        while True:
            if i >= len(tokens):
                raise StageSyntaxError(open_at.where, "this '(' is never closed")
            t = tokens[i]
            if t.kind == ")":
                return props, children, i + 1
            if t.kind != "word":
                raise StageSyntaxError(t.where, f"expected a property or an entity; got "
                                       f"{t.text!r}")
            if t.text in ("include", "define"):
                raise StageSyntaxError(t.where, f"{t.text} only at the top level of a file")
            if i + 1 < len(tokens) and tokens[i + 1].kind == "(":
                sub_props, sub_children, i = self._body(tokens, i + 2)
                children.append(Entity(t.text, t.where, props=sub_props, children=sub_children))
            else:
                prop, i = self._property(tokens, i)
                props[prop.name] = prop

    @staticmethod
    def _property(tokens: list[Token], i: int) -> tuple[Property, int]:
        name = tokens[i]
        if i + 1 >= len(tokens):
            raise StageSyntaxError(name.where, f"property {name.text!r} has no value; the "
                                   "file ends")
        v = tokens[i + 1]
        if v.kind == "[":
            items: list[Scalar] = []
            j = i + 2
            while True:
                if j >= len(tokens):
                    raise StageSyntaxError(v.where, "this '[' is never closed")
                t = tokens[j]
                if t.kind == "]":
                    return Property(name.text, tuple(items), True, name.where), j + 1
                if t.kind not in ("number", "string", "word"):
                    raise StageSyntaxError(t.where, f"expected a number or a string in the "
                                           f"tuple of {name.text!r}; got {t.text!r}")
                items.append(t.scalar)
                j += 1
        if v.kind in ("number", "string") or (
                v.kind == "word" and not (i + 2 < len(tokens) and tokens[i + 2].kind == "(")):
            return Property(name.text, (v.scalar,), False, name.where), i + 2
        raise StageSyntaxError(v.where, f"expected the value of property {name.text!r}; got "
                               f"{v.text!r}")

    # -- types ------------------------------------------------------------------------------
    def resolve(self, e: Entity, depth: int = 0) -> Entity:
        """``e`` with its type's chain applied, children resolved."""
        chain: list[str] = []
        props: dict[str, Property] = {}
        inherited: list[Entity] = []
        kind = e.kind
        layers: list[Define] = []
        while kind not in BASE_TYPES:
            d = self.defines.get(kind)
            if d is None:
                raise StageSyntaxError(e.where, f"unknown model type {kind!r} (not one of "
                                       "Stage's types nor defined before: a missing include?)")
            if len(layers) >= MAX_DEPTH or kind in chain:
                raise StageSyntaxError(d.where, f"define {kind}: its parents form a cycle")
            chain.append(kind)
            layers.append(d)
            kind = d.parent
        chain.append(kind)
        for d in reversed(layers):     # the built-in type's nearest define first
            props.update(d.props)
            inherited.extend(_copy_tree(c) for c in d.children)
        props.update(e.props)
        if depth > MAX_DEPTH:
            raise StageSyntaxError(e.where, f"models nested deeper than {MAX_DEPTH}")
        children = [self.resolve(c, depth + 1) for c in [*inherited, *e.children]]
        return Entity(e.kind, e.where, kind, props, children, tuple(chain))


def _copy_tree(e: Entity) -> Entity:
    return Entity(e.kind, e.where, e.base, dict(e.props), [_copy_tree(c) for c in e.children],
                  e.chain)


def stage_path() -> list[Path]:
    """The folders of ``PSHAL_STAGE_PATH`` (``:``-separated), in order."""
    raw = os.environ.get("PSHAL_STAGE_PATH", "")
    return [Path(p) for p in raw.split(os.pathsep) if p]


def parse_text(text: str, path: str | Path = "<text>") -> WorldFile:
    """Parse world-file ``text`` as if it were the file ``path`` (includes resolve from its
    folder)."""
    p = Path(path)
    parser = _Parser(stage_path())
    parser.parse_file(p, text=text, label=str(path))
    entities = [parser.resolve(e) for e in parser.raw]
    return WorldFile(str(path), parser.props, entities, parser.files, parser.defines)


def parse_file(path: str | Path) -> WorldFile:
    """Parse the world file at ``path`` (a missing or unreadable file: a
    :class:`~hal.errors.ConfigError`)."""
    from pshal.hal.errors import ConfigError

    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(str(p), "", str(p), "an existing world file") from None
    except UnicodeDecodeError:
        text = p.read_text(encoding="latin-1")
    except OSError as exc:
        raise ConfigError(str(p), "", str(p), f"a readable file ({exc.strerror})") from None
    return parse_text(text, p)
