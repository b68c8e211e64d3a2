"""What a pshal log holds: topics, schemas, and the encoding of every sample and command.

Pure functions, no I/O. Each interface's sample codec, schema and commands are declared in its
own module (``pshal.hal.interfaces.<name>.SPEC``); the tables here — :data:`SAMPLE_SCHEMAS`,
:data:`PSHAL_SCHEMAS`, :data:`ENCODERS`/:data:`DECODERS`, :data:`COMMANDS`,
:data:`COMMAND_SCHEMAS` — are derived from ``SPECS``, and the codec functions keep their names
here (``encode_*`` turn a HAL sample into a JSON-ready ``dict`` or bytes, ``decode_*`` turn it
back). The pair is *exact*: ``decode(encode(s)) == s`` bit for bit, because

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

import functools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from typing import Any, Protocol, runtime_checkable

import numpy as np

from pshal.hal.errors import LogError
from pshal.hal.geometry import Pose2d, Size2d
from pshal.hal.interfaces import SPECS, LaserData
from pshal.hal.interfaces import codec as _codec
from pshal.hal.interfaces.codec import (
    B64,
    BINARY_ENCODING,
    CDR_ENCODING,
    INT,
    NUM,
    json_schema_bytes,
)
from pshal.hal.interfaces.codec import CDR_LE as CDR_LE
from pshal.hal.interfaces.codec import JSON_LIBRARY as JSON_LIBRARY
from pshal.hal.interfaces.codec import dumps as dumps
from pshal.hal.interfaces.codec import loads as loads
from pshal.hal.interfaces.comms import decode_comms as decode_comms
from pshal.hal.interfaces.comms import encode_comms as encode_comms
from pshal.hal.interfaces.groundtruth import encode_groundtruth as encode_groundtruth
from pshal.hal.interfaces.groundtruth import pack_groundtruth as pack_groundtruth
from pshal.hal.interfaces.laser import LASER_HEAD as LASER_HEAD
from pshal.hal.interfaces.laser import LASER_LAYOUT as LASER_LAYOUT
from pshal.hal.interfaces.laser import decode_laser as decode_laser
from pshal.hal.interfaces.laser import encode_laser as encode_laser
from pshal.hal.interfaces.position2d import GEOMETRY_SCHEMA as GEOMETRY_SCHEMA
from pshal.hal.interfaces.position2d import encode_position2d as encode_position2d
from pshal.hal.interfaces.position2d import pack_position2d as pack_position2d
from pshal.hal.interfaces.spec import Codec, CommandSpec, Schema

# orjson itself and its options, for the log writer's own calls (and numpy arrays written
# without .tolist())
_orjson = _codec._orjson
_OPTS: int = getattr(_codec, "_OPTS", 0)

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

#: Every command, by its log name, from the interfaces' specs (the suffix of its topic after
#: the device address: ``/r0/position2d:0/cmd_vel``).
COMMAND_SPECS: dict[str, CommandSpec] = {
    command.name: command for spec in SPECS.values() for command in spec.commands}
COMMANDS = tuple(COMMAND_SPECS)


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


# -- schemas ----------------------------------------------------------------------------------

_schema = json_schema_bytes
_NUM, _INT, _B64 = NUM, INT, B64

#: Every schema an interface's spec declares (samples, commands), by name.
SPEC_SCHEMAS: dict[str, Schema] = {
    schema.name: schema for spec in SPECS.values()
    for schema in ((spec.schema,) if spec.schema else ()) + tuple(c.schema for c in spec.commands)
} | {GEOMETRY_SCHEMA.name: GEOMETRY_SCHEMA}

#: The JSON schemas of pshal's own channels: the interfaces' (samples, commands) and the
#: log's (tick, decision).
PSHAL_SCHEMAS: dict[str, bytes] = {
    name: schema.data for name, schema in SPEC_SCHEMAS.items() if schema.encoding == "jsonschema"
} | {
    "pshal.Tick": _schema(
        "pshal.Tick", "one step of the controllers at time t (s); stepped: which robots' "
        "controllers were (only when some were held)",
        {"t": _NUM, "stepped": {"type": "array", "items": {"type": "boolean"}}}, ("t",)),
    "pshal.Decision": _schema(
        "pshal.Decision", "a controller's decision: input state, chosen behaviour, TD error, "
        "reward, Q-values touched … (free-form fields)",
        {"robot": {"type": "string"}, "t": _NUM}, ("robot", "t")),
}

BINARY_SCHEMAS: dict[str, bytes] = {
    name: schema.data for name, schema in SPEC_SCHEMAS.items()
    if schema.encoding == BINARY_ENCODING}
ROS2MSG_SCHEMAS: dict[str, bytes] = {
    name: schema.data for name, schema in SPEC_SCHEMAS.items() if schema.encoding == "ros2msg"}

#: Schema name of each interface's sample channel.
SAMPLE_SCHEMAS: dict[str, str] = {
    name: spec.schema.name for name, spec in SPECS.items() if spec.schema is not None}

#: Schema name of each command's channel.
COMMAND_SCHEMAS: dict[str, str] = {name: c.schema.name for name, c in COMMAND_SPECS.items()}

FOXGLOVE_SCHEMAS = ("foxglove.LaserScan", "foxglove.PoseInFrame", "foxglove.FrameTransform",
                    "foxglove.SceneUpdate", "foxglove.Log")


@functools.cache
def foxglove_schema(name: str) -> bytes:
    """The JSON schema stored for a Foxglove channel: Foxglove's published schema, shipped in
    ``hal/foxglove_schemas`` (MIT, see the LICENSE there)."""
    short = name.split(".", 1)[1]
    return (resources.files("pshal.hal.foxglove_schemas") / f"{short}.json").read_bytes()


# -- samples ↔ bytes --------------------------------------------------------------------------
# Each interface's codec lives in its module (its spec); the names are kept here for the
# modules that import them from the log's schema.

_CODECS: dict[str, Codec] = {
    name: spec.codec for name, spec in SPECS.items() if spec.codec is not None}

#: Interface → sample → message bytes (exact).
ENCODERS: dict[str, Callable[[Any], bytes]] = {k: v.encode for k, v in _CODECS.items()}
#: Interface → message bytes → sample.
DECODERS: dict[str, Callable[[bytes], Any]] = {k: v.decode for k, v in _CODECS.items()}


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
    spec = COMMAND_SPECS.get(command)
    if spec is None:
        raise ValueError(f"unknown command {command!r}; known: {', '.join(COMMANDS)}")
    return spec.encode(args)


def decode_command(command: str, d: Mapping[str, Any]) -> tuple[Any, ...]:
    spec = COMMAND_SPECS.get(command)
    if spec is None:
        raise LogError(f"unknown command channel {command!r}")
    return spec.decode(d)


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
        """The world of a :class:`KnowsItsWorld` backend (the simulator): its arena and its
        beacons (objects with ``id``, ``x``, ``y`` and optionally ``size``, ``name``);
        ``None`` for a backend that knows no world (real robots, replays)."""
        if not isinstance(backend, KnowsItsWorld):
            return None
        arena = backend.arena_size
        return cls(
            arena=(float(arena[0]), float(arena[1])),
            beacons=tuple(
                SceneBeacon(int(b.id), float(b.x), float(b.y), float(getattr(b, "size", 0.1)),
                            str(getattr(b, "name", ""))) for b in backend.beacons),
        )


@runtime_checkable
class KnowsItsWorld(Protocol):
    """A backend that can tell its world (the simulator): the arena's (x, y) size in metres,
    centred on the origin, and its beacons."""

    @property
    def arena_size(self) -> tuple[float, float]: ...

    @property
    def beacons(self) -> Sequence[Any]: ...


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
