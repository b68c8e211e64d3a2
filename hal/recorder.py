"""Record any robot — simulated, real or replayed — to an MCAP log.

    backend, recorder = record_backend(SimBackend.from_file(None, seed=3), "run.mcap",
                                       {"world": "default", "seed": 3})
    controllers = [make_wander(r, rng, {}) for r, rng in zip(backend.robots, robot_rngs(3, 5))]
    with running(backend):                            # closing the backend closes the log
        LockstepRunner(backend, controllers).run(duration_s=60)

:func:`record_robot` wraps one :class:`~hal.robot.Robot`: the returned robot has the same
devices, each wrapped so that every *new* sample ``latest()`` returns (deduplicated by
timestamp and scan id) and every command (``set_cmd_vel``, ``set_motor_power``,
``set_odometry``, comms ``send``) is written to the log; received comms messages are written
as ``receive()`` hands them out. :func:`record_backend` wraps a whole backend and observes
the runner (:class:`hal.runner.RunObserver`, lockstep or fixed-rate alike): at every tick it
writes a tick marker (with the robots a fault policy holds) and polls every device, so the log
holds every sample even if the controller never read it, and a replay steps the controllers
at the recorded ticks. A wall-time backend's log is stamped with Unix-epoch time
(``wall_time=True``); files can be attached (``attachments``).

A backend that offers *recording frames* (a :class:`~hal.frames.FrameSource`; the simulator
is one) is recorded without wrapping its sample devices: after every step one frame carries
every robot's newest samples (the simulator's: one packed block its sensing kernel fills), so
every sample is logged (as with ``complete=True``) for a fraction of what wrapping
``latest()`` costs. Its velocity commands are logged from its command journal with each
tick's frame, in the order given and at the tick they were given in, instead of through a
wrapper per call; other commands and comms are always recorded by the wrappers.

Where the work happens and what a crash loses: :class:`Recorder`, :mod:`hal.logwriter`
(scripts that record with the writer process need the usual ``if __name__ == "__main__":``
guard). What goes where (topics, schemas, encodings, times): :mod:`hal.logschema`.

Thread safety: writes may come from any thread (a lock guards the writer). Signals are the
tools' (``tools.session.stop_on_signals``): a run stops at a tick boundary, and closing the
backend finishes the log.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from types import TracebackType
from typing import Any

import structlog

from pshal.hal import logschema as ls
from pshal.hal.backend import Backend, SteppedBackend
from pshal.hal.clock import Clock
from pshal.hal.errors import LogError, PshalError
from pshal.hal.frames import FRAME_INTERFACES, FrameSource
from pshal.hal.geometry import Pose2d, Size2d
from pshal.hal.interfaces import SPECS, CommsMessage
from pshal.hal.interfaces.spec import CommandSpec, InterfaceSpec, RequestSpec
from pshal.hal.logfile import open_log, refuse_input, replacing
from pshal.hal.logwriter import (
    OP_ATTACHMENT,
    OP_CMD_VEL,
    OP_CMDS,
    OP_COMMAND,
    OP_COMMAND_CH,
    OP_DEVICE,
    OP_FRAME,
    OP_LAYOUT,
    OP_METADATA,
    OP_SAMPLE,
    OP_TICK,
    OP_TICK_FRAME,
    OP_WRITE,
    DirectWriter,
    FrameRing,
    WriterProcess,
)
from pshal.hal.robot import Robot, parse_address
from pshal.hal.sink import LogSink, create_log, metadata_value
from pshal.hal.views import Views

log = structlog.get_logger(__name__)
_monotonic = time.monotonic
#: A recorded simulation's tick reads the clock (is a hand-over due?) every this many ticks.
_CHECK_TICKS = 8

#: Wall time (s) between two hand-overs to the writer process: what a ``kill -9`` of the
#: recording process can lose at most (plus what the writer had not yet written; see
#: :mod:`hal.logwriter`).
SEND_INTERVAL_S = 0.05

#: Footprint drawn for a robot whose position2d cannot tell its geometry (a Pioneer 3-DX).
DEFAULT_FOOTPRINT = Size2d(0.44, 0.38)


class Recorder:
    """An MCAP log being written. Also a :class:`~hal.decisions.DecisionSink`.

    ``metadata`` describes the run (world, configs, seed, …); it is stored as the MCAP
    metadata record ``pshal.run`` (non-string values as JSON) together with the pshal version
    and the creation time.

    The Foxglove viewing channels (LaserScan, poses, transforms) are written for at most
    ``foxglove_hz`` samples per second of log time per device (default 1 Hz: the views are
    JSON, and full-rate JSON scans would cost more than the simulation, see
    ``benchmarks/bench_mcap.py``; ``pshal log views`` adds views at any rate afterwards);
    ``foxglove_hz=None`` writes a view of every sample, ``foxglove=False`` no views and no
    scene. The exact pshal channels always get every sample.

    ``writer="process"`` (the default) hands each tick's samples and commands to a writer
    process (:mod:`hal.logwriter`, on a CPU of its own where there are two: ``place_writer``)
    that encodes them, draws the views, compresses and writes; ``start_method`` is its
    multiprocessing start method (default: forkserver where available, else spawn).
    ``writer="inline"`` does it all here, through a :class:`~hal.logwriter.DirectWriter`
    (what the writer process runs). The log is a valid MCAP file from the start: chunks are
    cut every ``flush_interval_s`` (0.5 s) of wall time, so a ``kill -9`` loses less than a
    second (``pshal log recover`` rebuilds the index).
    ``background_writer=True`` (inline only) compresses and writes closed chunks in a worker
    thread (see :mod:`hal.mcapwrite`); off by default because on a busy machine the thread
    hand-over cost more than it saved. ``zstd_level`` (default -5, one of zstd's fast levels):
    on these logs the writer's whole work per tick takes 11 % fewer instructions than at
    level -1 (valgrind), for files 3 % larger (``benchmarks/bench_writer.py``).

    ``path`` must not exist (a :class:`LogError` says so: a log is never overwritten by
    accident); ``overwrite=True`` replaces an existing file. ``sink`` (inline only): a
    :class:`~hal.sink.LogSink` of one's own to write to instead of the MCAP file at
    ``path`` (a live view); ``time_offset_ns`` is added to every message time (see
    :func:`record_backend`'s ``wall_time``).
    """

    def __init__(
        self,
        path: str | Path,
        metadata: Mapping[str, Any] | None = None,
        *,
        flush_interval_s: float = 0.5,
        chunk_size: int = 1 << 20,
        foxglove: bool = True,
        foxglove_hz: float | None = 1.0,
        background_writer: bool = False,
        zstd_level: int = -5,
        writer: str = "process",
        start_method: str | None = None,
        overwrite: bool = False,
        time_offset_ns: int = 0,
        sink: LogSink | None = None,
    ) -> None:
        if writer not in ("process", "inline"):
            raise ValueError(f"writer must be 'process' or 'inline'; got {writer!r}")
        if sink is not None and writer != "inline":
            raise ValueError("a sink of one's own is written in this process: writer='inline'")
        if not flush_interval_s > 0:
            raise ValueError(f"flush interval must be positive; got {flush_interval_s!r} s")
        self.path = Path(path)
        self._time_offset_ns = int(time_offset_ns)
        if foxglove_hz is not None and not foxglove_hz > 0:
            raise ValueError(f"foxglove_hz must be positive or None; got {foxglove_hz!r}")
        self.foxglove = foxglove
        self.view_period_s: float | None = (
            None if not foxglove else 0.0 if foxglove_hz is None else 1.0 / foxglove_hz)
        """Log time (s) between two Foxglove views of a device; None: no views."""
        self.flush_interval_s = float(flush_interval_s)
        self._lock = threading.Lock()
        self._closed = False
        self.now: float | None = None
        """Time of the last tick (s), the time commands are logged at; None before one."""
        self.hot = False
        """Commands go straight into the writer process's batch at ``now_ns`` (a tick has
        been marked, the log is open)."""
        self._messages = 0
        self.ticks = 0
        self.quiet = False
        """No "log closed" line (``add_views``' temporary file)."""
        self._keys = 0
        self._decision_channels: dict[str, tuple[str, dict[str, str]]] = {}
        """Per robot: the topic and channel metadata of its decisions."""
        self._proc: WriterProcess | None = None
        self._batch: deque[tuple[Any, ...]] | None = None
        """The writer process's next batch of operations (None: inline writer)."""
        self._loose_frames = 0
        """Frames in the batch that are not in the writer process's ring."""
        self._ring: FrameRing | None = None
        """The writer process's shared-memory frame ring (None: none, or inline)."""
        if writer == "process":
            # What the writer would find wrong at its start is found here, at once: the writer
            # starts in the background (WriterProcess) and says so only at the first hand-over.
            metadata = {str(k): metadata_value(v) for k, v in (metadata or {}).items()}
            create_log(self.path, overwrite).close()   # created here; the writer opens it again
            self._proc = WriterProcess(self.path, metadata, {
                "flush_interval_s": flush_interval_s, "chunk_size": chunk_size,
                "foxglove": foxglove, "foxglove_hz": foxglove_hz, "zstd_level": zstd_level,
                "time_offset_ns": time_offset_ns,
                "overwrite": True,            # the file this recorder has just created
            }, start_method)
            self._batch = deque()
            self._ring = self._proc.ring
            self._countdown = _CHECK_TICKS
            self._last_send = _monotonic()
            self._last_tick = self._last_send
            self._stop = threading.Event()
            self._flusher = threading.Thread(target=self._send_loop, name="pshal-log-send",
                                             daemon=True)
            self._flusher.start()
            return
        self._direct = DirectWriter(
            self.path, metadata, flush_interval_s=flush_interval_s, chunk_size=chunk_size,
            foxglove=foxglove, foxglove_hz=foxglove_hz, zstd_level=zstd_level,
            time_offset_ns=time_offset_ns, overwrite=overwrite, background=background_writer,
            sink=sink)
        """The inline writer (under ``_lock``): an MCAP file at ``path``, or the sink given."""
        self._stop = threading.Event()
        self._flusher = threading.Thread(target=self._flush_loop, name="pshal-log-flush",
                                         daemon=True)
        self._flusher.start()

    # -- low level ------------------------------------------------------------------------
    @contextmanager
    def _critical(self) -> Iterator[None]:
        with self._lock:
            if self._closed:
                raise LogError(f"log {str(self.path)!r} is closed")
            yield

    @property
    def sink(self) -> LogSink:
        """Where the inline writer writes: an MCAP file at ``path``, or the sink given."""
        return self._direct.sink

    @property
    def messages(self) -> int:
        """Messages written (with the writer process: as of its last flush or close)."""
        return self._direct.messages if self._batch is None else self._messages

    def write(self, topic: str, schema: str, payload: bytes, log_ns: int,
              publish_ns: int | None = None, channel_metadata: Mapping[str, str] = {}
              ) -> None:
        """Append one message (already encoded for ``schema``) on ``topic``: into the writer
        process's batch (handed over every ``SEND_INTERVAL_S`` or 4096 operations), or
        written at once (inline)."""
        batch = self._batch
        if batch is None:
            with self._critical():
                self._direct.write(topic, schema, payload, log_ns, publish_ns, channel_metadata)
            return
        if self._closed:
            raise LogError(f"log {str(self.path)!r} is closed")
        batch.append((OP_WRITE, topic, schema, payload, log_ns,
                      log_ns if publish_ns is None else publish_ns, channel_metadata))
        if len(batch) >= 4096:
            self.drain()

    def _send_locked(self) -> None:
        batch = self._batch
        if batch:
            assert self._proc is not None
            # popleft, never swap lists: another thread may be appending right now
            popleft = batch.popleft
            frames: list[bytes] = []
            if not self._loose_frames:       # the frames are in the ring (or none)
                ops = [popleft() for _ in range(len(batch))]
            else:
                self._loose_frames = 0
                ops = []
                add, keep = ops.append, frames.append
                for _ in range(len(batch)):
                    op = popleft()
                    if op[0] == OP_FRAME and len(op) == 3:
                        keep(op[2])
                        op = (OP_FRAME, op[1], len(op[2]))
                    add(op)
            self._last_send = _monotonic()
            self._proc.send(ops, frames)

    def drain(self) -> None:
        """Hand the batch to the writer process (inline: flush if the interval is over)."""
        with self._lock:
            if self._closed:
                pass
            elif self._batch is not None:
                self._send_locked()
            else:
                self._direct.flush_if_due()

    def _key(self, op: tuple[Any, ...]) -> int:
        """A new channel key for the writer process, announced by ``op`` (with ``op[1]``
        left for the key)."""
        assert self._batch is not None
        if self._closed:
            raise LogError(f"log {str(self.path)!r} is closed")
        self._keys += 1
        self._batch.append((op[0], self._keys, *op[1:]))
        return self._keys

    def device_key(self, topic: str, schema: str, meta: Mapping[str, str], robot: str,
                   interface: str, address: str, mount: Pose2d | None) -> int:
        """Announce a device's sample channel to the writer process (which draws its views
        from the samples marked for one); returns the key of :data:`OP_SAMPLE` operations."""
        return self._key((OP_DEVICE, topic, schema, dict(meta), robot, interface, address,
                          None if mount is None else (mount.x, mount.y, mount.yaw)))

    def command_key(self, topic: str, schema: str, meta: Mapping[str, str], command: str
                    ) -> int:
        """Announce a command channel to the writer process; the key of :data:`OP_COMMAND`."""
        return self._key((OP_COMMAND_CH, topic, schema, dict(meta), command))

    def frame_layout(self, layout: Mapping[str, Any], keys: Sequence[Mapping[str, int]]
                     ) -> None:
        """Announce a backend's recording-frame layout (see
        :class:`~hal.frames.FrameSource`) and each robot's device keys by interface."""
        assert self._batch is not None
        self._batch.append((OP_LAYOUT, dict(layout), [dict(k) for k in keys]))

    def frame(self, frame: memoryview | bytes) -> None:
        """Log one recording frame (a :class:`~hal.frames.FrameSource`'s block of bytes),
        observed at the last tick (or, before the first tick, at the samples' own time)."""
        batch = self._batch
        assert batch is not None
        if self._closed:
            raise LogError(f"log {str(self.path)!r} is closed")
        seen = None if self.now is None else self.now_ns
        proc = self._proc
        assert proc is not None
        position = proc.put_frame(frame)
        if position is None and proc.fits(len(frame)):   # the ring is full
            self.drain()                 # what fills it goes to the writer, then wait
            position = proc.put_frame(frame, wait=True)
        if position is None:             # sent apart from the batch (WriterProcess.send)
            batch.append((OP_FRAME, seen, bytes(frame)))
            self._loose_frames += 1
        else:                            # in the shared-memory ring: only where it is
            batch.append((OP_FRAME, seen, position, len(frame)))

    def commands(self, journal: Sequence[tuple[int, float, float, float]] | bytes) -> None:
        """Log a backend's velocity commands (robot index, vx, va, vy, in the order given;
        or a journal's bytes, see :func:`hal.frames.journal_commands`)
        at the last tick, each on its robot's cmd_vel channel (announced in
        :meth:`frame_layout`'s keys as ``"cmd_vel"``). The writer process only."""
        if len(journal):
            if self._closed:
                raise LogError(f"log {str(self.path)!r} is closed")
            assert self._batch is not None
            self._batch.append((OP_CMDS, journal))

    @property
    def now_ns(self) -> int:
        """:attr:`now` in integer ns (0 before the first tick)."""
        t = self.now
        if t is None:
            return 0
        return round(t * 1e9) if 0.0 <= t < 1e10 else ls.to_ns(t)

    def tick_packed(self, t: float, frame: memoryview | None, commands: bytes) -> None:
        """:meth:`commands` (a journal's bytes: those given since the last tick), :meth:`tick`
        at ``t`` (s), then :meth:`frame` (if not None), in one operation for the writer
        process: what a :class:`~hal.frames.FrameSource` calls after each step
        (``record_ticks``).

        The hot path of a recorded simulation: a frame that fits in the ring costs one copy
        and one tuple here, and a clock read every few ticks."""
        ring = self._ring
        head = None
        if (ring is not None and frame is not None and not self._closed
                and t.__class__ is float and 0.0 <= t < 1e10):   # never a numpy scalar
            head = ring.put(frame)
        if head is None:                 # no ring, full, closed, or no frame: step by step
            self.commands(commands)
            self.tick(t)
            if frame is not None:
                self.frame(frame)
            return
        self.now = t
        self.ticks += 1
        self.hot = True
        self._batch.append(  # type: ignore[union-attr]
            (OP_TICK_FRAME, t, head, len(frame), commands))  # type: ignore[arg-type]
        # The clock is read every _CHECK_TICKS ticks (a send is due every SEND_INTERVAL_S;
        # between ticks slower than that the send thread hands over).
        self._countdown -= 1
        if self._countdown <= 0:
            self._countdown = _CHECK_TICKS
            self._last_tick = now = _monotonic()
            if (now - self._last_send >= SEND_INTERVAL_S
                    or len(self._batch) >= 4096):  # type: ignore[arg-type]
                self.drain()

    def write_json(self, topic: str, schema: str, message: Any, log_ns: int,
                   publish_ns: int | None = None, channel_metadata: Mapping[str, str] = {}
                   ) -> None:
        self.write(topic, schema, ls.dumps(message), log_ns, publish_ns, channel_metadata)

    def add_metadata(self, name: str, data: Mapping[str, Any]) -> None:
        """An MCAP metadata record (values that are not strings are stored as JSON)."""
        with self._critical():
            values = {str(k): metadata_value(v) for k, v in data.items()}
            if self._batch is not None:
                self._batch.append((OP_METADATA, name, values))
            else:
                self._direct.add_metadata(name, values)

    def add_attachment(self, name: str, data: bytes, media_type: str = "text/plain") -> None:
        """Store a file in the log (an MCAP attachment: the world or robot file, the
        controller's resolved options), stamped with the last tick's time."""
        with self._critical():
            ns = self.now_ns + self._time_offset_ns
            if self._batch is not None:
                self._batch.append((OP_ATTACHMENT, name, bytes(data), media_type, ns))
            else:
                self._direct.sink.attachment(name, bytes(data), media_type, ns)

    def _flush_locked(self) -> None:
        if self._proc is not None:
            self._send_locked()
            self._proc.flush()
            self._messages = self._proc.messages
        else:
            self._direct.flush()

    def flush(self) -> None:
        """Cut the current chunk and hand everything to the OS (survives ``kill -9``)."""
        with self._critical():
            self._flush_locked()

    def _send_loop(self) -> None:
        """The writer process's hand-over between ticks: a recording that pauses for
        ``SEND_INTERVAL_S`` (while ticks come, each hands over when it is due, so this
        thread never works inside another run's timing, as in ``bench_mcap``)."""
        while not self._stop.wait(SEND_INTERVAL_S):
            now = _monotonic()
            if (self._batch and now - self._last_send >= SEND_INTERVAL_S
                    and now - self._last_tick >= SEND_INTERVAL_S):
                with self._lock:
                    if self._closed:
                        return
                    try:
                        self._send_locked()
                    except LogError as exc:    # the next write or close raises it too
                        log.error("log hand-over failed", path=str(self.path),
                                  error=str(exc))
                        return

    def _flush_loop(self) -> None:
        while not self._stop.wait(self.flush_interval_s / 4):
            with self._lock:
                if not self._closed:
                    try:
                        self._direct.flush_if_due()
                    except Exception as exc:   # the next write or close raises it too
                        log.error("log flush failed", path=str(self.path), error=str(exc))
                        return

    def close(self) -> None:
        """Write the summary and index and close the file. Safe to call more than once."""
        if self._closed:
            return
        self._stop.set()
        proc = self._proc
        with self._lock:
            if self._closed:
                return
            self._closed = True
            self.hot = False
            if proc is None:
                self._direct.close()
            else:
                try:
                    self._send_locked()
                finally:
                    proc.close()
                    self._messages = proc.messages
        if self._flusher is not threading.current_thread():
            self._flusher.join(timeout=2.0)
        if not self.quiet:
            log.debug("log closed", path=str(self.path), messages=self.messages,
                      ticks=self.ticks, writer_pid=proc and proc.pid,
                      writer_cpu_s=proc and round(proc.cpu_s, 3))

    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def writer_cpu_s(self) -> float | None:
        """CPU time (s) the writer process used (once closed); None for the inline writer."""
        return None if self._proc is None else self._proc.cpu_s

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    # -- what tools and controllers call ---------------------------------------------------
    def tick(self, t: float, stepped: Sequence[bool] | None = None) -> None:
        """Mark one step of the controllers at time ``t`` (s): commands that follow are logged
        at ``t`` and samples observed from now on become visible at ``t`` in a replay.
        ``stepped``: which robots' controllers are stepped (None: all; logged only when some
        are not, so that a replay steps the same ones)."""
        ns = ls.to_ns(t)
        self.now = t
        self.ticks += 1
        held = None if stepped is None or all(stepped) else [bool(s) for s in stepped]
        if self._batch is not None:
            if self._closed:
                raise LogError(f"log {str(self.path)!r} is closed")
            self.hot = True
            batch = self._batch
            # never a numpy scalar (marshal)
            batch.append((OP_TICK, float(t)) if held is None else (OP_TICK, float(t), held))
            # One hand-over per SEND_INTERVAL_S of wall time (or 4096 operations): a pipe
            # write costs ~10 µs of system time whatever its size, so a fast simulation
            # sends many ticks at once; a slow one still every tick or so. Between ticks
            # the send thread hands over what waits longer than that.
            self._last_tick = now = _monotonic()
            if len(batch) >= 4096 or now - self._last_send >= SEND_INTERVAL_S:
                self.drain()
            return
        self.write_json(ls.TICK_TOPIC, "pshal.Tick",
                        {"t": t} if held is None else {"t": t, "stepped": held}, ns)
        self.drain()

    def decision(self, robot_name: str, t: float, **fields: Any) -> None:
        """Log one decision of ``robot_name``'s controller at ``t`` (s) on
        ``/<robot>/decisions`` (see :class:`hal.decisions.DecisionSink`)."""
        if "robot" in fields or "t" in fields:
            raise ValueError("decision fields may not be called 'robot' or 't'")
        channel = self._decision_channels.get(robot_name)
        if channel is None:
            channel = self._decision_channels[robot_name] = (
                ls.decision_topic(robot_name), {"robot": robot_name})
        ns = ls.to_ns(t)
        self.write(channel[0], "pshal.Decision", ls.dumps({"robot": robot_name, "t": t, **fields}),
                   ns, ns, channel[1])

    def log_text(self, message: str, t: float | None = None, level: int = 2,
                 name: str = "pshal") -> None:
        """A line on ``/log`` (foxglove.Log; level 1 debug … 5 fatal) at ``t`` (default: the
        last tick); nothing without Foxglove channels."""
        if not self.foxglove:
            return
        ns = ls.to_ns(t if t is not None else (self.now or 0.0))
        self.write_json(ls.LOG_TOPIC, "foxglove.Log", ls.fox_log(ns, level, message, name), ns)

    def scene(self, scene: ls.SceneDescription | None,
              robots: Sequence[tuple[str, Size2d, int | None]], t: float = 0.0) -> None:
        """Draw the world (arena, beacons) and the robots on ``/scene`` (foxglove.SceneUpdate)."""
        if not self.foxglove:
            return
        ns = ls.to_ns(t)
        self.write_json(ls.SCENE_TOPIC, "foxglove.SceneUpdate",
                        ls.fox_scene_update(scene, list(robots), ns), ns)


# -- recording robots ---------------------------------------------------------------------

class _Recorded:
    """A device wrapper: the HAL methods are overridden; anything else passes through."""

    interface = ""

    def __init__(self, inner: Any, owner: RecordedRobot, address: str) -> None:
        self._inner = inner
        self._owner = owner
        self.address = address
        self._last: Any = None
        self._last_key: Any = None
        self.topic = ls.sample_topic(owner.name, address)
        self.schema = ls.SAMPLE_SCHEMAS[self.interface]
        self.encode = ls.ENCODERS.get(self.interface, bytes)
        self.meta = {"robot": owner.name, "address": address}
        self.next_view = -math.inf          # sample time (s) of the next Foxglove view
        self.key = 0                        # channel key in the writer process (0: none)
        self._where = f"robot {owner.name!r} {address}"

    @property
    def connected(self) -> bool:
        return bool(self._inner.connected)

    def age_s(self) -> float | None:
        age: float | None = self._inner.age_s()
        return age

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__") or name == "_inner":
            raise AttributeError(name)
        return getattr(self._inner, name)

    def latest(self) -> Any:
        sample = self._inner.latest()
        if sample is None or sample is self._last:
            return sample
        self._last = sample
        key = (sample.timestamp, getattr(sample, "id", None))
        if key != self._last_key:
            self._last_key = key
            self._owner._record_sample(self, sample)
        return sample

    def __repr__(self) -> str:
        return f"Recorded({self._inner!r})"


def _recorded_command(command: CommandSpec) -> Callable[..., None]:
    """A wrapper's method for ``command``: validated by the spec's check (the one every
    backend uses, so a refused command reaches neither the device nor the log), passed on,
    then logged as the spec's argument tuple."""
    method, name, check = command.method, command.name, command.check

    def call(self: _Recorded, *args: Any) -> None:
        recorded = check(*args, where=self._where)
        getattr(self._inner, method)(*args)
        self._owner._record_command(self.address, name, recorded)

    call.__name__ = method
    call.__doc__ = f"``{method}``, logged on ``<address>/{name}``."
    return call


def _passed_request(request: RequestSpec) -> Callable[[_Recorded], Any]:
    name = request.name

    def call(self: _Recorded) -> Any:
        return getattr(self._inner, name)()

    call.__name__ = name
    return call


def recorded_class(spec: InterfaceSpec) -> type[_Recorded]:
    """The recorder's wrapper of a device of ``spec``'s interface: samples logged as they are
    read (``latest``), every command of the spec logged on its channel, requests passed on
    (their answers are noted once, in the robot's metadata)."""
    namespace: dict[str, Any] = {"interface": spec.name, "__doc__": f"A recorded {spec.name}."}
    for command in spec.commands:
        namespace[command.method] = _recorded_command(command)
    for request in spec.requests:
        namespace[request.name] = _passed_request(request)
    return type(f"Recorded_{spec.name}", (_Recorded,), namespace)


_GENERIC: dict[str, type[_Recorded]] = {name: recorded_class(spec) for name, spec in SPECS.items()}


_GenericPosition2d: Any = _GENERIC["position2d"]
_GenericComms: Any = _GENERIC["comms"]


class _RecordedPosition2d(_GenericPosition2d):
    """The generic position2d wrapper with the measured hot path of ``set_cmd_vel``."""

    interface = "position2d"
    cmd_vel_key = 0                 # the writer process's cmd_vel channel, once announced

    def __init__(self, inner: Any, owner: RecordedRobot, address: str) -> None:
        super().__init__(inner, owner, address)
        self._rec = owner.recorder
        self._append = None if owner.recorder._batch is None else owner.recorder._batch.append

    def set_cmd_vel(self, vx: float, va: float, vy: float = 0.0) -> None:
        self._inner.set_cmd_vel(vx, va, vy)
        key = self.cmd_vel_key
        if key:
            rec = self._rec
            if rec.hot:
                # the hot path (a writer process, at a tick): one append of plain floats
                self._append((OP_CMD_VEL, key, rec.now_ns,  # type: ignore[misc]
                              float(vx), float(va), float(vy)))
                return
        owner = self._owner
        owner._record_command(self.address, "cmd_vel", (float(vx), float(va), float(vy)))
        if owner.recorder._batch is not None and owner._clock is None:
            self.cmd_vel_key = owner._commands[(self.address, "cmd_vel")][3]

    def reset_odometry(self) -> None:
        # REQ_RESET_ODOM is SET_ODOM to (0, 0, 0): logged as that, so a log needs no new
        # command and its replay compares the same way.
        self._inner.reset_odometry()
        self._owner._record_command(self.address, "set_odometry", (0.0, 0.0, 0.0))


class _RecordedComms(_GenericComms):
    """The generic comms wrapper, whose messages are received, not polled."""

    interface = "comms"

    @property
    def robot_id(self) -> int:
        return int(self._inner.robot_id)

    @property
    def dropped(self) -> int:
        return int(self._inner.dropped)

    def receive(self) -> tuple[CommsMessage, ...]:
        messages: tuple[CommsMessage, ...] = self._inner.receive()
        if messages:
            dropped = int(self._inner.dropped)
            for message in messages:
                self._owner._record_comms(self, message, dropped)
        return messages

    def latest(self) -> Any:
        raise AttributeError("comms has no latest(); use receive()")


#: Interface → the recorder's wrapper class: the generic one of its spec, but for the two
#: that add to it.
_WRAPPERS: dict[str, type[_Recorded]] = _GENERIC | {
    "position2d": _RecordedPosition2d,
    "comms": _RecordedComms,
}

#: Interfaces drawn in Foxglove (polled at the view rate so a robot is drawn even if its
#: controller never reads its pose).
_VIEWED = ("groundtruth", "position2d", "laser")


class RecordedRobot(Robot):
    """A robot whose devices write what passes through them to a :class:`Recorder`.

    ``inner`` is the wrapped robot. :meth:`poll` reads every device once (not comms, whose
    inbox belongs to the controller) so samples the controller skips are logged too;
    :meth:`poll_views` reads only the devices drawn in Foxglove whose view is due.
    """

    def __init__(self, robot: Robot, recorder: Recorder, *, clock: Clock | None = None,
                 index: int | None = None, count: int | None = None,
                 framed: bool = False) -> None:
        self.inner = robot
        self.recorder = recorder
        self.name = robot.name
        self._clock = clock
        self._last_time: float | None = None
        self._mounts: dict[str, Pose2d] = {}
        self._commands: dict[tuple[str, str], tuple[str, str, dict[str, str], int]] = {}
        self._before_command: Callable[[], None] | None = None
        self._footprint = DEFAULT_FOOTPRINT
        wrapped: dict[str, _Recorded] = {}
        for address in robot.addresses:
            interface, _ = parse_address(address)
            wrapped[address] = _WRAPPERS[interface](robot.device(address), self, address)
        super().__init__(robot.name, robot.id, wrapped)
        pollable = [d for d in wrapped.values() if d.interface != "comms"]
        pollable.sort(key=lambda d: d.interface != "groundtruth")  # truth first: tf
        self.framed: dict[str, _Recorded] = {}
        """Devices whose samples come from the backend's recording frames, by interface."""
        if framed:
            for device in pollable:
                if (device.interface in FRAME_INTERFACES
                        and device.address == f"{device.interface}:0"):
                    self.framed[device.interface] = device
                    device.latest = device._inner.latest    # type: ignore[method-assign]
        self._describe(index, count)
        self._views = Views(recorder, self.name, self._mounts)
        if recorder._batch is not None:
            for device in pollable:
                device.key = recorder.device_key(
                    device.topic, device.schema, device.meta, self.name, device.interface,
                    device.address, self._mounts.get(device.address))
        pollable = [d for d in pollable if d.interface not in self.framed]
        self._pollable = pollable
        self._viewed = [d for d in pollable if d.interface in _VIEWED]

    def _describe(self, index: int | None, count: int | None) -> None:
        info: dict[str, Any] = {"name": self.name, "id": self.id,
                                "index": self.id if index is None else index,
                                "addresses": list(self.addresses)}
        if count is not None:
            info["count"] = count
        for address in self.addresses:
            interface, _ = parse_address(address)
            device = self.inner.device(address)
            try:
                for request in SPECS[interface].requests:
                    answer = getattr(device, request.name)()
                    info[f"{address}.{request.name}"] = request.encode(answer)
                    if interface == "laser":
                        self._mounts[address] = answer
                    elif address == "position2d:0":
                        self._footprint = answer.size
                if interface == "comms":
                    info[f"{address}.robot_id"] = int(device.robot_id)
            except (PshalError, AttributeError, NotImplementedError) as exc:
                log.debug("device description unavailable", robot=self.name, address=address,
                          error=str(exc))
        self.recorder.add_metadata(ls.ROBOT_METADATA_PREFIX + self.name, info)

    @property
    def footprint(self) -> Size2d:
        return self._footprint

    def poll(self) -> None:
        """Read every device (comms excepted) so each new sample is logged."""
        for device in self._pollable:
            device.latest()

    def poll_views(self, t: float) -> None:
        """Read the devices drawn in Foxglove whose next view is due at time ``t`` (s)."""
        for device in self._viewed:
            if t >= device.next_view:
                device.latest()

    # -- writing --------------------------------------------------------------------------
    def _seen(self, sample_time: float) -> float:
        if self._clock is not None:
            return self._clock.now()
        now = self.recorder.now
        return sample_time if now is None else now

    def _record_sample(self, device: _Recorded, sample: Any) -> None:
        rec = self.recorder
        t = sample.timestamp
        ns = round(t * 1e9) if 0.0 <= t < 1e10 else ls.to_ns(t)   # to_ns raises if bad
        if self._clock is not None:
            seen = ls.to_ns(self._clock.now())
        else:
            now = rec.now
            seen = ns if now is None else rec.now_ns
        last = self._last_time
        if last is None or t > last:
            self._last_time = t
        period = rec.view_period_s
        view = period is not None and t >= device.next_view
        if view:
            device.next_view = t + period * (1.0 - 1e-9)   # type: ignore[operator]
        batch = rec._batch
        if batch is not None:            # the writer process draws the view
            if rec._closed:
                raise LogError(f"log {str(rec.path)!r} is closed")
            batch.append((OP_SAMPLE, device.key, device.encode(sample), ns, seen, view))
            return
        rec.write(device.topic, device.schema, device.encode(sample), ns, seen, device.meta)
        if view:
            self._view(device, sample, ns, seen)

    def _view(self, device: _Recorded, sample: Any, ns: int, seen: int) -> None:
        self._views.write(device.interface, device.address, device.topic, device.meta, sample,
                          ns, seen)

    def _record_comms(self, device: _Recorded, message: CommsMessage, dropped: int) -> None:
        seen = self._seen(message.timestamp)
        self.recorder.write_json(device.topic, "pshal.CommsMessage",
                                 ls.encode_comms(message, dropped), ls.to_ns(message.timestamp),
                                 ls.to_ns(seen), device.meta)

    def _command_channel(self, address: str, command: str, args: tuple[Any, ...]
                         ) -> tuple[str, str, dict[str, str], int]:
        """The channel of ``command`` on ``address`` (topic, schema, metadata, writer key),
        announced the first time (``args``, a sample of its arguments, are checked)."""
        key = (address, command)
        channel = self._commands.get(key)
        if channel is None:
            rec = self.recorder
            topic = ls.command_topic(self.name, address, command)
            schema = ls.COMMAND_SCHEMAS[command]
            meta = {"robot": self.name, "address": address, "command": command}
            ls.encode_command(command, args)          # an unknown command fails here
            number = (rec.command_key(topic, schema, meta, command)
                      if rec._batch is not None else 0)
            channel = self._commands[key] = (topic, schema, meta, number)
        return channel

    def journal_cmd_vel(self, flush: Callable[[], None]) -> int:
        """Leave ``position2d:0``'s velocity commands to the backend's command journal (see
        :class:`RecordingBackend`): its ``set_cmd_vel`` is the backend's own from now on.
        ``flush`` logs the journal so far (called before any other command, to keep their
        order). Returns the cmd_vel channel's writer key (0: no position2d:0 in frames)."""
        device = self.framed.get("position2d")
        if device is None or self.recorder._batch is None:
            return 0
        self._before_command = flush
        device.set_cmd_vel = device._inner.set_cmd_vel  # type: ignore[attr-defined]
        return self._command_channel(device.address, "cmd_vel", (0.0, 0.0, 0.0))[3]

    def _record_command(self, address: str, command: str, args: tuple[Any, ...]) -> None:
        rec = self.recorder
        if self._before_command is not None:
            self._before_command()
        if self._clock is not None:
            ns = ls.to_ns(self._clock.now())
        elif rec.now is not None:
            ns = rec.now_ns
        else:
            ns = ls.to_ns(self._last_time or 0.0)
        topic, schema, meta, number = self._command_channel(address, command, args)
        batch = rec._batch
        if batch is not None:
            if rec._closed:
                raise LogError(f"log {str(rec.path)!r} is closed")
            batch.append((OP_COMMAND, number, ns, args))
            return
        rec.write(topic, schema, ls.dumps(ls.encode_command(command, args)), ns, ns, meta)


def record_robot(robot: Robot, recorder: Recorder, *, clock: Clock | None = None,
                 index: int | None = None, count: int | None = None,
                 framed: bool = False) -> RecordedRobot:
    """Wrap ``robot`` so everything its devices hand out is logged: each new sample that
    ``latest()`` returns, each message ``receive()`` returns, each command.

    Commands are logged at ``clock.now()`` if a clock is given, else at the recorder's last
    tick, else at the newest sample time seen. ``index``/``count`` are the robot's place in
    its run (for the per-robot random streams a replay recreates; default: its id).
    ``framed``: the samples of its ``<interface>:0`` devices of
    :data:`hal.frames.FRAME_INTERFACES` come from the backend's recording frames (see
    :class:`RecordingBackend`), so those devices are not wrapped."""
    return RecordedRobot(robot, recorder, clock=clock, index=index, count=count,
                         framed=framed)


# -- recording backends -------------------------------------------------------------------

def uses_frames(backend: Any, recorder: Recorder) -> bool:
    """Whether ``recorder`` can take ``backend``'s recording frames (it is a
    :class:`~hal.frames.FrameSource`, and the writer process decodes them)."""
    return recorder._batch is not None and isinstance(backend, FrameSource)


class RecordingBackend:
    """A backend whose robots are recorded (see :func:`record_backend`); it observes the runner
    (:attr:`run_observers`, :class:`hal.runner.RunObserver`): at every tick it marks the tick
    (with the robots the runner steps) and logs the devices' new samples. Everything else —
    the simulator's ``timing``, a hardware backend's ``robots_to_step``, ``health`` and
    ``resume`` — is the inner backend's, passed through.

    A :class:`~hal.frames.FrameSource` (the simulator) hands the recorder each step itself
    (``record_ticks``): its ticks cost the runner nothing more."""

    def __init__(self, inner: Backend, recorder: Recorder,
                 scene: ls.SceneDescription | None = None, *, complete: bool = False,
                 frames: bool = True) -> None:
        self.inner = inner
        self.recorder = recorder
        self.scene_description = scene
        self.framed = frames and uses_frames(inner, recorder)
        """Whether the samples come from the backend's recording frames (every sample is
        then logged, as with ``complete``)."""
        self.complete = complete
        n = len(inner.robots)
        self._robots = [record_robot(r, recorder, index=i, count=n, framed=self.framed)
                        for i, r in enumerate(inner.robots)]
        self._unframed = any(r._pollable for r in self._robots)
        """Whether some devices are not in the frames (and still polled)."""
        self._take_commands: Callable[[], bytes] | None = None
        """The backend's command journal (see :meth:`flush_commands`), if it keeps one
        (:func:`hal.frames.journal_commands`)."""
        keys = [{k: d.key for k, d in r.framed.items()} for r in self._robots]
        self._records_itself = False
        """The backend hands the recorder each step itself (``record_ticks``)."""
        if self.framed:
            assert isinstance(inner, FrameSource)
            # Velocity commands go into the backend's journal instead of through a wrapper
            # per call; the journal is logged with every tick's frame.
            inner.journal_commands()
            self._take_commands = inner.take_command_bytes
            for robot, robot_keys in zip(self._robots, keys, strict=True):
                key = robot.journal_cmd_vel(self.flush_commands)
                if key:
                    robot_keys["cmd_vel"] = key
            recorder.frame_layout(inner.recording_layout(), keys)
            self._records_itself = not self._unframed
            if self._records_itself:
                inner.record_ticks(recorder.tick_packed)
        self._scene_written = False
        self.run_observers: tuple[RecordingBackend, ...] = (
            () if self._records_itself else (self,))
        """What the runner tells of each tick (:class:`hal.runner.Observed`)."""

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__") or name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

    @property
    def robots(self) -> Sequence[RecordedRobot]:
        return self._robots

    @property
    def clock(self) -> Clock:
        return self.inner.clock

    def poll(self) -> None:
        """After a tick: log every new sample (``complete``) or those whose view is due;
        with recording frames, the frame and whatever the frames do not carry."""
        if self.framed:
            frame = self.inner.recording_frame()  # type: ignore[attr-defined]
            if frame is not None:
                self.recorder.frame(frame)
            if not self._unframed:
                return
        if self.complete:
            for robot in self._robots:
                robot.poll()
        elif self.recorder.view_period_s is not None:
            t = self.inner.clock.now()
            for robot in self._robots:
                robot.poll_views(t)

    def configure(self) -> None:
        self.inner.configure()
        self.poll()
        if not self._scene_written:
            self._scene_written = True
            robots = [(r.name, r.footprint, None) for r in self._robots]
            t = self.inner.clock.now()
            self.recorder.scene(self.scene_description, robots, t)
            self.recorder.log_text(f"recording {type(self.inner).__name__}: "
                                   + ", ".join(r.name for r in self._robots), t)

    def activate(self) -> None:
        self.inner.activate()

    def deactivate(self) -> None:
        self.inner.deactivate()

    def close(self) -> None:
        try:
            if not self.recorder.closed:
                self.flush_commands()    # those given after the last tick
            if self._records_itself:
                self.inner.record_ticks(None)  # type: ignore[attr-defined]
            self.inner.close()
        finally:
            self.recorder.close()

    def check(self) -> None:
        self.inner.check()

    def flush_commands(self) -> None:
        """Log the velocity commands in the backend's journal (at the last tick)."""
        if self._take_commands is not None:
            self.recorder.commands(self._take_commands())

    # -- hal.runner.RunObserver ---------------------------------------------------------------
    def tick(self, now: float, stepped: Sequence[bool] | None) -> None:
        """Mark the tick at ``now`` (after the journal's commands of the last one) and log
        what the devices show at it."""
        self.flush_commands()
        self.recorder.tick(now, stepped)
        self.poll()

    def tick_done(self, now: float) -> None:
        pass


class RecordingSteppedBackend(RecordingBackend):
    """A recorded :class:`~hal.backend.SteppedBackend` (each step is a tick). One that
    records its own steps is stepped directly: a recorded step costs no call more."""

    inner: SteppedBackend

    def __init__(self, inner: SteppedBackend, recorder: Recorder,
                 scene: ls.SceneDescription | None = None, *, complete: bool = False,
                 frames: bool = True) -> None:
        super().__init__(inner, recorder, scene, complete=complete, frames=frames)
        if self._records_itself:
            self.step = inner.step  # type: ignore[method-assign]

    @property
    def dt_s(self) -> float:
        return self.inner.dt_s

    def step(self) -> None:
        self.inner.step()


def record_backend(
    backend: Backend,
    path: str | Path,
    metadata: Mapping[str, Any] | None = None,
    *,
    scene: ls.SceneDescription | None = None,
    complete: bool = False,
    foxglove: bool = True,
    foxglove_hz: float | None = 1.0,
    flush_interval_s: float = 0.5,
    background_writer: bool = False,
    zstd_level: int = -5,
    writer: str = "process",
    start_method: str | None = None,
    frames: bool = True,
    overwrite: bool = False,
    attachments: Mapping[str, bytes] = {},
    wall_time: bool = False,
) -> tuple[RecordingBackend, Recorder]:
    """Record every robot of ``backend`` to ``path``; returns the recording backend (use it in
    place of ``backend``: its ``robots`` are the recorded robots) and the recorder.

    By default a sample is logged when a controller reads it (enough to replay the run
    exactly, and cheap); ``complete=True`` also polls every device after every tick so the log
    holds every sample the backend produced. ``scene`` defaults to what the backend tells
    (:meth:`SceneDescription.from_backend`: the simulator's arena and beacons). Closing the
    returned backend closes the log. ``writer``/``start_method``: see :class:`Recorder`
    (default: a writer process). ``frames``: take every sample from the backend's recording
    frames when it offers them (the simulator) and the writer is a process: every sample is
    logged (as ``complete``) for less than wrapping the devices costs. ``overwrite``: replace
    an existing file at ``path`` (otherwise a :class:`LogError`). ``attachments``: files
    stored in the log (name → bytes). ``wall_time``: stamp every message with Unix-epoch time
    (the backend's clock plus its offset from the epoch now, kept in the run metadata as
    ``time_offset_ns``), so that logs of several real robots line up; the samples and ticks
    keep the backend's own times, which a replay gives the controllers."""
    offset = time.time_ns() - ls.to_ns(backend.clock.now()) if wall_time else 0
    recorder = Recorder(path, metadata, foxglove=foxglove, foxglove_hz=foxglove_hz,
                        flush_interval_s=flush_interval_s, background_writer=background_writer,
                        zstd_level=zstd_level, writer=writer, start_method=start_method,
                        overwrite=overwrite, time_offset_ns=offset)
    for name, data in attachments.items():
        recorder.add_attachment(name, data)
    recorder.add_metadata("pshal.backend", {
        "type": f"{type(backend).__module__}.{type(backend).__qualname__}",
        "robot_count": len(backend.robots),
        "dt_s": backend.dt_s if isinstance(backend, SteppedBackend) else None,
        "complete": complete or (frames and uses_frames(backend, recorder)),
    })
    try:
        if scene is None:
            scene = ls.SceneDescription.from_backend(backend)
        if isinstance(backend, SteppedBackend):
            return RecordingSteppedBackend(backend, recorder, scene, complete=complete,
                                           frames=frames), recorder
        return RecordingBackend(backend, recorder, scene, complete=complete,
                                frames=frames), recorder
    except BaseException:
        recorder.close()
        raise


def add_views(src: str | Path, dst: str | Path, foxglove_hz: float | None = None) -> int:
    """Copy the pshal log ``src`` to ``dst`` with Foxglove views of every logged laser,
    position2d and ground-truth sample (``foxglove_hz``: at most that many per second and
    device; default all). The views a recording made itself are replaced; everything else
    (exact channels, commands, decisions, scene, metadata) is copied unchanged, so the copy
    replays exactly like the original. Returns the number of view messages written.

    Recording with ``foxglove=False, complete=True`` and adding the views afterwards gives a
    full-rate Foxglove file at the lowest recording cost.

    ``src`` is only read: ``dst`` is written as a temporary file beside it and moved into
    place (replacing any file there) only once complete, so a failure midway leaves no
    partial ``dst``; a ``dst`` that is ``src`` (or a link to it) is a :class:`LogError`."""
    src_p, dst_p = Path(src), Path(dst)
    refuse_input(src_p, dst_p, "adding views")
    with open_log(src_p) as log, replacing(dst_p, src_p, "adding views") as part:
        recorder = Recorder(part, dict(log.run), foxglove_hz=foxglove_hz, writer="inline",
                            overwrite=True)
        recorder.quiet = True              # no "log closed" line naming the temporary file
        try:
            for name, data in log.metadata.items():
                if name != ls.RUN_METADATA:
                    recorder.add_metadata(name, data)
            views: dict[str, Views] = {}
            for info in log.robots:
                mounts = {k[: -len(".pose")]: Pose2d(*(float(x) for x in v))
                          for k, v in info.extra.items() if k.endswith(".pose")}
                views[info.name] = Views(recorder, info.name, mounts)
            period = recorder.view_period_s or 0.0
            due: dict[str, int] = {}
            written = 0
            for channel, message in log.messages():
                schema = log.schemas[channel.schema_id].name if channel.schema_id else ""
                if (schema.startswith("foxglove.")
                        and channel.topic not in (ls.SCENE_TOPIC, ls.LOG_TOPIC)):
                    continue
                recorder.write(channel.topic, schema, message.data, message.log_time,
                               message.publish_time, channel.metadata)
                robot, address, rest = ls.split_topic(channel.topic)
                if rest or robot not in views or not address:
                    continue
                interface = address.partition(":")[0]
                if interface not in _VIEWED or message.log_time < due.get(channel.topic, 0):
                    continue
                due[channel.topic] = message.log_time + round(period * 1e9 * (1 - 1e-9))
                sample = ls.DECODERS[interface](message.data)
                written += views[robot].write(interface, address, channel.topic,
                                              channel.metadata, sample, message.log_time,
                                              message.publish_time)
        finally:
            recorder.close()
    return written
