"""The speed and acceleration settings Player users configure (SETA, SETRA, SETV, SETRV):
their bytes, their options (Player's names, SI units), and when the driver sends them."""

from __future__ import annotations

import math

import pytest
from p2os_support import connected, fake_robot, make_driver, wait_until

from pshal.drivers.p2os import protocol as p
from pshal.drivers.p2os.fake import FakeP2osRobot
from pshal.hal.errors import ConfigError

SETTINGS = {"max_xaccel": 0.3, "max_xdecel": -0.5, "max_yawaccel": math.radians(90),
            "max_yawdecel": math.radians(-60), "top_xspeed": 0.4,
            "top_yawspeed": math.radians(50)}
#: What those options put on the wire, in the order the driver sends them.
EXPECTED = [(p.Command.SETA, 300), (p.Command.SETA, -500), (p.Command.SETRA, 90),
            (p.Command.SETRA, -60), (p.Command.SETV, 400), (p.Command.SETRV, 50)]
SETTING_NUMBERS = {p.Command.SETA, p.Command.SETRA, p.Command.SETV, p.Command.SETRV}


def settings_received(fake: FakeP2osRobot) -> list[tuple[int, object]]:
    return [(c.number, c.arg) for c in fake.commands if c.number in SETTING_NUMBERS]


def test_setv_400_is_the_worked_example_of_p2os_md() -> None:
    assert p.setv(400) == bytes.fromhex("FA FB 06 06 3B 90 01 96 3C")


@pytest.mark.parametrize(("packet", "number", "kind"), [
    (p.seta(300), p.Command.SETA, p.ARGINT), (p.seta(-500), p.Command.SETA, p.ARGNINT),
    (p.setra(90), p.Command.SETRA, p.ARGINT), (p.setra(-60), p.Command.SETRA, p.ARGNINT),
    (p.setrv(50), p.Command.SETRV, p.ARGINT)])
def test_accelerations_are_signed_integer_arguments(packet: bytes, number: int,
                                                    kind: int) -> None:
    data = p.decode_packet(packet)
    assert (data[0], data[1]) == (number, kind)


def test_seta_minus_500_bytes() -> None:
    # 05 1B F4 01: checksum 0x051B + 0xF401 = 0xF91C
    assert p.seta(-500) == bytes.fromhex("FA FB 06 05 1B F4 01 F9 1C")


def test_the_settings_are_sent_after_the_handshake() -> None:
    fake = fake_robot()
    with connected(fake, fake.pty(), **SETTINGS):
        assert wait_until(lambda: len(settings_received(fake)) == len(EXPECTED))
        assert settings_received(fake) == EXPECTED
        # after the session's set-up (SONAR follows OPEN and the first SIP)
        set_up = [c.number for c in fake.commands].index(p.Command.SONAR)
        first_setting = next(i for i, c in enumerate(fake.commands)
                             if c.number in SETTING_NUMBERS)
        assert first_setting > set_up


def test_without_the_options_nothing_is_sent_and_the_robot_keeps_its_own() -> None:
    fake = fake_robot()
    with connected(fake, fake.pty()) as driver:
        assert wait_until(lambda: driver.counters.sips >= 3)
        assert settings_received(fake) == []


def test_the_settings_are_sent_again_after_a_reconnect() -> None:
    fake = fake_robot()
    port = fake.serve_tcp(0)
    with connected(fake, f"socket://127.0.0.1:{port}", **SETTINGS) as driver:
        assert wait_until(lambda: len(settings_received(fake)) == len(EXPECTED))
        fake.drop_connection()
        assert wait_until(lambda: not driver.connected)
        fake.serve_tcp(port)
        assert wait_until(lambda: driver.connected, timeout_s=3.0)
        assert wait_until(lambda: len(settings_received(fake)) == 2 * len(EXPECTED))
        assert settings_received(fake) == EXPECTED + EXPECTED


@pytest.mark.parametrize(("key", "value"), [
    ("max_xaccel", -0.3), ("max_xdecel", 0.3), ("max_yawaccel", -1.0),
    ("max_yawdecel", 1.0), ("top_xspeed", 0.0), ("top_xspeed", 100.0)])
def test_a_setting_of_the_wrong_sign_or_size_is_a_config_error_naming_it(
        key: str, value: float) -> None:
    with pytest.raises(ConfigError, match=rf"position2d:0\.{key}"):
        make_driver("/dev/null", **{key: value})
