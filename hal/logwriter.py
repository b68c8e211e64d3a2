"""The recorder's writer process: encoding, Foxglove views, compression and file writes of a
log, done on another core than the simulation's.

A :class:`~hal.recorder.Recorder` with ``writer="process"`` (the default) keeps, in the
recording process, only what must happen there, as small tuples of plain values in a *batch*:
the exact bytes of each sample a wrapped device hands out, the arguments of each command, and —
for a :class:`~hal.frames.FrameSource` (the simulator) — one *recording frame* per tick holding
every robot's newest samples as one block of bytes, which the writer decodes with the codec
the frame layout names (:func:`hal.frames.frame_codec`).

A frame (~10 KB for five robots with 361-beam lasers) is copied into a shared-memory ring
(:class:`FrameRing`); the batch only says where it is (without shared memory, or for a frame
larger than the ring, frames follow the batch in a second pipe message). A backend that
journals its velocity commands hands them over with each tick's frame. Every
``SEND_INTERVAL_S`` (50 ms) of wall time, or 4096 operations, the batch is serialised
(:mod:`marshal`; pickle if a value needs it) and piped to the child (:func:`serve`), which
writes the frames' samples and due views (:class:`FrameSink`) and every other operation
through a :class:`DirectWriter`: the file holds what the inline writer writes.

The recording process never blocks while the writer keeps up. It waits only when the ring
is full, or when a batch it sent has been waiting in the writer for more than
:data:`MAX_LAG_S` (0.3 s; both bound the memory and what a crash can lose).

Failure behaviour:

* The recording process is killed (``kill -9``): the writer sees the end of its pipe, writes
  everything it has received (its mapping of the ring outlives the recording process),
  finishes the file (summary and index: ``pshal log`` reads it as is) and exits. Lost: the
  batch not yet sent (at most 50 ms of wall time).
* Both are killed: what the writer had received but not written (at most ``MAX_LAG_S``) and
  its open chunk (it cuts one every ``flush_interval_s``, 0.5 s) are lost too, and
  ``pshal log recover`` rebuilds the index.
* The writer dies or fails (disk full): the next hand-over, flush or close in the recording
  process raises :class:`~hal.errors.LogError` naming the log and the writer's error; nothing
  waits for a dead writer.
* SIGINT and SIGHUP (Ctrl-C and a closed terminal reach the whole process group) are ignored
  by the writer: the recording process decides, flushes and closes. SIGTERM makes the writer
  finish the file and exit.
* No crash leaves the ring in ``/dev/shm``: its name is unlinked as soon as the writer has
  mapped it (see :class:`FrameRing`).

The child is started with ``forkserver`` (tens of ms instead of the ~0.5 s of ``spawn``; see
:func:`start_method`), in the background (:class:`WriterProcess`); it inherits no state of
the recording process.
"""

from __future__ import annotations

import contextlib
import marshal
import math
import multiprocessing
import os
import pickle
import secrets
import signal
import struct
import tempfile
import threading
import time
from collections import deque
from collections.abc import Mapping, Sequence
from multiprocessing.connection import Connection
from multiprocessing.shared_memory import SharedMemory
from pathlib import Path
from types import FrameType
from typing import Any

import structlog

from pshal.hal import logschema as _ls
from pshal.hal.errors import LogError
from pshal.hal.frames import FRAME_INTERFACES, frame_codec, journal_commands
from pshal.hal.interfaces.blobfinder import BLOB_FIELDS
from pshal.hal.sink import LogSink, McapSink, pshal_version, run_record

if _ls._orjson is not None:          # orjson's own call: no wrapper per message
    _orjson_dumps: Any = _ls._orjson.dumps
    _OPTS: int = _ls._OPTS
else:  # pragma: no cover - exercised only where orjson is missing
    def _orjson_dumps(obj: Any, option: int = 0) -> bytes:
        return _ls.dumps(obj)

    _OPTS = 0

log = structlog.get_logger(__name__)

# Operation codes of a batch (the first element of each tuple).
OP_WRITE = 0        # (op, topic, schema, payload, log_ns, publish_ns, channel metadata)
OP_DEVICE = 1       # (op, key, topic, schema, meta, robot, interface, address, mount xyz)
OP_SAMPLE = 2       # (op, key, payload, log_ns, publish_ns, view)
OP_COMMAND_CH = 3   # (op, key, topic, schema, meta, command)
OP_COMMAND = 4      # (op, key, log_ns, args)
OP_TICK = 5         # (op, t) or (op, t, [stepped per robot])
OP_METADATA = 6     # (op, name, data)
OP_FLUSH = 7        # (op,)              answered ("flushed", messages, ticks)
OP_CLOSE = 8        # (op,)              answered ("closed", messages, ticks, CPU s)
OP_LAYOUT = 9       # (op, layout, [{interface: device key}] per robot)
OP_FRAME = 10       # (op, publish_ns or None, ring position, length): a FrameSource's frame
#                     (hal.frames) in the FrameRing, or (op, publish_ns or None, length):
#                     in the message that follows the batch (see WriterProcess.send)
OP_CMD_VEL = 11     # (op, key, log_ns, vx, va, vy): OP_COMMAND of a cmd_vel, flat
OP_TICK_FRAME = 12  # (op, t, ring position, length, commands): OP_CMDS of the commands,
#                     OP_TICK, then that tick's frame (in the FrameRing), observed at the tick
OP_ATTACHMENT = 16  # (op, name, data, media type, log_ns)
OP_CMDS = 15        # (op, [(robot index, vx, va, vy)] or their journal's bytes, see
#                     hal.frames.journal_commands): cmd_vels of a backend's command
#                     journal, at the last tick, on the robots' "cmd_vel" keys of OP_LAYOUT

#: How long a flush or close waits for the writer's answer before checking it is alive (s).
_POLL_S = 0.1
#: How long a flush or close waits at most for the writer's answer (s): never hang.
_ANSWER_S = 60.0
#: Bytes of the shared-memory frame ring (a 5-robot, 361-beam frame is ~10.5 KB: ~1500
#: ticks, more than MAX_LAG_S of the fastest simulation).
RING_BYTES = 16 << 20
#: At most this long (s of wall time) may a batch wait in the writer before the recording
#: process waits for it: what a kill -9 of both processes can lose beyond the writer's open
#: chunk (flush_interval_s) and the batch not yet sent (SEND_INTERVAL_S).
MAX_LAG_S = 0.3
#: Prefix of the ring's name in /dev/shm (unlinked as soon as the writer has attached).
RING_PREFIX = "pshal-log-"
_WAIT_S = 0.0005
_PAGE = 4096
_U64X2 = struct.Struct("<QQ")


class FrameRing:
    """The recording process's end of the shared-memory ring that carries
    recording frames to the writer process, so the pipe only carries small operations.

    Layout: a 64-byte header — bytes consumed and batches done, two little-endian u64 the
    writer stores after each batch — then ``capacity`` bytes of frames, each contiguous
    (one that would not fit before the end starts again at 0). Positions are absolute
    byte counts since the start; a frame at position ``p`` lies at ``64 + p % capacity``.
    A frame is copied in with one slice assignment; :meth:`put` never overwrites what the
    writer has not consumed (it returns None when full). Only one thread puts (the one
    that steps the backend).

    The segment's name exists only until the writer process has attached it
    (:meth:`unlink`, called by :class:`WriterProcess` once the writer is ready, and in a
    ``finally`` if it never is; if the recording process dies before that the
    multiprocessing resource tracker unlinks it), so no crash leaves it in /dev/shm."""

    HEADER = 64

    def __init__(self, capacity: int = RING_BYTES) -> None:
        self.capacity = int(capacity)
        name = f"{RING_PREFIX}{os.getpid()}-{secrets.token_hex(4)}"
        self._shm: SharedMemory | None = SharedMemory(name, create=True,
                                                      size=self.HEADER + self.capacity)
        self.name = name
        buf = self._shm.buf
        assert buf is not None
        buf[:self.HEADER] = bytes(self.HEADER)
        self._buf: memoryview | None = buf
        self.head = 0
        """Position after the last frame put (absolute)."""
        self._consumed = 0
        self._linked = True

    def progress(self) -> tuple[int, int]:
        """(bytes consumed, batches done) as the writer last stored them."""
        assert self._buf is not None
        consumed, done = _U64X2.unpack_from(self._buf, 0)
        return consumed, done

    def put(self, data: bytes | memoryview) -> int | None:
        """Copy ``data`` in; returns its position, or None if the ring has no room now
        (the writer has not consumed enough) or ever (``data`` is larger than the ring)."""
        n = len(data)
        cap = self.capacity
        head = self.head
        pos = head % cap
        if pos + n > cap:                    # never split a frame: start again at 0
            head += cap - pos
            pos = 0
        if head + n - self._consumed > cap:
            self._consumed = self.progress()[0]
            if head + n - self._consumed > cap:
                return None
        start = self.HEADER + pos
        self._buf[start:start + n] = data    # type: ignore[index]
        self.head = head + n
        return head

    def map_pages(self) -> None:
        """Touch every page once, before the first frame: the first copy into a page would
        otherwise fault, a few µs per frame."""
        assert self._buf is not None
        view = self._buf[_PAGE::_PAGE]      # page 0 (the header) is written already
        view[:] = bytes(len(view))         # a write: a read would map them read-only
        view.release()

    def unlink(self) -> None:
        """Remove the segment's name (the memory lives on while it is mapped)."""
        if self._linked and self._shm is not None:
            self._linked = False
            with contextlib.suppress(FileNotFoundError):
                self._shm.unlink()

    def close(self) -> None:
        """Unmap the segment (and unlink it if still linked)."""
        self.unlink()
        if self._shm is not None:
            self._buf = None
            self._shm.close()
            self._shm = None


def _attach_ring(name: str) -> SharedMemory:
    """The writer's mapping of the ring. The recording process may be putting frames in
    already (the writer starts in the background): nothing here writes to it. Python < 3.13
    registers the attach with the resource tracker the recording process shares with it: a
    no-op (the name is already registered), and the recording process's unlink unregisters
    it."""
    return SharedMemory(name)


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


def place_writer(pid: int) -> int | None:
    """Keep the writer process ``pid`` on one CPU, the last the recording process may use,
    if it may use two or more; returns that CPU (None: not placed). :class:`WriterProcess`
    then keeps the thread that records (the simulation's) off that CPU until it closes.

    Left to the scheduler, the writer (woken by the simulation's hand-overs) often ran on the
    simulation's core: a recorded transport run's ticks took +21–33 % wall time and +11–20 %
    CPU in the simulating process, with the writer kept on one CPU +8–14 % and +5–8 % (median
    of 6–10 pairs, ``benchmarks/bench_record_run.py``); with the simulation kept off the
    writer's CPU as well, its added CPU fell from +13 % to +4 % of the whole run (10 pairs)."""
    try:
        cpus = sorted(os.sched_getaffinity(0))
        if len(cpus) < 2:
            return None
        os.sched_setaffinity(pid, {cpus[-1]})
    except (AttributeError, OSError) as exc:   # no affinity on this platform: not needed
        log.debug("log writer not placed on a CPU", error=str(exc))
        return None
    return cpus[-1]


#: The longest path of a Unix socket (``sun_path``, 108 bytes with its NUL on Linux).
UNIX_SOCKET_PATH_MAX = 107
#: What multiprocessing adds to the temporary folder for the forkserver's socket
#: (``/pymp-XXXXXXXX/listener-XXXXXXXX``).
_FORKSERVER_SOCKET_SUFFIX = 32


def start_method() -> str:
    """``forkserver`` where available (POSIX) and its socket fits in the temporary folder,
    else ``spawn``.

    The forkserver listens on a Unix socket under ``tempfile.gettempdir()``; with a long
    ``TMPDIR`` its path exceeds what a socket address holds and the writer could not start
    (``AF_UNIX path too long``). ``spawn`` needs no socket; it starts slower, in the
    background like the forkserver."""
    methods = multiprocessing.get_all_start_methods()
    if "forkserver" not in methods:
        return "spawn"
    folder = len(os.fsencode(tempfile.gettempdir()))
    return "forkserver" if folder + _FORKSERVER_SOCKET_SUFFIX <= UNIX_SOCKET_PATH_MAX else "spawn"


class WriterProcess:
    """The recording process's end of a writer process writing ``path``.

    ``options`` are the in-process :class:`~hal.recorder.Recorder`'s keyword arguments
    (``flush_interval_s``, ``chunk_size``, ``foxglove``, ``foxglove_hz``, ``zstd_level``).
    ``ring_bytes``: the capacity of the :class:`FrameRing` (default :data:`RING_BYTES`; 0:
    no ring, frames go over the pipe).

    Returns at once: the writer starts in the background (a first writer also starts the
    forkserver, ~0.4 s here), while the recording process goes on setting up its run; frames
    go into the ring meanwhile, and the first hand-over, flush or close waits until the
    writer is ready (and raises its :class:`LogError` if it could not start). The caller
    checks that ``path`` can be written first (as :class:`~hal.recorder.Recorder` does)."""

    def __init__(self, path: str | Path, metadata: Mapping[str, Any], options: Mapping[str, Any],
                 method: str | None = None, ring_bytes: int | None = None) -> None:
        self.path = Path(path)
        ctx = multiprocessing.get_context(method or start_method())
        self._method = ctx.get_start_method()
        if ctx.get_start_method() == "forkserver":
            ctx.set_forkserver_preload(["pshal.hal.logwriter", "pshal.hal.recorder"])
        self.ring: FrameRing | None = None
        """The shared-memory ring frames go through (None: frames go over the pipe)."""
        if ring_bytes is None:
            ring_bytes = RING_BYTES
        if ring_bytes:
            try:
                self.ring = FrameRing(ring_bytes)
            except OSError as exc:          # no /dev/shm (or full): the pipe still works
                log.debug("no shared-memory ring for the log writer", error=str(exc))
        ours, theirs = ctx.Pipe(duplex=True)
        self._conn: Connection = ours
        ring = None if self.ring is None else (self.ring.name, self.ring.capacity)
        self._dead: str | None = None
        self.messages = 0
        self.ticks = 0
        self.cpu_s = 0.0
        """CPU time (s) the writer process used once started (not its start-up), known once
        it has closed."""
        self._sent = 0                      # batches sent
        self._unfinished: deque[tuple[int, float]] = deque()  # (batch number, sent at)
        self._pid = 0
        self._cpu: int | None = None
        self._recording_thread = threading.get_native_id()   # kept off the writer's CPU
        self._affinity: set[int] | None = None
        self._start_error: BaseException | None = None
        self._process = ctx.Process(  # type: ignore[attr-defined]
            target=serve, name="pshal-log-writer", daemon=True,
            args=(theirs, str(path), dict(metadata), dict(options), ring))
        self._starting: threading.Thread | None = threading.Thread(
            target=self._start, args=(theirs,), name="pshal-log-writer-start", daemon=True)
        self._starting.start()
        if self.ring is not None:
            self.ring.map_pages()

    def _start(self, theirs: Connection) -> None:
        """The background start (see the class docstring): start the writer, wait for it to
        say it is ready, place it on its CPU. An error is kept for :meth:`_ready`."""
        try:
            try:
                self._process.start()
            finally:
                theirs.close()
            try:
                answer = self._answer("ready")
            except LogError as exc:
                if "failed" in str(exc):
                    raise
                raise LogError(f"{exc}; a script that records needs the usual multiprocessing "
                               "guard `if __name__ == '__main__':` (or writer='inline')"
                               ) from None
            self._pid = int(answer[1])
            self._cpu = place_writer(self._pid)
            if self._cpu is not None:     # and the recording thread off it, until close
                thread = self._recording_thread
                try:
                    self._affinity = os.sched_getaffinity(thread)
                    os.sched_setaffinity(thread, self._affinity - {self._cpu})
                except OSError as exc:        # the recording thread has ended: nothing to do
                    self._affinity = None
                    log.debug("recording thread not placed", error=str(exc))
        except BaseException as exc:
            self._start_error = exc
        finally:
            if self.ring is not None:       # the writer has it mapped (or never will)
                self.ring.unlink()

    def _ready(self) -> None:
        """Wait until the writer is ready; raise why it could not start, if it could not."""
        starting = self._starting
        if starting is not None:
            starting.join()
            self._starting = None
        if self._start_error is not None:
            if self._dead is None:
                self._dead = str(self._start_error)
            error = self._start_error
            if isinstance(error, LogError):
                raise LogError(str(error))
            raise LogError(f"cannot write log {str(self.path)!r}: the log writer process "
                           f"could not start: {error!r}") from error

    @property
    def pid(self) -> int:
        """The writer's process id (waits until it is ready)."""
        self._ready()
        return self._pid

    @property
    def cpu(self) -> int | None:
        """The CPU the writer is kept on (None: wherever the OS puts it; waits until it is
        ready)."""
        self._ready()
        return self._cpu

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
        """Hand one batch of operations to the writer. ``frames``: the batch's
        frames in order that are not in the ring (each of its ``OP_FRAME`` operations giving
        the length of its frame in their place), sent joined in a second message: marshal
        would copy large bytes several times slower.

        With the ring, first waits while the writer is more than :data:`MAX_LAG_S` behind
        (so a crash of both processes loses little)."""
        self._ready()
        if self._dead is not None:
            raise self._failure("write")
        if self.ring is not None and self._unfinished:
            self._keep_up()
        try:
            self._conn.send_bytes(encode_batch(batch, bool(frames)))
            if frames:
                self._conn.send_bytes(b"".join(frames))
        except OSError:            # BrokenPipe / ConnectionReset: the writer is gone
            raise self._failure("write") from None
        self._sent += 1
        if self.ring is not None:
            self._unfinished.append((self._sent, time.monotonic()))

    def _keep_up(self) -> None:
        assert self.ring is not None
        unfinished = self._unfinished
        done = self.ring.progress()[1]
        while unfinished and unfinished[0][0] <= done:
            unfinished.popleft()
        late = time.monotonic() - MAX_LAG_S
        if unfinished and unfinished[0][1] < late:     # wait for every batch sent before
            number = max(n for n, sent in unfinished if sent < late)
            self._wait(lambda: self.ring is not None and self.ring.progress()[1] >= number)

    def _wait(self, ready: Any) -> None:
        """Wait until ``ready()`` (the writer's progress in the ring), checking it lives."""
        deadline = time.monotonic() + _ANSWER_S
        checked = time.monotonic()
        while not ready():
            now = time.monotonic()
            if now > deadline:
                self._dead = f"the log writer process made no progress in {_ANSWER_S:.0f} s"
                self._process.kill()
                raise LogError(f"cannot write log {str(self.path)!r}: {self._dead}")
            if now - checked > _POLL_S:
                checked = now
                if not self._alive() or self._conn.poll(0):
                    raise self._failure("write")
            time.sleep(_WAIT_S)

    def put_frame(self, data: bytes | memoryview, wait: bool = False) -> int | None:
        """Copy a frame into the ring; returns its position, or
        None: no ring, a frame larger than the ring (send it with the batch), or a full ring
        and not
        ``wait`` (send the batch that fills it, then put again with ``wait``: wait for
        the writer to consume)."""
        ring = self.ring
        if ring is None:
            return None
        position = ring.put(data)
        if position is None and wait and len(data) <= ring.capacity:
            self._ready()
            if self._dead is not None:
                raise self._failure("write")
            self._wait(lambda: ring.put(data) is not None)
            position = ring.head - len(data)
        return position

    def fits(self, size: int) -> bool:
        """Whether a frame of ``size`` bytes can go through the ring at all."""
        return self.ring is not None and size <= self.ring.capacity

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
            if not self._alive():
                raise self._failure("write")

    def _alive(self) -> bool:
        """Whether the writer still runs, asked of the OS: a forkserver's child is not ours,
        and multiprocessing takes it for dead once the forkserver has gone (a closed
        terminal's SIGHUP ends it while the writer, which ignores it, goes on)."""
        if self._process.is_alive():
            return True
        if not self._pid or self._method != "forkserver":
            return False
        try:
            os.kill(self._pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:       # pragma: no cover - a pid taken by another user's
            return False
        return True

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
            if self._process.pid is not None:   # started (it may have failed since)
                self._process.join(timeout=5.0)
                if self._process.is_alive():   # pragma: no cover - a writer stuck in the OS
                    self._process.kill()
                    self._process.join()
            if self.ring is not None:
                self.ring.close()
            self._restore_affinity()

    def _restore_affinity(self) -> None:
        if self._affinity is not None:
            with contextlib.suppress(OSError):
                os.sched_setaffinity(self._recording_thread, self._affinity)
            self._affinity = None

    def kill(self) -> None:
        """Stop the writer at once (tests: a writer that dies)."""
        self._ready()
        self._process.kill()
        self._process.join()


# -- the writer process -----------------------------------------------------------------------

def _reply(conn: Connection, *message: Any) -> None:
    with contextlib.suppress(OSError):   # the recording process is gone: nobody to tell
        conn.send_bytes(pickle.dumps(message, 5))


def serve(conn: Connection, path: str, metadata: dict[str, Any],
          options: dict[str, Any], ring: tuple[str, int] | None = None) -> None:
    """The writer process's main loop (see the module docstring). ``ring``: the name and
    capacity of the recording process's :class:`FrameRing`, if it made one."""
    shm: SharedMemory | None = None
    try:
        shm = None if ring is None else _attach_ring(ring[0])
    except OSError as exc:
        _reply(conn, "error", f"cannot map the frame ring: {exc}")
        return
    try:
        _serve(conn, path, metadata, options, shm, 0 if ring is None else ring[1])
    finally:
        if shm is not None:
            with contextlib.suppress(BufferError):   # a view held by a traceback: exiting
                shm.close()


def _serve(conn: Connection, path: str, metadata: dict[str, Any], options: dict[str, Any],
           shm: SharedMemory | None, capacity: int) -> None:
    from pshal.hal import logschema as ls
    from pshal.hal.geometry import Pose2d
    from pshal.hal.views import Views

    # Ctrl-C and a terminal's hang-up reach the whole process group: the recording process
    # decides (it stops the robots, then closes the log), not the writer.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGHUP, signal.SIG_IGN)
    stop = threading.Event()
    busy = [False]                   # applying a batch: finish it before stopping

    def on_term(signum: int, frame: FrameType | None) -> None:
        stop.set()
        if not busy[0]:
            raise SystemExit(0)

    signal.signal(signal.SIGTERM, on_term)
    try:
        rec = DirectWriter(path, metadata, **options)
    except Exception as exc:
        _reply(conn, "error", str(exc))
        return
    started_cpu = time.process_time()
    _reply(conn, "ready", multiprocessing.current_process().pid)
    devices: dict[int, tuple[str, str, dict[str, str], Views, str, str]] = {}
    commands: dict[int, tuple[str, str, dict[str, str], str]] = {}
    views: dict[str, Views] = {}
    write, dumps, encode_command = rec.write, ls.dumps, ls.encode_command
    decoders = ls.DECODERS
    frames_in: FrameSink | None = None
    ring = None if shm is None else shm.buf
    header = FrameRing.HEADER
    batches = consumed = 0
    idle_s = rec.flush_interval_s / 4
    sink = rec.sink
    assert isinstance(sink, McapSink)
    add = sink.write
    command_channels: dict[int, int] = {}    # cmd_vel key → channel id, once it has one
    tick_channel = 0

    def tick(t: float, stepped: list[bool] | None = None) -> int:
        """What ``rec.tick(t, stepped)`` does, without its drain; returns the tick's time in
        ns."""
        nonlocal tick_channel
        ns = ls.to_ns(t)
        rec.now = t
        rec.ticks += 1
        if stepped is None and tick_channel:
            add(tick_channel, _orjson_dumps({"t": t}, option=_OPTS), ns, ns)
            rec.messages += 1
        else:
            rec.write_json(ls.TICK_TOPIC, "pshal.Tick",
                           {"t": t} if stepped is None else {"t": t, "stepped": stepped}, ns)
            tick_channel = rec._channels[ls.TICK_TOPIC]
        return ns

    def cmd_vel_payload(vx: float, va: float, vy: float) -> bytes:
        """What ``ls.encode_command`` gives for a cmd_vel, directly."""
        return _orjson_dumps({"vx": vx, "va": va, "vy": vy}, option=_OPTS)

    cmd_keys: list[int] = []              # per robot index: its cmd_vel key (OP_LAYOUT)

    def put_command(key: int, ns: int, args: tuple[Any, ...]) -> None:
        """OP_COMMAND: a command on the channel of writer key ``key``."""
        channel = command_channels.get(key)
        if channel is None:      # the first on its channel: the ordinary path
            topic, schema, meta, name = commands[key]
            write(topic, schema, dumps(encode_command(name, args)), ns, ns, meta)
            if name == "cmd_vel":
                command_channels[key] = rec._channels[topic]
        else:                    # a cmd_vel on its known channel
            add(channel, cmd_vel_payload(*args), ns, ns)
            rec.messages += 1

    def journaled(journal: Any) -> None:
        """OP_CMDS: each command (tuples, or a journal's bytes: see
        :func:`hal.frames.journal_commands`) as OP_CMD_VEL on its robot's key, at the
        last tick."""
        ns = rec.now_ns
        if not isinstance(journal, list | tuple):    # a journal's bytes
            journal = journal_commands(journal)
        pending: list[tuple[int, bytes]] = []       # on known channels: added at once
        for i, vx, va, vy in journal:
            key = cmd_keys[i] if i < len(cmd_keys) else 0
            if not key:
                raise LogError(f"a journaled command of robot index {i}, which has no "
                               f"cmd_vel channel")
            channel = command_channels.get(key)
            if channel is None:      # the first on its channel, in order after the others
                add_pending(ns, pending)
                pending = []
                put_command(key, ns, (vx, va, vy))
            else:
                pending.append((channel, cmd_vel_payload(vx, va, vy)))
        add_pending(ns, pending)

    def add_pending(ns: int, pending: list[tuple[int, bytes]]) -> None:
        if pending:
            sink.write_many(ns, ns, pending)
            rec.messages += len(pending)

    try:
        while True:
            try:
                if not conn.poll(idle_s):
                    rec.flush_if_due()
                    continue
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
                if code == OP_TICK_FRAME:
                    _, t, position, size, journal = op
                    if journal:
                        journaled(journal)
                    ns = tick(t)
                    start = header + position % capacity
                    consumed = position + size
                    assert frames_in is not None, "a recording frame before its layout"
                    frames_in.write(bytes(ring[start:start + size]), ns)  # type: ignore[index]
                elif code == OP_FRAME:
                    if len(op) == 4:                     # in the ring
                        _, seen, position, size = op
                        start = header + position % capacity
                        block = bytes(ring[start:start + size])  # type: ignore[index]
                        consumed = position + size
                    else:                                # its length in ``frames``
                        _, seen, size = op
                        block = bytes(frames[offset:offset + size])
                        offset += size
                    assert frames_in is not None, "a recording frame before its layout"
                    frames_in.write(block, seen)
                elif code == OP_CMD_VEL:
                    put_command(op[1], op[2], op[3:])
                elif code == OP_COMMAND:
                    put_command(*op[1:])
                elif code == OP_TICK:
                    tick(*op[1:])
                elif code == OP_SAMPLE:
                    _, key, payload, ns, seen, view = op
                    topic, schema, meta, robot_views, interface, address = devices[key]
                    write(topic, schema, payload, ns, seen, meta)
                    if view:
                        robot_views.write(interface, address, topic, meta,
                                          decoders[interface](payload), ns, seen)
                elif code == OP_LAYOUT:
                    frames_in = FrameSink(rec, op[1], op[2], devices)
                    cmd_keys[:] = [keys.get("cmd_vel", 0) for keys in op[2]]
                elif code == OP_CMDS:
                    journaled(op[1])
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
                elif code == OP_ATTACHMENT:
                    _, name, blob, media_type, ns = op
                    sink.attachment(name, blob, media_type, ns)
                elif code == OP_FLUSH:
                    rec.flush()
                    _reply(conn, "flushed", rec.messages, rec.ticks)
                elif code == OP_CLOSE:
                    rec.close()
                    _reply(conn, "closed", rec.messages, rec.ticks,
                           time.process_time() - started_cpu)
                    return
                else:     # a recording process of another pshal version: never skip data
                    raise LogError(f"unknown log writer operation {code!r}")
            batches += 1
            if ring is not None:
                _U64X2.pack_into(ring, 0, consumed, batches)
            rec._dirty = True
            rec.flush_if_due()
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


class DirectWriter:
    """A log written straight into a :class:`~hal.sink.LogSink` (an
    :class:`~hal.sink.McapSink` unless ``sink`` is given): the writer process's, and the
    inline recorder's (under its lock). No queue, no thread: the caller calls
    :meth:`flush_if_due`. The options are the recorder's (see :class:`hal.recorder.Recorder`)."""

    def __init__(self, path: str | Path, metadata: Mapping[str, Any] | None, *,
                 flush_interval_s: float = 0.5, chunk_size: int = 1 << 20,
                 foxglove: bool = True, foxglove_hz: float | None = 1.0, zstd_level: int = -5,
                 time_offset_ns: int = 0, overwrite: bool = False, background: bool = False,
                 sink: LogSink | None = None) -> None:
        if not flush_interval_s > 0:
            raise ValueError(f"flush interval must be positive; got {flush_interval_s!r} s")
        self.sink: LogSink = sink if sink is not None else McapSink(
            path, overwrite=overwrite, chunk_size=chunk_size, zstd_level=zstd_level,
            background=background, time_offset_ns=time_offset_ns,
            library=f"pshal/{pshal_version()}")
        self.flush_interval_s = float(flush_interval_s)
        self.view_period_s: float | None = (
            None if not foxglove else 0.0 if foxglove_hz is None else 1.0 / foxglove_hz)
        self._channels: dict[str, int] = {}
        self.now: float | None = None
        self.ticks = 0
        self.messages = 0
        self._dirty = False
        self._last_flush = time.monotonic()
        self.sink.metadata(_ls.RUN_METADATA, run_record(metadata, time_offset_ns))
        self.sink.flush()

    @property
    def now_ns(self) -> int:
        return 0 if self.now is None else _ls.to_ns(self.now)

    def channel(self, topic: str, schema: str, metadata: Mapping[str, str]) -> int:
        """``topic``'s channel id, registered with the sink the first time."""
        channel = self._channels.get(topic)
        if channel is None:
            channel = self._channels[topic] = self.sink.channel(topic, schema, metadata)
        return channel

    def write(self, topic: str, schema: str, payload: bytes, log_ns: int,
              publish_ns: int | None = None, channel_metadata: Mapping[str, str] = {}
              ) -> None:
        channel = self.channel(topic, schema, channel_metadata)
        self.sink.write(channel, payload, log_ns, log_ns if publish_ns is None else publish_ns)
        self.messages += 1
        self._dirty = True

    def write_json(self, topic: str, schema: str, message: Any, log_ns: int,
                   publish_ns: int | None = None, channel_metadata: Mapping[str, str] = {}
                   ) -> None:
        self.write(topic, schema, _ls.dumps(message), log_ns, publish_ns, channel_metadata)

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        self.sink.metadata(name, data)

    def flush(self) -> None:
        self.sink.flush()
        self._dirty = False
        self._last_flush = time.monotonic()

    def flush_if_due(self) -> None:
        if self._dirty and time.monotonic() - self._last_flush >= self.flush_interval_s:
            self.flush()

    def close(self) -> None:
        self.sink.close()


class FrameSink:
    """Writes recording frames (decoded by the layout's codec into a
    :class:`~hal.frames.Frame`) into the writer process's recorder: the same messages, in
    the same order, as writing each sample the frame describes, encoded as its interface's
    codec does (skipping a device whose sample time has not changed),
    followed by the due Foxglove views that :class:`hal.recorder.Views` draws — with the
    channels, frame names and constant parts looked up once instead of per message, and one
    frame's messages (which share their times) added to the chunk in one call.

    ``keys``: per robot, the device key (of ``devices``: key → (topic, schema, meta,
    views, interface, address)) of each interface."""

    def __init__(self, rec: Any, layout: Mapping[str, Any], keys: Sequence[Mapping[str, int]],
                 devices: Mapping[int, tuple[str, str, dict[str, str], Any, str, str]]
                 ) -> None:
        from pshal.hal import logschema as ls
        self._rec = rec
        self._ls = ls
        self._count = int(layout["count"])
        self._lasers = layout.get("laser")
        self._cameras = layout.get("blobfinder")
        self._layout = dict(layout)
        self._codec = frame_codec(str(layout.get("codec")))
        self._devices = devices
        self._period = rec.view_period_s
        #: per interface, per robot: a _Slot (None: not recorded)
        self._slots: dict[str, list[_Slot | None]] = {
            interface: [None if keys[i].get(interface) is None
                        else _Slot(keys[i][interface], devices[keys[i][interface]])
                        for i in range(self._count)]
            for interface in FRAME_INTERFACES}

    def _sample_channel(self, slot: _Slot) -> int:
        slot.channel = self._rec.channel(slot.topic, slot.schema, slot.meta)
        return slot.channel

    def write(self, packed: bytes, seen: int | None) -> None:
        ls = self._ls
        frame = self._codec.decode(self._layout, packed)
        (_, t, truth, odometry, velocity, stall, ranges, intensity, beams, scan_id, blobs,
         fiducials) = frame
        ns = ls.to_ns(t)
        at = ns if seen is None else seen
        period = self._period
        due = -math.inf if period is None else t   # a view is due when next_view <= due
        ahead = 0.0 if period is None else period * (1.0 - 1e-9)
        dumps, opts = _orjson_dumps, _OPTS
        pack_groundtruth, pack_position2d, cdr = ls.pack_groundtruth, ls.pack_position2d, ls.CDR_LE
        pending: list[tuple[int, bytes]] = []
        add = pending.append
        slots = self._slots
        if truth is not None:
            for slot, (x, y, yaw) in zip(slots["groundtruth"], truth, strict=False):
                if slot is None or slot.t == t:
                    continue
                slot.t = t
                add((slot.channel or self._sample_channel(slot),
                     pack_groundtruth(cdr, t, x, y, yaw)))
                if slot.next_view <= due:
                    slot.next_view = t + ahead
                    self._view(slot, "groundtruth", pending, ns, at)
        if odometry is not None:
            for slot, (x, y, yaw), (vx, vy, va), st in zip(
                    slots["position2d"], odometry, velocity, stall, strict=True):
                if slot is None or slot.t == t:
                    continue
                slot.t = t
                add((slot.channel or self._sample_channel(slot), pack_position2d(
                    cdr, t, x, y, yaw, vx, vy, va, st != 0)))
                if slot.next_view <= due:
                    slot.next_view = t + ahead
                    self._view(slot, "position2d", pending, ns, at)
        lasers = self._lasers
        if ranges is not None and intensity is not None and lasers is not None:
            n = self._count
            m = len(intensity) // n if n else 0
            pack = ls.LASER_HEAD.pack
            rv, iv = memoryview(ranges), memoryview(intensity)
            step = 4 * beams
            for i, (slot, config) in enumerate(zip(slots["laser"], lasers, strict=True)):
                if config is None or slot is None or slot.t == t:
                    continue
                slot.t = t
                lo, hi, res, max_range = config
                add((slot.channel or self._sample_channel(slot), b"".join((
                    pack(t, lo, hi, res, max_range, scan_id, beams, m),
                    rv[step * i: step * (i + 1)], iv[m * i: m * (i + 1)]))))
                if slot.next_view <= due:
                    slot.next_view = t + ahead
                    self._view(slot, "laser", pending, ns, at)
        cameras = self._cameras
        if blobs is not None and cameras is not None:
            for slot, config, rows in zip(slots["blobfinder"], cameras, blobs, strict=False):
                if config is None or slot is None or slot.t == t:
                    continue
                slot.t = t
                width, height = config
                add((slot.channel or self._sample_channel(slot), dumps(
                    {"t": t, "width": width, "height": height,
                     "blobs": [dict(zip(BLOB_FIELDS, row, strict=True)) for row in rows]},
                    option=opts)))
        if fiducials is not None:
            for slot, items in zip(slots["fiducial"], fiducials, strict=False):
                if slot is None or slot.t == t:
                    continue
                slot.t = t
                add((slot.channel or self._sample_channel(slot), dumps({"t": t, "items": [
                    {"id": fid, "pose": pose, "upose": upose} for fid, pose, upose in items]},
                    option=opts)))
        if pending:
            rec = self._rec
            rec.sink.write_many(ns, at, pending)
            rec.messages += len(pending)
            rec._dirty = True

    def _view(self, slot: _Slot, interface: str, pending: list[tuple[int, bytes]], ns: int,
              at: int) -> None:
        """The Foxglove views of the sample just added (the last of ``pending``), drawn by
        the one implementation of them (:class:`hal.recorder.Views`), after the messages
        before them: a view is due about once a second per device, so decoding its sample
        again costs nothing that shows."""
        payload = pending[-1][1]
        rec = self._rec
        rec.sink.write_many(ns, at, pending)
        rec.messages += len(pending)
        pending.clear()
        slot.views.write(interface, slot.address, slot.topic, slot.meta,
                         self._ls.DECODERS[interface](payload), ns, at)


class _Slot:
    """One framed device in the writer: its channel and where its samples and views are."""

    __slots__ = ("address", "channel", "meta", "next_view", "schema", "t", "topic", "views")

    def __init__(self, key: int, device: tuple[str, str, dict[str, str], Any, str, str]
                 ) -> None:
        self.topic, self.schema, self.meta, self.views, _, self.address = device
        self.channel = 0                  # 0: not registered yet
        self.t: float | None = None       # time of the last sample written
        self.next_view = -1.0             # sample time (s) of the next view
