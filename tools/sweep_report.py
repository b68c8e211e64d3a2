"""Which of the paper's claims hold where: the claims of ``pshal report`` judged at every
point of a sweep, as a table (``claims.csv``), a summary per point, and heat maps.

Each point is judged on its own runs, as ``pshal report`` would judge an experiment of those
runs (:func:`tools.experiment_report.analyse`, Holm-corrected across the point's claims).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table

from pshal.tools import sweep

HEATMAP_FILES = ("sweep_claims.png", "sweep_ratio.png")


def point_result(out: Path, point: sweep.Point, block: int) -> dict[str, Any] | None:
    """``pshal report``'s analysis of one point's finished runs (None: none finished)."""
    from pshal.tools import experiment_report as report
    from pshal.tools import experiment_stats as st
    from pshal.tools.experiment_store import CONDITIONS

    by_condition: dict[str, list[st.RunData]] = {}
    for run in sweep.runs_of(out, point):
        by_condition.setdefault(run.condition, []).append(st.load_run(run))
    if not by_condition:
        return None
    data = {c: by_condition[c] for c in CONDITIONS if c in by_condition}
    return report.analyse(data, block)


def claim_rows(point: sweep.Point, keys: Sequence[str], result: Mapping[str, Any]
               ) -> list[dict[str, Any]]:
    rows = []
    for c in result["claims"]:
        row: dict[str, Any] = {"point": point.id}
        row.update({k: point.values.get(k, "") for k in keys})
        row.update({"claim": c["claim"], "mean_a": c["mean_a"], "mean_b": c["mean_b"],
                    "p": c["test"]["p"], "p_holm": c.get("p_holm"), "level": c["level"],
                    "reproduced": _verdict(c["reproduced"]),
                    "reproduced_holm": _verdict(c.get("reproduced_holm"))})
        rows.append(row)
    return rows


def _verdict(value: bool | None) -> str:
    return {True: "yes", False: "no", None: "not judged"}[value]


def point_summary(point: sweep.Point, result: Mapping[str, Any]) -> dict[str, Any]:
    """How many claims hold at the point (after Holm), the no-communication ratio and how
    many runs stalled."""
    claims = result["claims"]
    judged = [c for c in claims if c.get("reproduced_holm") is not None]
    ratio = next((c["ratio_final_initial"] for c in claims
                  if c["claim"].startswith("none: traversal time at")), None)
    stalled = sum(c["stalled"] for c in result["conditions"].values())
    runs = sum(c["runs"] for c in result["conditions"].values())
    return {"point": point.id, "label": point.label(),
            "holds": sum(bool(c["reproduced_holm"]) for c in judged),
            "judged": len(judged), "claims": len(claims), "ratio_none": ratio,
            "stalled": stalled, "runs": runs}


def render(summaries: Sequence[Mapping[str, Any]], console: Console) -> None:
    t = Table(title="Sweep: the paper's claims that hold at each point (Holm-corrected; "
                    "ratio: no communication, final / initial traversal time, paper 0.47)")
    for col in ("point", "values", "claims holding", "ratio none", "stalled runs"):
        t.add_column(col, overflow="fold")
    for s in sorted(summaries, key=lambda s: (-s["holds"], s["point"])):
        ratio = "–" if s["ratio_none"] is None else f"{s['ratio_none']:.2f}"
        t.add_row(s["point"], s["label"], f"{s['holds']} of {s['judged']} judged "
                  f"({s['claims']} tested)", ratio, f"{s['stalled']} of {s['runs']}")
    console.print(t)


def heatmaps(summaries: Sequence[Mapping[str, Any]], points: Sequence[sweep.Point],
             keys: Sequence[str], folder: Path) -> list[Path]:
    """Claims holding and the none ratio over the first two swept parameters (averaged over
    any others); one row of cells when only one parameter is swept."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    if not keys:
        return []
    by_id = {s["point"]: s for s in summaries}
    xk = keys[0]
    yk = keys[1] if len(keys) > 1 else None
    xs = _distinct(p.values[xk] for p in points)
    ys = _distinct(p.values[yk] for p in points) if yk else [""]
    written = []
    for name, field, title in (("sweep_claims.png", "holds", "claims holding (Holm)"),
                               ("sweep_ratio.png", "ratio_none",
                                "none: final / initial traversal time")):
        grid = np.full((len(ys), len(xs)), np.nan)
        for iy, y in enumerate(ys):
            for ix, x in enumerate(xs):
                cell = [by_id[p.id][field] for p in points if p.id in by_id
                        and p.values[xk] == x and (yk is None or p.values[yk] == y)
                        and by_id[p.id][field] is not None]
                if cell:
                    grid[iy, ix] = float(np.mean(cell))
        fig, ax = plt.subplots(figsize=(max(4.5, 1.6 + 1.2 * len(xs)),
                                        1.6 + 0.8 * len(ys)))
        image = ax.imshow(grid, cmap="viridis", origin="lower", aspect="auto")
        for iy in range(len(ys)):
            for ix in range(len(xs)):
                if math.isfinite(grid[iy, ix]):
                    ax.text(ix, iy, f"{grid[iy, ix]:.2g}", ha="center", va="center",
                            color="white")
        ax.set_xticks(range(len(xs)), [str(x) for x in xs])
        ax.set_xlabel(xk)
        ax.set_yticks(range(len(ys)), [str(y) for y in ys])
        ax.set_ylabel(yk or "")
        others = [k for k in keys[2:] if len(_distinct(p.values[k] for p in points)) > 1]
        ax.set_title(title + ("\n(mean over " + ", ".join(others) + ")" if others else ""),
                     fontsize="medium")
        fig.colorbar(image, ax=ax)
        fig.tight_layout()
        path = folder / name
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written


def _distinct(values: Any) -> list[Any]:
    out: list[Any] = []
    for v in values:
        if v not in out:
            out.append(v)
    return out
