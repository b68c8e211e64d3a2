"""A fake battery monitor on a pseudo-terminal: it answers ``V?`` with the voltage it is
told, in a thread. ``fake.path`` is what the driver opens."""

from __future__ import annotations

import os
import select
import threading
import tty

from batmon import protocol


class FakeBatteryMonitor:
    def __init__(self, volts: float = 12.5) -> None:
        self.volts = volts
        self.silent = False            # True: a monitor that hangs (no replies)
        self.requests = 0
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.path = os.ttyname(self._slave)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="fake-batmon", daemon=True)

    def __enter__(self) -> FakeBatteryMonitor:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        os.close(self._master)
        os.close(self._slave)

    def _run(self) -> None:
        buffer = b""
        while not self._stop.is_set():
            ready, _, _ = select.select([self._master], [], [], 0.02)
            if not ready:
                continue
            buffer += os.read(self._master, 1024)
            while b"\n" in buffer:
                line, buffer = buffer.split(b"\n", 1)
                if line.strip() == protocol.request().strip() and not self.silent:
                    self.requests += 1
                    os.write(self._master, protocol.encode_reply(self.volts))
