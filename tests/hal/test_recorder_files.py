"""What the recorder and the log tools do to files: a recording never replaces a file unless
told to; recover and add_views never write their input, and their output appears only whole."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader
from recorder_fakes import FakeWorld, make_fake_wanderer

from pshal.hal import LockstepRunner, robot_rngs, running
from pshal.hal.errors import LogError
from pshal.hal.logfile import log_info, open_log, recover
from pshal.hal.recorder import Recorder, add_views, record_backend


def recorded(path: Path, ticks: int = 10) -> Path:
    backend, _ = record_backend(FakeWorld(2, seed=1), path, {"seed": 1}, writer="inline")
    controllers = [make_fake_wanderer(r, g, {})
                   for r, g in zip(backend.robots, robot_rngs(1, 2), strict=True)]
    with running(backend):
        LockstepRunner(backend, controllers).run(max_ticks=ticks)
    return path


@pytest.fixture
def log(tmp_path: Path) -> Path:
    return recorded(tmp_path / "run.mcap")


# -- a recording never replaces a file unless told to -----------------------------------------

@pytest.mark.parametrize("writer", ["inline", "process"])
def test_a_recorder_refuses_an_existing_file_and_leaves_it_as_it_was(
        writer: str, tmp_path: Path) -> None:
    path = tmp_path / "precious.mcap"
    path.write_bytes(b"a day of recording")
    with pytest.raises(LogError, match="precious.mcap' exists"):
        Recorder(path, {}, writer=writer)
    assert path.read_bytes() == b"a day of recording"


@pytest.mark.parametrize("writer", ["inline", "process"])
def test_overwrite_replaces_an_existing_file(writer: str, tmp_path: Path) -> None:
    path = tmp_path / "old.mcap"
    path.write_bytes(b"old")
    with Recorder(path, {"seed": 4}, writer=writer, overwrite=True) as recorder:
        recorder.tick(0.1)
    info = log_info(path)
    assert info.finished and info.metadata["pshal.run"]["seed"] == "4"


def test_record_backend_refuses_an_existing_file_unless_told_to_overwrite(
        log: Path) -> None:
    before = log.read_bytes()
    with pytest.raises(LogError, match="exists"):
        record_backend(FakeWorld(1), log, {}, writer="inline")
    assert log.read_bytes() == before
    backend, _ = record_backend(FakeWorld(1), log, {"seed": 9}, writer="inline",
                                overwrite=True)
    backend.close()
    assert log_info(log).metadata["pshal.run"]["seed"] == "9"


def test_a_recorder_on_a_directory_says_so(tmp_path: Path) -> None:
    with pytest.raises(LogError, match="is a directory"):
        Recorder(tmp_path, {}, writer="inline")


# -- recover and add_views never write their input --------------------------------------------

def _other_name(log: Path, how: str) -> Path:
    if how == "itself":
        return log
    if how == "dot-slash":
        return log.parent / "." / log.name
    other = log.with_name("other.mcap")
    if how == "symlink":
        other.symlink_to(log)
    else:
        os.link(log, other)
    return other


@pytest.mark.parametrize("how", ["itself", "dot-slash", "symlink", "hard link"])
@pytest.mark.parametrize("write", [add_views, recover], ids=["add_views", "recover"])
def test_an_output_that_is_the_input_is_refused_and_the_input_survives(
        how: str, write: Any, log: Path) -> None:
    before = log.read_bytes()
    with pytest.raises(LogError, match="would overwrite its input"):
        write(log, _other_name(log, how))
    assert log.read_bytes() == before


def test_add_views_failing_midway_leaves_no_output_and_no_temporary_file(
        log: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    calls = [0]
    write = Recorder.write

    def disk_fills_up(self: Recorder, *args: Any, **kwargs: Any) -> None:
        calls[0] += 1
        if calls[0] > 50:
            raise OSError(28, "No space left on device")
        write(self, *args, **kwargs)

    monkeypatch.setattr(Recorder, "write", disk_fills_up)
    with pytest.raises(OSError, match="No space left"):
        add_views(log, tmp_path / "viewed.mcap")
    assert calls[0] > 50
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.mcap"]


def test_add_views_failing_midway_keeps_the_file_it_was_to_replace(
        log: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "viewed.mcap"
    out.write_bytes(b"the previous copy")

    def fails(self: Any, *args: Any, **kwargs: Any) -> int:
        raise RuntimeError("a bug in the views")

    monkeypatch.setattr("pshal.hal.recorder.Views.write", fails)
    with pytest.raises(RuntimeError):
        add_views(log, out)
    assert out.read_bytes() == b"the previous copy"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.mcap", "viewed.mcap"]


@pytest.mark.parametrize("write", [add_views, recover], ids=["add_views", "recover"])
def test_the_output_replaces_an_existing_file_once_complete(write: Any, log: Path,
                                                            tmp_path: Path) -> None:
    out = tmp_path / "out.mcap"
    out.write_bytes(b"old")
    write(log, out)
    with open_log(out) as copy:
        assert copy.count("/pshal/tick") == 10
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.mcap", "run.mcap"]


def test_an_output_in_a_missing_folder_is_a_log_error(log: Path, tmp_path: Path) -> None:
    with pytest.raises(LogError, match="cannot write"):
        recover(log, tmp_path / "missing" / "out.mcap")


# -- a file with MCAP's magic bytes and nothing after them -----------------------------------

@pytest.mark.parametrize("size", [8, 20])
@pytest.mark.parametrize("read", [log_info, open_log,
                                  lambda path: recover(path, path.with_name("out.mcap"))],
                         ids=["log_info", "open_log", "recover"])
def test_a_file_with_no_complete_record_is_a_log_error_saying_so(
        size: int, read: Any, log: Path, tmp_path: Path) -> None:
    bare = tmp_path / "bare.mcap"
    bare.write_bytes(log.read_bytes()[:size])
    with pytest.raises(LogError, match="no complete record") as error:
        read(bare)
    assert "\n" not in str(error.value)
    assert not (tmp_path / "out.mcap").exists()


LONG_TMPDIR_RECORDING = """
import sys
from pshal.hal.recorder import Recorder
if __name__ == "__main__":
    rec = Recorder(sys.argv[1], {"seed": 0})
    for k in range(20):
        rec.tick(0.1 * (k + 1))
    rec.close()
"""


def test_a_recording_works_under_a_temporary_folder_too_long_for_a_unix_socket(
        tmp_path: Path) -> None:
    """The writer process's forkserver listens on a Unix socket in the temporary folder; a
    long TMPDIR (a CI runner's, a deep home) must not keep the writer from starting."""
    from pshal.hal.logwriter import UNIX_SOCKET_PATH_MAX

    tmpdir = tmp_path / ("t" * 40) / ("u" * 40)
    tmpdir.mkdir(parents=True)
    assert len(str(tmpdir)) + 32 > UNIX_SOCKET_PATH_MAX
    script = tmp_path / "record.py"
    script.write_text(LONG_TMPDIR_RECORDING)
    log = tmp_path / "long.mcap"
    proc = subprocess.run([sys.executable, str(script), str(log)],
                          env={**os.environ, "TMPDIR": str(tmpdir)},
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    with log.open("rb") as f:
        ticks = sum(1 for _, channel, _ in make_reader(f).iter_messages()
                    if channel.topic.endswith("tick"))
    assert ticks == 20
