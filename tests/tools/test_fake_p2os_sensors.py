"""``pshal fake p2os --battery V --sonar M``: the fake's battery voltage and sonar ranges
reach a controller through the HAL (a P2OS driver providing power and sonar, over TCP, the
fake in its own process as a user runs it); a value a SIP cannot carry is one line."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest

from pshal.drivers.p2os.driver import P2osDriver
from pshal.hal.clock import WallClock
from pshal.hal.config import ConfigNode
from pshal.hal.robot import Robot
from pshal.tools.cli import main


@pytest.mark.parametrize(("option", "value"), [
    ("--battery", "-1"), ("--battery", "30"), ("--battery", "nan"), ("--sonar", "-0.5"),
    ("--sonar", "20"), ("--sonar", "x")])
def test_a_value_a_sip_cannot_carry_is_one_line_naming_it(
        option: str, value: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["fake", "p2os", option, value])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and err.count("\n") == 1
    assert f"argument {option}: " in err and repr(value) in err


def test_the_fakes_battery_and_sonar_reach_a_controller_through_the_hal() -> None:
    proc = subprocess.Popen(
        [sys.executable, "-m", "pshal", "fake", "p2os", "--tcp", "0", "--battery", "11.6",
         "--sonar", "1.5", "--sip-period", "0.05"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        first = proc.stdout.readline()
        url = "socket://" + first.split("socket://")[1].split()[0]
        options = ConfigNode({"driver": "p2os", "port": url, "timeout_s": 0.2}, "robot.yaml",
                             ("devices", "position2d:0"))
        driver = P2osDriver(("position2d:0", "sonar:0", "power:0"), options, {}, WallClock())
        robot = Robot("r0", 0, driver.devices)
        driver.configure()
        driver.activate()
        try:
            deadline = time.monotonic() + 5.0
            while time.monotonic() < deadline:
                sonar = robot.sonar().latest()
                if sonar is not None and (abs(sonar.ranges - 1.5) < 1e-3).all():
                    break
                time.sleep(0.02)
            sonar, power = robot.sonar().latest(), robot.power().latest()
            assert sonar is not None and power is not None
            assert (abs(sonar.ranges - 1.5) < 1e-3).all()
            assert power.volts == pytest.approx(11.6)
        finally:
            driver.deactivate()
            driver.close()
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0
