"""Bitmap floorplans: an image's dark pixels as obstacle rectangles, merged as Stage merges
them.

Any image Pillow reads (PNG, JPEG, BMP, GIF, TIFF, PNM…). A pixel is an obstacle when its
first channel (the grey level, or red) is at most 127, as in Stage's
``rotrects_from_image_file``. Rectangles are grown the way Stage grows them: scanning rows
top to bottom and each row left to right, a dark pixel starts a rectangle; it widens along the
row while pixels stay dark, and is as tall as the shallowest column of dark pixels below its
run; its pixels are then cleared, so every dark pixel lies in exactly one rectangle. Two
differences from Stage, both fixes: the bottom row of the image counts (Stage's downward scan
stops one row short, so dark pixels on the last row make zero-height rectangles), and the
image as a whole — not the bounding box of its dark pixels — is scaled to the model's size,
so a wall drawn at a place in the image is at that place in the world (the same for every
floorplan with a border, as Stage's are).

    rects = bitmap_rectangles(load_bitmap("cave.png"))       # pixel rectangles
    boxes = scale_rectangles(rects, image_shape, size=(16, 16), centre=(0, 0))
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt

from pshal.hal.errors import ConfigError

#: A pixel whose first channel is above this is free space (Stage's threshold).
THRESHOLD = 127

#: A pixel rectangle: column, row of its top-left pixel, width and height in pixels.
PixelRect = tuple[int, int, int, int]


def load_bitmap(path: str | Path, *, source: str = "", key: str = "bitmap"
                ) -> npt.NDArray[np.bool_]:
    """The obstacle mask of the image at ``path``: (rows, columns), row 0 at the top, True
    where dark. A file Pillow cannot read: a :class:`~hal.errors.ConfigError` naming
    ``source`` (the world file) and ``key``."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as img:
            img.load()
            # Stage reads each pixel's first byte: the grey level, or red.
            gray = img if img.mode == "L" else img.convert("RGB")
            arr = np.asarray(gray)
    except FileNotFoundError:
        raise ConfigError(source or str(path), key, str(path), "an existing image file") \
            from None
    except (UnidentifiedImageError, OSError) as exc:
        raise ConfigError(source or str(path), key, str(path),
                          f"an image Pillow reads ({exc})") from None
    if arr.ndim == 3:
        arr = arr[..., 0]
    return np.asarray(arr <= THRESHOLD)


def bitmap_rectangles(dark: npt.NDArray[np.bool_]) -> list[PixelRect]:
    """Stage's merge of the dark pixels of ``dark`` (rows, columns) into rectangles
    (column, row, width, height), in the order Stage finds them."""
    mask = np.array(dark, dtype=bool)
    rows, cols = mask.shape
    # depth[r, c]: dark pixels from (r, c) downwards, (r, c) included, in the original mask.
    # Clearing a rectangle never changes the depth of a pixel still dark in a row not yet
    # scanned (a cleared pixel lies in a scanned row's rectangle, below only its own column
    # rows of that rectangle), so one pass suffices.
    depth = np.zeros((rows + 1, cols), dtype=np.int64)
    for r in range(rows - 1, -1, -1):
        depth[r] = np.where(mask[r], depth[r + 1] + 1, 0)
    out: list[PixelRect] = []
    for r in range(rows):
        row = mask[r]
        if not row.any():
            continue
        edges = np.flatnonzero(np.diff(np.concatenate(([0], row.view(np.int8), [0]))))
        for start, end in zip(edges[0::2].tolist(), edges[1::2].tolist(), strict=True):
            height = int(depth[r, start:end].min())
            mask[r:r + height, start:end] = False
            out.append((start, r, end - start, height))
    return out


def scale_rectangles(rects: list[PixelRect], shape: tuple[int, int], size: tuple[float, float],
                     centre: tuple[float, float] = (0.0, 0.0), yaw: float = 0.0
                     ) -> list[npt.NDArray[np.float64]]:
    """Each pixel rectangle as the (4, 2) corners (m, counter-clockwise) of its place in the
    world: the image (``shape`` rows, columns) stretched to ``size`` (x, y in m), its centre
    at ``centre`` and turned by ``yaw`` (rad); image rows run from the top (+y) down."""
    rows, cols = shape
    sx, sy = size[0] / cols, size[1] / rows
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.array([[c, s], [-s, c]])
    out = []
    for col, row, w, h in rects:
        x0 = (col - cols / 2.0) * sx
        x1 = (col + w - cols / 2.0) * sx
        y1 = (rows / 2.0 - row) * sy
        y0 = (rows / 2.0 - row - h) * sy
        local = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
        out.append(local @ rot + centre)
    return out
