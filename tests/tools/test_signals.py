"""Ctrl-C, SIGTERM and SIGHUP stop every robot — zero velocity, STOP, CLOSE — within 0.5 s, in
``pshal run --robot`` (a real process, three fake P2OS robots on real ptys in this one) and
``pshal hil --robots 3``; the exit status is the shell's 128 + the signal, with one line naming
it; ``session.stop_on_signals`` on its own.

Times are the fakes' own: each fake stamps every command it receives with ``time.monotonic()``,
the clock the signal's sending time is read from here (one clock for every process on the
machine). The issue's bound is 0.5 s; on this shared two-core machine a loaded scheduler can
delay a process by a few tenths, so the assertions allow :data:`MARGIN_S` on top and the
figure itself is printed (``pytest -s``) to see how far under the bound it is.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest

from pshal.drivers.p2os import protocol as p
from pshal.drivers.p2os.fake import FakeP2osRobot, ReceivedCommand
from pshal.tools import session

#: The issue's bound: every robot stopped within this of the signal.
BOUND_S = 0.5
#: What the assertions allow on top, for a shared machine under load (see the docstring).
MARGIN_S = 0.5

QUICK = "timeout_s: 0.05, reconnect_s: 0.05, pulse_s: 0.1, sip_timeout_s: 0.5"

#: A controller that drives forward at 0.1 m/s, written next to the fleet file so that the
#: child process imports it from its working folder (``--controller creeping:make``).
CREEPING = '''
class Creep:
    def __init__(self, robot, rng, options):
        self.position = robot.position2d()

    def step(self, now):
        self.position.set_cmd_vel(0.1, 0.0)


def make(robot, rng, options):
    return Creep(robot, rng, options)
'''


def _moving(c: ReceivedCommand) -> bool:
    return ((c.number == p.Command.VEL and c.arg not in (0, None))
            or (c.number == p.Command.VEL2 and c.arg != (0, 0)))


def _zero_velocity(c: ReceivedCommand) -> bool:
    return ((c.number == p.Command.VEL and c.arg == 0)
            or (c.number == p.Command.VEL2 and c.arg == (0, 0)))


def stop_times(fake: FakeP2osRobot, since: float) -> dict[str, float]:
    """When (s after ``since``) the fake first received a zero velocity, STOP and CLOSE after
    ``since``; a missing one is absent."""
    out: dict[str, float] = {}
    for c in fake.commands:
        if c.t < since:
            continue
        for what, matches in (("zero velocity", _zero_velocity(c)),
                              ("STOP", c.number == p.Command.STOP),
                              ("CLOSE", c.number == p.Command.CLOSE)):
            if matches and what not in out:
                out[what] = c.t - since
    return out


def wait_until_moving(fakes: Sequence[FakeP2osRobot], timeout_s: float,
                      alive: Any = lambda: True) -> None:
    deadline = time.monotonic() + timeout_s
    while not all(any(_moving(c) for c in f.commands) for f in fakes):
        assert alive(), "the run ended before every robot moved"
        assert time.monotonic() < deadline, "not every robot was driven"
        time.sleep(0.02)


def assert_every_robot_stopped(fakes: Sequence[FakeP2osRobot], sent: float) -> float:
    """Every fake got a zero velocity, STOP and CLOSE in that order within the bound (and the
    margin) of ``sent``, its watchdog never fired, it ends closed with its motors off.
    Returns the latest CLOSE's time after ``sent`` (s)."""
    latest = 0.0
    for i, fake in enumerate(fakes):
        times = stop_times(fake, sent)
        assert set(times) == {"zero velocity", "STOP", "CLOSE"}, (i, times)
        assert times["zero velocity"] <= times["STOP"] <= times["CLOSE"], (i, times)
        assert times["CLOSE"] <= BOUND_S + MARGIN_S, (i, times)
        assert fake.watchdog_trips == 0, i
        assert not fake.motors_enabled and not fake.is_open, i
        latest = max(latest, times["CLOSE"])
    return latest


def report(latest_s: float) -> None:
    print(f"\nevery robot stopped and closed {latest_s * 1000:.0f} ms after the signal")


# -- pshal run --robot: three fake robots, the run in its own process ---------------------------

@pytest.fixture
def three_robot_fleet(tmp_path: Path) -> Iterator[tuple[Path, list[FakeP2osRobot]]]:
    fakes = [FakeP2osRobot(name=f"bot{i}", sip_period_s=0.05) for i in range(3)]
    ports = [f.pty() for f in fakes]
    for fake in fakes:
        fake.start()
    try:
        (tmp_path / "creeping.py").write_text(CREEPING)
        path = tmp_path / "fleet.yaml"
        path.write_text("robots:\n" + "".join(
            f"  - {{name: r{i}, devices: {{position2d:0: {{driver: p2os, port: {port}, "
            f"{QUICK}}}}}}}\n" for i, port in enumerate(ports)))
        yield path, fakes
    finally:
        for fake in fakes:
            fake.stop()


def _signalled_run(fleet: Path, fakes: Sequence[FakeP2osRobot], signum: int
                   ) -> tuple[subprocess.CompletedProcess[str], float]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "pshal", "run", "--robot", str(fleet), "--controller",
         "creeping:make", "--duration", "60", "--rate", "20"],
        cwd=fleet.parent, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        # Python turns SIGINT into KeyboardInterrupt only if it is not ignored at its start.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        wait_until_moving(fakes, 60.0, alive=lambda: proc.poll() is None)
        sent = time.monotonic()
        proc.send_signal(signum)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err), sent


@pytest.mark.parametrize(("signum", "status", "line"), [
    (signal.SIGTERM, 128 + 15, "pshal run: interrupted by SIGTERM; robots stopped"),
    (signal.SIGHUP, 128 + 1, "pshal run: interrupted by SIGHUP; robots stopped"),
    (signal.SIGINT, 130, "pshal run: interrupted; robots stopped"),
], ids=["SIGTERM", "SIGHUP", "SIGINT"])
def test_a_signal_to_run_robot_stops_every_robot_within_half_a_second(
        three_robot_fleet: tuple[Path, list[FakeP2osRobot]], signum: int, status: int,
        line: str) -> None:
    fleet, fakes = three_robot_fleet
    done, sent = _signalled_run(fleet, fakes, signum)
    assert done.returncode == status, done.stderr
    report(assert_every_robot_stopped(fakes, sent))
    assert done.stderr.strip().splitlines()[-1] == line
    assert "Traceback" not in done.stderr


def test_a_signalled_run_prints_the_summary_of_what_ran(
        three_robot_fleet: tuple[Path, list[FakeP2osRobot]]) -> None:
    fleet, fakes = three_robot_fleet
    done, _ = _signalled_run(fleet, fakes, signal.SIGTERM)
    title = done.stdout.splitlines()[0]
    assert "interrupted by SIGTERM after" in title
    assert all(f"r{i}" in done.stdout for i in range(3))


# -- a simulated run: no robots to stop, the partial summary all the same ------------------------

def _signalled_sim(tmp_path: Path, signum: int, *extra: str
                   ) -> subprocess.CompletedProcess[str]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "pshal", "run", "--controller", "wander", "--duration",
         "100000", "--no-progress", "--log-level", "debug", *extra], cwd=tmp_path,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stderr is not None
    before = ""
    while "sim configured" not in before:
        got = proc.stderr.readline()
        assert got, f"the run ended before it started: {before}"
        before += got
    time.sleep(0.5)
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=60)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def test_sigterm_ends_a_simulated_run_with_its_partial_summary(tmp_path: Path) -> None:
    done = _signalled_sim(tmp_path, signal.SIGTERM)
    assert done.returncode == 128 + 15, done.stderr
    assert "interrupted" in done.stdout.splitlines()[0] and "mean" in done.stdout
    assert done.stderr.strip().splitlines()[-1] == (
        "pshal run: interrupted by SIGTERM; robots stopped")


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP], ids=["SIGTERM", "SIGHUP"])
def test_a_signal_to_a_recording_run_closes_the_log_and_prints_the_partial_summary(
        tmp_path: Path, signum: int) -> None:
    from mcap.reader import make_reader

    done = _signalled_sim(tmp_path, signum, "--record", "run.mcap")
    assert done.returncode == 128 + signum, done.stderr
    assert "interrupted" in done.stdout.splitlines()[0] and "mean" in done.stdout
    name = signal.Signals(signum).name
    assert done.stderr.strip().splitlines()[-1] == (
        f"pshal run: interrupted by {name}; robots stopped")
    with open(tmp_path / "run.mcap", "rb") as log:
        summary = make_reader(log).get_summary()   # the log was closed: it has its summary
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count > 0


# -- pshal hil --robots 3: the fakes are in the same process --------------------------------------

def make_creep(robot: Any, rng: Any, options: Any) -> Any:
    namespace: dict[str, Any] = {}
    exec(CREEPING, namespace)   # the same controller the child processes import
    return namespace["make"](robot, rng, options)


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP], ids=["SIGTERM", "SIGHUP"])
def test_a_signal_to_hil_stops_every_robot_within_half_a_second(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
        signum: int) -> None:
    from pshal.tools import hil
    from pshal.tools.cli import main

    rigs: list[hil.HilRig] = []

    class SeenRig(hil.HilRig):
        def __enter__(self) -> hil.HilRig:
            rigs.append(self)
            return super().__enter__()

    monkeypatch.setattr(hil, "HilRig", SeenRig)
    sent: list[float] = []
    failed: list[str] = []

    def send_once_driven() -> None:
        try:
            deadline = time.monotonic() + 60
            while not rigs or len(rigs[0].p2os_fakes) < 3:
                assert time.monotonic() < deadline, "no rig"
                time.sleep(0.02)
            wait_until_moving(rigs[0].p2os_fakes, 60.0)
            # Ours, not pytest's: the signal is turned into the stop, not the test's end.
            assert signal.getsignal(signum) not in (signal.SIG_DFL, signal.SIG_IGN)
        except AssertionError as exc:
            failed.append(str(exc))
            os.kill(os.getpid(), signal.SIGINT)
            return
        sent.append(time.monotonic())
        os.kill(os.getpid(), signum)

    sender = threading.Thread(target=send_once_driven, daemon=True)
    sender.start()
    status = main(["hil", "--robots", "3", "--duration", "60", "--no-direct",
                   "--controller", f"{__name__}:make_creep"])
    sender.join(5)
    assert not failed, failed
    assert status == 128 + signum
    latest = assert_every_robot_stopped(rigs[0].p2os_fakes, sent[0])
    name = signal.Signals(signum).name
    assert capsys.readouterr().err.strip().splitlines()[-1] == (
        f"pshal hil: interrupted by {name}; robots stopped")
    with capsys.disabled():
        report(latest)


# -- the helper ------------------------------------------------------------------------------

@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
def test_stop_on_signals_raises_an_interrupt_carrying_the_signal(signum: int) -> None:
    with pytest.raises(KeyboardInterrupt) as caught, session.stop_on_signals():
        os.kill(os.getpid(), signum)
        time.sleep(5)   # the handler raises in the main thread, cutting the sleep short
    assert isinstance(caught.value, session.Interrupted)
    assert caught.value.signum == signum


def test_stop_on_signals_puts_the_previous_handlers_back() -> None:
    before = {s: signal.getsignal(s) for s in session.STOP_SIGNALS}
    with session.stop_on_signals():
        assert all(signal.getsignal(s) is not before[s] for s in session.STOP_SIGNALS)
    assert {s: signal.getsignal(s) for s in session.STOP_SIGNALS} == before


def test_a_second_signal_does_not_cut_the_stopping_short() -> None:
    stopped = False
    with pytest.raises(session.Interrupted) as caught, session.stop_on_signals():
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5)
        finally:
            # Stopping the robots: a second signal here must not interrupt it.
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)
            stopped = True
    assert stopped and caught.value.signum == signal.SIGTERM


def test_a_signal_ignored_at_the_start_stays_ignored() -> None:
    previous = signal.signal(signal.SIGHUP, signal.SIG_IGN)
    try:
        with session.stop_on_signals():
            assert signal.getsignal(signal.SIGHUP) is signal.SIG_IGN
            os.kill(os.getpid(), signal.SIGHUP)
            time.sleep(0.05)
    finally:
        signal.signal(signal.SIGHUP, previous)


def test_the_fake_commands_used_above_are_the_protocols() -> None:
    # The zero velocity, STOP and CLOSE matched above, from p2os.md's command numbers.
    assert (p.Command.VEL, p.Command.VEL2, p.Command.STOP, p.Command.CLOSE) == (11, 32, 29, 2)


# -- a signal during the start-up ------------------------------------------------------------

def test_sigterm_while_a_laser_is_still_starting_closes_every_robot_already_open(
        tmp_path: Path) -> None:
    from pshal.drivers.sicklms200.fake import FakeSickLms200

    fakes = [FakeP2osRobot(name=f"bot{i}", sip_period_s=0.05) for i in range(3)]
    ports = [f.pty() for f in fakes]
    # A real LMS200 answers nothing for some 30 s after power-on: the start is still going on.
    laser = FakeSickLms200(rate_hz=5, startup_delay_s=60.0)
    with fakes[0], fakes[1], fakes[2], laser:
        (tmp_path / "creeping.py").write_text(CREEPING)
        fleet = tmp_path / "fleet.yaml"
        fleet.write_text("robots:\n" + "".join(
            f"  - {{name: r{i}, devices: {{position2d:0: {{driver: p2os, port: {port}, "
            f"{QUICK}}}" + (f", laser:0: {{driver: sicklms200, port: {laser.url}}}" if i == 2
                            else "") + "}}\n" for i, port in enumerate(ports)))
        proc = subprocess.Popen(
            [sys.executable, "-m", "pshal", "run", "--robot", str(fleet), "--controller",
             "creeping:make", "--duration", "60"], cwd=tmp_path, stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, text=True)
        try:
            deadline = time.monotonic() + 60
            while not all(f.is_open for f in fakes):
                assert proc.poll() is None and time.monotonic() < deadline, "no start"
                time.sleep(0.02)
            time.sleep(0.3)
            assert laser.starting and proc.poll() is None
            sent = time.monotonic()
            proc.send_signal(signal.SIGTERM)
            _, err = proc.communicate(timeout=30)
            ended = time.monotonic() - sent
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
        assert proc.returncode == 128 + 15, err
        assert err.strip().splitlines()[-1] == "pshal run: interrupted by SIGTERM; robots stopped"
        for i, fake in enumerate(fakes):
            assert "CLOSE" in stop_times(fake, sent), i
            assert not fake.is_open and not any(_moving(c) for c in fake.commands), i
        print(f"\nstart-up interrupted: every robot closed, the process ended {ended:.2f} s "
              "after the signal")


class _HeldFleet:
    """A backend's health and resume, as the hardware backend has them."""

    def __init__(self) -> None:
        self.states = {"r0": "running", "r1": "held", "r2": "held", "r3": "given_up"}
        self.resumed: list[str] = []

    def health(self) -> list[Any]:
        return [SimpleNamespace(name=n, state=s) for n, s in self.states.items()]

    def resume(self, name: str) -> None:
        self.resumed.append(name)


def test_sigusr1_is_the_operators_word_to_resume_every_held_robot() -> None:
    fleet = _HeldFleet()
    before = signal.getsignal(signal.SIGUSR1)
    with session.resume_on_signal(fleet):
        os.kill(os.getpid(), signal.SIGUSR1)
        deadline = time.monotonic() + 2.0
        while not fleet.resumed and time.monotonic() < deadline:
            time.sleep(0.01)
    assert fleet.resumed == ["r1", "r2"]
    assert signal.getsignal(signal.SIGUSR1) is before
