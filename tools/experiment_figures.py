"""The figures of ``pshal report --plots``: Figure 3 (convergence) and where the robots drove.

What a figure shows is computed apart from the drawing, so that it can be tested without
pixels: :func:`experiment_stats.curve` (each condition's line and where it is cut),
:func:`paper_points` (the paper's Tables 1–3 as reference points), :data:`NAMES` (the legend)
and :func:`arena_of` (the arena's walls and beacons on the heat map).

A figure must not claim more than its data: a block counts in a run only when every robot of
the run made it (the fastest robots of a run go on until the slowest finishes, and alone they
would draw a run faster than it was); the line is solid where every run counts, dashed where
only some do (the legend says how many), and ends where fewer than
:data:`~tools.experiment_stats.MIN_RUNS` remain.

    written = plots(data, block=10, out=Path("figs"))   # the PNG paths
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pshal.tools import experiment_stats as st

#: The conditions in plain words, for legends and titles.
NAMES = {"none": "no communication",
         "ebe": "expressed behaviour evaluation (EBE)",
         "imitation": "imitation"}
COLORS = {"none": "tab:blue", "ebe": "tab:orange", "imitation": "tab:green"}
WALL_COLOR = "tab:gray"   # seen on the heat map's black and on the white around it
#: The files :func:`plots` writes (the heat map only if a run recorded where robots drove).
FILES = ("fig3_target_time.png", "fig3_traversal_time.png", "heatmap.png")
#: Figure 3's axes: (kind, y label, points every … indices).
KINDS = (("target", "target time (ticks)", 25), ("traversal", "traversal time (ticks)", 5))
Y_FLOOR = 50.0          # the log axis starts here: no block mean of the task is shorter


def name(condition: str) -> str:
    return NAMES.get(condition, condition)


def paper_points(condition: str, kind: str, block: int) -> tuple[list[float], list[float]]:
    """The paper's block means of ``condition`` (Tables 1–3, ``kind`` "traversal" or
    "target") as x, y: row 0 (the first block) at the first block's end, as our curve."""
    size = block if kind == "traversal" else 5 * block
    rows = sorted(st.PAPER.get(condition, {}).get(kind, {}).items())
    return [float(max(k, size)) for k, _ in rows], [mean for _, (mean, _sd) in rows]


def legend_label(condition: str, curve: st.Curve) -> str:
    """``"no communication (5 runs)"``, and where only some runs count, how many."""
    label = f"{name(condition)} ({curve.total_runs} run{'s' if curve.total_runs != 1 else ''}"
    partial = curve.runs[~curve.every_run]
    if partial.size:
        lo, hi = int(partial.min()), int(partial.max())
        few = f"{lo}" if lo == hi else f"{lo}–{hi}"
        label += f"; dashed: only {few} of {curve.total_runs}"
    return label + ")"


@dataclass(frozen=True)
class Beacon:
    name: str
    x: float
    y: float


@dataclass(frozen=True)
class Arena:
    """What the heat map outlines: the arena (centred on the origin), its extra walls and the
    beacons, in metres."""

    size: tuple[float, float]
    walls: tuple[tuple[tuple[float, float], ...], ...]
    beacons: tuple[Beacon, ...]


def arena_of(runs: Sequence[st.RunData]) -> Arena:
    """The arena the runs drove in: the world file a run names (the paper's arena if none),
    with the size and beacons the run itself wrote down where it did (config and summary)."""
    from pshal.hal.errors import PshalError
    from pshal.sim_backend.worldfile import load_world

    run = runs[0]
    world = run.config.get("world")
    size: tuple[float, float] = (8.0, 6.0)
    walls: tuple[tuple[tuple[float, float], ...], ...] = ()
    beacons: tuple[Beacon, ...] = ()
    try:
        spec = load_world(world or None)
    except (OSError, PshalError):
        spec = None          # the world file has moved: what the run wrote down (below)
    if spec is not None:
        size = (float(spec.arena_size[0]), float(spec.arena_size[1]))
        walls = spec.walls
        beacons = tuple(Beacon(b.name, b.x, b.y) for b in spec.beacons)
    options = run.config.get("controller_options") or {}
    recorded_size = run.summary.get("arena_size") or options.get("arena_size")
    if recorded_size:
        size = (float(recorded_size[0]), float(recorded_size[1]))
    if options.get("beacons"):
        beacons = tuple(Beacon(str(b.get("name", "")), float(b["x"]), float(b["y"]))
                        for b in options["beacons"])
    return Arena(size, walls, beacons)


CAPTION = ("Line: mean over runs of each run's block mean; band: 95 % confidence interval "
           "over runs. A block counts in a run only once all its robots made it: solid where "
           "every run counts, dashed where only some do, cut where fewer than {min_runs} "
           "remain. Circles: the paper's Tables 1–3.")


def plots(data: dict[str, list[st.RunData]], block: int, out: Path) -> list[Path]:
    """Write Figure 3 (both kinds) and the heat map to the folder ``out`` (which exists);
    return the paths written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    for kind, ylabel, step in KINDS:
        fig, ax = plt.subplots(figsize=(8, 5.2))
        for cond, runs in data.items():
            color = COLORS.get(cond)
            c = st.curve(runs, kind, block, step, st.requested_horizon(runs, kind))
            if c.x.size:
                _draw_curve(ax, c, color, legend_label(cond, c))
            px, py = paper_points(cond, kind, block)
            if px:
                ax.plot(px, py, linestyle="none", marker="o", markerfacecolor="none",
                        markeredgecolor=color, markersize=7, label=f"paper: {name(cond)}")
        ax.set_xlabel("arrivals of any robot (target times)" if kind == "target"
                      else "traversals per robot")
        ax.set_ylabel(ylabel + ", log scale")
        ax.set_yscale("log")
        ax.set_ylim(bottom=Y_FLOOR)
        size = block if kind == "traversal" else 5 * block
        ax.set_title(f"Figure 3: convergence of the {kind} time (blocks of {size})")
        ax.legend(fontsize="small")
        ax.grid(alpha=0.3)
        fig.text(0.01, 0.01, CAPTION.format(min_runs=st.MIN_RUNS), fontsize="x-small",
                 wrap=True, va="bottom")
        fig.tight_layout(rect=(0, 0.07, 1, 1))
        path = out / f"fig3_{kind}_time.png"
        fig.savefig(path, dpi=120)
        plt.close(fig)
        written.append(path)
    conds = [c for c, runs in data.items() if any(r.occupancy is not None for r in runs)]
    if conds:
        fig, axes = plt.subplots(1, len(conds), figsize=(5.5 * len(conds), 4.4), squeeze=False)
        for ax, cond in zip(axes[0], conds, strict=True):
            runs = [r for r in data[cond] if r.occupancy is not None]
            _draw_heatmap(fig, ax, runs, cond)
        path = out / "heatmap.png"
        fig.tight_layout()
        fig.savefig(path, dpi=120)
        plt.close(fig)
        written.append(path)
    return written


def _draw_curve(ax: Any, c: st.Curve, color: str | None, label: str) -> None:
    full = c.every_run
    n_full = int(full.sum())
    lower = np.maximum(c.mean - c.half, Y_FLOOR)
    upper = c.mean + c.half
    banded = np.isfinite(c.half)
    if n_full:
        ax.plot(c.x[:n_full], c.mean[:n_full], color=color, label=label)
        ax.fill_between(c.x[:n_full], lower[:n_full], upper[:n_full], color=color, alpha=0.2,
                        where=banded[:n_full], linewidth=0)
    if n_full < c.x.size:
        start = max(n_full - 1, 0)          # join the dashed part to the solid one
        ax.plot(c.x[start:], c.mean[start:], color=color, linestyle="--",
                label=None if n_full else label)
        ax.fill_between(c.x[start:], lower[start:], upper[start:], color=color, alpha=0.08,
                        where=banded[start:], linewidth=0)


def _draw_heatmap(fig: Any, ax: Any, runs: list[st.RunData], cond: str) -> None:
    from matplotlib.patches import Rectangle

    occ = sum(r.occupancy for r in runs if r.occupancy is not None)
    arena = arena_of(runs)
    hx, hy = arena.size[0] / 2, arena.size[1] / 2
    im = ax.imshow(np.log1p(np.asarray(occ)), origin="lower", cmap="magma",
                   extent=(-hx, hx, -hy, hy))
    ax.add_patch(Rectangle((-hx, -hy), 2 * hx, 2 * hy, fill=False, edgecolor=WALL_COLOR,
                           linewidth=2.5))
    for wall in arena.walls:
        xs, ys = zip(*wall, strict=True)
        ax.plot(xs, ys, color=WALL_COLOR, linewidth=2.5)
    for b in arena.beacons:
        ax.plot(b.x, b.y, marker="*", markersize=14, color="cyan", markeredgecolor="black")
        ax.annotate(b.name, (b.x, b.y), xytext=(0, 9), textcoords="offset points",
                    ha="center", color="cyan", fontsize="small")
    margin = 0.3
    ax.set_xlim(-hx - margin, hx + margin)
    ax.set_ylim(-hy - margin, hy + margin)
    ax.set_title(f"where robots drove: {name(cond)}\n({len(runs)} run"
                 f"{'s' if len(runs) != 1 else ''}; arena {2 * hx:g} × {2 * hy:g} m, "
                 "beacons ★)", fontsize="medium")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    fig.colorbar(im, ax=ax, label="log(1 + samples)")

