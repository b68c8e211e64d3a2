"""A log cut short (a killed recording) and recovered replays without a false divergence:
the recovery ends it at its last complete tick, never at one whose commands were half lost."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "hal"))
from recorder_fakes import FakeWorld, make_fake_wanderer

from pshal.drivers.replay import ReplayBackend, compare_commands
from pshal.hal import LockstepRunner, robot_rngs, running
from pshal.hal.errors import LogError
from pshal.hal.logfile import recover
from pshal.hal.recorder import record_backend


def _recorded(path: Path, ticks: int = 40) -> None:
    """The fake world, every sample logged, small chunks (so a cut falls inside a tick)."""
    backend, recorder = record_backend(FakeWorld(2, seed=6, beams=31), path, {"seed": 6},
                                       writer="inline", foxglove=False, complete=True)
    recorder.sink.writer._chunk_size = 1500      # type: ignore[attr-defined]  # small chunks
    controllers = [make_fake_wanderer(r, g, {})
                   for r, g in zip(backend.robots, robot_rngs(6, 2), strict=True)]
    with running(backend):
        LockstepRunner(backend, controllers).run(max_ticks=ticks)


def _replay(path: Path) -> tuple[int, object]:
    backend = ReplayBackend(path)
    controllers = [make_fake_wanderer(r, robot_rngs(6, 2)[i.index], {})
                   for r, i in zip(backend.robots, backend.infos, strict=True)]
    with running(backend):
        LockstepRunner(backend, controllers, on_tick=lambda now: backend.finished).run()
        backend.drain()
    return backend.ticks, compare_commands(backend.logged_commands, backend.commands)


def test_a_recovered_log_replays_to_its_last_complete_tick_without_divergence(
        tmp_path: Path) -> None:
    full = tmp_path / "full.mcap"
    _recorded(full)
    assert _replay(full) == (40, None)
    data = full.read_bytes()
    offsets = np.random.default_rng(3).integers(len(data) // 4, len(data) - 200, 25)
    replayed = set()
    for offset in sorted(set(offsets.tolist())):
        cut = tmp_path / "cut.mcap"
        cut.write_bytes(data[:offset])
        out = tmp_path / f"saved-{offset}.mcap"
        try:
            report = recover(cut, out)
        except LogError:        # nothing that names a robot survived this cut
            continue
        ticks, divergence = _replay(out)
        assert divergence is None, f"cut at {offset} ({report}): {divergence}"
        replayed.add(ticks)
    assert len(replayed) > 5 and min(replayed) < 40     # many cuts, most a shorter log


def test_a_log_whose_data_ended_keeps_every_tick(tmp_path: Path) -> None:
    full = tmp_path / "full.mcap"
    _recorded(full, ticks=10)
    data = full.read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[:-30])   # the footer lost, the data whole
    report = recover(tmp_path / "cut.mcap", tmp_path / "saved.mcap")
    assert report.cut == 0
    assert _replay(tmp_path / "saved.mcap") == (10, None)
