"""The 5-bit input state, from hal samples.

Bit ``i`` is the paper's input ``i + 1`` (least significant first)::

    TARGET  = 1    the current target beacon is identified by the fiducial sensor
    RANDOM  = 2    the random bit (on for U(1, 30) s, off for U(1, 30) s, per robot)
    RED     = 4    the closest visible robot shows its left side  (red,    0xFF0000)
    GREEN   = 8    ...                             its right side (green,  0x00FF00)
    YELLOW  = 16   ...                             its rear       (yellow, 0xFFFF00)

All three colour bits 0 means no robot is visible. "Closest" is decided by the tallest blob
(ACTS reports no range); when the tracker does give ranges (> 0), the nearest blob decides.
Only blobs of the closest robot count: those at least ``same_robot_ratio`` as tall as the
tallest (or within ``same_robot_range_m`` of the nearest range) and horizontally adjacent to it.
"""

from __future__ import annotations

import numpy as np

from pshal.hal.interfaces.blobfinder import Blob, BlobfinderData
from pshal.hal.interfaces.fiducial import FiducialData

TARGET, RANDOM, RED, GREEN, YELLOW = 1, 2, 4, 8, 16
BIT_NAMES = ("target", "random", "red", "green", "yellow")
ROBOT_BITS = RED | GREEN | YELLOW

RED_COLOR, GREEN_COLOR, YELLOW_COLOR = 0xFF0000, 0x00FF00, 0xFFFF00
_COLOR_BITS = {RED_COLOR: RED, GREEN_COLOR: GREEN, YELLOW_COLOR: YELLOW}


def describe(state: int) -> str:
    """``"target+yellow"`` for 17; ``"-"`` for 0."""
    names = [n for i, n in enumerate(BIT_NAMES) if state & (1 << i)]
    return "+".join(names) or "-"


def target_visible(fiducial: FiducialData | None, target_id: int) -> bool:
    """The fiducial sensor identifies the current target's id."""
    if fiducial is None:
        return False
    for item in fiducial.items:  # noqa: SIM110 -- a loop beats any(genexpr), every tick
        if item.id == target_id:
            return True
    return False


def robot_bits(blobs: BlobfinderData | None, min_area: int = 4,
               same_robot_ratio: float = 0.7, same_robot_range_m: float = 0.3) -> int:
    """RED | GREEN | YELLOW bits of the closest visible robot's markings (0: none visible)."""
    if blobs is None or not blobs.blobs:
        return 0
    # Plain loops (this runs every tick for every robot): one pass filters the markings and
    # finds the nearest by range (the *first* minimum, as min() does) while every one so far
    # has a range (> 0; NaN has none).
    color_bits = _COLOR_BITS
    marks = []
    ranged = True
    nearest: Blob | None = None
    near_range = 0.0
    for b in blobs.blobs:
        if b.color in color_bits and b.area >= min_area:
            marks.append(b)
            if ranged:
                r = b.range
                if not r > 0.0:
                    ranged = False
                elif nearest is None or r < near_range:
                    nearest, near_range = b, r
    if nearest is None:
        return 0 if not marks else _closest_by_height(marks, same_robot_ratio)
    if not ranged:
        return _closest_by_height(marks, same_robot_ratio)
    # Its blobs: within the range tolerance and adjacent (_adjacent written out: the gap
    # max(b.left - right, left - b.right, 0) is at most limit >= 1 iff both differences are).
    reach = near_range + same_robot_range_m
    left, right = nearest.left, nearest.right
    h = nearest.bottom - nearest.top + 1
    limit = h if h > 1 else 1
    bits = 0
    for b in marks:
        if b.range <= reach and b.left - right <= limit and left - b.right <= limit:
            bits |= color_bits[b.color]
    return bits


def _closest_by_height(marks: list[Blob], ratio: float) -> int:
    # No ranges (ACTS): the tallest blob (then the largest) is the nearest robot's, and its
    # blobs are those nearly as tall and adjacent. Each loop picks the *first* extreme.
    heights = [b.height for b in marks]
    best = 0
    for i in range(1, len(marks)):
        if (heights[i], marks[i].area) > (heights[best], marks[best].area):
            best = i
    nearest = marks[best]
    floor = ratio * heights[best]
    bits = 0
    for b, h in zip(marks, heights, strict=True):
        if h >= floor and _adjacent(b, nearest):
            bits |= _COLOR_BITS[b.color]
    return bits


def _adjacent(b: Blob, ref: Blob) -> bool:
    """Blobs of one robot touch or nearly touch horizontally (gap at most one blob height)."""
    gap = max(b.left - ref.right, ref.left - b.right, 0)
    h = ref.height
    return gap <= (h if h > 1 else 1)


class RandomBit:
    """On for U(on_min, on_max) s, then off for U(off_min, off_max) s (or an exponential
    off-period of mean ``off_mean_s``), and so on.

    Starts off, with its first off-period drawn like the others, so robots do not switch in
    step. All draws come from the robot's own generator."""

    def __init__(self, rng: np.random.Generator, on_s: tuple[float, float] = (1.0, 30.0),
                 off_s: tuple[float, float] = (1.0, 30.0), start_s: float = 0.0,
                 off_mean_s: float | None = None) -> None:
        """``off_mean_s``: off-periods exponential with this mean ("at random intervals")
        instead of uniform in ``off_s``."""
        self._rng = rng
        self._on = on_s
        self._off = off_s
        self._off_mean = off_mean_s
        self.value = False
        self._switch_at = start_s + self._draw_off()

    def _draw(self, bounds: tuple[float, float]) -> float:
        return float(self._rng.uniform(bounds[0], bounds[1]))

    def _draw_off(self) -> float:
        if self._off_mean is None:
            return self._draw(self._off)
        return float(self._rng.exponential(self._off_mean))

    def update(self, now: float) -> bool:
        """The bit at time ``now`` (s); call with non-decreasing times."""
        while now >= self._switch_at:
            self.value = not self.value
            self._switch_at += self._draw(self._on) if self.value else self._draw_off()
        return self.value


def encode(target: bool, random: bool, markings: int) -> int:
    """The state index from its parts; ``markings`` is an OR of RED, GREEN, YELLOW."""
    return (TARGET if target else 0) | (RANDOM if random else 0) | (markings & ROBOT_BITS)
