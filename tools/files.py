"""The one rule for files a command writes: never over an input, never over an existing file
unless the user passes ``--force``, and a clear error before anything is opened.
For example ``check_output("rec.mcap", inputs=["rec.mcap"], option="OUT")`` raises
``PshalError("OUT: 'rec.mcap' is an input of this command; write to another file")``.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from pshal.hal.errors import PshalError


def _same(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return a.resolve() == b.resolve()


def check_output(path: str | Path, *, force: bool = False, inputs: Iterable[str | Path] = (),
                 option: str = "output") -> Path:
    """``path`` as a file this command may write, or a :class:`PshalError` naming ``option``.

    Refused always: an input of the same command (whatever ``force`` says: it would be
    truncated before it is read), a directory, a file in a folder that does not exist.
    Refused unless ``force``: any other existing file.
    """
    out = Path(path)
    for source in inputs:
        if _same(out, Path(source)):
            raise PshalError(f"{option}: {str(out)!r} is an input of this command; "
                             "write to another file")
    if out.is_dir():
        raise PshalError(f"{option}: {str(out)!r} is a directory; expected a file path")
    if out.exists() and not force:
        raise PshalError(f"{option}: {str(out)!r} exists; pass --force to overwrite it")
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise PshalError(f"{option}: the folder {str(parent)!r} does not exist")
    return out


def check_output_folder(path: str | Path, *, option: str) -> Path:
    """``path`` as a folder this command may write into, or may make: a :class:`PshalError`
    naming ``option`` for a file in its place, a folder it cannot write in, or a path under a
    file. Nothing is made here (:func:`make_output_folder` does it, once every other check
    has passed, so a mistyped path leaves nothing behind)."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise PshalError(f"{option}: {str(out)!r} is a file, not a folder; choose a folder")
    if out.is_dir() and not os.access(out, os.W_OK | os.X_OK):
        raise PshalError(f"{option}: cannot write in the folder {str(out)!r} (permission denied)")
    existing = out
    while not existing.exists():
        existing = existing.parent if str(existing.parent) else Path(".")
    if not existing.is_dir():
        raise PshalError(f"{option}: cannot make the folder {str(out)!r}: {str(existing)!r} "
                         "is a file")
    return out


def make_output_folder(path: str | Path, *, option: str) -> None:
    """Make the folder :func:`check_output_folder` allowed (and its parents)."""
    try:
        Path(path).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise PshalError(f"{option}: cannot make the folder {str(path)!r} "
                         f"({exc.strerror or exc})") from None
