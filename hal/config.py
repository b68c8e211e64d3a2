"""YAML loading with validation that names the file, the key path, the bad value and what was
expected — never a bare traceback for a user's mistake.

    node = load_yaml("world.yaml")
    size = node.vector("size", 2, positive=True)       # world.yaml: size: got ... expected ...
    for r in node.sequence("robots"):
        r.check_keys({"name", "pose", "color"})
        r.number("max_speed", default=0.5, min=0.0)
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import yaml

from pshal.hal.errors import ConfigError

_MISSING: Any = object()


def load_yaml(path: str | Path) -> ConfigNode:
    """Parse a YAML file into a :class:`ConfigNode` whose errors name ``path``."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(str(p), "", str(p), "an existing file") from None
    except OSError as exc:
        raise ConfigError(str(p), "", str(p), f"a readable file ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise ConfigError(str(p), "", "undecodable bytes", "a UTF-8 text file") from None
    return parse_yaml(text, str(p))


def parse_yaml(text: str, source: str) -> ConfigNode:
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "somewhere"
        problem = getattr(exc, "problem", None) or str(exc)
        raise ConfigError(source, "", f"YAML syntax error at {where}: {problem}",
                          "well-formed YAML") from None
    if data is None:
        data = {}
    return ConfigNode(data, source)


class ConfigNode:
    """A value inside a config file that knows where it came from."""

    def __init__(self, value: Any, source: str, path: tuple[str | int, ...] = ()) -> None:
        self.value = value
        self.source = source
        self.path = path

    # -- errors -----------------------------------------------------------------------------
    def error(self, value: Any, expected: str, key: str | int | None = None) -> ConfigError:
        path = self.path if key is None else (*self.path, key)
        return ConfigError(self.source, path, value, expected)

    def _mapping(self) -> Mapping[str, Any]:
        if not isinstance(self.value, Mapping):
            raise self.error(self.value, "a mapping of keys to values")
        return self.value

    # -- structure --------------------------------------------------------------------------
    def key_list(self) -> list[str]:
        return [str(k) for k in self._mapping()]

    def has(self, key: str) -> bool:
        return key in self._mapping()

    def check_keys(self, allowed: Iterable[str]) -> None:
        """Reject keys not in ``allowed``, suggesting the nearest valid one."""
        allowed = set(allowed)
        for key in self._mapping():
            if key not in allowed:
                close = difflib.get_close_matches(str(key), allowed, n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                raise self.error(key, "one of: " + ", ".join(sorted(allowed)) + hint, key)

    def child(self, key: str, default: Any = _MISSING) -> ConfigNode:
        mapping = self._mapping()
        if key not in mapping:
            if default is _MISSING:
                raise self.error("<missing>", "this key to be present", key)
            return ConfigNode(default, self.source, (*self.path, key))
        return ConfigNode(mapping[key], self.source, (*self.path, key))

    def sequence(self, key: str, default: Any = _MISSING) -> list[ConfigNode]:
        node = self.child(key, default)
        if not isinstance(node.value, list):
            raise node.error(node.value, "a list")
        return [ConfigNode(v, self.source, (*node.path, i)) for i, v in enumerate(node.value)]

    def get(self, key: str, default: Any = None) -> Any:
        return self._mapping().get(key, default)

    # -- scalars ----------------------------------------------------------------------------
    def number(
        self,
        key: str,
        default: Any = _MISSING,
        *,
        min: float | None = None,
        max: float | None = None,
        positive: bool = False,
    ) -> float:
        node = self.child(key, default)
        return node.as_float(min=min, max=max, positive=positive)

    def as_float(
        self, *, min: float | None = None, max: float | None = None, positive: bool = False
    ) -> float:
        v = self.value
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise self.error(v, "a finite number")
        bounds = []
        if positive:
            bounds.append("> 0")
        if min is not None:
            bounds.append(f">= {min}")
        if max is not None:
            bounds.append(f"<= {max}")
        if (positive and v <= 0) or (min is not None and v < min) or (max is not None and v > max):
            raise self.error(v, "a number " + " and ".join(bounds))
        return float(v)

    def integer(
        self, key: str, default: Any = _MISSING, *, min: int | None = None, max: int | None = None
    ) -> int:
        node = self.child(key, default)
        v = node.value
        if isinstance(v, bool) or not isinstance(v, int):
            raise node.error(v, "an integer")
        if (min is not None and v < min) or (max is not None and v > max):
            rng = f"between {min} and {max}" if min is not None and max is not None else (
                f">= {min}" if min is not None else f"<= {max}")
            raise node.error(v, f"an integer {rng}")
        return v

    def string(self, key: str, default: Any = _MISSING, *, choices: Iterable[str] | None = None
            ) -> str:
        node = self.child(key, default)
        v = node.value
        if not isinstance(v, str):
            raise node.error(v, "a string")
        if choices is not None:
            options = list(choices)
            if v not in options:
                raise node.error(v, "one of: " + ", ".join(options))
        return v

    def boolean(self, key: str, default: Any = _MISSING) -> bool:
        node = self.child(key, default)
        if not isinstance(node.value, bool):
            raise node.error(node.value, "true or false")
        return node.value

    def vector(self, key: str, n: int, default: Any = _MISSING, *, positive: bool = False,
               what: str | None = None) -> tuple[float, ...]:
        """A list of exactly ``n`` finite numbers, e.g. a pose ``[x, y, yaw_deg]``."""
        node = self.child(key, default)
        expected = what or f"a list of {n} numbers"
        v = node.value
        if not isinstance(v, list | tuple) or len(v) != n:
            raise node.error(v, expected)
        out = []
        for i, item in enumerate(v):
            finite = isinstance(item, int | float) and math.isfinite(item)
            if isinstance(item, bool) or not finite:
                raise node.error(v, expected + f" (item {i} is not a finite number)")
            if positive and item <= 0:
                raise node.error(v, expected + f" (item {i} must be > 0)")
            out.append(float(item))
        return tuple(out)
