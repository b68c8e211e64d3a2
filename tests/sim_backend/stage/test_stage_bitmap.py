"""Bitmap floorplans: dark pixels merged into rectangles as Stage merges them, scaled to size."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from pshal.hal.errors import ConfigError
from pshal.sim_backend.bitmap import bitmap_rectangles, load_bitmap, scale_rectangles


def test_one_black_row_is_one_wall_at_its_place_within_half_a_pixel(
        tmp_path: Path, save_bitmap: Callable[[Path, np.ndarray], Path]) -> None:
    dark = np.zeros((50, 100), dtype=bool)
    dark[10, 10:90] = True                      # row 10 from the top, columns 10..89
    mask = load_bitmap(save_bitmap(tmp_path / "row.png", dark))
    rects = bitmap_rectangles(mask)
    assert rects == [(10, 10, 80, 1)]
    # 100 × 50 px stretched to 10 × 5 m: 0.1 m a pixel, the image centred on (0, 0).
    (corners,) = scale_rectangles(rects, mask.shape, (10.0, 5.0))
    xs, ys = corners[:, 0], corners[:, 1]
    half_pixel = 0.05
    assert xs.min() == pytest.approx(-4.0, abs=half_pixel)
    assert xs.max() == pytest.approx(4.0, abs=half_pixel)
    # Row 10's centre is 10.5 px below the top edge (+2.5 m): y = 2.5 - 1.05 = 1.45 m.
    assert (ys.min() + ys.max()) / 2 == pytest.approx(1.45, abs=half_pixel)
    assert ys.max() - ys.min() == pytest.approx(0.1)


def test_rectangles_grow_along_the_row_then_down_to_the_shallowest_column() -> None:
    dark = np.zeros((4, 5), dtype=bool)
    dark[0, 0:3] = True
    dark[1:4, 0] = True      # column 0 goes 4 deep, columns 1–2 one
    dark[2, 3:5] = True
    dark[3, 3:5] = True
    assert bitmap_rectangles(dark) == [(0, 0, 3, 1), (0, 1, 1, 3), (3, 2, 2, 2)]


def test_the_bottom_row_counts() -> None:
    dark = np.zeros((3, 3), dtype=bool)
    dark[2, :] = True
    assert bitmap_rectangles(dark) == [(0, 2, 3, 1)]


@settings(max_examples=60, deadline=None)
@given(arrays(np.bool_, st.tuples(st.integers(1, 12), st.integers(1, 12))))
def test_every_dark_pixel_lies_in_exactly_one_rectangle(dark: np.ndarray) -> None:
    cover = np.zeros(dark.shape, dtype=np.int64)
    for col, row, w, h in bitmap_rectangles(dark):
        assert w > 0 and h > 0
        cover[row:row + h, col:col + w] += 1
    assert np.array_equal(cover, dark.astype(np.int64))


def test_light_grey_is_free_and_dark_grey_an_obstacle_as_in_stage(tmp_path: Path) -> None:
    from PIL import Image

    Image.fromarray(np.array([[127, 128, 0, 255]], dtype=np.uint8), mode="L").save(
        tmp_path / "g.png")
    assert load_bitmap(tmp_path / "g.png").tolist() == [[True, False, True, False]]


def test_colour_images_use_their_first_channel_as_stage_does(tmp_path: Path) -> None:
    from PIL import Image

    rgb = np.array([[[200, 0, 0], [0, 200, 200]]], dtype=np.uint8)
    Image.fromarray(rgb, mode="RGB").save(tmp_path / "c.png")
    assert load_bitmap(tmp_path / "c.png").tolist() == [[False, True]]


def test_a_file_that_is_no_image_names_the_world_and_key(tmp_path: Path) -> None:
    (tmp_path / "x.png").write_text("not an image")
    with pytest.raises(ConfigError, match=r"w.world:3:1: model 'cave' bitmap: .* an image "):
        load_bitmap(tmp_path / "x.png", source="w.world:3:1", key="model 'cave' bitmap")
    with pytest.raises(ConfigError, match="an existing image file"):
        load_bitmap(tmp_path / "missing.png", source="w.world:3:1")


def test_a_turned_floorplan_turns_its_rectangles() -> None:
    (corners,) = scale_rectangles([(0, 0, 1, 1)], (2, 2), (2.0, 2.0), centre=(1.0, 0.0),
                                  yaw=np.pi / 2)
    # The top-left pixel spans x -1..0, y 0..1; turned a quarter: x -1..0, y -1..0; moved +1 x.
    assert corners[:, 0].min() == pytest.approx(0.0)
    assert corners[:, 0].max() == pytest.approx(1.0)
    assert corners[:, 1].min() == pytest.approx(-1.0)
    assert corners[:, 1].max() == pytest.approx(0.0, abs=1e-12)
