"""The thread every fake device runs in: start, stop, ``with``.

A fake subclasses :class:`FakeDeviceThread`, implements ``_run`` (loop until ``self._stop`` is
set) and calls :meth:`_start_thread` / :meth:`_stop_thread` from its own ``start`` / ``stop``,
around whatever it opens and closes (a pty, a listening socket).
"""

from __future__ import annotations

import threading
from typing import Self


class FakeDeviceThread:
    #: Name of the fake's thread (shows in stack dumps and thread listings).
    thread_name = "fake-device"

    def __init__(self) -> None:
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def _run(self) -> None:
        raise NotImplementedError

    def start(self) -> Self:
        raise NotImplementedError

    def stop(self) -> None:
        raise NotImplementedError

    def _start_thread(self) -> None:
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name=self.thread_name, daemon=True)
        self._thread.start()

    def _stop_thread(self, timeout_s: float = 2.0) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=timeout_s)
            self._thread = None

    @property
    def thread(self) -> threading.Thread | None:
        """The fake's thread while it runs."""
        return self._thread

    def __enter__(self) -> Self:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
