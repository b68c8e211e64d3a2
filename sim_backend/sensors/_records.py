"""Cheaper construction of the hal records the sensors return (blobs, fiducial items).

A frozen slotted dataclass's generated ``__init__`` sets every field through
``object.__setattr__``; filling the slots through their member descriptors builds the same
object in about half the time, which matters for the few dozen records a tick makes.
(``sim_backend.devices`` uses it for the world's samples too.)
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, TypeVar

T = TypeVar("T")


def slot_builder(cls: type[T], *, skip_post_init: bool = False) -> Callable[..., T]:
    """A positional constructor for a frozen, slotted hal dataclass that fills the slots
    through their member descriptors instead of the generated ``__init__``'s
    ``object.__setattr__`` calls: the same object for about half the cost. Every field must
    be passed, already of its declared type. Returns ``cls`` itself (the ordinary
    constructor) for a class that is not a plain slotted dataclass, or that has a
    ``__post_init__`` unless ``skip_post_init`` says its checks are known to hold."""
    if not dataclasses.is_dataclass(cls):
        return cls
    names = [f.name for f in dataclasses.fields(cls)]
    descriptors = [cls.__dict__.get(n) for n in names]
    if (set(getattr(cls, "__slots__", ())) != set(names)
            or not all(type(d).__name__ == "member_descriptor" for d in descriptors)
            or (hasattr(cls, "__post_init__") and not skip_post_init)):
        return cls
    scope: dict[str, Any] = {"new": object.__new__, "cls": cls}
    lines = [f"def build({', '.join(names)}):", "    obj = new(cls)"]
    for i, (name, d) in enumerate(zip(names, descriptors, strict=True)):
        scope[f"set_{i}"] = d.__set__  # type: ignore[union-attr]
        lines.append(f"    set_{i}(obj, {name})")
    lines.append("    return obj")
    exec("\n".join(lines), scope)  # the same technique dataclasses uses for __init__
    build: Callable[..., T] = scope["build"]
    build.__doc__ = f"Build a {cls.__name__} from every field, positionally."
    return build
