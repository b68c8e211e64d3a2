"""What a pshal log holds: topics, schemas, and the encoding of every sample and command.

Pure functions, no I/O: ``encode_*`` turn a HAL sample into a JSON-ready ``dict`` and
``decode_*`` turn it back. The pair is *exact*: ``decode(encode(s)) == s`` bit for bit, because

* Python floats (IEEE float64) are written with the shortest repr that reads back to the same
  double (both ``json`` and ``orjson`` do this), and
* arrays travel as their little-endian bytes (laser ranges as float32, intensity as uint8;
  base64 inside JSON), never as decimal text, so float32 ranges and any NaN/inf survive.

Every channel is JSON (``message_encoding="json"``, schema encoding ``jsonschema``), so any MCAP
viewer shows every message — except two kinds of exact channels written every tick:

* position2d and ground truth are ROS 2 CDR (``cdr``, schema encoding ``ros2msg``: the
  definitions in :data:`ROS2MSG_SCHEMAS`), which Foxglove and Lichtblick decode and plot
  without ROS or plugins, at a struct pack per sample instead of a dict and a JSON dump;
* the laser is a little-endian struct (``pshal-struct``, layout in :data:`LASER_LAYOUT` and
  in the file's schema record), because JSON cost ten times more per scan.

Logs written before position2d and ground truth were CDR (JSON) still decode. Two families
of channels (one per robot and interface):

* **pshal channels** (schema names ``pshal.*``) are exact and are what a replay reads:
  ``/r0/laser:0``, ``/r0/position2d:0``, ``/r0/position2d:0/cmd_vel``, ``/r0/decisions`` …
* **Foxglove channels** use Foxglove's well-known schemas so Foxglove and Lichtblick draw them
  without plugins: ``/r0/laser:0/scan`` (foxglove.LaserScan, in the robot's base frame),
  ``/r0/position2d:0/pose`` (foxglove.PoseInFrame, odometry frame), ``/r0/tf``
  (foxglove.FrameTransform: ``world → r0/odom → r0/base_link``), ``/scene``
  (foxglove.SceneUpdate: arena, beacons, robots) and ``/log`` (foxglove.Log). They are for
  viewing only; a replay never reads them.

Times: ``log_time`` of a sample is its timestamp in ns; ``publish_time`` is the time the
recorder *observed* it (the controller tick at which it became visible), which is what a
replay uses to show the sample at the same tick. Commands carry the tick time in both.
"""

from __future__ import annotations

import base64
import functools
import json
import math
import struct
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from importlib import resources
from typing import Any

import numpy as np

from pshal.hal.errors import LogError
from pshal.hal.geometry import Pose2d, Pose3d, Size2d, Velocity2d
from pshal.hal.interfaces import (
    Blob,
    BlobfinderData,
    CommsMessage,
    FiducialData,
    FiducialItem,
    GroundTruthData,
    LaserData,
    Position2dData,
    Position2dGeometry,
)

try:  # orjson is 10-20x faster than json for scans; json gives the same floats.
    import orjson as _orjson
except ImportError:  # pragma: no cover - exercised only where orjson is missing
    _orjson = None  # type: ignore[assignment]

#: MCAP header profile of a pshal log.
PROFILE = "pshal"
#: Metadata record holding the run's description (world, configs, seed, version).
RUN_METADATA = "pshal.run"
#: Metadata records describing each recorded robot are named ``pshal.robot.<name>``.
ROBOT_METADATA_PREFIX = "pshal.robot."
#: Topic of the tick marker: one message per controller step (lockstep) or runner tick.
TICK_TOPIC = "/pshal/tick"
SCENE_TOPIC = "/scene"
LOG_TOPIC = "/log"
WORLD_FRAME = "world"

#: The suffix of each command topic after the device address, by command.
COMMANDS = ("cmd_vel", "motor_power", "set_odometry", "send")


def sample_topic(robot: str, address: str) -> str:
    """``("r0", "laser:0")`` → ``"/r0/laser:0"``: the exact channel of a device's samples."""
    return f"/{robot}/{address}"


def command_topic(robot: str, address: str, command: str) -> str:
    """``("r0", "position2d:0", "cmd_vel")`` → ``"/r0/position2d:0/cmd_vel"``."""
    return f"/{robot}/{address}/{command}"


def decision_topic(robot: str) -> str:
    return f"/{robot}/decisions"


def split_topic(topic: str) -> tuple[str, str, str]:
    """``"/r0/position2d:0/cmd_vel"`` → ``("r0", "position2d:0", "cmd_vel")``; the last part
    is ``""`` for a sample channel."""
    parts = topic.split("/", 3)
    if len(parts) < 3 or parts[0]:
        return "", "", ""
    return parts[1], parts[2], parts[3] if len(parts) == 4 else ""


# -- JSON -------------------------------------------------------------------------------------

def _json_default(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (bytes, bytearray)):
        return base64.b64encode(value).decode("ascii")
    if isinstance(value, (tuple, set, frozenset)):
        return list(value)
    raise TypeError(f"cannot write {type(value).__name__} to a log: {value!r}")


if _orjson is not None:
    _OPTS = _orjson.OPT_SERIALIZE_NUMPY | _orjson.OPT_NON_STR_KEYS
    _orjson_dumps = _orjson.dumps

    def dumps(obj: Any) -> bytes:
        """Compact JSON bytes (orjson when installed; numpy arrays and scalars allowed)."""
        return _orjson_dumps(obj, default=_json_default, option=_OPTS)

    loads: Callable[[str | bytes], Any] = _orjson.loads
    JSON_LIBRARY = "orjson"
else:  # pragma: no cover
    def dumps(obj: Any) -> bytes:
        """Compact JSON bytes (orjson when installed; numpy arrays and scalars allowed)."""
        return json.dumps(obj, separators=(",", ":"), default=_json_default).encode()

    loads = json.loads
    JSON_LIBRARY = "json"


def b64(array: np.ndarray, dtype: str) -> str:
    """Little-endian bytes of ``array`` as ``dtype``, base64 (exact, compact)."""
    return base64.b64encode(np.ascontiguousarray(array, dtype=dtype).tobytes()).decode("ascii")


def unb64(text: str, dtype: str) -> np.ndarray:
    return np.frombuffer(base64.b64decode(text), dtype=dtype)


def _num(value: Any) -> float:
    """A float read back from JSON; ``None`` is what orjson writes for a non-finite scalar."""
    return math.nan if value is None else float(value)


# -- pshal schemas ----------------------------------------------------------------------------

def _schema(title: str, description: str, properties: Mapping[str, Any],
            required: tuple[str, ...] = ()) -> bytes:
    body: dict[str, Any] = {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "description": description,
        "type": "object",
        "properties": dict(properties),
    }
    if required:
        body["required"] = list(required)
    return json.dumps(body, indent=1).encode()


_NUM = {"type": ["number", "null"]}
_INT = {"type": "integer"}
_B64 = {"type": "string", "contentEncoding": "base64"}
_POSE = {"type": "array", "items": _NUM, "minItems": 6, "maxItems": 6,
         "description": "px, py, pz (m), roll, pitch, yaw (rad)"}

PSHAL_SCHEMAS: dict[str, bytes] = {
    "pshal.Position2dData": _schema(
        "pshal.Position2dData", "position2d sample: odometric pose (m, rad), velocity "
        "(m/s, rad/s, robot frame), stall; t = timestamp (s)",
        {k: _NUM for k in ("t", "x", "y", "yaw", "vx", "vy", "va")}
        | {"stall": {"type": "boolean"}},
        ("t", "x", "y", "yaw", "vx", "vy", "va", "stall")),
    "pshal.BlobfinderData": _schema(
        "pshal.BlobfinderData", "blobfinder: image size (px) and blobs "
        "[id, color 0xRRGGBB, area, x, y, left, right, top, bottom, range m]",
        {"t": _NUM, "width": _INT, "height": _INT,
         "blobs": {"type": "array", "items": {"type": "array", "minItems": 10, "maxItems": 10}}},
        ("t", "width", "height", "blobs")),
    "pshal.FiducialData": _schema(
        "pshal.FiducialData", "fiducial: items with id and pose in the sensor frame",
        {"t": _NUM, "items": {"type": "array", "items": {
            "type": "object", "properties": {"id": _INT, "pose": _POSE, "upose": _POSE},
            "required": ["id", "pose", "upose"]}}},
        ("t", "items")),
    "pshal.GroundTruthData": _schema(
        "pshal.GroundTruthData", "true pose in the world frame (m, rad); simulators only",
        {k: _NUM for k in ("t", "x", "y", "yaw")}, ("t", "x", "y", "yaw")),
    "pshal.CommsMessage": _schema(
        "pshal.CommsMessage", "a message received by comms: sender id and pose, payload "
        "(base64), inbox drops so far",
        {"t": _NUM, "sender": _INT, "x": _NUM, "y": _NUM, "yaw": _NUM, "payload": _B64,
         "dropped": _INT},
        ("t", "sender", "x", "y", "yaw", "payload")),
    "pshal.CmdVel": _schema(
        "pshal.CmdVel", "set_cmd_vel as the controller called it (m/s, rad/s)",
        {"vx": _NUM, "va": _NUM, "vy": _NUM}, ("vx", "va", "vy")),
    "pshal.MotorPower": _schema(
        "pshal.MotorPower", "set_motor_power", {"on": {"type": "boolean"}}, ("on",)),
    "pshal.SetOdometry": _schema(
        "pshal.SetOdometry", "set_odometry (m, rad)", {k: _NUM for k in ("x", "y", "yaw")},
        ("x", "y", "yaw")),
    "pshal.CommsSend": _schema(
        "pshal.CommsSend", "comms send: payload (base64)", {"payload": _B64}, ("payload",)),
    "pshal.Position2dGeometry": _schema(
        "pshal.Position2dGeometry", "body pose in the robot frame and footprint (m)",
        {k: _NUM for k in ("x", "y", "yaw", "length", "width")}),
    "pshal.Tick": _schema(
        "pshal.Tick", "one step of the controllers at time t (s)", {"t": _NUM}, ("t",)),
    "pshal.Decision": _schema(
        "pshal.Decision", "a controller's decision: input state, chosen behaviour, TD error, "
        "reward, Q-values touched … (free-form fields)",
        {"robot": {"type": "string"}, "t": _NUM}, ("robot", "t")),
}

#: The exact laser channel is binary: JSON cost ~10 µs per 361-beam scan against ~1 µs for a
#: struct (``benchmarks/bench_mcap.py``), which mattered more than readability in a viewer.
BINARY_ENCODING = "pshal-struct"
LASER_HEAD = struct.Struct("<dddddqII")
LASER_LAYOUT = (
    b"pshal.LaserData, little-endian, no padding:\n"
    b"  float64 timestamp (s), float64 min_angle, float64 max_angle, float64 resolution (rad),\n"
    b"  float64 max_range (m), int64 id, uint32 n_ranges, uint32 n_intensity,\n"
    b"  float32 ranges[n_ranges] (m), uint8 intensity[n_intensity]\n"
)
BINARY_SCHEMAS: dict[str, bytes] = {"pshal.LaserData": LASER_LAYOUT}

#: The exact position2d and ground-truth channels are ROS 2 CDR (XCDR1, little endian, the
#: encapsulation header then the fields; float64s need no padding after it), with their
#: ``ros2msg`` definitions stored as the schemas: Foxglove and Lichtblick decode them natively.
CDR_ENCODING = "cdr"
CDR_LE = b"\x00\x01\x00\x00"
POSITION2D_CDR = struct.Struct("<4s7d?")
GROUNDTRUTH_CDR = struct.Struct("<4s4d")
pack_position2d = POSITION2D_CDR.pack
pack_groundtruth = GROUNDTRUTH_CDR.pack
ROS2MSG_SCHEMAS: dict[str, bytes] = {
    "pshal_msgs/msg/Position2dData": (
        b"# position2d sample (pshal): odometric pose (m, rad), velocity (m/s, rad/s, robot\n"
        b"# frame), stall; t = timestamp (s)\n"
        b"float64 t\nfloat64 x\nfloat64 y\nfloat64 yaw\nfloat64 vx\nfloat64 vy\n"
        b"float64 va\nbool stall\n"),
    "pshal_msgs/msg/GroundTruthData": (
        b"# true pose in the world frame (m, rad); simulators only (pshal); t = timestamp (s)\n"
        b"float64 t\nfloat64 x\nfloat64 y\nfloat64 yaw\n"),
}

#: Schema name of each interface's sample channel.
SAMPLE_SCHEMAS: dict[str, str] = {
    "position2d": "pshal_msgs/msg/Position2dData",
    "laser": "pshal.LaserData",
    "blobfinder": "pshal.BlobfinderData",
    "fiducial": "pshal.FiducialData",
    "groundtruth": "pshal_msgs/msg/GroundTruthData",
    "comms": "pshal.CommsMessage",
}

COMMAND_SCHEMAS: dict[str, str] = {
    "cmd_vel": "pshal.CmdVel",
    "motor_power": "pshal.MotorPower",
    "set_odometry": "pshal.SetOdometry",
    "send": "pshal.CommsSend",
}

FOXGLOVE_SCHEMAS = ("foxglove.LaserScan", "foxglove.PoseInFrame", "foxglove.FrameTransform",
                    "foxglove.SceneUpdate", "foxglove.Log")


@functools.cache
def foxglove_schema(name: str) -> bytes:
    """The JSON schema stored for a Foxglove channel: Foxglove's published schema, shipped in
    ``hal/foxglove_schemas`` (MIT, see the LICENSE there)."""
    short = name.split(".", 1)[1]
    return (resources.files("pshal.hal.foxglove_schemas") / f"{short}.json").read_bytes()


# -- samples ↔ dicts --------------------------------------------------------------------------

def encode_position2d(s: Position2dData) -> dict[str, Any]:
    """The JSON form (logs written before position2d was CDR; :func:`decode_position2d`)."""
    p, v = s.pose, s.velocity
    return {"t": s.timestamp, "x": p.x, "y": p.y, "yaw": p.yaw,
            "vx": v.vx, "vy": v.vy, "va": v.va, "stall": bool(s.stall)}


def decode_position2d(d: Mapping[str, Any]) -> Position2dData:
    return Position2dData(_num(d["t"]), Pose2d(_num(d["x"]), _num(d["y"]), _num(d["yaw"])),
                          Velocity2d(_num(d["vx"]), _num(d["vy"]), _num(d["va"])),
                          bool(d["stall"]))


def encode_position2d_cdr(s: Position2dData) -> bytes:
    """The exact position2d message (:data:`POSITION2D_CDR`)."""
    p, v = s.pose, s.velocity
    return pack_position2d(CDR_LE, s.timestamp, p.x, p.y, p.yaw, v.vx, v.vy, v.va,
                           bool(s.stall))


def decode_position2d_message(data: bytes) -> Position2dData:
    """An exact position2d message: CDR, or the JSON of older logs."""
    if data[:1] == b"{":
        return decode_position2d(loads(data))
    _check_cdr(data, POSITION2D_CDR, "position2d")
    _, t, x, y, yaw, vx, vy, va, stall = POSITION2D_CDR.unpack(data)
    return Position2dData(t, Pose2d(x, y, yaw), Velocity2d(vx, vy, va), stall)


def _check_cdr(data: bytes, layout: struct.Struct, what: str) -> None:
    if len(data) != layout.size or data[:4] != CDR_LE:
        raise ValueError(f"{what} message of {len(data)} bytes starting {bytes(data[:4])!r}: "
                         f"not the {layout.size}-byte little-endian CDR record")


def encode_laser(s: LaserData) -> bytes:
    """The exact binary form of a scan (layout: :data:`LASER_LAYOUT`)."""
    ranges, intensity = s.ranges, s.intensity
    return (LASER_HEAD.pack(s.timestamp, s.min_angle, s.max_angle, s.resolution, s.max_range,
                            s.id, ranges.size, intensity.size)
            + ranges.astype("<f4", copy=False).tobytes() + intensity.tobytes())


def decode_laser(data: bytes) -> LaserData:
    t, lo, hi, res, max_range, scan_id, n, m = LASER_HEAD.unpack_from(data)
    start = LASER_HEAD.size
    if len(data) != start + 4 * n + m:
        raise ValueError(f"laser record of {len(data)} bytes for {n} ranges, {m} intensities")
    ranges = np.frombuffer(data, "<f4", n, start)
    intensity = np.frombuffer(data, "u1", m, start + 4 * n)
    return LaserData(t, lo, hi, res, max_range, ranges, intensity, scan_id)


def _blob_row(b: Blob) -> list[Any]:
    return [b.id, b.color, b.area, b.x, b.y, b.left, b.right, b.top, b.bottom, b.range]


def encode_blobfinder(s: BlobfinderData) -> dict[str, Any]:
    return {"t": s.timestamp, "width": s.width, "height": s.height,
            "blobs": [_blob_row(b) for b in s.blobs]}


def decode_blobfinder(d: Mapping[str, Any]) -> BlobfinderData:
    blobs = tuple(Blob(int(r[0]), int(r[1]), int(r[2]), int(r[3]), int(r[4]), int(r[5]),
                       int(r[6]), int(r[7]), int(r[8]), _num(r[9])) for r in d["blobs"])
    return BlobfinderData(_num(d["t"]), int(d["width"]), int(d["height"]), blobs)


def _pose3(p: Pose3d) -> list[float]:
    return [p.px, p.py, p.pz, p.proll, p.ppitch, p.pyaw]


def _unpose3(v: list[Any]) -> Pose3d:
    return Pose3d(*(_num(x) for x in v))


def encode_fiducial(s: FiducialData) -> dict[str, Any]:
    return {"t": s.timestamp, "items": [
        {"id": it.id, "pose": _pose3(it.pose), "upose": _pose3(it.upose)} for it in s.items]}


def decode_fiducial(d: Mapping[str, Any]) -> FiducialData:
    items = tuple(FiducialItem(int(it["id"]), _unpose3(it["pose"]), _unpose3(it["upose"]))
                  for it in d["items"])
    return FiducialData(_num(d["t"]), items)


def encode_groundtruth(s: GroundTruthData) -> dict[str, Any]:
    """The JSON form (logs written before ground truth was CDR)."""
    return {"t": s.timestamp, "x": s.pose.x, "y": s.pose.y, "yaw": s.pose.yaw}


def decode_groundtruth(d: Mapping[str, Any]) -> GroundTruthData:
    return GroundTruthData(_num(d["t"]), Pose2d(_num(d["x"]), _num(d["y"]), _num(d["yaw"])))


def encode_groundtruth_cdr(s: GroundTruthData) -> bytes:
    """The exact ground-truth message (:data:`GROUNDTRUTH_CDR`)."""
    return pack_groundtruth(CDR_LE, s.timestamp, s.pose.x, s.pose.y, s.pose.yaw)


def decode_groundtruth_message(data: bytes) -> GroundTruthData:
    """An exact ground-truth message: CDR, or the JSON of older logs."""
    if data[:1] == b"{":
        return decode_groundtruth(loads(data))
    _check_cdr(data, GROUNDTRUTH_CDR, "groundtruth")
    _, t, x, y, yaw = GROUNDTRUTH_CDR.unpack(data)
    return GroundTruthData(t, Pose2d(x, y, yaw))


def encode_comms(m: CommsMessage, dropped: int = 0) -> dict[str, Any]:
    p = m.sender_pose
    return {"t": m.timestamp, "sender": m.sender, "x": p.x, "y": p.y, "yaw": p.yaw,
            "payload": base64.b64encode(bytes(m.payload)).decode("ascii"), "dropped": dropped}


def decode_comms(d: Mapping[str, Any]) -> tuple[CommsMessage, int]:
    """A received message and the inbox's drop count when it was received."""
    msg = CommsMessage(_num(d["t"]), int(d["sender"]),
                       Pose2d(_num(d["x"]), _num(d["y"]), _num(d["yaw"])),
                       base64.b64decode(d["payload"]))
    return msg, int(d.get("dropped", 0))


def _json_codec(encode: Callable[[Any], dict[str, Any]],
                decode: Callable[[Mapping[str, Any]], Any]
                ) -> tuple[Callable[[Any], bytes], Callable[[bytes], Any]]:
    return (lambda sample: dumps(encode(sample))), (lambda data: decode(loads(data)))


_CODECS: dict[str, tuple[Callable[[Any], bytes], Callable[[bytes], Any]]] = {
    "position2d": (encode_position2d_cdr, decode_position2d_message),
    "laser": (encode_laser, decode_laser),
    "blobfinder": _json_codec(encode_blobfinder, decode_blobfinder),
    "fiducial": _json_codec(encode_fiducial, decode_fiducial),
    "groundtruth": (encode_groundtruth_cdr, decode_groundtruth_message),
}

#: Interface → sample → message bytes (exact).
ENCODERS: dict[str, Callable[[Any], bytes]] = {k: v[0] for k, v in _CODECS.items()}
#: Interface → message bytes → sample.
DECODERS: dict[str, Callable[[bytes], Any]] = {k: v[1] for k, v in _CODECS.items()}


def schema_record(name: str) -> tuple[str, str, bytes]:
    """(schema encoding, message encoding, schema data) of a schema name."""
    if name in BINARY_SCHEMAS:
        return BINARY_ENCODING, BINARY_ENCODING, BINARY_SCHEMAS[name]
    if name in ROS2MSG_SCHEMAS:
        return "ros2msg", CDR_ENCODING, ROS2MSG_SCHEMAS[name]
    if name in PSHAL_SCHEMAS:
        return "jsonschema", "json", PSHAL_SCHEMAS[name]
    if name in FOXGLOVE_SCHEMAS:
        return "jsonschema", "json", foxglove_schema(name)
    raise ValueError(f"unknown schema {name!r}")


def encode_geometry(g: Position2dGeometry) -> dict[str, Any]:
    return {"x": g.pose.x, "y": g.pose.y, "yaw": g.pose.yaw,
            "length": g.size.length, "width": g.size.width}


def decode_geometry(d: Mapping[str, Any]) -> Position2dGeometry:
    return Position2dGeometry(Pose2d(_num(d["x"]), _num(d["y"]), _num(d["yaw"])),
                              Size2d(_num(d["length"]), _num(d["width"])))


# -- commands ---------------------------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class Command:
    """One command a controller gave: when (s), which robot, which device and command, and
    its arguments exactly as passed (``cmd_vel``: (vx, va, vy); ``motor_power``: (on,);
    ``set_odometry``: (x, y, yaw); ``send``: (payload bytes,))."""

    t: float
    robot: str
    address: str
    command: str
    args: tuple[Any, ...]

    def __str__(self) -> str:
        return f"{self.address}.{self.command}{self.args!r} at t={self.t!r} s"


def encode_command(command: str, args: tuple[Any, ...]) -> dict[str, Any]:
    if command == "cmd_vel":
        vx, va, vy = args
        return {"vx": vx, "va": va, "vy": vy}
    if command == "motor_power":
        return {"on": bool(args[0])}
    if command == "set_odometry":
        x, y, yaw = args
        return {"x": x, "y": y, "yaw": yaw}
    if command == "send":
        return {"payload": base64.b64encode(bytes(args[0])).decode("ascii")}
    raise ValueError(f"unknown command {command!r}; known: {', '.join(COMMANDS)}")


def decode_command(command: str, d: Mapping[str, Any]) -> tuple[Any, ...]:
    if command == "cmd_vel":
        return (_num(d["vx"]), _num(d["va"]), _num(d["vy"]))
    if command == "motor_power":
        return (bool(d["on"]),)
    if command == "set_odometry":
        return (_num(d["x"]), _num(d["y"]), _num(d["yaw"]))
    if command == "send":
        return (base64.b64decode(d["payload"]),)
    raise LogError(f"unknown command channel {command!r}")


# -- Foxglove messages ------------------------------------------------------------------------

def to_ns(t_s: float) -> int:
    """Seconds → integer nanoseconds (MCAP times are unsigned)."""
    if not math.isfinite(t_s) or t_s < 0:
        raise LogError(f"cannot log time {t_s!r} s: MCAP times are non-negative and finite")
    return round(t_s * 1e9)


def fox_time(ns: int) -> dict[str, int]:
    sec, nsec = divmod(ns, 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def _quat_yaw(yaw: float) -> dict[str, float]:
    return {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2.0), "w": math.cos(yaw / 2.0)}


def _finite(v: float) -> float:
    return v if math.isfinite(v) else 0.0


def fox_pose(p: Pose2d, z: float = 0.0) -> dict[str, Any]:
    return {"position": {"x": _finite(p.x), "y": _finite(p.y), "z": z},
            "orientation": _quat_yaw(_finite(p.yaw))}


def fox_laser_scan(s: LaserData, ns: int, frame_id: str, mount: Pose2d) -> dict[str, Any]:
    """foxglove.LaserScan in ``frame_id`` (the robot's base frame) with the laser's mount pose.
    Foxglove spaces beams evenly from start to end angle, so end = min + (n-1)·resolution.
    Non-finite ranges are drawn as 0 (JSON has no inf)."""
    n = s.ranges.size
    ranges = s.ranges
    if not np.isfinite(ranges).all():
        ranges = np.where(np.isfinite(ranges), ranges, np.float32(0.0))
    return {"timestamp": fox_time(ns), "frame_id": frame_id, "pose": fox_pose(mount, 0.0),
            "start_angle": s.min_angle,
            "end_angle": s.min_angle + max(n - 1, 0) * s.resolution,
            "ranges": ranges if _orjson is not None else ranges.tolist(),
            "intensities": s.intensity if _orjson is not None else s.intensity.tolist()}


def fox_pose_in_frame(p: Pose2d, ns: int, frame_id: str) -> dict[str, Any]:
    return {"timestamp": fox_time(ns), "frame_id": frame_id, "pose": fox_pose(p)}


def fox_transform(parent: str, child: str, p: Pose2d, ns: int) -> dict[str, Any]:
    return {"timestamp": fox_time(ns), "parent_frame_id": parent, "child_frame_id": child,
            "translation": {"x": _finite(p.x), "y": _finite(p.y), "z": 0.0},
            "rotation": _quat_yaw(_finite(p.yaw))}


def fox_log(ns: int, level: int, message: str, name: str) -> dict[str, Any]:
    return {"timestamp": fox_time(ns), "level": level, "message": message, "name": name,
            "file": "", "line": 0}


def inverse(p: Pose2d) -> Pose2d:
    """The pose whose composition with ``p`` is the identity."""
    c, s = math.cos(p.yaw), math.sin(p.yaw)
    return Pose2d(-(c * p.x + s * p.y), s * p.x - c * p.y, -p.yaw)


# -- the scene --------------------------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class SceneBeacon:
    """A landmark post: a square of side ``size`` (m) centred on (x, y) in the world frame."""

    id: int
    x: float
    y: float
    size: float = 0.1
    name: str = ""


@dataclass(frozen=True, slots=True)
class SceneDescription:
    """What to draw in the world frame, given by whoever knows the world (hal never imports
    the simulator). ``arena`` is (x length, y width) in metres, centred on the origin;
    ``walls`` are extra segments (x0, y0, x1, y1) in metres."""

    arena: tuple[float, float] | None = None
    beacons: tuple[SceneBeacon, ...] = ()
    walls: tuple[tuple[float, float, float, float], ...] = ()

    @classmethod
    def from_backend(cls, backend: Any) -> SceneDescription | None:
        """Duck-typed: a backend with ``arena_size`` (x, y) and/or ``beacons`` (objects with
        ``id``, ``x``, ``y`` and optionally ``size``, ``name``), like the simulator; ``None``
        for a backend that knows no world (real robots, replays)."""
        arena = getattr(backend, "arena_size", None)
        beacons = getattr(backend, "beacons", None)
        if arena is None and beacons is None:
            return None
        return cls(
            arena=(float(arena[0]), float(arena[1])) if arena is not None else None,
            beacons=tuple(
                SceneBeacon(int(b.id), float(b.x), float(b.y), float(getattr(b, "size", 0.1)),
                            str(getattr(b, "name", ""))) for b in (beacons or ())),
        )


def _color(rgb: int, a: float = 1.0) -> dict[str, float]:
    return {"r": ((rgb >> 16) & 0xFF) / 255.0, "g": ((rgb >> 8) & 0xFF) / 255.0,
            "b": (rgb & 0xFF) / 255.0, "a": a}


_IDENTITY = fox_pose(Pose2d())


def _entity(ns: int, frame_id: str, entity_id: str, *, frame_locked: bool = False,
            **primitives: list[dict[str, Any]]) -> dict[str, Any]:
    entity: dict[str, Any] = {
        "timestamp": fox_time(ns), "frame_id": frame_id, "id": entity_id,
        "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": frame_locked, "metadata": [],
    }
    for kind in ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts",
                 "models"):
        entity[kind] = primitives.get(kind, [])
    return entity


def _text(text: str, x: float, y: float, z: float) -> dict[str, Any]:
    return {"pose": fox_pose(Pose2d(x, y), z), "billboard": True, "font_size": 14.0,
            "scale_invariant": True, "color": _color(0xFFFFFF), "text": text}


def _line(kind: int, points: list[tuple[float, float]], rgb: int, thickness: float
          ) -> dict[str, Any]:
    return {"type": kind, "pose": _IDENTITY, "thickness": thickness, "scale_invariant": False,
            "points": [{"x": x, "y": y, "z": 0.0} for x, y in points], "color": _color(rgb),
            "colors": [], "indices": []}


def fox_scene_update(scene: SceneDescription | None,
                     robots: list[tuple[str, Size2d, int | None]], ns: int) -> dict[str, Any]:
    """foxglove.SceneUpdate: the arena outline, walls and beacons in the world frame, and one
    box per robot locked to its ``<name>/base_link`` frame. ``robots`` are (name, footprint,
    colour 0xRRGGBB or None)."""
    entities: list[dict[str, Any]] = []
    if scene is not None:
        lines = []
        if scene.arena is not None:
            hx, hy = scene.arena[0] / 2.0, scene.arena[1] / 2.0
            lines.append(_line(1, [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)], 0xC0C0C0, 0.05))
        if scene.walls:
            pts = [p for x0, y0, x1, y1 in scene.walls for p in ((x0, y0), (x1, y1))]
            lines.append(_line(2, pts, 0xC0C0C0, 0.05))
        if lines:
            entities.append(_entity(ns, WORLD_FRAME, "arena", lines=lines))
        for b in scene.beacons:
            cube = {"pose": fox_pose(Pose2d(b.x, b.y), 0.25),
                    "size": {"x": b.size, "y": b.size, "z": 0.5}, "color": _color(0xFFD700)}
            entities.append(_entity(ns, WORLD_FRAME, f"beacon/{b.id}", cubes=[cube],
                                    texts=[_text(b.name or f"beacon {b.id}", b.x, b.y, 0.7)]))
    for name, size, rgb in robots:
        cube = {"pose": fox_pose(Pose2d(), 0.12),
                "size": {"x": size.length, "y": size.width, "z": 0.24},
                "color": _color(0x3070E0 if rgb is None else rgb, 0.8)}
        arrow = {"pose": fox_pose(Pose2d(), 0.25), "shaft_length": size.length * 0.4,
                 "shaft_diameter": 0.03, "head_length": 0.1, "head_diameter": 0.08,
                 "color": _color(0xFFFFFF)}
        entities.append(_entity(ns, f"{name}/base_link", f"robot/{name}", frame_locked=True,
                                cubes=[cube], arrows=[arrow], texts=[_text(name, 0.0, 0.0, 0.5)]))
    return {"deletions": [], "entities": entities}


# -- recording frames (a backend's per-tick snapshot of every robot) -------------------------

FRAME_INTERFACES = ("groundtruth", "position2d", "laser", "blobfinder", "fiducial")
"""The interfaces a recording frame carries (position2d, groundtruth: ``:0`` of each robot)."""


FRAME_VERSION = 3
"""The newest recording-frame layout (``layout["version"]``; absent: 1)."""

PACKED_HEAD = struct.Struct("=qdqiiii")
"""A packed frame's head (layout version 3): seq, time s, scan id, robots n, laser beams b
(-1: no laser readings), blobs k and fiducial items j (-1: no blob or fiducial readings)."""


def journal_commands(data: bytes | memoryview) -> list[tuple[int, float, float, float]]:
    """A backend's velocity-command journal (float64 quadruples robot index, vx, va, vy in
    native byte order, as the simulator keeps it: one C call per command) as tuples."""
    view = memoryview(data)
    if view.nbytes % 32:
        raise LogError(f"velocity-command journal of {view.nbytes} bytes: not a whole number "
                       "of (robot, vx, va, vy) float64 quadruples")
    flat = view.cast("B").cast("d").tolist()
    return list(zip(map(int, flat[0::4]), flat[1::4], flat[2::4], flat[3::4], strict=True))


@dataclass(frozen=True)
class PackedOffsets:
    """Where each block of a packed frame (layout version 3) starts, in bytes."""

    motion: int
    truth: int
    ranges: int
    intensity: int
    blob_rows: int
    blob_ranges: int
    fiducial_rows: int
    fiducial_xy: int
    end: int


@functools.lru_cache(maxsize=256)
def packed_offsets(n: int, beams: int, k: int, j: int) -> PackedOffsets:
    """The block offsets of a packed frame of ``n`` robots, ``beams`` laser beams, ``k``
    blobs and ``j`` fiducial items (negative counts: no such block). Every block starts on
    8 bytes: the head, motion (float64 (7n,): every robot's odometry x, y, yaw, then every
    velocity vx, vy, va, then every stall 0/1), truth (float64 (n, 3)), laser ranges
    (float32 (n, b)), intensity (uint8 (n, b), padded to 8), blob rows (int64 (k, 10):
    robot, id, color, area, x, y, left, right, top, bottom, robot ascending), blob ranges
    (float64 (k,)), fiducial rows (int64 (j, 2): robot, id), fiducial x, y (float64 (j, 2))."""
    motion = PACKED_HEAD.size
    truth = motion + 56 * n
    ranges = truth + 24 * n
    m = n * max(beams, 0)
    intensity = ranges + 4 * m
    blob_rows = intensity + ((m + 7) & ~7)
    blob_ranges = blob_rows + 80 * max(k, 0)
    fiducial_rows = blob_ranges + 8 * max(k, 0)
    fiducial_xy = fiducial_rows + 16 * max(j, 0)
    return PackedOffsets(motion, truth, ranges, intensity, blob_rows, blob_ranges,
                         fiducial_rows, fiducial_xy, fiducial_xy + 16 * max(j, 0))


def expand_frame(layout: Mapping[str, Any], frame: Any) -> tuple[Any, ...]:
    """A recording frame in the form of version 1 (the same frame of a layout without
    ``version`` is returned as it is). Version 3 frames are one bytes-like block each, the
    *packed frame* (:data:`PACKED_HEAD`, then the blocks of :func:`packed_offsets`), all in
    native byte order (the writer runs on the recording machine): the simulator copies its
    readings into it as its kernels wrote them and the writer process decodes it here. Its
    fiducial items have the pose (x, y, 0, 0, 0, 0) and the uncertainty
    ``layout["fiducial_upose"]``."""
    if layout.get("version", 1) == 1:
        return frame
    if layout["version"] != FRAME_VERSION:
        raise LogError(f"recording frame layout version {layout['version']!r}; expected 1 "
                       f"or {FRAME_VERSION}")
    data = memoryview(frame)
    if data.nbytes < PACKED_HEAD.size:
        raise LogError(f"packed recording frame of {data.nbytes} bytes: shorter than its head")
    seq, t, scan_id, n, beams, k, j = PACKED_HEAD.unpack_from(data, 0)
    at = packed_offsets(n, beams, k, j)
    if n != int(layout["count"]) or data.nbytes != at.end:
        raise LogError(f"packed recording frame {seq}: {data.nbytes} bytes for {n} robots, "
                       f"{beams} beams, {k} blobs, {j} fiducial items (expected {at.end} bytes "
                       f"and {layout['count']} robots)")
    # memoryview casts, not numpy: a few C calls per block (the writer decodes every frame);
    # the motion block and the truth after it in one.
    v = data[at.motion:at.ranges].cast("d").tolist()
    m = 7 * n
    odometry = list(zip(v[0:3 * n:3], v[1:3 * n:3], v[2:3 * n:3], strict=True))
    velocity = list(zip(v[3 * n:6 * n:3], v[3 * n + 1:6 * n:3], v[3 * n + 2:6 * n:3],
                        strict=True))
    stall = [s != 0.0 for s in v[6 * n:m]]
    truth = list(zip(v[m::3], v[m + 1::3], v[m + 2::3], strict=True))
    ranges = intensity = None
    if beams >= 0:            # views of the frame's bytes, not copies
        ranges = data[at.ranges:at.intensity]
        intensity = data[at.intensity:at.intensity + n * beams]
    blobs: list[list[tuple[Any, ...]]] | None = None
    fiducials: list[list[tuple[Any, ...]]] | None = None
    if k >= 0:
        blobs = [[] for _ in range(n)]
        flat = data[at.blob_rows:at.blob_ranges].cast("q").tolist()
        for i, rng in enumerate(data[at.blob_ranges:at.fiducial_rows].cast("d").tolist()):
            row = flat[10 * i:10 * i + 10]
            blobs[row[0]].append((*row[1:], rng))
        upose = tuple(layout["fiducial_upose"])
        fiducials = [[] for _ in range(n)]
        ids = data[at.fiducial_rows:at.fiducial_xy].cast("q").tolist()
        xy = data[at.fiducial_xy:at.end].cast("d").tolist()
        for r, fid, x, y in zip(ids[0::2], ids[1::2], xy[0::2], xy[1::2], strict=True):
            fiducials[r].append((fid, (x, y, 0.0, 0.0, 0.0, 0.0), upose))
    return (seq, t, truth, odometry, velocity, stall, ranges, intensity, max(beams, 0),
            scan_id, blobs, fiducials)


def frame_payloads(layout: Mapping[str, Any], frame: tuple[Any, ...]
                   ) -> list[tuple[int, str, float, bytes]]:
    """The exact sample channels' messages of one *recording frame*: (robot index, interface,
    sample time s, payload), each payload byte for byte what :data:`ENCODERS` gives for the
    sample the backend's device hands out in that tick.

    A backend that can describe all its robots' newest samples at once (the simulator) offers
    ``recording_layout()`` (once) and ``recording_frame()`` (per tick), and the recorder
    logs these instead of wrapping every ``latest()``: a few array copies per tick instead
    of microseconds per sample. ``layout``: ``count`` robots; ``laser``: per robot
    (min_angle, max_angle, resolution, max_range) or None; ``blobfinder``: per robot
    (image width, height) or None. ``frame``: (seq, time s, truth [(x, y, yaw)] or None,
    odometry [(x, y, yaw)] or None, velocity [(vx, vy, va)], stall [bool], laser ranges
    (count × beams float32 little-endian bytes) or None, laser intensity (count × beams
    uint8 bytes), beams, scan id, blobs per robot [(id, color, area, x, y, left, right,
    top, bottom, range)] or None, fiducials per robot [(id, (6 pose values), (6 upose
    values))] or None). Every sample of a frame is stamped with its time. Compact forms
    (what the simulator sends): truth as (count × 3) float64 little-endian bytes, a fiducial
    item as one flat (id, 6 pose values, 6 upose values) tuple.

    Layout ``version`` 3 (the simulator's packed frames, see :func:`expand_frame`): the
    whole frame as one block of bytes, decoded here into the same messages."""
    frame = expand_frame(layout, frame)
    (_, t, truth, odometry, velocity, stall, ranges, intensity, beams, scan_id, blobs,
     fiducials) = frame
    n = int(layout["count"])
    out: list[tuple[int, str, float, bytes]] = []
    if truth is not None:
        if isinstance(truth, bytes | bytearray | memoryview):   # (count × 3) float64 LE
            flat = np.frombuffer(truth, "<f8").tolist()
            truth = list(zip(flat[0::3], flat[1::3], flat[2::3], strict=True))
        for i, (x, y, yaw) in enumerate(truth):
            out.append((i, "groundtruth", t, pack_groundtruth(CDR_LE, t, x, y, yaw)))
    if odometry is not None:
        for i, ((x, y, yaw), (vx, vy, va), st) in enumerate(
                zip(odometry, velocity, stall, strict=True)):
            out.append((i, "position2d", t, pack_position2d(CDR_LE, t, x, y, yaw, vx, vy, va,
                                                            bool(st))))
    lasers = layout.get("laser")
    if ranges is not None and lasers is not None:
        m = len(intensity) // n if n else 0
        for i, config in enumerate(lasers):
            if config is None:
                continue
            lo, hi, res, max_range = config
            out.append((i, "laser", t,
                        LASER_HEAD.pack(t, lo, hi, res, max_range, scan_id, beams, m)
                        + ranges[4 * beams * i: 4 * beams * (i + 1)]
                        + intensity[m * i: m * (i + 1)]))
    cameras = layout.get("blobfinder")
    if blobs is not None and cameras is not None:
        for i, config in enumerate(cameras):
            if config is not None:
                width, height = config
                out.append((i, "blobfinder", t, dumps(
                    {"t": t, "width": width, "height": height,
                     "blobs": [list(row) for row in blobs[i]]})))
    if fiducials is not None:
        for i, items in enumerate(fiducials):
            out.append((i, "fiducial", t, dumps({"t": t, "items": [
                {"id": item[0], "pose": list(item[1:7]), "upose": list(item[7:13])}
                if len(item) == 13 else
                {"id": item[0], "pose": list(item[1]), "upose": list(item[2])}
                for item in items]})))
    return out
