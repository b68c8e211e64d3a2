"""``pshal fake DEVICE …``: start a fake device that speaks the real bytes, for tests and
hardware-free demos. Each device module adds its own sub-parser; this module also holds what
the three share: listening on a TCP port, and serving until Ctrl-C."""

from __future__ import annotations

import argparse
import importlib
import os
import time
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

from pshal.hal.errors import PshalError

FAKE_MODULES = ("pshal.tools.fake_p2os", "pshal.tools.fake_sick", "pshal.tools.fake_acts")

DESCRIPTION = """\
Start a fake device that speaks the real device's bytes, on a new pseudo-terminal or a TCP
port of this computer, until Ctrl-C. Point the matching driver at the path or port it prints:
no hardware needed for tests and demos.
"""

T = TypeVar("T")


def register(sub: Any) -> None:
    p = sub.add_parser("fake", help="start a fake P2OS robot, SICK LMS200 or ACTS server",
                       description=DESCRIPTION,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    fakes = p.add_subparsers(dest="device", metavar="DEVICE", required=True,
                             title="devices")
    for name in FAKE_MODULES:
        importlib.import_module(name).add_parser(fakes)


def one_of(kind: Callable[[str], T], values: Sequence[T], what: str) -> Callable[[str], T]:
    """An option type that takes only ``values`` (each read with ``kind``), naming them and
    the value given when it refuses one."""
    listed = ", ".join(str(v) for v in values)

    def parse(text: str) -> T:
        try:
            value = kind(text)
        except ValueError:
            value = None
        if value is None or value not in values:
            raise argparse.ArgumentTypeError(f"must be one of {listed}, got {text!r}")
        return value

    parse.__name__ = what  # argparse names a type in its messages
    return parse


def listen(open_port: Callable[[], T], option: str, port: int) -> T:
    """``open_port()`` (which binds 127.0.0.1:``port``), or a :class:`PshalError` naming
    ``option`` and the port when the system refuses it (in use, not allowed)."""
    try:
        return open_port()
    except OSError as exc:
        # os.strerror: socket.create_server adds the address to the error's own text.
        reason = os.strerror(exc.errno) if exc.errno else str(exc)
        raise PshalError(f"{option} {port}: cannot listen on 127.0.0.1:{port}: {reason}"
                         + ("; is another fake or server using it? (0 picks a free port)"
                            if "in use" in reason else "")) from None


def open_pty(open_it: Callable[[], T]) -> T:
    """``open_it()`` (which opens a pseudo-terminal), or a :class:`PshalError` saying why the
    system gave none."""
    try:
        return open_it()
    except OSError as exc:
        raise PshalError(f"cannot open a pseudo-terminal: {exc.strerror or exc}; "
                         "try --tcp PORT") from None


def announce_and_wait(message: str) -> None:
    """Print where the fake is, then sleep until Ctrl-C (the fake serves from its own threads
    meanwhile); a Ctrl-C as soon as the message shows ends the wait as well."""
    from pshal.tools.output import stdout_console

    try:
        stdout_console().print(message, markup=False, highlight=False)
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        pass


def print_result(message: str) -> None:
    from pshal.tools.output import stdout_console

    stdout_console().print(message, markup=False, highlight=False)
