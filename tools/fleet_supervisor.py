"""The fleet's supervisor: every robot in a process of its own (``pshal fleet run FLEET
--only NAME``), watched, its status shown in a live table.

A robot process that dies — a crash, SIGKILL — is reported with how it ended and the end of
its log, and the others go on: its robot stops by itself (without its process nothing
commands the base, and the base's firmware watchdog stops the wheels; a fleet stop reaches the
others over the bus). Ctrl-C, SIGTERM or SIGHUP to the supervisor is passed to every robot
process, which stops its robot and prints its summary.

Each process's log (its stderr) goes to ``logs/NAME.log`` when a folder is given; its status
lines and summary (JSON on its stdout) are read here.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

#: How often a robot process reports its status (s).
STATUS_EVERY_S = 0.5


@dataclass
class RobotProcess:
    """One robot's process and what it said."""

    name: str
    proc: subprocess.Popen[str]
    status: dict[str, Any] = field(default_factory=dict)
    summary: dict[str, Any] | None = None
    tail: deque[str] = field(default_factory=lambda: deque(maxlen=20))
    reported: bool = False

    @property
    def ended(self) -> str | None:
        """How the process ended (None: still running): ``exit N`` or the signal's name."""
        code = self.proc.poll()
        if code is None:
            return None
        if code < 0:
            return f"killed by {signal.Signals(-code).name}"
        return f"exit {code}"

    @property
    def crashed(self) -> bool:
        code = self.proc.poll()
        return code is not None and (code < 0 or self.summary is None)


def _read_stdout(rp: RobotProcess, stream: IO[str]) -> None:
    for line in stream:
        try:
            record = json.loads(line)
        except json.JSONDecodeError:
            rp.tail.append(line.rstrip())
            continue
        if isinstance(record, dict) and "status" in record:
            rp.status = record["status"]
        elif isinstance(record, dict) and "summary" in record:
            rp.summary = record["summary"]
            rp.status = record["summary"]


def _read_stderr(rp: RobotProcess, stream: IO[str], log: IO[str] | None) -> None:
    for line in stream:
        rp.tail.append(line.rstrip())
        if log is not None:
            log.write(line)
            log.flush()


def start(fleet_path: str, names: Sequence[str], child_args: Sequence[str],
          logs: Path | None) -> list[RobotProcess]:
    """Start one robot process per name, each reporting every :data:`STATUS_EVERY_S`."""
    out = []
    for name in names:
        cmd = [sys.executable, "-m", "pshal", "fleet", "run", fleet_path, "--only", name,
               "--status-every", str(STATUS_EVERY_S), *child_args]
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                bufsize=1)
        rp = RobotProcess(name, proc)
        log = (logs / f"{name}.log").open("w", encoding="utf-8") if logs is not None else None
        assert proc.stdout is not None and proc.stderr is not None
        for target, stream, extra in ((_read_stdout, proc.stdout, ()),
                                      (_read_stderr, proc.stderr, (log,))):
            threading.Thread(target=target, args=(rp, stream, *extra), daemon=True,
                             name=f"fleet {name}").start()
        out.append(rp)
    return out


def signal_all(robots: Sequence[RobotProcess], signum: int) -> None:
    for rp in robots:
        if rp.proc.poll() is None:
            rp.proc.send_signal(signum)


def wait_all(robots: Sequence[RobotProcess], timeout_s: float) -> None:
    """Wait for every process; one still running after ``timeout_s`` is killed."""
    end = time.monotonic() + timeout_s
    for rp in robots:
        try:
            rp.proc.wait(max(0.0, end - time.monotonic()))
        except subprocess.TimeoutExpired:
            rp.proc.kill()
            rp.proc.wait()
    time.sleep(0.05)   # the readers' last lines


def row(rp: RobotProcess) -> dict[str, Any]:
    """One robot's row: process, state, links, battery, traversals, last error."""
    s = rp.status
    links = s.get("links") or {}
    down = [a for a, up in links.items() if not up]
    ended = rp.ended
    state = s.get("state", "starting")
    if rp.crashed:
        state = "crashed"
    error = s.get("last_error")
    if rp.crashed and not error:
        error = next((line for line in reversed(rp.tail) if line), None)
    return {"robot": rp.name, "process": ended or f"pid {rp.proc.pid}", "state": state,
            "links": ("all up" if links and not down else
                      ("down: " + ", ".join(down)) if down else "–"),
            "battery_v": s.get("battery_v"), "traversals": s.get("traversals"),
            "last_error": error}


COLUMNS = (("robot", "robot"), ("process", "process"), ("state", "state"),
           ("links", "links"), ("battery V", "battery_v"), ("traversals", "traversals"),
           ("last error", "last_error"))


def table(robots: Sequence[RobotProcess], title: str) -> Any:
    from rich.table import Table

    t = Table(title=title)
    for heading, _ in COLUMNS:
        t.add_column(heading, overflow="fold")
    for rp in robots:
        r = row(rp)
        t.add_row(*("–" if r[key] is None else
                    f"{r[key]:.1f}" if isinstance(r[key], float) else str(r[key])
                    for _, key in COLUMNS))
    return t


def supervise(robots: Sequence[RobotProcess], console: Any, *, live: bool,
              title: str) -> KeyboardInterrupt | None:
    """Watch the processes until every one has ended, reporting each crash once; a stop
    signal is passed on to every process. The interrupt that ended the watch, if any."""
    from rich.live import Live

    interrupt: KeyboardInterrupt | None = None

    def watch(update: Any) -> None:
        while any(rp.proc.poll() is None for rp in robots):
            for rp in robots:
                if rp.crashed and not rp.reported:
                    rp.reported = True
                    console.print(f"robot {rp.name}: process {rp.ended}; its robot stops "
                                  "(no commands reach it); the others go on",
                                  markup=False, highlight=False)
            update()
            time.sleep(0.2)

    try:
        if live:
            with Live(table(robots, title), console=console, refresh_per_second=4,
                      transient=True) as view:
                watch(lambda: view.update(table(robots, title)))
        else:
            watch(lambda: None)
    except KeyboardInterrupt as exc:
        interrupt = exc
        signum = getattr(exc, "signum", signal.SIGINT)
        signal_all(robots, signum)
        wait_all(robots, 10.0)
    wait_all(robots, 10.0)
    for rp in robots:
        if rp.crashed and not rp.reported:
            rp.reported = True
            console.print(f"robot {rp.name}: process {rp.ended}", markup=False,
                          highlight=False)
    return interrupt
