"""Player's XDR bodies, byte for byte.

The vectors marked player.md are ``/work/shared/protocols/player.md``'s **[golden]** bytes
(Player 3.1.1-dev's own XDR packing). The sonar, bumper, power and ranger vectors are written
here from Player's interface definitions (playerproject/player @ cb1e0b13,
``libplayerinterface/interfaces/005_sonar.def``, ``014_bumper.def``, ``002_power.def``,
``062_ranger.def``) with the XDR rules of player.md §1.8 (count, count, elements; bytes packed
and padded to four; every scalar at least four bytes) — each test says which struct.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pshal.drivers.player import codec as c
from pshal.drivers.player import xdr
from pshal.hal.geometry import Pose2d, Pose3d, Size2d, Velocity2d
from pshal.hal.interfaces.blobfinder import Blob, BlobfinderData
from pshal.hal.interfaces.bumper import BumperData, BumperDefinition, BumperGeometry
from pshal.hal.interfaces.fiducial import FiducialData, FiducialItem
from pshal.hal.interfaces.laser import LaserConfig, LaserData
from pshal.hal.interfaces.position2d import Position2dData, Position2dGeometry
from pshal.hal.interfaces.power import PowerData
from pshal.hal.interfaces.sonar import SonarData, SonarGeometry


def hx(text: str) -> bytes:
    return bytes.fromhex(text.replace("|", " "))


# -- player.md golden vectors -----------------------------------------------------------------

def test_header_golden() -> None:  # player.md §1.2
    h = xdr.Header(interf=4, index=0, type=1, subtype=1, timestamp=1.5, seq=7, size=60,
                   host=0x7F000001, robot=6665)
    assert h.pack() == hx("7f000001 00001a09 00000004 00000000 00000001 00000001 "
                          "3ff8000000000000 00000007 0000003c")
    assert xdr.unpack_header(h.pack()) == h


def test_banner_is_32_bytes_player_v_version() -> None:  # player.md §1.1
    assert xdr.banner("3.1.1-dev") == hx("50 6c 61 79 65 72 20 76 2e 33 2e 31 2e 31 2d 64 65 76"
                                         ) + bytes(14)


def test_subscribe_request_captured_from_libplayerc() -> None:  # player.md §1.6
    body = hx("00000000 00000000 00000004 00000000 00000001 00000000 00000000")
    req = c.decode_device_req(body)
    assert req == c.DeviceRequest(c.DevAddr(0, 0, 4, 0), c.OPEN_MODE, "")
    assert c.encode_device_req(req) == body


def test_subscribe_ack_with_driver_name_golden() -> None:  # player.md §1.6
    body = c.encode_device_req(c.DeviceRequest(c.DevAddr(0, 6665, 4, 0), 1, "p2os"))
    assert len(body) == 36
    assert body.endswith(hx("00000001 00000005 00000005 70326f73 00000000"))


def test_devlist_golden() -> None:  # player.md §1.6
    addrs = [c.DevAddr(0, 6665, 4, 0), c.DevAddr(0, 6665, 6, 0)]
    body = hx("00000002 00000002 00000000 00001a09 00000004 00000000 "
              "00000000 00001a09 00000006 00000000")
    assert c.encode_devlist(addrs) == body
    assert c.decode_devlist(body) == tuple(addrs)


def test_driverinfo_golden() -> None:  # player.md §1.6
    body = c.encode_driverinfo(c.DevAddr(0, 6665, 6, 0), "sicklms200")
    assert len(body) == 36
    assert body.endswith(hx("0000000b 0000000b 7369636b 6c6d7332 30300000"))
    assert c.decode_driverinfo(body) == (c.DevAddr(0, 6665, 6, 0), "sicklms200")


def test_position2d_data_golden() -> None:  # player.md §1.9
    s = Position2dData(0.0, Pose2d(1, -2, 0.5), Velocity2d(0.25, 0, -0.125), True)
    body = hx("3ff0000000000000 c000000000000000 3fe0000000000000 "
              "3fd0000000000000 0000000000000000 bfc0000000000000 00000001")
    assert c.encode_position2d(s) == body
    assert c.decode_position2d(body, 0.0) == s


def test_position2d_full_data_message_golden() -> None:  # player.md §1.9
    s = Position2dData(0.0, Pose2d(1, -2, 0.5), Velocity2d(0.25, 0, -0.125), True)
    msg = xdr.message(xdr.Header(4, 0, xdr.DATA, 1, 1.5, robot=6665), c.encode_position2d(s))
    assert len(msg) == 92
    assert msg[:40] == hx("00000000 00001a09 00000004 00000000 00000001 00000001 "
                          "3ff8000000000000 00000000 00000034")


def test_cmd_vel_golden() -> None:  # player.md §1.9, captured from libplayerc
    body = hx("3fc999999999999a 0000000000000000 3fb999999999999a 00000001")
    assert c.encode_cmd_vel(c.CmdVel(0.2, 0.0, 0.1, 1)) == body
    assert c.decode_cmd_vel(body) == c.CmdVel(0.2, 0.0, 0.1, 1)


def test_laser_golden() -> None:  # player.md §1.9
    body = hx("bfc90fdb 3fc90fdb 3fc90fdb 41000000 "
              "00000003 00000003 3f800000 40200000 41000000 "
              "00000003 00000003 00010200 0000002a")
    s = LaserData(0.0, np.float32(-math.pi / 2), np.float32(math.pi / 2),
                  np.float32(math.pi / 2), 8.0, [1.0, 2.5, 8.0], [0, 1, 2], 42)
    assert c.encode_laser(s) == body
    assert c.decode_laser(body, 0.0) == s


def test_laser_of_361_beams_is_1844_bytes() -> None:  # player.md §1.9
    s = LaserData(0.0, -1.0, 1.0, 0.01, 8.0, np.ones(361), np.zeros(361, np.uint8), 1)
    assert len(c.encode_laser(s)) == 1844


def test_laser_config_is_28_bytes() -> None:  # player.md §1.9
    body = c.encode_laser_config(LaserConfig(-1.0, 1.0, 0.5, 8.0, 0.01, True, 10.0))
    assert len(body) == 28 and body[20:24] == hx("00000001")


def test_geometry_is_72_bytes_pose3d_then_bbox_width_length() -> None:  # player.md §1.9
    body = c.encode_geom(Pose2d(-0.04, 0.0, 0.0), Size2d(0.44, 0.38))
    assert len(body) == 72
    assert body[48:64] == hx("3fd851eb851eb852 3fdc28f5c28f5c29")   # sw 0.38, sl 0.44
    assert c.decode_geom(body) == Position2dGeometry(Pose2d(-0.04, 0, 0), Size2d(0.44, 0.38))


def test_blobfinder_golden() -> None:  # player.md §1.9
    body = hx("000000a0 00000078 00000001 00000001 00000000 00ff0000 00000064 00000050 "
              "0000003c 0000004b 00000055 00000037 00000041 00000000")
    s = BlobfinderData(0.0, 160, 120, (Blob(0, 0xFF0000, 100, 80, 60, 75, 85, 55, 65, 0.0),))
    assert c.encode_blobfinder(s) == body
    assert c.decode_blobfinder(body, 0.0) == s


def test_blobfinder_without_blobs_golden() -> None:  # player.md §1.9
    assert c.encode_blobfinder(BlobfinderData(0.0, 160, 120, ())) == hx(
        "000000a0 00000078 00000000 00000000")


def test_fiducial_golden() -> None:  # player.md §1.9
    body = (hx("00000001 00000001 00000003 4000000000000000") + bytes(32)
            + hx("3ff0000000000000") + bytes(48))
    s = FiducialData(0.0, (FiducialItem(3, Pose3d(2.0, 0, 0, 0, 0, 1.0)),))
    assert len(body) == 108
    assert c.encode_fiducial(s) == body
    assert c.decode_fiducial(body, 0.0) == s
    assert c.encode_fiducial(FiducialData(0.0, ())) == bytes(8)


def test_opaque_golden() -> None:  # player.md §1.9
    body = hx("00000005 00000005 01020304 05000000")
    assert c.encode_opaque(bytes([1, 2, 3, 4, 5])) == body
    assert c.decode_opaque(body) == bytes([1, 2, 3, 4, 5])


def test_simulation_pose2d_golden() -> None:  # player.md §1.9
    body = hx("00000003 00000003 72300000 3ff0000000000000") + bytes(16)
    assert c.encode_sim_pose2d("r0", Pose2d(1.0, 0, 0)) == body
    assert c.decode_sim_pose2d(body) == ("r0", Pose2d(1.0, 0, 0))


def test_small_bodies_golden() -> None:  # player.md §1.9
    assert c.encode_u32(c.DATAMODE_PULL) == hx("00000002")
    assert c.encode_u32(1) == hx("00000001")           # motor power on
    assert c.encode_u32(5) == hx("00000005")           # SYNCH OVERFLOW of 5


# -- vectors from Player's .def files ---------------------------------------------------------

def test_sonar_data_from_005_sonar_def() -> None:
    # player_sonar_data_t {uint32 ranges_count; float *ranges}: count, count, float32s.
    body = hx("00000002 00000002 3f000000 40a00000")            # 0.5 m, 5.0 m
    s = SonarData(0.0, [0.5, 5.0])
    assert c.encode_sonar(s) == body
    assert np.array_equal(c.decode_sonar(body, 0.0).ranges, s.ranges)


def test_sonar_geom_from_005_sonar_def() -> None:
    # player_sonar_geom_t {uint32 poses_count; player_pose3d_t *poses}: count, count, 6 doubles.
    body = c.encode_sonar_geom(SonarGeometry((Pose2d(0.1, 0.0, math.pi / 2),)))
    assert body == (hx("00000001 00000001 3fb999999999999a") + bytes(32)
                    + hx("3ff921fb54442d18"))


def test_bumper_data_from_014_bumper_def() -> None:
    # player_bumper_data_t {uint32 bumpers_count; uint8 *bumpers}: count, XDR bytes, padding.
    body = hx("00000005 00000005 00010000 01000000")
    s = BumperData(0.0, (False, True, False, False, True))
    assert c.encode_bumper(s) == body
    assert c.decode_bumper(body, 0.0) == s


def test_bumper_geom_from_014_bumper_def() -> None:
    # player_bumper_geom_t {bumper_def_count; player_bumper_define_t *bumper_def} with
    # define = {pose3d pose; float length; float radius}: 56 bytes each.
    g = BumperGeometry((BumperDefinition(Pose2d(0.2, 0.0, 0.0), 0.1, 0.25),))
    body = c.encode_bumper_geom(g)
    assert body == (hx("00000001 00000001 3fc999999999999a") + bytes(40)
                    + hx("3dcccccd 3e800000"))
    decoded = c.decode_bumper_geom(body).bumpers[0]
    assert decoded.pose == g.bumpers[0].pose and decoded.radius == 0.25


def test_power_data_from_002_power_def() -> None:
    # player_power_data_t {uint32 valid; float volts, percent, joules, watts; int32 charging}
    # valid = PLAYER_POWER_MASK_VOLTS (1): only the voltage, 12.5 V.
    body = hx("00000001 41480000 00000000 00000000 00000000 00000000")
    assert c.encode_power(PowerData(0.0, 12.5)) == body
    assert c.decode_power(body, 0.0) == PowerData(0.0, 12.5, None, None)


def test_power_with_percent_and_charging_sets_their_bits() -> None:
    # MASK_PERCENT 8 | MASK_CHARGING 16 | MASK_VOLTS 1 = 0x19; percent 50.0; charging 1.
    body = c.encode_power(PowerData(0.0, 12.0, 50.0, True))
    assert body == hx("00000019 41400000 42480000 00000000 00000000 00000001")


def test_ranger_ranges_from_062_ranger_def() -> None:
    # player_ranger_data_range_t {uint32 ranges_count; double *ranges}: count, count, doubles.
    body = hx("00000002 00000002 3ff0000000000000 4004000000000000")
    assert c.encode_ranger_ranges([1.0, 2.5]) == body
    assert c.decode_ranger_ranges(body).tolist() == [1.0, 2.5]


def test_ranger_config_from_062_ranger_def() -> None:
    # player_ranger_config_t: six doubles → 48 bytes.
    cfg = c.RangerConfig(-1.5, 1.5, 0.01, 8.0, 0.01, 10.0)
    assert len(c.encode_ranger_config(cfg)) == 48
    assert c.decode_ranger_config(c.encode_ranger_config(cfg)) == cfg


def test_ranger_geom_of_one_element() -> None:
    # player_ranger_geom_t: pose3d, bbox3d, element_poses (count, count, pose3d),
    # element_sizes (count, count, bbox3d) → 72 + 8 + 48 + 8 + 24 = 160 bytes.
    body = c.encode_ranger_geom(Pose2d(0.1, 0, 0), Size2d(0.156, 0.155))
    assert len(body) == 160
    assert c.decode_ranger_geom(body).pose == Pose2d(0.1, 0, 0)


# -- malformed bodies -------------------------------------------------------------------------

def test_counts_that_disagree_are_refused() -> None:
    with pytest.raises(xdr.XdrError, match="count 2 but XDR length 1"):
        c.decode_sonar(hx("00000002 00000001 3f000000"), 0.0)


def test_a_short_body_is_refused() -> None:
    with pytest.raises(xdr.XdrError, match="too short"):
        c.decode_position2d(bytes(51), 0.0)


def test_bytes_left_over_are_refused() -> None:
    with pytest.raises(xdr.XdrError, match="left over"):
        c.decode_cmd_vel(bytes(32))


def test_a_huge_count_is_refused_before_allocating() -> None:
    with pytest.raises(xdr.XdrError):
        c.decode_laser(bytes(16) + hx("7fffffff 7fffffff"), 0.0)


def test_a_u8_over_255_is_refused() -> None:
    with pytest.raises(xdr.XdrError, match="uint8"):
        c.decode_cmd_vel(bytes(24) + hx("00000100"))


def test_header_with_type_over_u8_is_refused() -> None:
    raw = xdr.Header(4, 0, 1, 1).pack()
    with pytest.raises(xdr.XdrError):
        xdr.unpack_header(raw[:16] + hx("00000100") + raw[20:])


# -- round trips -------------------------------------------------------------------------------

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
f32 = st.floats(allow_nan=False, allow_infinity=False, width=32)
u32 = st.integers(0, 2**32 - 1)
pose2d = st.builds(Pose2d, finite, finite, finite)
pose3d = st.builds(Pose3d, finite, finite, finite, finite, finite, finite)
stamp = finite


def test_cmd_car_golden() -> None:
    # player_position2d_cmd_car_t (playerproject/player 004_position2d.def): double velocity,
    # double angle — 0.5 m/s, 0.25.
    body = hx("3fe0000000000000 3fd0000000000000")
    assert c.encode_cmd_car(c.CmdCar(0.5, 0.25)) == body
    assert c.decode_cmd_car(body) == c.CmdCar(0.5, 0.25)


@settings(max_examples=50)
@given(finite, finite)
def test_cmd_car_round_trip(velocity: float, angle: float) -> None:
    cmd = c.CmdCar(velocity, angle)
    assert c.decode_cmd_car(c.encode_cmd_car(cmd)) == cmd


@settings(max_examples=50)
@given(stamp, pose2d, st.builds(Velocity2d, finite, finite, finite), st.booleans())
def test_position2d_round_trip(t: float, p: Pose2d, v: Velocity2d, stall: bool) -> None:
    s = Position2dData(t, p, v, stall)
    assert c.decode_position2d(c.encode_position2d(s), t) == s


@settings(max_examples=50)
@given(finite, finite, finite, st.integers(0, 255))
def test_cmd_vel_round_trip(vx: float, vy: float, va: float, state: int) -> None:
    cmd = c.CmdVel(vx, vy, va, state)
    assert c.decode_cmd_vel(c.encode_cmd_vel(cmd)) == cmd


@settings(max_examples=50)
@given(stamp, f32, f32, f32, f32, st.lists(f32, max_size=400), st.booleans(), u32)
def test_laser_round_trip(t: float, lo: float, hi: float, res: float, mr: float,
                          ranges: list[float], with_intensity: bool, scan_id: int) -> None:
    intensity = [i % 8 for i in range(len(ranges))] if with_intensity else []
    s = LaserData(t, lo, hi, res, mr, ranges, intensity, scan_id)
    assert c.decode_laser(c.encode_laser(s), t) == s


@settings(max_examples=30)
@given(st.builds(LaserConfig, f32, f32, f32, f32, f32, st.booleans(), f32))
def test_laser_config_round_trip(cfg: LaserConfig) -> None:
    assert c.decode_laser_config(c.encode_laser_config(cfg)) == cfg


@settings(max_examples=30)
@given(pose2d, st.builds(Size2d, finite, finite))
def test_geom_round_trip(p: Pose2d, size: Size2d) -> None:
    g = Position2dGeometry(p, size)
    assert c.decode_geom(c.encode_geom(p, size)) == g
    assert c.decode_ranger_geom(c.encode_ranger_geom(p, size)) == g


@settings(max_examples=30)
@given(st.lists(finite, max_size=400))
def test_ranger_round_trip(ranges: list[float]) -> None:
    assert c.decode_ranger_ranges(c.encode_ranger_ranges(ranges)).tolist() == ranges


@settings(max_examples=30)
@given(st.builds(c.RangerConfig, finite, finite, finite, finite, finite, finite))
def test_ranger_config_round_trip(cfg: c.RangerConfig) -> None:
    assert c.decode_ranger_config(c.encode_ranger_config(cfg)) == cfg


blob = st.builds(Blob, u32, u32, u32, u32, u32, u32, u32, u32, u32, f32)


@settings(max_examples=30)
@given(stamp, u32, u32, st.lists(blob, max_size=20))
def test_blobfinder_round_trip(t: float, w: int, h: int, blobs: list[Blob]) -> None:
    s = BlobfinderData(t, w, h, tuple(blobs))
    assert c.decode_blobfinder(c.encode_blobfinder(s), t) == s


@settings(max_examples=30)
@given(stamp, st.lists(st.builds(FiducialItem, st.integers(-2**31, 2**31 - 1), pose3d, pose3d),
                       max_size=10))
def test_fiducial_round_trip(t: float, items: list[FiducialItem]) -> None:
    s = FiducialData(t, tuple(items))
    assert c.decode_fiducial(c.encode_fiducial(s), t) == s


@settings(max_examples=30)
@given(stamp, st.lists(f32, max_size=32))
def test_sonar_round_trip(t: float, ranges: list[float]) -> None:
    out = c.decode_sonar(c.encode_sonar(SonarData(t, ranges)), t)
    assert out.timestamp == t and out.ranges.tolist() == np.float32(ranges).tolist()


@settings(max_examples=30)
@given(st.lists(pose2d, max_size=16))
def test_sonar_geom_round_trip(poses: list[Pose2d]) -> None:
    g = SonarGeometry(tuple(poses))
    assert c.decode_sonar_geom(c.encode_sonar_geom(g)) == g


@settings(max_examples=30)
@given(stamp, st.lists(st.booleans(), max_size=20))
def test_bumper_round_trip(t: float, bits: list[bool]) -> None:
    s = BumperData(t, tuple(bits))
    assert c.decode_bumper(c.encode_bumper(s), t) == s


@settings(max_examples=30)
@given(st.lists(st.builds(BumperDefinition, pose2d, f32, f32), max_size=10))
def test_bumper_geom_round_trip(bumpers: list[BumperDefinition]) -> None:
    g = BumperGeometry(tuple(bumpers))
    assert c.decode_bumper_geom(c.encode_bumper_geom(g)) == g


@settings(max_examples=30)
@given(stamp, f32, st.none() | f32, st.none() | st.booleans())
def test_power_round_trip(t: float, volts: float, percent: float | None,
                          charging: bool | None) -> None:
    s = PowerData(t, volts, percent, charging)
    assert c.decode_power(c.encode_power(s), t) == s


@settings(max_examples=30)
@given(st.binary(max_size=2000))
def test_opaque_round_trip(payload: bytes) -> None:
    assert c.decode_opaque(c.encode_opaque(payload)) == payload


@settings(max_examples=30)
@given(st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\0"),
               max_size=30), pose2d)
def test_sim_pose2d_round_trip(name: str, p: Pose2d) -> None:
    assert c.decode_sim_pose2d(c.encode_sim_pose2d(name, p)) == (name, p)


@settings(max_examples=30)
@given(st.builds(c.DevAddr, u32, u32, st.integers(0, 0xFFFF), st.integers(0, 0xFFFF)),
       st.integers(0, 255), st.text(st.characters(min_codepoint=1, max_codepoint=127),
                                    max_size=60))
def test_device_req_round_trip(addr: c.DevAddr, access: int, name: str) -> None:
    req = c.DeviceRequest(addr, access, name)
    assert c.decode_device_req(c.encode_device_req(req)) == req


@settings(max_examples=30)
@given(st.lists(st.builds(c.DevAddr, u32, u32, st.integers(0, 0xFFFF),
                          st.integers(0, 0xFFFF)), max_size=50))
def test_devlist_round_trip(addrs: list[c.DevAddr]) -> None:
    assert c.decode_devlist(c.encode_devlist(addrs)) == tuple(addrs)


@settings(max_examples=30)
@given(st.builds(c.ReplaceRule, *(st.integers(-2**31, 2**31 - 1) for _ in range(5))))
def test_replace_rule_round_trip(rule: c.ReplaceRule) -> None:
    assert c.decode_replace_rule(c.encode_replace_rule(rule)) == rule


@settings(max_examples=30)
@given(st.builds(xdr.Header, st.integers(0, 0xFFFF), st.integers(0, 0xFFFF),
                 st.integers(0, 255), st.integers(0, 255), finite, u32, u32, u32, u32))
def test_header_round_trip(h: xdr.Header) -> None:
    assert xdr.unpack_header(h.pack()) == h


@settings(max_examples=30)
@given(st.builds(c.DevAddr, u32, u32, st.integers(0, 0xFFFF), st.integers(0, 0xFFFF)),
       st.text(st.characters(min_codepoint=1, max_codepoint=127), max_size=60))
def test_driverinfo_round_trip(addr: c.DevAddr, name: str) -> None:
    assert c.decode_driverinfo(c.encode_driverinfo(addr, name)) == (addr, name)


@settings(max_examples=30)
@given(u32, u32)
def test_capability_and_u32_round_trip(mtype: int, subtype: int) -> None:
    assert c.decode_capability(c.encode_capability(mtype, subtype)) == (mtype, subtype)
    assert c.decode_u32(c.encode_u32(mtype)) == mtype


@settings(max_examples=30)
@given(pose2d)
def test_pose2d_round_trip(p: Pose2d) -> None:
    assert c.decode_pose2d(c.encode_pose2d(p)) == p
