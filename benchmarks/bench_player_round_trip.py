"""The round trip: pshal's transport controllers driving the default world through Player.

    python benchmarks/bench_player_round_trip.py                    # 1200 s simulated
    python benchmarks/bench_player_round_trip.py --duration 600 --paced --rtf 5

Two runs of the same simulated duration and seed, and their traversals (summed over the five
robots):

1. **in process** — ``pshal run --duration D --seed S --json`` (lockstep: the reference);
2. **over Player, in lockstep** (default) — ``pshal serve --lockstep --seed S`` in one
   process; in this one a fleet of five robots, each one ``driver: player`` entry
   (position2d, laser, blobfinder, fiducial; ``mode: lockstep``) on its robot's port, run by
   pshal's :class:`LockstepRunner` through :class:`PlayerLockstepBackend` with the transport
   controllers built as ``pshal run`` builds them (the same seed, robot ids 0-4). Every
   sample and command crosses TCP as Player's bytes; the world ticks when the five have
   asked for their next frame, so each controller steps once per tick, on that tick's
   samples, as in process. Player's float32 fields (laser angles, blob ranges) round what
   pshal keeps as float64: the runs may part after a while.
3. ``--paced``: instead, ``pshal serve --rtf R`` paced by the wall clock and ``pshal run
   --robot FLEET --rate 10·R`` (PUSH): each controller steps at about the tick rate but not
   in step with it, and its ``now`` is the wall clock — a different run (as a different seed
   is), shown for what it is, not for the 10 %.

The issue asks for the two counts within 10 %. A 1200 s run makes about 50 traversals in
all (the count varies by about 20 % from seed to seed: 67-112 over seeds 0-5 in 1800 s).
"""

from __future__ import annotations

import argparse
import json
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from bench_player import free_base_port  # the same free ports, beside this script

WORLD_POSES = [(-2.0, -1.5, 0), (-1.0, 1.5, 0), (0.0, -1.5, 180), (1.0, 1.5, 180),
               (2.0, -1.5, 90)]   # sim_backend/worlds/default.yaml's robots


def fleet_file(folder: Path, base: int, mode: str = "push") -> Path:
    lines = ["arena:", "  size: [8, 6]", "  beacons:",
             "    - {name: source, id: 1, x: -3.4, y: 0.0}",
             "    - {name: sink,   id: 2, x: 3.4,  y: 0.0}", "robots:"]
    for i, (x, y, yaw) in enumerate(WORLD_POSES):
        # No pose in lockstep: the served odometry starts there already, and a SET_ODOM
        # would be one request more than the in-process run makes.
        lines += [f"  - name: r{i}"] + ([f"    pose: [{x}, {y}, {yaw}]"] if mode == "push"
                                        else []) + [
                  "    devices:",
                  f"      position2d:0: {{driver: player, host: 127.0.0.1, port: {base + i},",
                  f"                     mode: {mode}, data_timeout_s: 30,",
                  "                     provides: [laser:0, blobfinder:0, fiducial:0]}"]
    path = folder / "player-fleet.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


def pshal(*args: str) -> list[str]:
    return [sys.executable, "-m", "pshal", *args]


def traversals(summary: dict[str, Any]) -> int:
    return sum(int(row["controller"]["traversals"]) for row in summary["robots"])


def in_process(duration_s: float, seed: int) -> dict[str, Any]:
    out = subprocess.run(pshal("run", "--duration", f"{duration_s:g}", "--seed", str(seed),
                               "--json", "--no-progress"),
                         check=True, capture_output=True, text=True)
    return dict(json.loads(out.stdout))


def over_player(duration_s: float, seed: int, rtf: float) -> dict[str, Any]:
    base = free_base_port(5)
    with tempfile.TemporaryDirectory() as tmp:
        fleet = fleet_file(Path(tmp), base)
        # The server runs a little longer than the controllers: they stop first.
        server = subprocess.Popen(pshal("serve", "--host", "127.0.0.1", "--port", str(base),
                                        "--rtf", f"{rtf:g}", "--seed", str(seed),
                                        "--duration", f"{duration_s + 60 * rtf:g}"),
                                  stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        try:
            deadline = time.monotonic() + 120
            while True:   # wait for the last robot's port
                try:
                    socket.create_connection(("127.0.0.1", base + 4), timeout=1).close()
                    break
                except OSError:
                    if server.poll() is not None or time.monotonic() > deadline:
                        raise RuntimeError(server.communicate()[1]) from None
                    time.sleep(0.2)
            out = subprocess.run(pshal("run", "--robot", str(fleet), "--controller",
                                       "transport", "--rate", f"{10 * rtf:g}",
                                       "--duration", f"{duration_s / rtf:g}",
                                       "--set", "dt_s=0.1", "--seed", str(seed), "--json"),
                                 capture_output=True, text=True)
            if out.returncode != 0:
                raise RuntimeError(out.stderr)
            return dict(json.loads(out.stdout))
        finally:
            server.terminate()
            server.communicate(timeout=30)


def over_player_lockstep(duration_s: float, seed: int) -> int:
    """Traversals of the transport controllers run here, in lockstep over Player."""
    from pshal.drivers.player.lockstep import PlayerLockstepBackend
    from pshal.hal.backend import running
    from pshal.hal.runner import LockstepRunner
    from pshal.tools import session

    base = free_base_port(5)
    with tempfile.TemporaryDirectory() as tmp:
        fleet = fleet_file(Path(tmp), base, mode="lockstep")
        server = subprocess.Popen(pshal("serve", "--host", "127.0.0.1", "--port", str(base),
                                        "--lockstep", "--seed", str(seed), "--duration",
                                        f"{duration_s + 10:g}"),
                                  stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        try:
            wait_for_port(server, base + 4)
            backend = PlayerLockstepBackend.from_file(fleet, dt_s=0.1)
            controllers = session.build_controllers(backend.robots, "transport", seed,
                                                    backend.context(), ids=list(range(5)))
            with running(backend):
                LockstepRunner(backend, controllers).run(duration_s=duration_s)
            return sum(int(c.traversals) for c in controllers)
        finally:
            server.terminate()
            server.communicate(timeout=30)


def wait_for_port(server: subprocess.Popen[str], port: int) -> None:
    deadline = time.monotonic() + 120
    while True:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            return
        except OSError:
            if server.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(server.communicate()[1]) from None
            time.sleep(0.2)


def round_trip(duration_s: float, seed: int, rtf: float | None = None) -> tuple[int, int]:
    """(traversals in process, traversals over Player) for the same duration and seed;
    ``rtf``: the paced run instead of lockstep."""
    local = traversals(in_process(duration_s, seed))
    if rtf is None:
        return local, over_player_lockstep(duration_s, seed)
    return local, traversals(over_player(duration_s, seed, rtf))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=1200.0, help="simulated seconds")
    ap.add_argument("--paced", action="store_true",
                    help="the paced run (pshal serve --rtf, pshal run --robot) instead")
    ap.add_argument("--rtf", type=float, default=10.0, help="the paced world's pace")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    t0 = time.perf_counter()
    local, remote = round_trip(args.duration, args.seed, args.rtf if args.paced else None)
    how = f"paced at rtf {args.rtf:g}" if args.paced else "in lockstep"
    print(f"duration {args.duration:g} s simulated, seed {args.seed}, over Player {how}; "
          f"wall {time.perf_counter() - t0:.0f} s")
    print(f"traversals in process: {local}")
    print(f"traversals over Player: {remote}")
    print(f"ratio over/in: {remote / local:.3f}" if local else "ratio: no traversals")


if __name__ == "__main__":
    main()
