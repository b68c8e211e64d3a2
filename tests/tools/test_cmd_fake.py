"""``pshal fake p2os|sicklms200|acts``: a bad value or a port the system refuses is one line
naming the option and the value (exit 2, no traceback); the options the fakes share with the
drivers agree with the drivers; a fake serves until Ctrl-C and then says what it sent."""

from __future__ import annotations

import argparse
import signal
import socket
import subprocess
import sys
from collections.abc import Iterator

import pytest

from pshal.tools import fake_acts, fake_p2os, fake_sick
from pshal.tools.cli import build_parser, main

BAD_VALUES = [
    ("p2os", "--tcp", "99999"),
    ("p2os", "--tcp", "-1"),
    ("p2os", "--sip-period", "0"),
    ("p2os", "--watchdog", "-1"),
    ("p2os", "--watchdog", "0"),
    ("p2os", "--baud", "4800"),
    ("p2os", "--name", ""),
    ("p2os", "--name", "x" * 200),
    ("p2os", "--name", "robot €"),
    ("sicklms200", "--tcp", "65536"),
    ("sicklms200", "--rate", "0"),
    ("sicklms200", "--rate", "nan"),
    ("sicklms200", "--baud", "115200"),
    ("sicklms200", "--fov", "90"),
    ("sicklms200", "--resolution", "0.3"),
    ("acts", "--port", "70000"),
    ("acts", "--width", "0"),
    ("acts", "--height", "0"),
    ("acts", "--height", "5000"),
]


def one_error_line(err: str, command: str) -> str:
    assert err.count("\n") == 1 and err.endswith("\n"), err
    assert err.startswith(f"pshal fake {command}: error: "), err
    assert "Traceback" not in err
    return err


@pytest.mark.parametrize(("device", "option", "value"), BAD_VALUES,
                         ids=[f"{d} {o}={v}" for d, o, v in BAD_VALUES])
def test_a_bad_value_is_one_line_naming_the_option_and_the_value(
        device: str, option: str, value: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["fake", device, option, value])
    assert exit_.value.code == 2
    err = one_error_line(capsys.readouterr().err, device)
    assert f"argument {option}: " in err and repr(value) in err


def test_an_lms200_variant_it_does_not_have_is_refused_naming_both_options(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["fake", "sicklms200", "--fov", "180", "--resolution", "0.25"]) == 2
    err = one_error_line(capsys.readouterr().err, "sicklms200")
    assert "--fov 180 --resolution 0.25" in err and "100°/0.25°" in err


@pytest.fixture
def busy_port() -> Iterator[int]:
    """A port on 127.0.0.1 someone else listens on."""
    with socket.create_server(("127.0.0.1", 0)) as server:
        yield server.getsockname()[1]


@pytest.mark.parametrize(("device", "option"), [("p2os", "--tcp"), ("sicklms200", "--tcp"),
                                                ("acts", "--port")])
def test_a_port_in_use_is_one_line_naming_it(device: str, option: str, busy_port: int,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["fake", device, option, str(busy_port)]) == 2
    err = one_error_line(capsys.readouterr().err, device)
    assert f"{option} {busy_port}: cannot listen on 127.0.0.1:{busy_port}: " in err
    assert "in use" in err


def test_the_acts_protocol_version_is_acts_version_and_never_pshal_version(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert build_parser().parse_args(["fake", "acts", "--acts-version", "1.0"]
                                     ).acts_version == "1.0"
    assert main(["fake", "acts", "--version", "1.0"]) == 2
    assert capsys.readouterr().err.startswith(
        "pshal fake acts: error: unrecognized arguments: --version")


def test_the_p2os_fakes_baud_rates_are_the_drivers() -> None:
    from pshal.drivers.p2os.driver import BAUD_RATES

    assert sorted(fake_p2os.BAUD_RATES) == sorted(BAUD_RATES)


def test_the_lms200_fakes_rates_and_variants_are_the_protocols() -> None:
    from pshal.drivers.sicklms200 import protocol

    assert sorted(fake_sick.BAUD_RATES) == sorted(protocol.BAUD_MODES)
    assert sorted((fov, round(res * 100)) for fov, res in fake_sick.VARIANTS) == sorted(
        protocol.VARIANTS)
    assert {fov for fov, _ in fake_sick.VARIANTS} == set(fake_sick.FIELDS_OF_VIEW)
    assert {res for _, res in fake_sick.VARIANTS} == set(fake_sick.RESOLUTIONS)


def test_the_longest_name_the_p2os_fake_takes_fits_a_sync2_reply_of_any_subclass() -> None:
    from pshal.drivers.p2os import protocol as p
    from pshal.drivers.p2os.params import ROBOT_PARAMS

    longest = next(n for n in range(200, 0, -1) if _takes_name("n" * n))
    for subclass in ROBOT_PARAMS:
        p.encode_packet(p.encode_sync2_reply(p.RobotId("n" * longest, "Pioneer", subclass)))
    assert not _takes_name("n" * (longest + 1))
    assert _takes_name("Pioneer Ünïcode-1")   # Latin-1 goes through


def _takes_name(name: str) -> bool:
    try:
        fake_p2os.robot_name(name)
    except argparse.ArgumentTypeError:
        return False
    return True


@pytest.mark.parametrize("version", fake_acts.ACTS_VERSIONS)
@pytest.mark.parametrize(("width", "height"), [(1, 1), (7, 5), (4096, 4096)])
def test_the_acts_fakes_synthetic_blobs_stay_inside_any_image(version: str, width: int,
                                                              height: int) -> None:
    from pshal.drivers.acts import protocol as a
    from pshal.drivers.acts.fake import FakeActsServer

    fake = FakeActsServer(version=version, width=width, height=height)
    for _ in range(100):
        blobs = a.decode_packet(fake._packet(), a.Version.parse(version))
        for b in blobs:
            assert 0 <= b.left <= b.x <= b.right < width
            assert 0 <= b.top <= b.y <= b.bottom < height


@pytest.mark.parametrize(("device", "option", "what"), [
    ("p2os", "--tcp", "SIPs"), ("sicklms200", "--tcp", "scans"), ("acts", "--port", "packets"),
])
def test_a_fake_serves_where_it_says_until_ctrl_c(device: str, option: str, what: str) -> None:
    proc = subprocess.Popen([sys.executable, "-m", "pshal", "fake", device, option, "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        first = proc.stdout.readline()
        port = int(first.split("127.0.0.1:")[1].split()[0].rstrip(";"))
        with socket.create_connection(("127.0.0.1", port), timeout=5):
            pass  # it listens where it says
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert "Ctrl-C stops" in first
    assert (proc.returncode, err) == (0, "")
    assert f"stopped after 0 {what}" in out
