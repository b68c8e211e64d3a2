"""The experiment's files: atomic whole-file writes, append-only arrival logs."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pshal.tools.experiment_store import (
    ArrivalLog,
    atomic_write_json,
    load_qtables,
    read_arrivals,
    save_qtables,
)


def test_atomic_write_replaces_the_file_and_leaves_no_temporaries(tmp_path: Path) -> None:
    target = tmp_path / "summary.json"
    atomic_write_json(target, {"a": 1})
    atomic_write_json(target, {"a": 2})
    assert target.read_text().strip().endswith("}")
    assert '"a": 2' in target.read_text()
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]


def test_qtables_round_trip(tmp_path: Path) -> None:
    q = np.arange(5 * 32 * 3, dtype=np.float64).reshape(5, 32, 3)
    tried = np.ones((5, 32, 3), dtype=np.int64)
    save_qtables(tmp_path / "q.npz", q, tried)
    q2, t2 = load_qtables(tmp_path / "q.npz")
    np.testing.assert_array_equal(q2, q)
    np.testing.assert_array_equal(t2, tried)


def test_arrival_log_is_readable_line_by_line_while_written(tmp_path: Path) -> None:
    log = ArrivalLog(tmp_path / "a.jsonl")
    log.write({"robot": 0, "ticks": 300})
    assert read_arrivals(tmp_path / "a.jsonl") == [{"robot": 0, "ticks": 300}]   # flushed
    log.close()


def test_a_torn_last_line_is_skipped(tmp_path: Path) -> None:
    path = tmp_path / "a.jsonl"
    path.write_text('{"robot": 0, "ticks": 300}\n{"robot": 1, "ti')
    assert read_arrivals(path) == [{"robot": 0, "ticks": 300}]
