"""Stage world files written by the tests (never Stage's own), and bitmaps drawn for them."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

WorldWriter = Callable[..., Path]


@pytest.fixture
def write_world(tmp_path: Path) -> WorldWriter:
    """``write_world(text, name="t.world")`` writes a world file into a fresh folder."""

    def write(text: str, name: str = "t.world") -> Path:
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
        return path

    return write


def _save_bitmap(path: Path, dark: np.ndarray) -> Path:
    from PIL import Image

    Image.fromarray(np.where(dark, 0, 255).astype(np.uint8), mode="L").save(path)
    return path


def _room_mask(rows: int, cols: int) -> np.ndarray:
    m = np.zeros((rows, cols), dtype=bool)
    m[0, :] = m[-1, :] = m[:, 0] = m[:, -1] = True
    return m


@pytest.fixture
def save_bitmap() -> Callable[[Path, np.ndarray], Path]:
    """``save_bitmap(path, dark)``: a greyscale PNG, black where ``dark`` (rows from the
    top), white elsewhere."""
    return _save_bitmap


@pytest.fixture
def room_mask() -> Callable[[int, int], np.ndarray]:
    """``room_mask(rows, cols)``: a one-pixel frame, the outline of a room."""
    return _room_mask
