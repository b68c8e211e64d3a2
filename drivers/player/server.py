"""A Player 3.x server over pshal's robots: what ``pshal serve`` runs.

Unmodified Player clients (libplayerc, playerc++, their Python bindings) connect over TCP,
read the 32-byte banner, subscribe to devices and get their data and send their commands,
exactly as to Player with Stage's plugin (``docs/player.md``; the facts are
``../shared/protocols/player.md``)::

    backend = SimBackend.from_file(None, seed=0)
    layout = per_robot_layout(backend.robots, base_port=6665, simulated=True)
    server = PlayerServer(backend, layout, rtf=1.0)
    asyncio.run(server.serve())          # until cancelled, or duration_s

**What each robot offers** (:func:`device_table`): its ``position2d`` (data, velocity
commands, motor power, set/reset odometry, geometry), ``laser`` *and* ``ranger`` — the same
scan (Stage 4's clients use ranger), ``sonar``, ``blobfinder``, ``fiducial``, ``bumper`` and
``power`` where it has them, its ``comms`` as ``opaque``, and, in a simulated world,
``simulation:0`` (the true 2-D pose of a robot by name). Robot *i* is on ``base_port + i``
with index 0 (:func:`per_robot_layout`, as Stage's plugin is usually configured), or every
robot on one port with index *i* (:func:`shared_layout`), or as a Player ``.cfg`` says
(:mod:`.cfg`).

**The meta-device** answers DEVLIST, DRIVERINFO, DEV (subscribe/unsubscribe; an unknown
device is NACKed with access ERROR), DATAMODE (PUSH, the default, and PULL), DATA (PULL: the
ACK, then the queued DATA, then SYNCH — withheld until there is data), ADD_REPLACE_RULE, and
any device answers the capability request (subtype 255).

**Time.** A stepped backend (the simulator) is stepped here, one tick every
``dt_s / rtf`` wall seconds (``rtf`` 1: real time); robots given a pshal controller step in
lockstep with it, right after each tick, in robot order. Another backend (real robots)
publishes its latest samples every ``period_s``. Headers carry the wall clock (s since the
epoch) of the tick that produced the data, as a Player server stamps data from real devices.
With ``lockstep=True`` a simulated world instead ticks when every PULL client with a
subscription has asked for its next frame (REQ DATA), and stamps data with the world's time:
a controller over Player steps as in process (:mod:`.lockstep`).

**Robustness.** One asyncio loop serves every client (the standard library's; no thread per
client). A message is read only once whole; a header that is not Player's (a u8 field over
255, a type that is none of the six) or a size over :data:`MAX_BODY` closes that
connection; a body that does not decode gets a NACK (a request) or is dropped and counted (a
command). A client that stops reading never slows the simulation or the others: its writes
stop at the transport's high-water mark and its DATA waits in a queue of at most
:data:`QUEUE_MAX` messages, the oldest dropped and counted (the next SYNCH is OVERFLOW with
the count). A robot whose commanding client goes away (disconnects, unsubscribes its
position2d) is stopped at once.
"""

from __future__ import annotations

import asyncio
import contextlib
import socket
import time
from collections import deque
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import structlog

from pshal.drivers.player import codec as c
from pshal.drivers.player import xdr
from pshal.hal.errors import CommandError, PshalError
from pshal.hal.geometry import Pose2d, Size2d
from pshal.hal.interfaces.laser import LaserConfig
from pshal.hal.robot import Robot

log = structlog.get_logger(__name__)

#: The largest body we read (bytes). Player allows 32 MiB of XDR; nothing a client sends a
#: robot's devices is near 64 KiB, and buffering 32 MiB per client for a garbage header would
#: be the server's memory, not the client's.
MAX_BODY = 1 << 20
#: DATA messages held per client while it does not read (or has not asked, in PULL mode):
#: Player's default queue length (``PLAYER_MSGQUEUE_DEFAULT_MAXLEN``).
QUEUE_MAX = 1024
#: Bytes the transport may hold for a client before its writes pause.
WRITE_HIGH_WATER = 256 * 1024

#: The size Player reports for a SICK LMS200 (Stage's sick.inc, m: length, width).
LASER_SIZE = Size2d(0.156, 0.155)


# -- what is served ---------------------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class Served:
    """One device address on one port: the interface (``laser``, ``ranger``, ``opaque``, …),
    the robot (None for ``simulation``) and the pshal device behind it."""

    port: int
    interface: str
    index: int
    robot: Robot | None
    device: Any
    driver_name: str = "pshal"

    @property
    def code(self) -> int:
        return c.INTERFACES[self.interface]

    @property
    def key(self) -> tuple[int, int]:
        return (self.code, self.index)


#: pshal's interface → the Player interfaces it is served as.
SERVED_AS: dict[str, tuple[str, ...]] = {
    "position2d": ("position2d",), "laser": ("laser", "ranger"), "sonar": ("sonar",),
    "blobfinder": ("blobfinder",), "fiducial": ("fiducial",), "bumper": ("bumper",),
    "power": ("power",), "comms": ("opaque",),
}


def device_table(robot: Robot) -> dict[str, Any]:
    """The Player interfaces a robot can be served as → its pshal device (index 0 of each):
    ``{"position2d": …, "laser": …, "ranger": <the laser>, "opaque": <comms>, …}``."""
    out: dict[str, Any] = {}
    for interface, served in SERVED_AS.items():
        address = f"{interface}:0"
        if robot.has(address):
            for name in served:
                out[name] = robot.device(address)
    return out


def per_robot_layout(robots: Sequence[Robot], base_port: int = xdr.DEFAULT_PORT, *,
                     simulated: bool, driver_name: str = "pshal") -> list[Served]:
    """Robot *i* on ``base_port + i``, each device at index 0 (and ``simulation:0`` on every
    port of a simulated world)."""
    out: list[Served] = []
    for i, robot in enumerate(robots):
        port = base_port + i
        out += [Served(port, name, 0, robot, dev, driver_name)
                for name, dev in device_table(robot).items()]
        if simulated:
            out.append(Served(port, "simulation", 0, None, None, driver_name))
    return out


def shared_layout(robots: Sequence[Robot], port: int = xdr.DEFAULT_PORT, *,
                  simulated: bool, driver_name: str = "pshal") -> list[Served]:
    """Every robot on ``port``, robot *i*'s devices at index *i*."""
    out = [Served(port, name, i, robot, dev, driver_name)
           for i, robot in enumerate(robots) for name, dev in device_table(robot).items()]
    if simulated:
        out.append(Served(port, "simulation", 0, None, None, driver_name))
    return out


# -- what each interface answers --------------------------------------------------------------

#: (type, subtype) each interface accepts from a client: what the capability request says.
ACCEPTS: dict[str, frozenset[tuple[int, int]]] = {
    "position2d": frozenset({(xdr.CMD, c.POSITION2D_CMD_VEL), (xdr.CMD, c.POSITION2D_CMD_CAR),
                             (xdr.REQ, c.POSITION2D_REQ_GET_GEOM),
                             (xdr.REQ, c.POSITION2D_REQ_MOTOR_POWER),
                             (xdr.REQ, c.POSITION2D_REQ_SET_ODOM),
                             (xdr.REQ, c.POSITION2D_REQ_RESET_ODOM)}),
    "laser": frozenset({(xdr.REQ, c.LASER_REQ_GET_GEOM), (xdr.REQ, c.LASER_REQ_GET_CONFIG)}),
    "ranger": frozenset({(xdr.REQ, c.RANGER_REQ_GET_GEOM), (xdr.REQ, c.RANGER_REQ_GET_CONFIG)}),
    "sonar": frozenset({(xdr.REQ, c.SONAR_REQ_GET_GEOM)}),
    "bumper": frozenset({(xdr.REQ, c.BUMPER_REQ_GET_GEOM)}),
    "opaque": frozenset({(xdr.CMD, c.OPAQUE_CMD_DATA)}),
    "simulation": frozenset({(xdr.REQ, c.SIMULATION_REQ_GET_POSE2D),
                             (xdr.REQ, c.SIMULATION_REQ_SET_POSE2D)}),
    "blobfinder": frozenset(), "fiducial": frozenset(), "power": frozenset(),
    "player": frozenset({(xdr.REQ, s) for s in (
        c.PLAYER_REQ_DEVLIST, c.PLAYER_REQ_DRIVERINFO, c.PLAYER_REQ_DEV, c.PLAYER_REQ_DATA,
        c.PLAYER_REQ_DATAMODE, c.PLAYER_REQ_ADD_REPLACE_RULE)}),
}


@runtime_checkable
class Placing(Protocol):
    """A backend that can put a named robot at a pose at once (the simulator's
    ``SimWorld.place``): what ``simulation:0`` SET_POSE2D needs. It raises a
    :class:`~pshal.hal.errors.PshalError` (one line) for a pose it refuses."""

    def place(self, name: str, pose: Pose2d) -> None: ...


class Refused(Exception):
    """A request the server answers with NACK, ``body`` the NACK's (internal: never leaves
    this module)."""

    def __init__(self, why: str, body: bytes = b"") -> None:
        super().__init__(why)
        self.body = body


def _laser_body(sample: Any) -> list[tuple[int, bytes]]:
    return [(c.LASER_DATA_SCAN, c.encode_laser(sample))]


def _ranger_body(sample: Any) -> list[tuple[int, bytes]]:
    out = [(c.RANGER_DATA_RANGE, c.encode_ranger_ranges(sample.ranges))]
    if sample.intensity.size:
        out.append((c.RANGER_DATA_INTNS, c.encode_ranger_intensities(sample.intensity)))
    return out


#: Interface → the DATA messages (subtype, body) of one sample.
DATA_ENCODERS: dict[str, Callable[[Any], list[tuple[int, bytes]]]] = {
    "position2d": lambda s: [(c.POSITION2D_DATA_STATE, c.encode_position2d(s))],
    "laser": _laser_body,
    "ranger": _ranger_body,
    "sonar": lambda s: [(c.SONAR_DATA_RANGES, c.encode_sonar(s))],
    "blobfinder": lambda s: [(c.BLOBFINDER_DATA_BLOBS, c.encode_blobfinder(s))],
    "fiducial": lambda s: [(c.FIDUCIAL_DATA_SCAN, c.encode_fiducial(s))],
    "bumper": lambda s: [(c.BUMPER_DATA_STATE, c.encode_bumper(s))],
    "power": lambda s: [(c.POWER_DATA_STATE, c.encode_power(s))],
}


def _laser_config(sample: Any) -> LaserConfig:
    if sample is None:
        raise Refused("no scan yet")
    return LaserConfig(sample.min_angle, sample.max_angle, sample.resolution,
                       sample.max_range, 0.001, bool(sample.intensity.size), 10.0)


# -- a client ---------------------------------------------------------------------------------

@dataclass
class ClientStats:
    """What one connection did (for tests, benchmarks and the log)."""

    received: int = 0
    sent_data: int = 0
    dropped: int = 0
    bad_commands: int = 0
    nacks: int = 0


class Connection(asyncio.Protocol):
    """One Player client on one port."""

    def __init__(self, server: PlayerServer, port: int) -> None:
        self.server = server
        self.port = port
        self.transport: asyncio.Transport | None = None
        self.buffer = bytearray()
        self.subscribed: set[tuple[int, int]] = set()
        self.pull = False
        self.requested = False      # PULL: a REQ DATA is being answered
        self.frame_data = 0         # PULL: DATA sent since that REQ DATA
        self.queue: deque[tuple[tuple[int, int, int, int], bytes]] = deque()
        self.rules: list[c.ReplaceRule] = []
        self.overflow = 0           # dropped since the last SYNCH
        self.paused = False
        self.closed = False
        self.stats = ClientStats()
        self.peer = "?"
        #: (code, index) → the sample last queued to this client (real robots' devices
        #: send a sample once).
        self.last_sent: dict[tuple[int, int], Any] = {}

    # -- asyncio's side -------------------------------------------------------------------
    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        assert isinstance(transport, asyncio.Transport)
        self.transport = transport
        sock = transport.get_extra_info("socket")
        if sock is not None:
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        peer = transport.get_extra_info("peername")
        self.peer = f"{peer[0]}:{peer[1]}" if isinstance(peer, tuple) else str(peer)
        transport.set_write_buffer_limits(high=WRITE_HIGH_WATER)
        transport.write(xdr.banner())       # one write: libplayerc reads it with one recv
        self.server.clients.add(self)
        self.server.stats.connections += 1
        log.debug("player client connected", port=self.port, peer=self.peer)

    def connection_lost(self, exc: Exception | None) -> None:
        self.closed = True
        self.server.client_gone(self)
        log.debug("player client gone", port=self.port, peer=self.peer,
                  error=None if exc is None else str(exc))

    def pause_writing(self) -> None:
        self.paused = True

    def resume_writing(self) -> None:
        self.paused = False
        self.flush()

    def data_received(self, data: bytes) -> None:
        self.buffer += data
        buf = self.buffer
        while len(buf) >= xdr.HEADER_SIZE and not self.closed:
            try:
                header = xdr.unpack_header(buf)
            except xdr.XdrError as exc:
                self.abort(str(exc))
                return
            if header.type not in xdr.MESSAGE_TYPES or header.size > MAX_BODY:
                self.abort(f"type {header.type}, size {header.size}: not a Player message "
                           f"this server takes (size at most {MAX_BODY})")
                return
            end = xdr.HEADER_SIZE + header.size
            if len(buf) < end:
                return
            body = bytes(buf[xdr.HEADER_SIZE:end])
            del buf[:end]
            self.stats.received += 1
            self.server.stats.messages += 1
            self.server.handle(self, header, body)

    # -- sending --------------------------------------------------------------------------
    def abort(self, why: str) -> None:
        log.info("player client dropped", port=self.port, peer=self.peer, why=why)
        self.server.stats.aborted += 1
        self.closed = True
        if self.transport is not None:
            self.transport.abort()

    def send_now(self, msg: bytes) -> None:
        """A reply (ACK, NACK): never queued behind data, never replaced."""
        if self.transport is not None and not self.closed:
            self.transport.write(msg)

    def _replaces(self, key: tuple[int, int, int, int]) -> bool:
        for rule in reversed(self.rules):    # the newest rule that matches decides
            if rule.matches(*key):
                return bool(rule.replace)
        return False

    def enqueue(self, key: tuple[int, int, int, int], msg: bytes) -> None:
        """Queue one DATA message for this client (replace rules, the bound)."""
        queue = self.queue
        if queue and self._replaces(key):
            kept = [item for item in queue if item[0] != key]
            if len(kept) != len(queue):
                queue.clear()
                queue.extend(kept)
        if len(queue) >= QUEUE_MAX:
            queue.popleft()
            self.overflow += 1
            self.stats.dropped += 1
        queue.append((key, msg))

    def flush(self) -> None:
        """Write what may go: in PUSH all queued DATA, in PULL the requested frame and its
        SYNCH once at least one DATA went — each only while the transport takes more."""
        if self.closed or self.transport is None:
            return
        if self.pull and not self.requested:
            return
        queue = self.queue
        if self.paused:
            return
        # Everything that may go, in one write (one system call per client and tick): a
        # batch is at most QUEUE_MAX messages past the high-water mark.
        batch = [msg for _, msg in queue]
        queue.clear()
        self.stats.sent_data += len(batch)
        self.frame_data += len(batch)
        if self.pull and self.frame_data:
            if self.overflow:
                body = c.encode_u32(self.overflow)
                batch.append(self.server.meta_message(xdr.SYNCH, c.SYNCH_OVERFLOW, body))
            else:
                batch.append(self.server.meta_message(xdr.SYNCH, c.SYNCH_OK))
            self.overflow = 0
            self.requested = False
            self.frame_data = 0
        if batch:
            self.transport.write(b"".join(batch))


# -- the server -------------------------------------------------------------------------------

@dataclass
class ServerStats:
    """What the server did: ticks (late: more than a tick behind its pace), connections
    accepted and closed by the server for garbage, messages read."""

    ticks: int = 0
    late_ticks: int = 0
    connections: int = 0
    aborted: int = 0
    messages: int = 0


@dataclass
class _Port:
    number: int
    devices: dict[tuple[int, int], Served] = field(default_factory=dict)


class PlayerServer:
    """Serve ``backend``'s robots as ``layout`` says; see the module docstring.

    ``controllers`` maps a robot's index to the pshal controller that drives it (stepped after
    each tick); a client's commands to those robots are ignored. ``on_tick(now_s, wall_s)``
    is called after each tick's data is queued (benchmarks note when a sample was made)."""

    def __init__(self, backend: Any, layout: Iterable[Served], *, rtf: float = 1.0,
                 host: str = "127.0.0.1", controllers: Mapping[int, Any] | None = None,
                 period_s: float = 0.1, lockstep: bool = False,
                 on_tick: Callable[[float, float], None] | None = None) -> None:
        if not rtf > 0:
            raise ValueError(f"rtf must be positive; got {rtf!r}")
        self.backend = backend
        self.rtf = float(rtf)
        self.host = host
        self.controllers = dict(controllers or {})
        self.stepped = hasattr(backend, "step") and hasattr(backend, "dt_s")
        self.period_s = float(backend.dt_s) if self.stepped else float(period_s)
        self.on_tick = on_tick
        if lockstep and not self.stepped:
            raise PshalError("lockstep serves a simulated world only")
        self.lockstep = lockstep
        self._limit: int | None = None
        self._done: asyncio.Event | None = None
        self.ports: dict[int, _Port] = {}
        for served in layout:
            port = self.ports.setdefault(served.port, _Port(served.port))
            if served.key in port.devices:
                raise PshalError(f"port {served.port}: {served.interface}:{served.index} "
                                 "is served twice")
            port.devices[served.key] = served
        self.robots: list[Robot] = list(backend.robots)
        self._robot_index = {id(r): i for i, r in enumerate(self.robots)}
        self.clients: set[Connection] = set()
        #: Robot index → the connection whose velocity commands drive it.
        self.commander: dict[int, Connection] = {}
        self.stats = ServerStats()
        self._servers: list[asyncio.AbstractServer] = []
        self.bound_ports: dict[int, int] = {}               # configured → actual (port 0)

    # -- running --------------------------------------------------------------------------
    async def start(self) -> None:
        """Listen on every port (port 0: the system picks one; see :attr:`bound_ports`)."""
        loop = asyncio.get_running_loop()
        for number in self.ports:
            try:
                srv = await loop.create_server(lambda n=number: Connection(self, n),  # type: ignore[misc]
                                               self.host, number, reuse_address=True)
            except OSError as exc:
                await self.stop()
                raise PshalError(f"cannot listen on {self.host}:{number}: "
                                 f"{exc.strerror or exc}") from None
            self._servers.append(srv)
            self.bound_ports[number] = srv.sockets[0].getsockname()[1]
        log.info("player server listening", host=self.host, ports=list(self.bound_ports.values()))

    async def stop(self) -> None:
        for srv in self._servers:
            srv.close()
        for client in list(self.clients):
            if client.transport is not None:
                client.transport.abort()
        for srv in self._servers:
            await srv.wait_closed()
        self._servers.clear()

    async def serve(self, duration_s: float | None = None,
                    ready: Callable[[PlayerServer], None] | None = None) -> int:
        """Listen, then tick until ``duration_s`` of backend time (None: until cancelled).
        Returns the ticks run. Robots are stopped (their commands zeroed) on the way out."""
        await self.start()
        if ready is not None:
            ready(self)
        limit = None if duration_s is None else round(duration_s / self.period_s)
        try:
            if self.lockstep:
                self._limit, self._done = limit, asyncio.Event()
                await self._done.wait()
            else:
                await self._paced(limit)
        finally:
            self.stop_all_robots()
            await self.stop()
        return self.stats.ticks

    async def _paced(self, limit: int | None) -> None:
        loop = asyncio.get_running_loop()
        wall_dt = self.period_s / self.rtf if self.stepped else self.period_s
        next_at = loop.time()
        while limit is None or self.stats.ticks < limit:
            self.tick()
            next_at += wall_dt
            delay = next_at - loop.time()
            if delay < -wall_dt:          # more than a tick behind: do not race to catch up
                self.stats.late_ticks += 1
                next_at = loop.time()
                delay = 0.0
            await asyncio.sleep(max(0.0, delay))

    def _lockstep_tick(self) -> None:
        """Lockstep: tick once every client in PULL mode with a subscription has asked for
        its next frame (REQ DATA) — the commands it sent before that request are in."""
        if self._done is None or self._done.is_set():
            return
        waiting = [c for c in self.clients if c.pull and c.subscribed and not c.closed]
        if not waiting or not all(c.requested for c in waiting):
            return
        self.tick()
        if self._limit is not None and self.stats.ticks >= self._limit:
            self._done.set()

    def tick(self) -> None:
        """One tick: step the world (a stepped backend), step the pshal controllers, queue
        every subscribed device's new sample to its subscribers, flush."""
        backend = self.backend
        if self.stepped:
            backend.step()
        else:
            backend.check()
        now = backend.clock.now()
        # Real robots: a robot the fault policy holds is not stepped (hal.hardware).
        which = getattr(backend, "robots_to_step", None)
        flags = which() if which is not None and self.controllers else None
        for i, controller in self.controllers.items():
            if flags is None or flags[i]:
                controller.step(now)
        self.stats.ticks += 1
        # Lockstep stamps the data with the world's time (as Stage's plugin does), so a
        # lockstep client runs on it; otherwise the wall clock, as for real devices.
        wall = time.time()
        self.publish(now if self.lockstep else wall)
        if self.on_tick is not None:
            self.on_tick(now, wall)

    def publish(self, stamp: float) -> None:
        """Queue each subscribed device's data to its subscribers, then flush everyone.

        A simulated world's devices publish every tick, changed or not (as Stage's do: a
        PULL client waiting on a bumper alone still gets its frame); real robots' devices
        only a sample a subscriber has not had yet. Each message is encoded once per tick,
        whatever the number of subscribers."""
        wanted: dict[tuple[int, int, int], list[Connection]] = {}
        for client in self.clients:
            for code, index in client.subscribed:
                wanted.setdefault((client.port, code, index), []).append(client)
        for key, clients in wanted.items():
            port, code, index = key
            served = self.ports[port].devices.get((code, index))
            if served is None or served.device is None:
                continue
            if served.interface == "opaque":
                msgs = self._opaque_messages(served, stamp)
                for client in clients:
                    for dkey, msg in msgs:
                        client.enqueue(dkey, msg)
                continue
            sample = served.device.latest()
            if sample is None:
                continue
            encoded: list[tuple[tuple[int, int, int, int], bytes]] | None = None
            for client in clients:
                if not self.stepped and client.last_sent.get(served.key) is sample:
                    continue
                if encoded is None:
                    encoded = self._data_messages(served, sample, stamp)
                client.last_sent[served.key] = sample
                for dkey, msg in encoded:
                    client.enqueue(dkey, msg)
        for client in list(self.clients):
            client.flush()

    def _opaque_messages(self, served: Served, stamp: float
                         ) -> list[tuple[tuple[int, int, int, int], bytes]]:
        robot = served.robot
        if robot is None or self._robot_index[id(robot)] in self.controllers:
            return []     # a pshal controller reads its own inbox
        code, index = served.key
        h = xdr.Header(code, index, xdr.DATA, c.OPAQUE_DATA_STATE, stamp, robot=served.port)
        return [(h.key, xdr.message(h, c.encode_opaque(m.payload)))
                for m in served.device.receive()]

    def _data_messages(self, served: Served, sample: Any, stamp: float
                       ) -> list[tuple[tuple[int, int, int, int], bytes]]:
        code, index = served.key
        out = []
        for subtype, body in DATA_ENCODERS[served.interface](sample):
            h = xdr.Header(code, index, xdr.DATA, subtype, stamp, robot=served.port)
            out.append((h.key, xdr.message(h, body)))
        return out

    def stop_all_robots(self) -> None:
        for i in list(self.commander):
            self._stop_robot(i)

    def _stop_robot(self, i: int) -> None:
        self.commander.pop(i, None)
        try:
            self.robots[i].position2d().set_cmd_vel(0.0, 0.0)
        except PshalError as exc:   # a device already closed: it is stopped anyway
            log.warning("could not stop robot", robot=self.robots[i].name, error=str(exc))

    def client_gone(self, client: Connection) -> None:
        self.clients.discard(client)
        for i, commander in list(self.commander.items()):
            if commander is client:
                log.info("commanding client gone: robot stopped", robot=self.robots[i].name,
                         peer=client.peer)
                self._stop_robot(i)
        if self.lockstep:
            self._lockstep_tick()      # the others may all be waiting for this one

    # -- messages -------------------------------------------------------------------------
    def meta_message(self, mtype: int, subtype: int, body: bytes = b"") -> bytes:
        return xdr.message(xdr.Header(c.PLAYER, 0, mtype, subtype, time.time()), body)

    def handle(self, client: Connection, header: xdr.Header, body: bytes) -> None:
        if header.type == xdr.REQ:
            try:
                reply = self._request(client, header, body)
            except (Refused, xdr.XdrError, CommandError) as exc:
                client.stats.nacks += 1
                nack_body = exc.body if isinstance(exc, Refused) else b""
                client.send_now(xdr.message(header.reply(xdr.RESP_NACK, time.time()), nack_body))
                log.debug("player request refused", port=client.port, key=header.key,
                          why=str(exc.args[0]) if exc.args else "")
                return
            client.send_now(xdr.message(header.reply(xdr.RESP_ACK, time.time()), reply))
            if header.interf == c.PLAYER and header.subtype == c.PLAYER_REQ_DATA:
                client.requested = True
                client.flush()
                if self.lockstep:
                    self._lockstep_tick()
        elif header.type == xdr.CMD:
            try:
                self._command(client, header, body)
            except (Refused, xdr.XdrError, CommandError) as exc:
                client.stats.bad_commands += 1
                log.debug("player command dropped", port=client.port, key=header.key,
                          why=str(exc.args[0]) if exc.args else "")
        # DATA, ACK, NACK and SYNCH from a client mean nothing to a server: ignored.

    def _device(self, client: Connection, header: xdr.Header) -> Served:
        served = self.ports[client.port].devices.get((header.interf, header.index))
        if served is None:
            raise Refused(f"no device {header.interf}:{header.index}")
        return served

    def _request(self, client: Connection, header: xdr.Header, body: bytes) -> bytes:
        if header.subtype == xdr.CAPABILITIES_REQ:
            mtype, subtype = c.decode_capability(body)
            name = "player" if header.interf == c.PLAYER else self._device(client,
                                                                            header).interface
            if (mtype, subtype) not in ACCEPTS[name]:
                raise Refused(f"{name} does not take ({mtype}, {subtype})")
            return b""
        if header.interf == c.PLAYER:
            return self._meta(client, header, body)
        served = self._device(client, header)
        handler = _REQUESTS.get((served.interface, header.subtype))
        if handler is None:
            raise Refused(f"{served.interface} has no request {header.subtype}")
        return handler(self, served, body)

    def _meta(self, client: Connection, header: xdr.Header, body: bytes) -> bytes:
        sub = header.subtype
        port = self.ports[client.port]
        if sub == c.PLAYER_REQ_DEVLIST:
            xdr.read_all(body, "devlist request", lambda r: None)
            return c.encode_devlist([c.DevAddr(0, port.number, code, index)
                                     for code, index in port.devices])
        if sub == c.PLAYER_REQ_DRIVERINFO:
            addr, _ = _decode_driverinfo_req(body)
            served = port.devices.get((addr.interf, addr.index))
            if served is None:
                raise Refused(f"no device {addr.interf}:{addr.index}")
            return c.encode_driverinfo(c.DevAddr(0, port.number, addr.interf, addr.index),
                                       served.driver_name)
        if sub == c.PLAYER_REQ_DEV:
            req = c.decode_device_req(body)
            addr = c.DevAddr(0, port.number, req.addr.interf, req.addr.index)
            served = port.devices.get((addr.interf, addr.index))
            if served is None or req.access not in (c.OPEN_MODE, c.CLOSE_MODE):
                raise Refused("unknown device", c.encode_device_req(
                    c.DeviceRequest(addr, c.ERROR_MODE)))
            if req.access == c.OPEN_MODE:
                client.subscribed.add(served.key)
            else:
                client.subscribed.discard(served.key)
                if served.interface == "position2d" and served.robot is not None:
                    i = self._robot_index[id(served.robot)]
                    if self.commander.get(i) is client:
                        self._stop_robot(i)
            return c.encode_device_req(c.DeviceRequest(addr, req.access, served.driver_name))
        if sub == c.PLAYER_REQ_DATA:
            xdr.read_all(body, "data request", lambda r: None)
            return b""
        if sub == c.PLAYER_REQ_DATAMODE:
            mode = c.decode_u8(body, "datamode")
            if mode not in (c.DATAMODE_PUSH, c.DATAMODE_PULL):
                raise Refused(f"data mode {mode}")
            client.pull = mode == c.DATAMODE_PULL
            client.requested = False
            return b""
        if sub == c.PLAYER_REQ_ADD_REPLACE_RULE:
            client.rules.append(c.decode_replace_rule(body))
            return b""
        raise Refused(f"player request {sub}")

    def _command(self, client: Connection, header: xdr.Header, body: bytes) -> None:
        served = self._device(client, header)
        robot = served.robot
        if robot is None:
            raise Refused("no commands")
        i = self._robot_index[id(robot)]
        if i in self.controllers:
            raise Refused(f"robot {robot.name!r} is driven by a pshal controller")
        if served.interface == "position2d" and header.subtype == c.POSITION2D_CMD_VEL:
            cmd = c.decode_cmd_vel(body)
            served.device.set_cmd_vel(cmd.vx, cmd.va, cmd.vy)
            self.commander[i] = client
        elif served.interface == "position2d" and header.subtype == c.POSITION2D_CMD_CAR:
            car = c.decode_cmd_car(body)     # as Stage's plugin: the angle is the turn rate
            served.device.set_cmd_vel(car.velocity, car.angle)
            self.commander[i] = client
        elif served.interface == "opaque" and header.subtype == c.OPAQUE_CMD_DATA:
            served.device.send(c.decode_opaque(body))
        else:
            raise Refused(f"{served.interface} has no command {header.subtype}")


def _decode_driverinfo_req(body: bytes) -> tuple[c.DevAddr, str]:
    # libplayerc sends the address alone or with an empty name: take either.
    if len(body) == 16:
        return xdr.read_all(body, "driverinfo request", c.DevAddr.read), ""
    return c.decode_driverinfo(body)


# -- per-interface requests -------------------------------------------------------------------

def _empty(body: bytes, what: str) -> None:
    xdr.read_all(body, what, lambda r: None)


def _pos_geom(server: PlayerServer, s: Served, body: bytes) -> bytes:
    _empty(body, "position2d geometry request")
    g = s.device.geometry()
    return c.encode_geom(g.pose, g.size)


def _pos_motor(server: PlayerServer, s: Served, body: bytes) -> bytes:
    s.device.set_motor_power(bool(c.decode_u8(body, "motor power")))
    return b""


def _pos_set_odom(server: PlayerServer, s: Served, body: bytes) -> bytes:
    s.device.set_odometry(c.decode_pose2d(body))
    return b""


def _pos_reset_odom(server: PlayerServer, s: Served, body: bytes) -> bytes:
    _empty(body, "reset odometry request")
    s.device.reset_odometry()
    return b""


def _laser_geom(server: PlayerServer, s: Served, body: bytes) -> bytes:
    _empty(body, "laser geometry request")
    return c.encode_geom(s.device.pose(), LASER_SIZE)


def _laser_get_config(server: PlayerServer, s: Served, body: bytes) -> bytes:
    _empty(body, "laser config request")
    return c.encode_laser_config(_laser_config(s.device.latest()))


def _ranger_geom(server: PlayerServer, s: Served, body: bytes) -> bytes:
    _empty(body, "ranger geometry request")
    return c.encode_ranger_geom(s.device.pose(), LASER_SIZE)


def _ranger_get_config(server: PlayerServer, s: Served, body: bytes) -> bytes:
    _empty(body, "ranger config request")
    cfg = _laser_config(s.device.latest())
    return c.encode_ranger_config(c.RangerConfig(cfg.min_angle, cfg.max_angle,
                                                 cfg.resolution, cfg.max_range,
                                                 cfg.range_res, cfg.scanning_frequency))


def _sonar_geom(server: PlayerServer, s: Served, body: bytes) -> bytes:
    _empty(body, "sonar geometry request")
    return c.encode_sonar_geom(s.device.geometry())


def _bumper_geom(server: PlayerServer, s: Served, body: bytes) -> bytes:
    _empty(body, "bumper geometry request")
    return c.encode_bumper_geom(s.device.geometry())


def _sim_get_pose(server: PlayerServer, s: Served, body: bytes) -> bytes:
    name, _ = c.decode_sim_pose2d(body)
    for robot in server.robots:
        if robot.name == name and robot.has("groundtruth:0"):
            sample = robot.groundtruth().latest()
            if sample is not None:
                return c.encode_sim_pose2d(name, sample.pose)
    raise Refused(f"no model {name!r}")


def _sim_set_pose(server: PlayerServer, s: Served, body: bytes) -> bytes:
    name, pose = c.decode_sim_pose2d(body)
    backend = server.backend
    if not isinstance(backend, Placing):
        raise Refused(f"this world cannot place {name!r}")
    try:
        backend.place(name, pose)
    except PshalError as exc:
        raise Refused(str(exc)) from exc
    return b""


_REQUESTS: dict[tuple[str, int], Callable[[PlayerServer, Served, bytes], bytes]] = {
    ("position2d", c.POSITION2D_REQ_GET_GEOM): _pos_geom,
    ("position2d", c.POSITION2D_REQ_MOTOR_POWER): _pos_motor,
    ("position2d", c.POSITION2D_REQ_SET_ODOM): _pos_set_odom,
    ("position2d", c.POSITION2D_REQ_RESET_ODOM): _pos_reset_odom,
    ("laser", c.LASER_REQ_GET_GEOM): _laser_geom,
    ("laser", c.LASER_REQ_GET_CONFIG): _laser_get_config,
    ("ranger", c.RANGER_REQ_GET_GEOM): _ranger_geom,
    ("ranger", c.RANGER_REQ_GET_CONFIG): _ranger_get_config,
    ("sonar", c.SONAR_REQ_GET_GEOM): _sonar_geom,
    ("bumper", c.BUMPER_REQ_GET_GEOM): _bumper_geom,
    ("simulation", c.SIMULATION_REQ_GET_POSE2D): _sim_get_pose,
    ("simulation", c.SIMULATION_REQ_SET_POSE2D): _sim_set_pose,
}

__all__ = ["ACCEPTS", "Connection", "Placing", "PlayerServer", "Served", "device_table",
           "per_robot_layout", "shared_layout"]


class ServerThread:
    """A :class:`PlayerServer` on its own event loop in a background thread (tests,
    benchmarks, a program embedding a server)::

        with ServerThread(server) as running:
            port = running.server.bound_ports[6665]
    """

    def __init__(self, server: PlayerServer, duration_s: float | None = None) -> None:
        import threading

        self.server = server
        self.duration_s = duration_s
        self._ready = threading.Event()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._task: asyncio.Task[int] | None = None
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="player server", daemon=True)

    def _run(self) -> None:
        async def main() -> int:
            self._loop = asyncio.get_running_loop()
            self._task = asyncio.current_task()
            return await self.server.serve(self.duration_s, ready=lambda s: self._ready.set())
        try:
            asyncio.run(main())
        except asyncio.CancelledError:
            pass
        except BaseException as exc:   # handed to the caller: start() and stop() raise it
            self.error = exc
        finally:
            self._ready.set()

    def start(self, timeout_s: float = 60.0) -> ServerThread:
        self._thread.start()
        if not self._ready.wait(timeout_s):
            raise PshalError(f"the Player server did not start within {timeout_s:g} s")
        if self.error is not None:
            raise self.error
        return self

    def call(self, fn: Callable[[], Any]) -> None:
        """Run ``fn`` on the server's loop (between ticks)."""
        if self._loop is not None:
            self._loop.call_soon_threadsafe(fn)

    def stop(self, timeout_s: float = 10.0) -> None:
        loop, task = self._loop, self._task
        if loop is not None and task is not None and not loop.is_closed():
            # RuntimeError: the loop ended by itself (its duration reached)
            with contextlib.suppress(RuntimeError):
                loop.call_soon_threadsafe(task.cancel)
        self._thread.join(timeout_s)
        if self.error is not None:
            raise self.error

    def join(self, timeout_s: float | None = None) -> None:
        self._thread.join(timeout_s)

    def __enter__(self) -> ServerThread:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
