"""Colours as Stage reads them: X11 names (``rgb.txt``), ``color_rgba`` and ``"random"``.

Stage looks a ``color`` name up in X11's ``rgb.txt`` and, if it is not there, uses black.
pshal carries the X.Org table (``x11_colors.json``, made from X.Org's ``rgb.txt``; X11's
names, so ``green`` is 0x00FF00, not CSS's 0x008000) and looks names up exactly, then
ignoring case and spaces (``dark blue``, ``DarkBlue``, ``darkblue``); an unknown name is
black, as in Stage, and the caller warns.

    x11_color("gray30")    # 0x4D4D4D
"""

from __future__ import annotations

import json
from functools import cache
from importlib import resources

import numpy as np


@cache
def _table() -> tuple[dict[str, int], dict[str, int]]:
    text = (resources.files("pshal.sim_backend.stage") / "x11_colors.json").read_text("utf-8")
    exact: dict[str, int] = json.loads(text)
    loose = {k.lower().replace(" ", ""): v for k, v in exact.items()}
    return exact, loose


def x11_color(name: str) -> int | None:
    """0xRRGGBB of an X11 colour name, or None if X11 has no such name."""
    exact, loose = _table()
    found = exact.get(name)
    if found is None:
        found = loose.get(name.lower().replace(" ", ""))
    return found


def rgba_color(r: float, g: float, b: float) -> int:
    """0xRRGGBB of Stage's ``color_rgba`` components (0–1 each, clipped; alpha is not a
    colour)."""
    parts = [round(255 * min(1.0, max(0.0, c))) for c in (r, g, b)]
    return (parts[0] << 16) | (parts[1] << 8) | parts[2]


def random_color(rng: np.random.Generator) -> int:
    """Stage's ``color "random"``: any colour, here drawn from the world's seeded stream (never
    black: black is "unmarked" to the blobfinder)."""
    return int(rng.integers(1, 0x1000000))
