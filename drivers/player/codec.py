"""Player's message bodies ↔ pshal's samples: a pure XDR codec, keyed by Player codes.

Each interface's code comes from its spec (:data:`hal.interfaces.SPECS`: position2d 4,
laser 6, …); Player's interfaces pshal has no spec for (the server meta-device, ranger,
simulation, opaque) are named here. The layouts are Player's ``.def`` files
(``libplayerinterface/interfaces/NNN_name.def``), the XDR rules :mod:`.xdr`'s; units stay
SI both sides. Every ``encode_*`` returns the body's bytes, every ``decode_*`` reads a whole
body (bytes left over or missing: :class:`~.xdr.XdrError`) and, for data, stamps the sample
with the ``timestamp`` it is given (the header's, or the receiver's clock).

Where Player carries less than pshal (float32 ranges and blob ranges, no uncertainty in a
geometry's z) a round trip keeps what Player carries; where it carries more (a pose3d's z,
roll and pitch) the extra is zero one way and dropped the other.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from pshal.drivers.player.xdr import MAX_DRIVER_STRING, Reader, Writer, XdrError, read_all
from pshal.hal.geometry import Pose2d, Pose3d, Size2d, Velocity2d
from pshal.hal.interfaces import SPECS
from pshal.hal.interfaces.blobfinder import Blob, BlobfinderData
from pshal.hal.interfaces.bumper import BumperData, BumperDefinition, BumperGeometry
from pshal.hal.interfaces.fiducial import FiducialData, FiducialItem
from pshal.hal.interfaces.laser import LaserConfig, LaserData
from pshal.hal.interfaces.position2d import Position2dData, Position2dGeometry
from pshal.hal.interfaces.power import PowerData
from pshal.hal.interfaces.sonar import SonarData, SonarGeometry


def _code(name: str) -> int:
    code = SPECS[name].code
    assert code is not None, name
    return code


# Interface codes: pshal's from the specs, Player's own from player.h.
PLAYER = 1
POWER = _code("power")
POSITION2D = _code("position2d")
SONAR = _code("sonar")
LASER = _code("laser")
BLOBFINDER = _code("blobfinder")
FIDUCIAL = _code("fiducial")
BUMPER = _code("bumper")
SIMULATION = 31
OPAQUE = _code("comms")          # comms travels as opaque (51)
RANGER = 62

#: Interface name as Player writes it (in a .cfg, in an address) → code.
INTERFACES: dict[str, int] = {
    "player": PLAYER, "power": POWER, "position2d": POSITION2D, "sonar": SONAR,
    "laser": LASER, "blobfinder": BLOBFINDER, "fiducial": FIDUCIAL, "bumper": BUMPER,
    "simulation": SIMULATION, "opaque": OPAQUE, "ranger": RANGER,
}
NAMES: dict[int, str] = {code: name for name, code in INTERFACES.items()}

# The server meta-device's request subtypes and constants (001_player.def).
PLAYER_REQ_DEVLIST, PLAYER_REQ_DRIVERINFO, PLAYER_REQ_DEV, PLAYER_REQ_DATA = 1, 2, 3, 4
PLAYER_REQ_DATAMODE, PLAYER_REQ_AUTH, PLAYER_REQ_NAMESERVICE = 5, 7, 8
PLAYER_REQ_ADD_REPLACE_RULE = 10
SYNCH_OK, SYNCH_OVERFLOW = 1, 2
OPEN_MODE, CLOSE_MODE, ERROR_MODE = 1, 2, 3
DATAMODE_PUSH, DATAMODE_PULL = 1, 2

# Subtypes per interface (the .def files' message lines).
POSITION2D_DATA_STATE, POSITION2D_DATA_GEOM = 1, 2
POSITION2D_CMD_VEL, POSITION2D_CMD_POS, POSITION2D_CMD_CAR, POSITION2D_CMD_VEL_HEAD = 1, 2, 3, 4
POSITION2D_REQ_GET_GEOM, POSITION2D_REQ_MOTOR_POWER = 1, 2
POSITION2D_REQ_SET_ODOM, POSITION2D_REQ_RESET_ODOM = 5, 6
LASER_DATA_SCAN = 1
LASER_REQ_GET_GEOM, LASER_REQ_SET_CONFIG, LASER_REQ_GET_CONFIG = 1, 2, 3
RANGER_DATA_RANGE, RANGER_DATA_INTNS, RANGER_DATA_GEOM = 1, 3, 5
RANGER_REQ_GET_GEOM, RANGER_REQ_GET_CONFIG = 1, 5
SONAR_DATA_RANGES, SONAR_REQ_GET_GEOM = 1, 1
BUMPER_DATA_STATE, BUMPER_REQ_GET_GEOM = 1, 1
POWER_DATA_STATE = 1
BLOBFINDER_DATA_BLOBS = 1
FIDUCIAL_DATA_SCAN = 1
OPAQUE_DATA_STATE, OPAQUE_CMD_DATA = 1, 1
SIMULATION_REQ_GET_POSE2D, SIMULATION_REQ_SET_POSE2D = 1, 2

# player_power_data_t's ``valid`` bits (002_power.def).
POWER_MASK_VOLTS, POWER_MASK_PERCENT, POWER_MASK_CHARGING = 1, 8, 16

#: Most elements any array we decode may hold (a scan of 361 beams is far below it; a
#: count past it is a malformed message, not an allocation).
MAX_ELEMENTS = 1 << 16


# -- the meta-device --------------------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class DevAddr:
    """``player_devaddr_t``: host, robot (the TCP port), interface code, index."""

    host: int
    robot: int
    interf: int
    index: int

    def write(self, w: Writer) -> None:
        w.u32(self.host, self.robot, self.interf, self.index)

    @classmethod
    def read(cls, r: Reader) -> DevAddr:
        host, robot, interf, index = r.u32(), r.u32(), r.u32(), r.u32()
        if interf > 0xFFFF or index > 0xFFFF:
            raise XdrError(f"{r.what}: interf {interf}, index {index} over u16")
        return cls(host, robot, interf, index)


@dataclass(frozen=True, slots=True)
class DeviceRequest:
    """``player_device_req_t``: subscribe (access 1) or unsubscribe (2) a device; the reply
    carries the driver's name and the access granted (3: error)."""

    addr: DevAddr
    access: int
    driver_name: str = ""


def encode_device_req(req: DeviceRequest) -> bytes:
    w = Writer()
    req.addr.write(w)
    w.u32(req.access)
    name = req.driver_name.encode("ascii", "replace")
    return w.counted_bytes(name + b"\0" if name else b"").bytes()


def decode_device_req(data: bytes) -> DeviceRequest:
    def read(r: Reader) -> DeviceRequest:
        addr = DevAddr.read(r)
        access = r.u8()
        name = r.counted_bytes(MAX_DRIVER_STRING)
        return DeviceRequest(addr, access, name.split(b"\0")[0].decode("ascii", "replace"))
    return read_all(data, "player_device_req_t", read)


def encode_devlist(addrs: Sequence[DevAddr]) -> bytes:
    """``player_device_devlist_t``: devices_count, count, addresses."""
    return Writer().counted_items(addrs, lambda w, a: a.write(w)).bytes()


def decode_devlist(data: bytes) -> tuple[DevAddr, ...]:
    def read(r: Reader) -> tuple[DevAddr, ...]:
        return tuple(DevAddr.read(r) for _ in range(r.count(4096)))
    return read_all(data, "player_device_devlist_t", read)


def encode_driverinfo(addr: DevAddr, name: str) -> bytes:
    """``player_device_driverinfo_t``: the address, then the driver's name with its NUL."""
    w = Writer()
    addr.write(w)
    return w.counted_bytes(name.encode("ascii", "replace") + b"\0").bytes()


def decode_driverinfo(data: bytes) -> tuple[DevAddr, str]:
    def read(r: Reader) -> tuple[DevAddr, str]:
        addr = DevAddr.read(r)
        return addr, r.counted_bytes(MAX_DRIVER_STRING).split(b"\0")[0].decode("ascii",
                                                                                 "replace")
    return read_all(data, "player_device_driverinfo_t", read)


def encode_u32(value: int) -> bytes:
    """A one-uint32 body (``player_uint32_t``, a uint8 state, a data mode)."""
    return Writer().u32(value).bytes()


def decode_u32(data: bytes, what: str = "uint32") -> int:
    return read_all(data, what, Reader.u32)


def decode_u8(data: bytes, what: str = "uint8") -> int:
    return read_all(data, what, Reader.u8)


def encode_capability(mtype: int, subtype: int) -> bytes:
    """``player_capabilities_req_t``: the message type and subtype asked about."""
    return Writer().u32(mtype, subtype).bytes()


def decode_capability(data: bytes) -> tuple[int, int]:
    return read_all(data, "player_capabilities_req_t", lambda r: (r.u32(), r.u32()))


@dataclass(frozen=True, slots=True)
class ReplaceRule:
    """``player_add_replace_rule_req_t``: -1 in a field matches anything."""

    interf: int
    index: int
    type: int
    subtype: int
    replace: int

    def matches(self, interf: int, index: int, mtype: int, subtype: int) -> bool:
        return all(rule in (-1, value) for rule, value in
                   ((self.interf, interf), (self.index, index), (self.type, mtype),
                    (self.subtype, subtype)))


def encode_replace_rule(rule: ReplaceRule) -> bytes:
    return Writer().i32(rule.interf, rule.index, rule.type, rule.subtype, rule.replace).bytes()


def decode_replace_rule(data: bytes) -> ReplaceRule:
    return read_all(data, "player_add_replace_rule_req_t",
                    lambda r: ReplaceRule(r.i32(), r.i32(), r.i32(), r.i32(), r.i32()))


# -- shared structs ---------------------------------------------------------------------------

def _write_pose3d(w: Writer, p: Pose3d) -> None:
    w.f64(p.px, p.py, p.pz, p.proll, p.ppitch, p.pyaw)


def _read_pose3d(r: Reader) -> Pose3d:
    return Pose3d(*r.f64s(6))


def _pose3d(p: Pose2d) -> Pose3d:
    return Pose3d(p.x, p.y, 0.0, 0.0, 0.0, p.yaw)


def _pose2d(p: Pose3d) -> Pose2d:
    return Pose2d(p.px, p.py, p.pyaw)


def encode_geom(pose: Pose2d, size: Size2d, height: float = 0.0) -> bytes:
    """``player_*_geom_t`` of position2d, laser and fiducial's first part: pose3d (the
    device in the robot frame) and bbox3d (sw, sl, sh: width, length, height) → 72 bytes."""
    w = Writer()
    _write_pose3d(w, _pose3d(pose))
    return w.f64(size.width, size.length, height).bytes()


def decode_geom(data: bytes) -> Position2dGeometry:
    def read(r: Reader) -> Position2dGeometry:
        pose = _pose2d(_read_pose3d(r))
        width, length, _height = r.f64s(3)
        return Position2dGeometry(pose, Size2d(length, width))
    return read_all(data, "geometry", read)


# -- position2d (004_position2d.def) ----------------------------------------------------------

def encode_position2d(s: Position2dData) -> bytes:
    """``player_position2d_data_t``: pos, vel (3 doubles each), stall → 52 bytes."""
    p, v = s.pose, s.velocity
    return Writer().f64(p.x, p.y, p.yaw, v.vx, v.vy, v.va).u32(1 if s.stall else 0).bytes()


def decode_position2d(data: bytes, timestamp: float) -> Position2dData:
    def read(r: Reader) -> Position2dData:
        x, y, yaw, vx, vy, va = r.f64s(6)
        return Position2dData(timestamp, Pose2d(x, y, yaw), Velocity2d(vx, vy, va),
                              bool(r.u8()))
    return read_all(data, "player_position2d_data_t", read)


@dataclass(frozen=True, slots=True)
class CmdVel:
    """``player_position2d_cmd_vel_t``: vx, vy (m/s), va (rad/s), state (motors on)."""

    vx: float
    vy: float
    va: float
    state: int = 1


def encode_cmd_vel(cmd: CmdVel) -> bytes:
    return Writer().f64(cmd.vx, cmd.vy, cmd.va).u32(cmd.state).bytes()


def decode_cmd_vel(data: bytes) -> CmdVel:
    def read(r: Reader) -> CmdVel:
        vx, vy, va = r.f64s(3)
        return CmdVel(vx, vy, va, r.u8())
    return read_all(data, "player_position2d_cmd_vel_t", read)


@dataclass(frozen=True, slots=True)
class CmdCar:
    """``player_position2d_cmd_car_t`` (``004_position2d.def``): velocity (m/s), angle (the
    turning angle; Stage's plugin takes it as the turn rate, rad/s)."""

    velocity: float
    angle: float


def encode_cmd_car(cmd: CmdCar) -> bytes:
    return Writer().f64(cmd.velocity, cmd.angle).bytes()


def decode_cmd_car(data: bytes) -> CmdCar:
    return read_all(data, "player_position2d_cmd_car_t", lambda r: CmdCar(*r.f64s(2)))


def encode_pose2d(p: Pose2d) -> bytes:
    """``player_pose2d_t`` (SET_ODOM's body)."""
    return Writer().f64(p.x, p.y, p.yaw).bytes()


def decode_pose2d(data: bytes) -> Pose2d:
    return read_all(data, "player_pose2d_t", lambda r: Pose2d(*r.f64s(3)))


# -- laser (006_laser.def) --------------------------------------------------------------------

def encode_laser(s: LaserData) -> bytes:
    """``player_laser_data_t``: angles, max range, ranges (float), intensity (bytes), id."""
    ranges = np.asarray(s.ranges, dtype=">f4")
    n = ranges.size
    intensity = s.intensity.tobytes()
    return (Writer().f32(s.min_angle, s.max_angle, s.resolution, s.max_range).u32(n, n)
            .raw(ranges.tobytes()).counted_bytes(intensity).u32(s.id & 0xFFFFFFFF).bytes())


def decode_laser(data: bytes, timestamp: float) -> LaserData:
    def read(r: Reader) -> LaserData:
        lo, hi, res, max_range = r.f32(), r.f32(), r.f32(), r.f32()
        ranges = np.array(r.counted("f", 4, MAX_ELEMENTS), dtype=np.float32)
        intensity = np.frombuffer(r.counted_bytes(MAX_ELEMENTS), dtype=np.uint8)
        if intensity.size not in (0, ranges.size):
            raise XdrError(f"player_laser_data_t: {intensity.size} intensities for "
                           f"{ranges.size} ranges")
        return LaserData(timestamp, lo, hi, res, max_range, ranges, intensity, r.u32())
    return read_all(data, "player_laser_data_t", read)


def encode_laser_config(c: LaserConfig) -> bytes:
    """``player_laser_config_t`` → 28 bytes."""
    return (Writer().f32(c.min_angle, c.max_angle, c.resolution, c.max_range, c.range_res)
            .u32(1 if c.intensity else 0).f32(c.scanning_frequency).bytes())


def decode_laser_config(data: bytes) -> LaserConfig:
    def read(r: Reader) -> LaserConfig:
        lo, hi, res, max_range, range_res = (r.f32() for _ in range(5))
        return LaserConfig(lo, hi, res, max_range, range_res, bool(r.u8()), r.f32())
    return read_all(data, "player_laser_config_t", read)


# -- ranger (062_ranger.def): Stage 4's laser ------------------------------------------------

def encode_ranger_ranges(ranges: Sequence[float] | np.ndarray) -> bytes:
    """``player_ranger_data_range_t``: ranges as doubles (count, count, elements)."""
    values = np.asarray(ranges, dtype=">f8")
    n = values.size
    return Writer().u32(n, n).raw(values.tobytes()).bytes()


def decode_ranger_ranges(data: bytes) -> np.ndarray:
    """The doubles of a ``player_ranger_data_range_t`` (or ``_intns_t``: the same layout)."""
    def read(r: Reader) -> np.ndarray:
        return np.array(r.counted("d", 8, MAX_ELEMENTS), dtype=np.float64)
    return read_all(data, "player_ranger_data_range_t", read)


encode_ranger_intensities = encode_ranger_ranges
decode_ranger_intensities = decode_ranger_ranges


@dataclass(frozen=True, slots=True)
class RangerConfig:
    """``player_ranger_config_t``: 6 doubles (rad, rad, rad, m, m, Hz)."""

    min_angle: float
    max_angle: float
    angular_res: float
    max_range: float
    range_res: float
    frequency: float


def encode_ranger_config(c: RangerConfig) -> bytes:
    return Writer().f64(c.min_angle, c.max_angle, c.angular_res, c.max_range, c.range_res,
                        c.frequency).bytes()


def decode_ranger_config(data: bytes) -> RangerConfig:
    return read_all(data, "player_ranger_config_t", lambda r: RangerConfig(*r.f64s(6)))


def encode_ranger_geom(pose: Pose2d, size: Size2d) -> bytes:
    """``player_ranger_geom_t`` of a one-element ranger (a laser): pose3d, bbox3d, one
    element pose (the origin of the device) and one element size."""
    w = Writer().raw(encode_geom(pose, size))
    w.u32(1, 1)
    _write_pose3d(w, Pose3d())
    return w.u32(1, 1).f64(size.width, size.length, 0.0).bytes()


def decode_ranger_geom(data: bytes) -> Position2dGeometry:
    """The device's pose and size (elements are read and dropped)."""
    def read(r: Reader) -> Position2dGeometry:
        pose = _pose2d(_read_pose3d(r))
        width, length, _ = r.f64s(3)
        for _ in range(r.count(MAX_ELEMENTS)):
            _read_pose3d(r)
        for _ in range(r.count(MAX_ELEMENTS)):
            r.f64s(3)
        return Position2dGeometry(pose, Size2d(length, width))
    return read_all(data, "player_ranger_geom_t", read)


# -- sonar (005_sonar.def), bumper (014_bumper.def), power (002_power.def) -----------------

def encode_sonar(s: SonarData) -> bytes:
    """``player_sonar_data_t``: ranges_count, count, floats (m)."""
    ranges = np.asarray(s.ranges, dtype=">f4")
    n = ranges.size
    return Writer().u32(n, n).raw(ranges.tobytes()).bytes()


def decode_sonar(data: bytes, timestamp: float) -> SonarData:
    def read(r: Reader) -> SonarData:
        return SonarData(timestamp, np.array(r.counted("f", 4, MAX_ELEMENTS), np.float32))
    return read_all(data, "player_sonar_data_t", read)


def encode_sonar_geom(g: SonarGeometry) -> bytes:
    """``player_sonar_geom_t``: poses_count, count, pose3d each (robot frame)."""
    return Writer().counted_items(g.poses, lambda w, p: _write_pose3d(w, _pose3d(p))).bytes()


def decode_sonar_geom(data: bytes) -> SonarGeometry:
    def read(r: Reader) -> SonarGeometry:
        return SonarGeometry(tuple(_pose2d(_read_pose3d(r))
                                   for _ in range(r.count(MAX_ELEMENTS))))
    return read_all(data, "player_sonar_geom_t", read)


def encode_bumper(s: BumperData) -> bytes:
    """``player_bumper_data_t``: bumpers_count, then the uint8 bits as XDR bytes."""
    return Writer().counted_bytes(bytes(1 if b else 0 for b in s.bumpers)).bytes()


def decode_bumper(data: bytes, timestamp: float) -> BumperData:
    def read(r: Reader) -> BumperData:
        return BumperData(timestamp, tuple(b != 0 for b in r.counted_bytes(MAX_ELEMENTS)))
    return read_all(data, "player_bumper_data_t", read)


def _write_bumper_def(w: Writer, b: BumperDefinition) -> None:
    _write_pose3d(w, _pose3d(b.pose))
    w.f32(b.length, b.radius)


def encode_bumper_geom(g: BumperGeometry) -> bytes:
    """``player_bumper_geom_t``: bumper_def_count, count, each pose3d + length + radius."""
    return Writer().counted_items(g.bumpers, _write_bumper_def).bytes()


def decode_bumper_geom(data: bytes) -> BumperGeometry:
    def read(r: Reader) -> BumperGeometry:
        out = []
        for _ in range(r.count(MAX_ELEMENTS)):
            pose = _pose2d(_read_pose3d(r))
            out.append(BumperDefinition(pose, r.f32(), r.f32()))
        return BumperGeometry(tuple(out))
    return read_all(data, "player_bumper_geom_t", read)


def encode_power(s: PowerData) -> bytes:
    """``player_power_data_t``: valid bits, volts, percent, joules, watts (floats),
    charging (int32); the bits say which fields the robot reports."""
    valid = POWER_MASK_VOLTS
    if s.percent is not None:
        valid |= POWER_MASK_PERCENT
    if s.charging is not None:
        valid |= POWER_MASK_CHARGING
    return (Writer().u32(valid).f32(s.volts, s.percent or 0.0, 0.0, 0.0)
            .i32(1 if s.charging else 0).bytes())


def decode_power(data: bytes, timestamp: float) -> PowerData:
    def read(r: Reader) -> PowerData:
        valid = r.u32()
        volts, percent, _joules, _watts = r.f32(), r.f32(), r.f32(), r.f32()
        charging = r.i32()
        return PowerData(timestamp, volts,
                         percent if valid & POWER_MASK_PERCENT else None,
                         charging == 1 if valid & POWER_MASK_CHARGING else None)
    return read_all(data, "player_power_data_t", read)


# -- blobfinder (007_blobfinder.def), fiducial (010_fiducial.def) ------------------------

def _write_blob(w: Writer, b: Blob) -> None:
    w.u32(b.id, b.color, b.area, b.x, b.y, b.left, b.right, b.top, b.bottom).f32(b.range)


def _read_blob(r: Reader) -> Blob:
    i, color, area, x, y, left, right, top, bottom = (r.u32() for _ in range(9))
    return Blob(i, color, area, x, y, left, right, top, bottom, r.f32())


def encode_blobfinder(s: BlobfinderData) -> bytes:
    """``player_blobfinder_data_t``: width, height, blobs (40 bytes each)."""
    return Writer().u32(s.width, s.height).counted_items(s.blobs, _write_blob).bytes()


def decode_blobfinder(data: bytes, timestamp: float) -> BlobfinderData:
    def read(r: Reader) -> BlobfinderData:
        width, height = r.u32(), r.u32()
        blobs = tuple(_read_blob(r) for _ in range(r.count(MAX_ELEMENTS)))
        return BlobfinderData(timestamp, width, height, blobs)
    return read_all(data, "player_blobfinder_data_t", read)


def _write_fiducial(w: Writer, item: FiducialItem) -> None:
    w.i32(item.id)
    _write_pose3d(w, item.pose)
    _write_pose3d(w, item.upose)


def encode_fiducial(s: FiducialData) -> bytes:
    """``player_fiducial_data_t``: items of id (int32), pose, upose (100 bytes each)."""
    return Writer().counted_items(s.items, _write_fiducial).bytes()


def decode_fiducial(data: bytes, timestamp: float) -> FiducialData:
    def read(r: Reader) -> FiducialData:
        items = tuple(FiducialItem(r.i32(), _read_pose3d(r), _read_pose3d(r))
                      for _ in range(r.count(MAX_ELEMENTS)))
        return FiducialData(timestamp, items)
    return read_all(data, "player_fiducial_data_t", read)


# -- opaque (comms), simulation ---------------------------------------------------------------

def encode_opaque(payload: bytes) -> bytes:
    """``player_opaque_data_t``: data_count, then the bytes (XDR bytes)."""
    return Writer().counted_bytes(bytes(payload)).bytes()


def decode_opaque(data: bytes) -> bytes:
    return read_all(data, "player_opaque_data_t", lambda r: r.counted_bytes(MAX_ELEMENTS))


def encode_sim_pose2d(name: str, pose: Pose2d) -> bytes:
    """``player_simulation_pose2d_req_t``: the model's name (with its NUL), its pose."""
    return (Writer().counted_bytes(name.encode("utf-8") + b"\0")
            .f64(pose.x, pose.y, pose.yaw).bytes())


def decode_sim_pose2d(data: bytes) -> tuple[str, Pose2d]:
    def read(r: Reader) -> tuple[str, Pose2d]:
        name = r.counted_bytes(MAX_ELEMENTS).split(b"\0")[0].decode("utf-8", "replace")
        return name, Pose2d(*r.f64s(3))
    return read_all(data, "player_simulation_pose2d_req_t", read)
