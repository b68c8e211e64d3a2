"""Cheaper construction of the hal records the sensors return (blobs, fiducial items).

A frozen slotted dataclass's generated ``__init__`` sets every field through
``object.__setattr__``; filling the slots through their member descriptors builds the same
object in about half the time, which matters for the few dozen records a tick makes.
(``sim_backend.devices`` does the same for the world's samples.)
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, TypeVar

T = TypeVar("T")


def slot_builder(cls: type[T]) -> Callable[..., T]:
    """A positional constructor taking every field of ``cls`` (already of its type), or ``cls``
    itself when it is not a plain slotted dataclass without ``__post_init__``."""
    if not dataclasses.is_dataclass(cls) or hasattr(cls, "__post_init__"):
        return cls
    names = [f.name for f in dataclasses.fields(cls)]
    descriptors = [cls.__dict__.get(n) for n in names]
    if set(getattr(cls, "__slots__", ())) != set(names) or not all(
            type(d).__name__ == "member_descriptor" for d in descriptors):
        return cls
    scope: dict[str, Any] = {"new": object.__new__, "cls": cls}
    lines = [f"def build({', '.join(names)}):", "    obj = new(cls)"]
    for i, (name, d) in enumerate(zip(names, descriptors, strict=True)):
        scope[f"set_{i}"] = d.__set__  # type: ignore[union-attr]
        lines.append(f"    set_{i}(obj, {name})")
    lines.append("    return obj")
    exec("\n".join(lines), scope)  # how dataclasses itself generates __init__
    build: Callable[..., T] = scope["build"]
    return build
