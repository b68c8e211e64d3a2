"""The experiment's files: one directory per run, written so that a crash loses nothing.

Layout of ``pshal experiment --out DIR``::

    DIR/experiment.json                    what was asked for (conditions, runs, seed, options)
    DIR/<condition>/run_<k>/config.json    the run's full configuration (written first)
    DIR/<condition>/run_<k>/arrivals.jsonl one JSON line per arrival, flushed per line
    DIR/<condition>/run_<k>/qtables.npz    final Q-tables and tried-counts, (robots, 32, 3)
    DIR/<condition>/run_<k>/occupancy.npy  where the robots drove (ground-truth histogram)
    DIR/<condition>/run_<k>/summary.json   written last: the run is complete

Every whole-file write goes to a temporary file in the same directory and is moved into place
with :func:`os.replace`, so a reader sees the old file or the new one, never half of one.
``arrivals.jsonl`` is append-only; a torn last line (the process died mid-write) is skipped by
:func:`read_arrivals`.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

from pshal.hal.errors import PshalError

if TYPE_CHECKING:
    import numpy as np
    import numpy.typing as npt

#: The communication strategies, in the order the commands list them. (numpy is imported
#: where arrays are saved or loaded: the commands import this module to build their options.)
CONDITIONS = ("none", "ebe", "imitation")


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` via a temporary file and :func:`os.replace`."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def atomic_write_json(path: Path, value: Any) -> None:
    atomic_write_bytes(path, (json.dumps(value, indent=2, sort_keys=True) + "\n").encode())


def save_qtables(path: Path, q: npt.NDArray[np.float64], tried: npt.NDArray[np.int64]) -> None:
    """Q-tables (robots, 32, 3) and tried-counts, atomically (never a half-written file)."""
    import numpy as np

    buf = io.BytesIO()
    np.savez(buf, q=q, tried=tried)
    atomic_write_bytes(path, buf.getvalue())


def load_qtables(path: Path) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]:
    import numpy as np

    with np.load(path) as data:
        return np.array(data["q"]), np.array(data["tried"])


def save_array(path: Path, array: npt.NDArray[Any]) -> None:
    import numpy as np

    buf = io.BytesIO()
    np.save(buf, array)
    atomic_write_bytes(path, buf.getvalue())


def run_dir(out: Path, condition: str, run: int) -> Path:
    return out / condition / f"run_{run:02d}"


class ArrivalLog:
    """Append-only JSON lines, flushed after every line."""

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self._f: IO[str] = open(path, "w", encoding="utf-8")  # noqa: SIM115 (closed in close)

    def write(self, record: dict[str, Any]) -> None:
        self._f.write(json.dumps(record, separators=(",", ":")) + "\n")
        self._f.flush()

    def close(self) -> None:
        self._f.close()


def read_arrivals(path: Path) -> list[dict[str, Any]]:
    """Every complete line of an arrival log (a torn last line is skipped)."""
    out = []
    with open(path, encoding="utf-8") as f:
        for line in f:
            if not line.endswith("\n"):
                break
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError:
                break
    return out


@dataclass(frozen=True)
class RunFiles:
    """A run directory as read back by the report."""

    path: Path
    condition: str
    config: dict[str, Any]
    summary: dict[str, Any] | None

    @property
    def complete(self) -> bool:
        return self.summary is not None

    def arrivals(self) -> list[dict[str, Any]]:
        f = self.path / "arrivals.jsonl"
        return read_arrivals(f) if f.exists() else []

    def qtables(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]] | None:
        f = self.path / "qtables.npz"
        return load_qtables(f) if f.exists() else None

    def occupancy(self) -> npt.NDArray[np.float64] | None:
        import numpy as np

        f = self.path / "occupancy.npy"
        return np.load(f) if f.exists() else None


def find_runs(root: Path) -> Iterator[RunFiles]:
    """Every run directory under ``root`` (``root`` itself may be one), sorted by path."""
    candidates = [root] if (root / "config.json").exists() else sorted(
        p.parent for p in root.rglob("config.json"))
    for path in candidates:
        config = _read_json(path / "config.json")
        summary_file = path / "summary.json"
        summary = _read_json(summary_file) if summary_file.exists() else None
        yield RunFiles(path, str(config.get("condition", "none")), config, summary)


def _read_json(path: Path) -> dict[str, Any]:
    """A run's JSON file (written whole by :func:`atomic_write_json`), or a
    :class:`PshalError` naming it: a file of that name that is not ours is not a run."""
    try:
        value = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise PshalError(f"{path}: not a run's file of pshal experiment ({exc})") from None
    if not isinstance(value, dict):
        raise PshalError(f"{path}: not a run's file of pshal experiment (expected a JSON "
                         f"object, got {type(value).__name__})")
    return value
