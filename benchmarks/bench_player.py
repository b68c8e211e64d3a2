"""Load on ``pshal serve``: many Player clients on the paper's five robots, in real time.

    python benchmarks/bench_player.py                      # 50 clients (10 per robot), 20 s
    python benchmarks/bench_player.py --clients 10 --seconds 30

The server is a real ``pshal serve`` process (the default world, ``--rtf 1``: 10 ticks a
second, robot *i* on its own port). The clients are in this process, one thread with a
selector, each a plain socket speaking player.md's bytes (no pshal code): it reads the
banner, subscribes to ``position2d:0`` and ``laser:0`` of its robot (clients spread evenly
over the five), and stays in PUSH mode. Measured over a window after a warm-up:

* **every frame**: each client's position2d samples, told apart by their header timestamps,
  against the ticks the server made in the window (its timestamps seen by any client): a
  client that missed one shows as ``missed``;
* **pace**: distinct tick timestamps per wall second (10 for real time);
* **server CPU**: ``/proc/PID/stat`` utime + stime over the window, as % of one core; the
  same server with no client at all, measured first for as long, is the simulation's own
  share, and the difference is what serving costs;
* **latency**: a DATA message's header timestamp (the wall clock when the tick's samples were
  published) to the moment this process has read the whole message, over every message of
  every client: p50, p99, max; and per tick the first client to have its data (the
  server's share, without this one process's time reading the other sockets).

Targets (issue 18): every client every frame; the world at its pace; serving ≤ 10 % of one
core for 5 robots × 10 clients; latency p99 ≤ 5 ms on localhost.
"""

from __future__ import annotations

import argparse
import os
import selectors
import socket
import struct
import subprocess
import sys
import time
from dataclasses import dataclass, field

HEADER = struct.Struct(">IIIIIIdII")
CLK_TCK = os.sysconf("SC_CLK_TCK")


def free_base_port(n: int) -> int:
    for _ in range(100):
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            base = s.getsockname()[1]
        if base + n > 65535:
            continue
        try:
            for p in range(base, base + n):
                with socket.socket() as t:
                    t.bind(("127.0.0.1", p))
        except OSError:
            continue
        return base
    raise RuntimeError("no free ports")


def cpu_s(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


@dataclass
class Client:
    sock: socket.socket
    robot: int
    buf: bytearray = field(default_factory=bytearray)
    stamps: list[float] = field(default_factory=list)     # position2d header timestamps
    latencies: list[float] = field(default_factory=list)
    firsts: dict[float, float] = field(default_factory=dict)   # tick stamp → latency
    data: int = 0


def subscribe(sock: socket.socket, port: int, interf: int) -> None:
    body = struct.pack(">7I", 0, 0, interf, 0, 1, 0, 0)
    sock.sendall(HEADER.pack(0, port, 1, 0, 3, 3, time.time(), 0, len(body)) + body)


def start_server(base: int, seconds: float) -> subprocess.Popen[bytes]:
    proc = subprocess.Popen([sys.executable, "-m", "pshal", "serve", "--host", "127.0.0.1",
                             "--port", str(base), "--rtf", "1", "--duration", f"{seconds:g}"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while True:
        try:
            socket.create_connection(("127.0.0.1", base + 4), timeout=1).close()
            return proc
        except OSError:
            if proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError("the server did not start") from None
            time.sleep(0.2)


def idle_cpu(seconds: float, warmup_s: float) -> float:
    base = free_base_port(5)
    proc = start_server(base, warmup_s + seconds + 30)
    try:
        time.sleep(warmup_s)
        c0, t0 = cpu_s(proc.pid), time.monotonic()
        time.sleep(seconds)
        return (cpu_s(proc.pid) - c0) / (time.monotonic() - t0)
    finally:
        proc.terminate()
        proc.wait(30)


def loaded(n_clients: int, seconds: float, warmup_s: float) -> dict[str, float]:
    base = free_base_port(5)
    proc = start_server(base, warmup_s + seconds + 30)
    sel = selectors.DefaultSelector()
    clients: list[Client] = []
    try:
        for k in range(n_clients):
            robot = k % 5
            sock = socket.create_connection(("127.0.0.1", base + robot))
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            clients.append(Client(sock, robot))
            subscribe(sock, base + robot, 4)
            subscribe(sock, base + robot, 6)
            sock.setblocking(False)
            sel.register(sock, selectors.EVENT_READ, clients[-1])
        banner_left = {id(c): 32 for c in clients}
        t_start = time.monotonic()
        window: tuple[float, float] | None = None
        c0 = 0.0
        while True:
            now = time.monotonic()
            if window is None and now - t_start >= warmup_s:
                window = (time.time(), 0.0)
                c0, m0 = cpu_s(proc.pid), now
                for c in clients:
                    c.stamps.clear()
                    c.latencies.clear()
            if window is not None and now - m0 >= seconds:
                cpu = (cpu_s(proc.pid) - c0) / (now - m0)
                wall = now - m0
                break
            for key, _ in sel.select(timeout=0.1):
                c: Client = key.data
                try:
                    chunk = c.sock.recv(262144)
                except BlockingIOError:
                    continue
                if not chunk:
                    raise RuntimeError("the server closed a client")
                c.buf += chunk
                skip = banner_left[id(c)]
                if skip:
                    take = min(skip, len(c.buf))
                    del c.buf[:take]
                    banner_left[id(c)] = skip - take
                got = time.time()
                while len(c.buf) >= 40:
                    h = HEADER.unpack_from(c.buf)
                    size = h[8]
                    if len(c.buf) < 40 + size:
                        break
                    del c.buf[:40 + size]
                    if h[4] != 1:         # replies to the subscriptions
                        continue
                    c.data += 1
                    if window is not None and h[6] >= window[0]:
                        c.latencies.append(got - h[6])
                        c.firsts.setdefault(h[6], got - h[6])
                        if h[2] == 4:
                            c.stamps.append(h[6])
    finally:
        for c in clients:
            c.sock.close()
        proc.terminate()
        proc.wait(30)
    ticks_by_robot: dict[int, set[float]] = {}
    for c in clients:
        ticks_by_robot.setdefault(c.robot, set()).update(c.stamps)
    # A tick published at the window's very end may reach some clients only: leave the
    # last 0.2 s out of the every-frame count.
    cut = max(max(s) for s in ticks_by_robot.values()) - 0.2
    missed = 0
    for c in clients:
        want = {t for t in ticks_by_robot[c.robot] if t <= cut}
        missed += len(want - set(c.stamps))
    lat = sorted(x for c in clients for x in c.latencies)
    # Per tick, the first client to have its data: the server's (and the kernel's) share,
    # without the time this one process takes to read the other sockets.
    first: dict[float, float] = {}
    for c in clients:
        for stamp, latency in c.firsts.items():
            first[stamp] = min(latency, first.get(stamp, latency))
    firsts = sorted(first.values())
    pace = sum(len(s) for s in ticks_by_robot.values()) / 5 / wall
    return {"cpu": cpu, "missed": float(missed), "pace": pace,
            "p50": lat[len(lat) // 2], "p99": lat[int(len(lat) * 0.99)], "max": lat[-1],
            "messages": float(len(lat)), "wall": wall,
            "first_p50": firsts[len(firsts) // 2], "first_p99": firsts[int(len(firsts) * 0.99)]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--clients", type=int, nargs="+", default=[10, 50])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--warmup", type=float, default=3.0)
    args = ap.parse_args()
    idle = idle_cpu(args.seconds, args.warmup)
    print(f"server, no client: {100 * idle:.1f} % of one core (the simulation, 5 robots, "
          "10 ticks/s)")
    for n in args.clients:
        r = loaded(n, args.seconds, args.warmup)
        print(f"{n} clients ({n // 5} per robot, position2d + laser, PUSH), "
              f"{r['wall']:.0f} s: server {100 * r['cpu']:.1f} % of one core "
              f"(serving {100 * (r['cpu'] - idle):+.1f} %), pace {r['pace']:.2f} ticks/s, "
              f"frames missed {int(r['missed'])}, latency p50 {1e3 * r['p50']:.2f} ms "
              f"p99 {1e3 * r['p99']:.2f} ms max {1e3 * r['max']:.2f} ms over "
              f"{int(r['messages'])} messages; first client of each tick p50 "
              f"{1e3 * r['first_p50']:.2f} ms p99 {1e3 * r['first_p99']:.2f} ms")


if __name__ == "__main__":
    main()
