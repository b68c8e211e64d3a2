"""The worked example of docs/writing-a-driver.md works as the page says: the battery monitor
in docs/examples/battery-monitor, registered as a ``pshal.drivers`` entry point would register
it, named in a robot file, runs against its fake on a real pty; its voltage reaches the
robot's ``power`` device, a hung monitor holds the robot and it resumes when the link comes
back."""

from __future__ import annotations

import re
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from pshal.hal import registry
from pshal.hal.backend import running
from pshal.hal.hardware import HardwareBackend, load_robot_file

REPO = Path(__file__).resolve().parents[2]
DOC = REPO / "docs" / "writing-a-driver.md"
EXAMPLE = REPO / "docs" / "examples" / "battery-monitor"
sys.path.insert(0, str(EXAMPLE))

from batmon import protocol  # noqa: E402
from batmon.driver import BatteryMonitorDriver  # noqa: E402
from batmon.fake import FakeBatteryMonitor  # noqa: E402


def wait_until(condition: Callable[[], bool], timeout_s: float = 3.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.01)
    return condition()


@pytest.fixture
def fake() -> Iterator[FakeBatteryMonitor]:
    with FakeBatteryMonitor(volts=12.5) as monitor:
        yield monitor


@pytest.fixture
def backend(fake: FakeBatteryMonitor, tmp_path: Path,
            monkeypatch: pytest.MonkeyPatch) -> HardwareBackend:
    # what `pip install docs/examples/battery-monitor` adds through its entry point
    monkeypatch.setitem(registry.DRIVERS, "batmon", "batmon.driver:BatteryMonitorDriver")
    robot_file = tmp_path / "robot.yaml"
    robot_file.write_text(
        "name: bench\n"
        "devices:\n"
        f"  power:0: {{driver: batmon, port: {fake.path}, rate_hz: 20, timeout_s: 0.2,"
        " reconnect_s: 0.05}\n")
    return load_robot_file(robot_file)


def test_the_protocol_reads_a_reply_and_refuses_anything_else() -> None:
    assert protocol.decode_reply(protocol.encode_reply(12.345)) == pytest.approx(12.35)
    with pytest.raises(protocol.ProtocolError):
        protocol.decode_reply(b"E=1\r\n")


def test_the_robot_file_builds_the_example_driver() -> None:
    assert registry.resolve("batmon.driver:BatteryMonitorDriver") is BatteryMonitorDriver
    assert BatteryMonitorDriver.PROVIDES == ("power",)


def test_its_voltage_reaches_the_robots_power_device(fake: FakeBatteryMonitor,
                                                      backend: HardwareBackend) -> None:
    with running(backend):
        power = backend.robots[0].power()
        sample = power.latest()
        assert sample is not None and sample.volts == pytest.approx(12.5)
        fake.volts = 11.8
        assert wait_until(lambda: (s := power.latest()) is not None
                          and s.volts == pytest.approx(11.8))
        age = power.age_s()
        assert power.connected and age is not None and age < 1.0


def test_a_hung_monitor_holds_its_robot_and_it_resumes_when_the_link_comes_back(
        fake: FakeBatteryMonitor, backend: HardwareBackend) -> None:
    with running(backend):
        (driver,) = backend.drivers
        power = backend.robots[0].power()
        fake.silent = True
        assert wait_until(lambda: not power.connected)
        backend.check()  # the fault policy holds the robot rather than ending the run
        (health,) = backend.health()
        assert health.state == "held" and "no reply within 0.2 s" in (health.last_error or "")
        fake.silent = False
        assert wait_until(lambda: power.connected)
        assert wait_until(lambda: (backend.check(), backend.health()[0].state)[1] == "running")
        assert isinstance(driver, BatteryMonitorDriver)
        assert driver.counts()["disconnects"] == 1 and driver.reconnects >= 1
        assert backend.health()[0].faults == 1


@pytest.mark.parametrize(("marker", "module"), [
    ("class BatteryMonitorDriver", "driver.py"), ("def decode_reply", "protocol.py")])
def test_the_page_shows_the_example_folders_code(marker: str, module: str) -> None:
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)
    shown = [b for b in blocks if marker in b]
    source = (EXAMPLE / "batmon" / module).read_text()
    assert shown
    for block in shown:
        for line in block.splitlines():
            if line.strip() and line.strip() != "...":
                assert line in source, line
