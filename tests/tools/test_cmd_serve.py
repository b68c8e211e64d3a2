"""``pshal serve``: a real process serving the default world to the independent Player client
(tests/drivers/player/player_client.py), and its mistakes told in one line."""

from __future__ import annotations

import signal
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parents[1] / "drivers" / "player"))
from player_client import (
    ACK,
    DATA,
    LASER,
    NACK,
    PLAYER,
    POSITION2D,
    PULL,
    RANGER,
    REQ_ADD_REPLACE_RULE,
    REQ_DEVLIST,
    SIMULATION,
    PlayerClient,
    laser,
    position2d,
    ranger_doubles,
    xdr_bytes,
)

from pshal.tools.cli import main


def free_ports(n: int) -> int:
    """A base port with n free ports after it (checked now; good enough for a test)."""
    for _ in range(50):
        s = socket.socket()
        s.bind(("127.0.0.1", 0))
        base = s.getsockname()[1]
        s.close()
        if base + n >= 65535:
            continue
        ok = True
        for p in range(base, base + n):
            t = socket.socket()
            try:
                t.bind(("127.0.0.1", p))
            except OSError:
                ok = False
            finally:
                t.close()
        if ok:
            return base
    raise RuntimeError("no free ports")


def serve(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "pshal", "serve", "--host", "127.0.0.1",
                             *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def connect(port: int, proc: subprocess.Popen[str], timeout_s: float = 60.0) -> PlayerClient:
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            return PlayerClient(port)
        except OSError:
            if proc.poll() is not None or time.monotonic() > deadline:
                raise AssertionError(proc.communicate()[1]) from None
            time.sleep(0.1)


def test_serves_each_robot_on_its_own_port() -> None:
    base = free_ports(5)
    proc = serve("--port", str(base), "--rtf", "10", "--duration", "600")
    try:
        with connect(base + 4, proc) as cl:
            assert cl.subscribe(POSITION2D, 0).type == ACK
            x = position2d(cl.data_until(POSITION2D, 0, 1).body)
            assert (x[0], x[1]) == pytest.approx((2.0, -1.5), abs=0.2)      # r4
        with connect(base, proc) as cl:
            m = cl.request(PLAYER, 0, REQ_DEVLIST)
            (n,) = struct.unpack_from(">I", m.body)
            kinds = {struct.unpack_from(">4I", m.body, 8 + 16 * i)[2] for i in range(n)}
            assert {POSITION2D, LASER, RANGER} <= kinds
    finally:
        proc.send_signal(signal.SIGTERM)
        _out, err = proc.communicate(timeout=30)
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert "every robot stopped" in err


def test_a_cfg_chooses_the_addresses(tmp_path: Path) -> None:
    base = free_ports(1)
    cfg = tmp_path / "two.cfg"
    cfg.write_text(f'driver ( name "stage" provides ["{base}:position2d:0" "{base}:ranger:0"] '
                   'model "r2" )\n'
                   f'driver ( name "stage" provides ["{base}:position2d:1"] model "r3" )\n'
                   f'driver ( name "rangertolaser" requires ["{base}:ranger:0"] '
                   f'provides ["{base}:laser:0"] )\n')
    proc = serve("--cfg", str(cfg), "--rtf", "10", "--duration", "600")
    try:
        with connect(base, proc) as cl:
            assert cl.subscribe(LASER, 0).type == ACK
            assert cl.subscribe(POSITION2D, 1).type == ACK
            assert cl.subscribe(POSITION2D, 2).type == NACK
            x = position2d(cl.data_until(POSITION2D, 1, 1).body)
            assert (x[0], x[1]) == pytest.approx((1.0, 1.5), abs=0.2)       # r3
    finally:
        proc.send_signal(signal.SIGTERM)
        _out, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert f"port {base}: r2 position2d:0" in err


def test_a_robot_with_a_controller_ignores_client_commands() -> None:
    base = free_ports(5)
    proc = serve("--port", str(base), "--rtf", "10", "--duration", "600",
                 "--controller", "r1=wander")
    try:
        with connect(base + 1, proc) as driven, connect(base, proc) as free:
            for cl in (driven, free):
                cl.datamode(PULL)
                cl.request(PLAYER, 0, REQ_ADD_REPLACE_RULE,
                           struct.pack(">5i", -1, -1, DATA, -1, 1))
                cl.subscribe(POSITION2D, 0)
                cl.cmd_vel(0, 0.0, 0.0, 0.0)           # "stand still"
            x1 = position2d(driven.pull_frame()[1].body)
            x0 = position2d(free.pull_frame()[1].body)
            time.sleep(0.5)                            # about 5 s simulated
            y1 = position2d(driven.pull_frame()[1].body)
            y0 = position2d(free.pull_frame()[1].body)
    finally:
        proc.send_signal(signal.SIGINT)
        _out, err = proc.communicate(timeout=30)
    assert abs(y1[0] - x1[0]) + abs(y1[1] - x1[1]) > 0.2     # wander drove r1
    assert (y0[0], y0[1]) == (x0[0], x0[1])                  # r0 stood still
    assert "r1 by wander" in err


@pytest.mark.parametrize(("argv", "message"), [
    (["serve", "--controller", "r9=wander"], "--controller: no robot 'r9'"),
    (["serve", "--controller", "nosuch"], "unknown controller 'nosuch'"),
    (["serve", "--port", "65534"], "5 robots need ports 65534 to 65538"),
    (["serve", "--cfg", "/nonexistent/x.cfg"], "a readable Player .cfg"),
    (["serve", "--controller", "=wander"], "must be NAME or ROBOT[,ROBOT…]=NAME"),
])
def test_mistakes_are_one_line(argv: list[str], message: str,
                               capsys: pytest.CaptureFixture[str]) -> None:
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2
    assert message in err and err.count("\n") == 1, err
    assert "Traceback" not in err


def test_a_port_in_use_is_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        code = main(["serve", "--host", "127.0.0.1", "--port", str(port), "--ports", "shared",
                     "--duration", "1"])
    err = capsys.readouterr().err
    assert code == 2 and f"cannot listen on 127.0.0.1:{port}" in err


def test_duration_ends_the_serve(capsys: pytest.CaptureFixture[str]) -> None:
    port = free_ports(1)
    code = main(["serve", "--host", "127.0.0.1", "--port", str(port), "--ports", "shared",
                 "--rtf", "20", "--duration", "1"])
    err = capsys.readouterr().err
    assert code == 0
    assert "served 10 ticks;" in err
    assert f"port {port}: r0 position2d:0" in err


STAGE_WORLD = '''# A Stage world (STAGE.md): a wall across x = 0, two Pioneers with a SICK each.
include "pioneer.inc"
include "sick.inc"
interval_sim 100
model( name "wall" pose [ 0 0 0 0 ] size [ 0.2 6 1 ] )
define bot pioneer2dx ( sicklaser( samples 3 fov 20 ) )
bot( name "west" pose [ -2 0 0 0 ] )
bot( name "east" pose [ 3 0 0 180 ] )
'''


def test_a_cfg_naming_a_stage_world_serves_it(tmp_path: Path) -> None:
    base = free_ports(2)
    (tmp_path / "wall.world").write_text(STAGE_WORLD)
    cfg = tmp_path / "wall.cfg"
    cfg.write_text(   # as STAGE.md §2.8 lays out a Stage plugin's .cfg
        f'driver ( name "stage" provides ["{base}:simulation:0"] plugin "stageplugin"\n'
        '         worldfile "wall.world" )\n'
        f'driver ( name "stage" provides ["{base}:position2d:0" "{base}:ranger:0"] '
        'model "west" )\n'
        f'driver ( name "stage" provides ["{base + 1}:position2d:0" "{base + 1}:ranger:0"] '
        'model "east" )\n'
        f'driver ( name "rangertolaser" requires ["{base}:ranger:0"] '
        f'provides ["{base}:laser:0"] )\n')
    proc = serve("--cfg", str(cfg), "--rtf", "10", "--duration", "600")
    try:
        with connect(base, proc) as west, connect(base + 1, proc) as east:
            assert west.subscribe(LASER, 0).type == ACK
            assert east.subscribe(RANGER, 0).type == ACK
            assert east.subscribe(LASER, 0).type == NACK             # no rangertolaser there
            assert east.subscribe(POSITION2D, 0).type == ACK
            x = position2d(east.data_until(POSITION2D, 0, 1).body)
            assert (x[0], x[1]) == pytest.approx((3.0, 0.0), abs=0.1)
            assert laser(west.data_until(LASER, 0, 1).body)[1][1] == pytest.approx(1.9,
                                                                                   abs=0.02)
            assert ranger_doubles(east.data_until(RANGER, 0, 1).body)[1] == pytest.approx(
                2.9, abs=0.02)
            # simulation:0 from the cfg's plugin block: place "west" 1 m nearer the wall.
            assert west.subscribe(SIMULATION, 0).type == ACK
            body = xdr_bytes(b"west\0") + struct.pack(">3d", -1.0, 0.0, 0.0)
            assert west.request(SIMULATION, 0, 2, body).type == ACK
            deadline = time.monotonic() + 10
            near = 0.0
            while time.monotonic() < deadline and near != pytest.approx(0.9, abs=0.02):
                near = laser(west.data_until(LASER, 0, 1).body)[1][1]
            assert near == pytest.approx(0.9, abs=0.02)
    finally:
        proc.send_signal(signal.SIGTERM)
        _out, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM, err
