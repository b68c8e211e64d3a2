"""The recorder's writer process: encoding, Foxglove views, compression and file writes of a
log, done on another core than the simulation's.

A :class:`~hal.recorder.Recorder` with ``writer="process"`` (the default) keeps, in the
recording process, only what must happen there, as small tuples of plain values in a *batch*:
the exact bytes of each sample a wrapped device hands out, the arguments of each command, and —
for a backend that offers them (the simulator) — one *recording frame* per tick holding every
robot's newest samples as plain values and array bytes (:func:`hal.logschema.frame_payloads`).
Every ``SEND_INTERVAL_S`` (50 ms) of wall time, or 4096 operations, the batch is serialised
(:mod:`marshal`; pickle if a value needs it; the frames, marshalled as they are recorded,
follow joined in a second message, see :meth:`WriterProcess.send`) and sent over a pipe to a
child process (:func:`serve`) that applies it to an ordinary in-process recorder: it encodes
commands and frames, draws the Foxglove views, and compresses and writes the chunks, so the
file is what the inline writer writes.

Failure behaviour:

* The recording process is killed (``kill -9``): the writer sees the end of its pipe, writes
  everything it has received, finishes the file (summary and index: ``pshal log`` reads it as
  is) and exits. Lost: the batch not yet sent (at most 50 ms of wall time).
* Both are killed: the writer's open chunk is lost too (it cuts one every
  ``flush_interval_s``, 0.5 s), and ``pshal log recover`` rebuilds the index.
* The writer dies or fails (disk full): the next hand-over, flush or close in the recording
  process raises :class:`~hal.errors.LogError` naming the log and the writer's error; nothing
  waits for a dead writer.
* SIGINT (Ctrl-C reaches the whole process group) is ignored by the writer: the recording
  process decides, flushes and closes. SIGTERM makes the writer finish the file and exit.

The child is started with ``forkserver`` where the platform has it (a fork of a small clean
server: tens of ms instead of the ~0.5 s of ``spawn``), else ``spawn``; both need only what is
pickled here, never state inherited from the recording process.
"""

from __future__ import annotations

import contextlib
import marshal
import multiprocessing
import pickle
import signal
import threading
import time
from collections.abc import Mapping, Sequence
from multiprocessing.connection import Connection
from pathlib import Path
from types import FrameType
from typing import Any

import structlog

from hal.errors import LogError

log = structlog.get_logger(__name__)

# Operation codes of a batch (the first element of each tuple).
OP_WRITE = 0        # (op, topic, schema, payload, log_ns, publish_ns, channel metadata)
OP_DEVICE = 1       # (op, key, topic, schema, meta, robot, interface, address, mount xyz)
OP_SAMPLE = 2       # (op, key, payload, log_ns, publish_ns, view)
OP_COMMAND_CH = 3   # (op, key, topic, schema, meta, command)
OP_COMMAND = 4      # (op, key, log_ns, args)
OP_TICK = 5         # (op, t)
OP_METADATA = 6     # (op, name, data)
OP_FLUSH = 7        # (op,)              answered ("flushed", messages, ticks)
OP_CLOSE = 8        # (op,)              answered ("closed", messages, ticks, CPU s)
OP_LAYOUT = 9       # (op, layout, [{interface: device key}] per robot)
OP_FRAME = 10       # (op, publish_ns or None, frame, or its marshalled length: see send)
#                     the frame: see hal.logschema.frame_payloads

#: How long a flush or close waits for the writer's answer before checking it is alive (s).
_POLL_S = 0.1
#: How long a flush or close waits at most for the writer's answer (s): never hang.
_ANSWER_S = 60.0


def encode_batch(batch: list[tuple[Any, ...]], frames: bool = False) -> bytes:
    """A batch as bytes: :mod:`marshal` (3x faster than pickle for a batch of frames:
    no memo) when it holds only plain values, else pickle; the first byte tells which, and
    (upper case) whether a second message with the batch's frames follows (see
    :meth:`WriterProcess.send`)."""
    try:
        return (b"M" if frames else b"m") + marshal.dumps(batch, 2)
    except ValueError:           # e.g. a numpy scalar among the values
        return (b"P" if frames else b"p") + pickle.dumps(batch, 5)


def frames_follow(data: bytes) -> bool:
    """Whether the batch ``data`` is followed by a message holding its frames' bytes."""
    return data[:1] in (b"M", b"P")


def decode_batch(data: bytes) -> list[tuple[Any, ...]]:
    body = memoryview(data)[1:]
    kind = data[:1]
    if kind not in (b"m", b"p", b"M", b"P"):
        raise LogError(f"log writer: unknown batch encoding {bytes(kind)!r}")
    ops: list[tuple[Any, ...]] = (marshal.loads(body) if kind in (b"m", b"M")
                                  else pickle.loads(body))
    return ops


def start_method() -> str:
    """``forkserver`` where available (POSIX), else ``spawn``."""
    methods = multiprocessing.get_all_start_methods()
    return "forkserver" if "forkserver" in methods else "spawn"


class WriterProcess:
    """The recording process's end of a writer process writing ``path``.

    ``options`` are the in-process :class:`~hal.recorder.Recorder`'s keyword arguments
    (``flush_interval_s``, ``chunk_size``, ``foxglove``, ``foxglove_hz``, ``zstd_level``).
    Returns once the writer has opened the file and written its first records; an unwritable
    path raises :class:`LogError` here."""

    def __init__(self, path: str | Path, metadata: Mapping[str, Any], options: Mapping[str, Any],
                 method: str | None = None) -> None:
        self.path = Path(path)
        ctx = multiprocessing.get_context(method or start_method())
        if ctx.get_start_method() == "forkserver":
            ctx.set_forkserver_preload(["hal.logwriter", "hal.recorder"])
        ours, theirs = ctx.Pipe(duplex=True)
        self._conn: Connection = ours
        self._process = ctx.Process(  # type: ignore[attr-defined]
            target=serve, name="pshal-log-writer", daemon=True,
            args=(theirs, str(path), dict(metadata), dict(options)))
        self._process.start()
        theirs.close()
        self._dead: str | None = None
        self.messages = 0
        self.ticks = 0
        self.cpu_s = 0.0
        """CPU time (s) the writer process used once started (not its start-up), known once
        it has closed."""
        try:
            answer = self._answer("ready")
        except LogError as exc:
            if "failed" in str(exc):
                raise
            raise LogError(f"{exc}; a script that records needs the usual multiprocessing "
                           "guard `if __name__ == '__main__':` (or writer='inline')") from None
        self.pid = int(answer[1])

    def _failure(self, what: str) -> LogError:
        """The error to raise once the writer is gone: its own message if it sent one."""
        if self._dead is None:
            reason = "the log writer process exited"
            try:
                while self._conn.poll(0):
                    reply = pickle.loads(self._conn.recv_bytes())
                    if reply[0] == "error":
                        reason = f"the log writer process failed: {reply[1]}"
                        break
            except (EOFError, OSError):
                pass
            self._process.join(timeout=1.0)
            code = self._process.exitcode
            if code is not None and code != 0 and "failed" not in reason:
                reason += f" (exit code {code})"
            self._dead = reason
        return LogError(f"cannot {what} log {str(self.path)!r}: {self._dead}")

    def send(self, batch: list[tuple[Any, ...]], frames: Sequence[bytes] = ()) -> None:
        """Hand one batch of operations to the writer. ``frames``: the batch's marshalled
        frames in order (each of its ``OP_FRAME`` operations giving the length of its frame
        in their place), sent joined in a second message: marshal would copy large bytes
        several times slower."""
        if self._dead is not None:
            raise self._failure("write")
        try:
            self._conn.send_bytes(encode_batch(batch, bool(frames)))
            if frames:
                self._conn.send_bytes(b"".join(frames))
        except OSError:            # BrokenPipe / ConnectionReset: the writer is gone
            raise self._failure("write") from None

    def _answer(self, expected: str) -> tuple[Any, ...]:
        deadline = time.monotonic() + _ANSWER_S
        while True:
            if time.monotonic() > deadline:
                self._dead = f"no answer from the log writer process in {_ANSWER_S:.0f} s"
                self._process.kill()
                raise LogError(f"cannot write log {str(self.path)!r}: {self._dead}")
            try:
                if self._conn.poll(_POLL_S):
                    reply: tuple[Any, ...] = pickle.loads(self._conn.recv_bytes())
                    if reply[0] == expected:
                        return reply
                    if reply[0] == "error":
                        self._dead = f"the log writer process failed: {reply[1]}"
                        self._process.join(timeout=1.0)
                        raise LogError(f"cannot write log {str(self.path)!r}: {reply[1]}")
                    continue
            except (EOFError, OSError):
                raise self._failure("write") from None
            if not self._process.is_alive():
                raise self._failure("write")

    def flush(self) -> None:
        """Return once everything sent so far is written and handed to the OS."""
        self.send([(OP_FLUSH,)])
        _, self.messages, self.ticks = self._answer("flushed")

    def close(self) -> None:
        """Finish the file and wait for the writer to exit."""
        try:
            self.send([(OP_CLOSE,)])
            _, self.messages, self.ticks, self.cpu_s = self._answer("closed")
        finally:
            self._conn.close()
            self._process.join(timeout=5.0)
            if self._process.is_alive():   # pragma: no cover - a writer stuck in the OS
                self._process.kill()
                self._process.join()

    def kill(self) -> None:
        """Stop the writer at once (tests: a writer that dies)."""
        self._process.kill()
        self._process.join()


# -- the writer process -----------------------------------------------------------------------

def _reply(conn: Connection, *message: Any) -> None:
    with contextlib.suppress(OSError):   # the recording process is gone: nobody to tell
        conn.send_bytes(pickle.dumps(message, 5))


def serve(conn: Connection, path: str, metadata: dict[str, Any],
          options: dict[str, Any]) -> None:
    """The writer process's main loop (see the module docstring)."""
    from hal import logschema as ls
    from hal.geometry import Pose2d
    from hal.recorder import Recorder, Views

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    stop = threading.Event()
    busy = [False]                   # applying a batch: finish it before stopping

    def on_term(signum: int, frame: FrameType | None) -> None:
        stop.set()
        if not busy[0]:
            raise SystemExit(0)

    signal.signal(signal.SIGTERM, on_term)
    try:
        rec = Recorder(path, metadata, writer="inline", **options)
    except Exception as exc:
        _reply(conn, "error", str(exc))
        return
    rec.quiet = True                 # the recording process logs the closing line
    started_cpu = time.process_time()
    _reply(conn, "ready", multiprocessing.current_process().pid)
    devices: dict[int, tuple[str, str, dict[str, str], Views, str, str]] = {}
    commands: dict[int, tuple[str, str, dict[str, str], str]] = {}
    views: dict[str, Views] = {}
    write, dumps, encode_command = rec.write, ls.dumps, ls.encode_command
    decoders = ls.DECODERS
    layout: dict[str, Any] = {}
    frame_keys: list[dict[str, int]] = []
    last_t: dict[int, float] = {}
    next_view: dict[int, float] = {}
    period = rec.view_period_s
    try:
        while True:
            try:
                data = conn.recv_bytes()
            except (EOFError, OSError):
                break                # the recording process is gone: keep what we have
            busy[0] = True
            frames = memoryview(b"")
            offset = 0
            if frames_follow(data):
                try:
                    frames = memoryview(conn.recv_bytes())
                except (EOFError, OSError):
                    break            # gone half-way through a hand-over: keep the rest
            for op in decode_batch(data):
                code = op[0]
                if code == OP_SAMPLE:
                    _, key, payload, ns, seen, view = op
                    topic, schema, meta, robot_views, interface, address = devices[key]
                    write(topic, schema, payload, ns, seen, meta)
                    if view:
                        robot_views.write(interface, address, topic, meta,
                                          decoders[interface](payload), ns, seen)
                elif code == OP_COMMAND:
                    _, key, ns, args = op
                    topic, schema, meta, command = commands[key]
                    write(topic, schema, dumps(encode_command(command, args)), ns, ns, meta)
                elif code == OP_FRAME:
                    _, seen, frame = op
                    if frame.__class__ is int:           # its length in ``frames``
                        frame = marshal.loads(frames[offset:offset + frame])
                        offset += op[2]
                    elif not isinstance(frame, tuple):   # marshalled bytes
                        frame = marshal.loads(frame)
                    for i, interface, t, payload in ls.frame_payloads(layout, frame):
                        key = frame_keys[i].get(interface)
                        if key is None or last_t.get(key) == t:
                            continue
                        last_t[key] = t
                        ns = ls.to_ns(t)
                        at = ns if seen is None else seen
                        topic, schema, meta, robot_views, _, address = devices[key]
                        write(topic, schema, payload, ns, at, meta)
                        if period is not None and t >= next_view.get(key, -1.0):
                            next_view[key] = t + period * (1.0 - 1e-9)
                            robot_views.write(interface, address, topic, meta,
                                              decoders[interface](payload), ns, at)
                elif code == OP_LAYOUT:
                    layout, frame_keys = op[1], op[2]
                elif code == OP_TICK:
                    rec.tick(op[1])
                elif code == OP_WRITE:
                    write(*op[1:])
                elif code == OP_DEVICE:
                    _, key, topic, schema, meta, robot, interface, address, mount = op
                    if robot not in views:
                        views[robot] = Views(rec, robot, {})
                    robot_views = views[robot]
                    if mount is not None:
                        robot_views.mounts[address] = Pose2d(*mount)  # type: ignore[index]
                    devices[key] = (topic, schema, meta, robot_views, interface, address)
                elif code == OP_COMMAND_CH:
                    _, key, topic, schema, meta, command = op
                    commands[key] = (topic, schema, meta, command)
                elif code == OP_METADATA:
                    rec.add_metadata(op[1], op[2])
                elif code == OP_FLUSH:
                    rec.flush()
                    _reply(conn, "flushed", rec.messages, rec.ticks)
                elif code == OP_CLOSE:
                    rec.close()
                    _reply(conn, "closed", rec.messages, rec.ticks,
                           time.process_time() - started_cpu)
                    return
            busy[0] = False
            if stop.is_set():
                break
    except SystemExit:
        pass
    except BaseException as exc:
        _reply(conn, "error", f"{type(exc).__name__}: {exc}")
        try:
            rec.close()
        finally:
            raise SystemExit(1) from None
    rec.close()
