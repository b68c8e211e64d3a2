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
