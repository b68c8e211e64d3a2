"""Fuzz: mutated and random messages from several clients at once. The server survives,
a well-behaved client keeps receiving, memory stays bounded (player.md's header; messages
built by the independent client's packing, mutated with a seeded generator)."""

from __future__ import annotations

import random
import resource
import select
import socket
import struct
import threading
import time
from collections.abc import Iterator

import pytest
from player_client import (
    CMD,
    DATA,
    LASER,
    PLAYER,
    POSITION2D,
    RANGER,
    REQ,
    PlayerClient,
)

from pshal.drivers.player.server import (
    MAX_BODY,
    QUEUE_MAX,
    WRITE_HIGH_WATER,
    PlayerServer,
    ServerThread,
    shared_layout,
)
from pshal.sim_backend.world import SimBackend

HEADER = struct.Struct(">IIIIIIdII")


def valid_messages() -> list[bytes]:
    def msg(interf: int, index: int, mtype: int, subtype: int, body: bytes = b"") -> bytes:
        return HEADER.pack(0, 6665, interf, index, mtype, subtype, 1.0, 0, len(body)) + body
    return [
        msg(PLAYER, 0, REQ, 3, struct.pack(">7I", 0, 0, POSITION2D, 0, 1, 0, 0)),
        msg(PLAYER, 0, REQ, 3, struct.pack(">7I", 0, 0, LASER, 1, 1, 0, 0)),
        msg(PLAYER, 0, REQ, 3, struct.pack(">7I", 0, 0, RANGER, 2, 2, 0, 0)),
        msg(PLAYER, 0, REQ, 5, struct.pack(">I", 2)),
        msg(PLAYER, 0, REQ, 4),
        msg(PLAYER, 0, REQ, 1),
        msg(PLAYER, 0, REQ, 2, struct.pack(">6I", 0, 0, LASER, 0, 0, 0)),
        msg(PLAYER, 0, REQ, 10, struct.pack(">5i", -1, -1, DATA, -1, 1)),
        msg(POSITION2D, 0, CMD, 1, struct.pack(">dddI", 0.1, 0.0, 0.2, 1)),
        msg(POSITION2D, 1, REQ, 1),
        msg(POSITION2D, 2, REQ, 2, struct.pack(">I", 1)),
        msg(LASER, 3, REQ, 3),
        msg(POSITION2D, 0, REQ, 255, struct.pack(">II", CMD, 1)),
        msg(51, 4, CMD, 1, struct.pack(">II", 3, 3) + b"abc\0"),
        msg(31, 0, REQ, 1, struct.pack(">II", 3, 3) + b"r0\0\0" + bytes(24)),
    ]


def mutate(rng: random.Random, good: list[bytes]) -> bytes:
    m = bytearray(rng.choice(good))
    kind = rng.randrange(7)
    if kind == 0:                                       # flip bytes anywhere
        for _ in range(rng.randint(1, 4)):
            m[rng.randrange(len(m))] = rng.randrange(256)
    elif kind == 1:                                     # a body shorter than its size says
        m = m[:rng.randrange(len(m) + 1)]
    elif kind == 2:                                     # a size that lies
        struct.pack_into(">I", m, 36, rng.choice([0, 1, 7, 1000, MAX_BODY + 1, 2**32 - 1]))
    elif kind == 3:                                     # any interface, index, subtype
        struct.pack_into(">III", m, 8, rng.randrange(70), rng.randrange(8),
                         rng.randrange(3, 4))
        struct.pack_into(">I", m, 20, rng.randrange(256))
    elif kind == 4:                                     # plain garbage
        m = bytearray(rng.randbytes(rng.randint(1, 200)))
    elif kind == 5:                                     # a valid header, random body
        body = rng.randbytes(rng.randint(0, 120))
        m = bytearray(m[:36]) + struct.pack(">I", len(body)) + body
    return bytes(m)                                      # kind 6: unchanged


def fuzz_client(port: int, count: int, seed: int, stop: threading.Event) -> int:
    """Send ``count`` messages (mostly mutated), one at a time, each followed by whatever
    the server answers within a few milliseconds, reconnecting whenever the server closes;
    returns the connections it needed."""
    rng = random.Random(seed)
    good = valid_messages()
    connections = 0
    sent = 0
    while sent < count and not stop.is_set():
        s = socket.create_connection(("127.0.0.1", port), timeout=5)
        connections += 1
        try:
            while sent < count:
                s.sendall(mutate(rng, good) if rng.random() < 0.9 else rng.choice(good))
                sent += 1
                ready, _, _ = select.select([s], [], [], 0.005)
                if ready and not s.recv(65536):
                    break                   # closed by the server
                if rng.random() < 0.01:     # hang up mid-stream now and then
                    break
        except OSError:
            pass                            # the server closed us mid-send
        finally:
            s.close()
    return connections


@pytest.fixture(scope="module")
def served() -> Iterator[ServerThread]:
    backend = SimBackend.from_file(None, seed=0)
    backend.activate()
    server = PlayerServer(backend, shared_layout(backend.robots, 0, simulated=True), rtf=20)
    with ServerThread(server) as running:
        yield running


def run_fuzz(served: ServerThread, messages: int, clients: int) -> None:
    server = served.server
    port = server.bound_ports[0]
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    stop = threading.Event()
    with PlayerClient(port) as watcher:
        watcher.subscribe(POSITION2D, 0)
        watcher.data_until(POSITION2D, 0, 1)
        results: list[int] = []
        threads = [threading.Thread(target=lambda k=k: results.append(
            fuzz_client(port, messages // clients, 1000 + k, stop))) for k in range(clients)]
        for t in threads:
            t.start()
        got, ticks0 = 0, server.stats.ticks
        messages0, aborted0 = server.stats.messages, server.stats.aborted
        while any(t.is_alive() for t in threads):
            watcher.data_until(POSITION2D, 0, 1, timeout_s=5.0)   # keeps receiving
            got += 1
            # nothing a client holds grows past its bounds
            for conn in list(server.clients):
                assert len(conn.buffer) <= MAX_BODY + 40 + 65536
                assert len(conn.queue) <= QUEUE_MAX
                transport = conn.transport
                assert transport is None or transport.get_write_buffer_size() <= (
                    WRITE_HIGH_WATER + 2 * 1024 * 1024)
        for t in threads:
            t.join()
        assert got > 0 and server.stats.ticks > ticks0
        assert len(results) == clients
        # the server read a good share of the messages and closed the garbage
        assert server.stats.messages - messages0 > messages // 5
        assert server.stats.aborted - aborted0 > messages // 20
        print(f"fuzz: {messages} messages, {sum(results)} connections, "
              f"{server.stats.messages - messages0} read, "
              f"{server.stats.aborted - aborted0} closed for garbage, {got} data received")
        for _ in range(3):                    # still served after the storm
            watcher.data_until(POSITION2D, 0, 1)
    assert served.error is None and served._thread.is_alive()
    growth_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - rss0
    assert growth_kib < 100 * 1024, f"peak memory grew by {growth_kib} KiB"


def test_fuzz_1000_messages_from_4_clients(served: ServerThread) -> None:
    run_fuzz(served, 1000, 4)


@pytest.mark.slow
def test_fuzz_10000_messages_from_8_clients(served: ServerThread) -> None:
    t0 = time.monotonic()
    run_fuzz(served, 10_000, 8)
    assert time.monotonic() - t0 < 600
