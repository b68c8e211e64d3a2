"""World files: the YAML description of a simulated arena, read into frozen specs.

Units follow Stage: lengths in metres, **angles in degrees** in the file (``pose: [x, y,
yaw_deg]``, ``max_turn: 90`` °/s, ``fov: 180``), radians everywhere inside. The arena is
centred on the origin: ``arena: {size: [8, 6]}`` puts its short walls at x = ±4 and its long
walls at y = ±3. Every key is validated through :class:`hal.config.ConfigNode`, so a mistake is
reported with the file, the key path, the bad value and what was expected; unknown keys are
rejected with a suggestion. Robots that start inside a wall or beacon, outside the arena, or
overlapping each other are refused with a :class:`~hal.errors.ConfigError` naming them.

A complete file (every section but ``arena`` and ``robots`` is optional)::

    interval_sim: 100          # ms per tick (Stage's default)
    physics_substeps: 2
    seed: 7                    # run seed if the caller gives none
    arena: {size: [8, 6]}
    walls: [[[0, -1], [0, 1]]]             # extra polylines, each a list of [x, y]
    beacons:
      - {name: source, id: 1, pose: [-3.4, 0], size: 0.15, reflect: 1}
    pioneer2dx: {size: [0.44, 0.38], origin_x: -0.04, max_speed: 0.5, max_turn: 90}
    robots:
      - {name: r0, pose: [-2, 1, 0]}
    laser: {samples: 361, fov: 180, range_max: 8.0}
    blobfinder: {image: [80, 60], fov: 60, range_max: 12.0, pan: 0, colors: [red, green, yellow]}
    fiducial: {range_max: 8.0, range_max_id: 5.0, fov: 180}
    odometry: {trans_noise: 0.01, rot_noise: 0.02, drift_noise: 0.0}
    comms: {radius: 2.0, inbox_size: 64, max_payload: 1024}

Sonar, bumpers and a battery are opt-in on the robot type (off unless asked for, so a world
without them senses and runs exactly as before)::

    pioneer2dx:
      sonar: true              # the Pioneer 2DX ring: 16 transducers at ARIA's p2dx poses
      bumper: true             # 5 front and 5 rear segments on the footprint's outline
      power: {volts: 12.6, discharge: 0.5}   # start V, V lost per simulated hour

**More lasers.** ``extra_lasers: [{samples: 90, fov: 90, pose: [-0.2, 0, 180]}]`` gives
every robot of the world's kind (or of a type that lists its own) ``laser:1``, ``laser:2``…

**Boxes to push.** ``boxes: [{name: crate, pose: [1, 0, 30], size: [0.5, 0.4], mass: 10,
friction: 0.5, color: orange}]``: each slides when pushed, against floor friction of
``friction`` × its weight; sensors see it where it is.

**Robots of different kinds.** ``robot_types`` names kinds of robot, each the world's robot
type (``pioneer2dx``) and sensors (``laser``, ``blobfinder``, ``fiducial``) with its own
values over them; a robot with ``type: NAME`` is of that kind, one without of the world's::

    robot_types:
      scout: {size: [0.3, 0.25], max_speed: 1.0, color_left: blue, laser: {samples: 90}}
    robots:
      - {name: r0, pose: [-2, 1, 0]}                 # a pioneer2dx with the world's laser
      - {name: s0, pose: [2, 1, 0], type: scout, color: orange}   # its own colour

or in full: ``sonar: {poses: [[x, y, yaw_deg], ...], range_max: 5.0, rays: 3, beam: 15}``
(poses ``p2dx`` or a list, m and degrees on the robot; each transducer casts ``rays`` rays
evenly over a ``beam``° cone and reads the nearest hit), ``bumper: {bumpers: [[x, y, yaw_deg,
length], ...]}`` (each bumper a straight segment centred on (x, y), facing ``yaw``, m and
degrees on the robot, pressed while a contact point lies on it).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import numpy.typing as npt

from pshal.hal.config import ConfigNode, load_yaml

T = TypeVar("T")

WORLD_KEYS = (
    "interval_sim", "physics_substeps", "seed", "name", "arena", "walls", "beacons",
    "pioneer2dx", "robots", "laser", "blobfinder", "fiducial", "odometry", "comms",
    "walls_block", "controller", "quit_time", "robot_types", "boxes", "extra_lasers",
)

#: What a robot type may set: the keys of ``pioneer2dx`` and the per-robot sensors.
KIND_SENSOR_KEYS = ("laser", "blobfinder", "fiducial", "extra_lasers", "odometry")

#: Colour names accepted wherever a colour is expected (else an int 0xRRGGBB or "#RRGGBB").
COLOR_NAMES: dict[str, int] = {
    "red": 0xFF0000, "green": 0x00FF00, "blue": 0x0000FF, "yellow": 0xFFFF00,
    "cyan": 0x00FFFF, "magenta": 0xFF00FF, "orange": 0xFFA500, "white": 0xFFFFFF,
    "black": 0x000000, "gray": 0x808080, "grey": 0x808080,
}


@dataclass(frozen=True, slots=True)
class Beacon:
    """A static, laser-reflective, uniquely identified landmark: a square post of side
    ``size`` (m) centred on (x, y) (m, world frame). ``reflect`` is the laser intensity it
    returns (walls and robots return 0)."""

    name: str
    id: int
    x: float
    y: float
    size: float
    reflect: int = 1


#: ARIA's p2dx sonar poses (x mm, y mm, yaw °), transducers 0–15 (ARIA ``params/p2dx.p``).
P2DX_SONAR_POSES_MM_DEG: tuple[tuple[int, int, int], ...] = (
    (69, 136, 90), (114, 119, 50), (148, 78, 30), (166, 27, 10), (166, -27, -10),
    (148, -78, -30), (114, -119, -50), (69, -136, -90), (-157, -136, -90), (-203, -119, -130),
    (-237, -78, -150), (-255, -27, -170), (-255, 27, 170), (-237, 78, 150), (-203, 119, 130),
    (-157, 136, 90),
)


def p2dx_sonar_poses() -> tuple[tuple[float, float, float], ...]:
    """The Pioneer 2DX ring as (x, y, yaw) on the robot (m, m, rad)."""
    return tuple((x / 1000.0, y / 1000.0, math.radians(t)) for x, y, t in P2DX_SONAR_POSES_MM_DEG)


@dataclass(frozen=True, slots=True)
class SonarConfig:
    """A ring of sonars: each transducer at ``poses[i]`` (x, y, yaw on the robot, m and rad)
    casts ``rays`` rays evenly spread over a cone of ``beam`` rad and reads the nearest hit, up
    to ``range_max`` m (a miss reads ``range_max``). Walls, beacons and other robots echo."""

    poses: tuple[tuple[float, float, float], ...] = field(default_factory=p2dx_sonar_poses)
    range_max: float = 5.0
    rays: int = 3
    beam: float = math.radians(15.0)


@dataclass(frozen=True, slots=True)
class BumperSegment:
    """One bumper: a straight segment of ``length`` m centred on (x, y) on the robot (m),
    facing ``yaw`` (rad; the segment runs across that direction)."""

    x: float
    y: float
    yaw: float
    length: float

    def ends(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """The segment's two end points on the robot (m), left end first seen facing out."""
        h = self.length / 2.0
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return ((self.x - s * h, self.y + c * h), (self.x + s * h, self.y - c * h))


@dataclass(frozen=True, slots=True)
class BumperConfig:
    """Bumpers in bumper order (front then rear, as P2OS reports them); empty: the default
    ring made from the footprint (:func:`default_bumpers`)."""

    bumpers: tuple[BumperSegment, ...] = ()


@dataclass(frozen=True, slots=True)
class PowerConfig:
    """A battery that starts at ``volts`` V (12.6 V: fully charged lead-acid, a Pioneer's)
    and loses ``discharge`` V per simulated hour, linearly, never below 0; it never charges."""

    volts: float = 12.6
    discharge: float = 0.0


@dataclass(frozen=True, slots=True)
class RobotModel:
    """The robot type shared by every robot (Stage's ``pioneer2dx`` defaults).

    ``origin_x`` (m) is the offset of the footprint centre from the robot's pose (the wheel
    axle, which is also the centre of rotation), as Stage's ``origin``. Colours are the
    markings the blobfinder sees on each side of the footprint (``None``: unmarked)."""

    length: float = 0.44
    width: float = 0.38
    origin_x: float = -0.04
    mass: float = 23.0
    max_speed: float = 0.5
    max_turn: float = math.radians(90.0)
    max_force: float = 500.0
    max_torque: float = 100.0
    stall_ratio: float = 0.5
    color_front: int | None = None
    color_left: int | None = 0xFF0000
    color_right: int | None = 0x00FF00
    color_rear: int | None = 0xFFFF00
    sonar: SonarConfig | None = None
    bumper: BumperConfig | None = None
    power: PowerConfig | None = None
    drive: str = "diff"
    """``diff``: forward speed and turn rate (a command's vy is ignored); ``omni``: also
    sideways, up to ``max_speed_y`` (Stage's ``drive "omni"``)."""
    max_speed_y: float = 0.5
    """An omni robot's largest sideways speed (m/s)."""

    def bumper_segments(self) -> tuple[BumperSegment, ...]:
        """The bumpers of this type (its own list, else :func:`default_bumpers`); () without
        bumpers."""
        if self.bumper is None:
            return ()
        return self.bumper.bumpers or default_bumpers(self)


def default_bumpers(model: RobotModel, per_side: int = 5) -> tuple[BumperSegment, ...]:
    """``per_side`` equal segments across the footprint's front edge, from the robot's left
    to its right, then as many across its rear edge, from its right to its left (each ring
    left to right seen looking out of it, as a Pioneer's 5 + 5)."""
    hl, hw, ox = model.length / 2.0, model.width / 2.0, model.origin_x
    w = model.width / per_side
    front = tuple(BumperSegment(ox + hl, hw - (k + 0.5) * w, 0.0, w) for k in range(per_side))
    rear = tuple(BumperSegment(ox - hl, -hw + (k + 0.5) * w, math.pi, w)
                 for k in range(per_side))
    return front + rear


@dataclass(frozen=True, slots=True)
class RobotPlacement:
    name: str
    x: float
    y: float
    yaw: float
    kind: int = 0
    """Index of the robot's kind in :attr:`WorldSpec.kinds` (0: the world's own)."""
    color: int | None = None
    """The robot's own colour on all four sides (0xRRGGBB), over its kind's markings; None:
    its kind's."""


@dataclass(frozen=True, slots=True)
class LaserConfig:
    """A SICK LMS200 (Stage's ``sicklaser``): ``samples`` beams over ``fov`` (rad), first and
    last exactly at ±fov/2, ranges up to range_max (m); ``range_noise`` is the
    s.d. (m) of Gaussian noise added to readings below range_max. ``pose`` is (x, y, yaw) on the
    robot (m, rad). The default is the LMS200's 180° at 0.5° (361 beams); Stage's sick.inc
    has 180."""

    samples: int = 361
    fov: float = math.pi
    range_max: float = 8.0
    range_noise: float = 0.0
    pose: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True)
class BlobfinderConfig:
    """A colour-tracking camera at the robot's pose (Stage's blobfinder defaults): ``image``
    pixels, ``fov`` and ``pan`` in rad, blobs up to ``range_max`` m. ``colors`` are the
    channels reported (a blob's id is its colour's index); ``None``: the robots' markings in
    the order left, right, rear, front (the paper's red, green, yellow)."""

    image_width: int = 80
    image_height: int = 60
    fov: float = math.radians(60.0)
    pan: float = 0.0
    range_max: float = 12.0
    colors: tuple[int, ...] | None = None
    enabled: bool = True
    """False (``blobfinder: false``): the robots have no ``blobfinder:0`` at all (a Stage
    robot without a blobfinder model), and nothing is computed for one."""


@dataclass(frozen=True, slots=True)
class FiducialConfig:
    """Beacon detector at the robot's pose (Stage's fiducial defaults): beacons seen within
    [range_min, range_max] m and ``fov`` rad with line of sight; identified (id ≠ -1) within
    ``range_max_id`` m."""

    range_min: float = 0.0
    range_max: float = 8.0
    range_max_id: float = 5.0
    fov: float = math.pi
    pose: tuple[float, float] = (0.0, 0.0)
    """Where it sits on the robot: x forward (m) and heading (rad)."""


@dataclass(frozen=True, slots=True)
class OdometryConfig:
    """Odometry error (see :mod:`sim_backend.odometry`). ``trans_noise``: s.d. (m) of the
    distance error after travelling 1 m; ``rot_noise``: s.d. (rad) of the heading error after
    turning 1 rad; ``drift_noise``: s.d. (rad) of the heading error after travelling 1 m;
    variances grow linearly with the motion (random walk), independent of the tick length.
    ``trans_bias``/``rot_bias``: fixed scale errors (0.01 = reads 1 % long)."""

    trans_noise: float = 0.01
    rot_noise: float = 0.02
    drift_noise: float = 0.0
    trans_bias: float = 0.0
    rot_bias: float = 0.0


@dataclass(frozen=True, slots=True)
class CommsConfig:
    """Local radio: delivered to robots within ``radius`` m; ``inbox_size`` messages kept per
    robot (oldest dropped); payloads up to ``max_payload`` bytes."""

    radius: float = 2.0
    inbox_size: int = 64
    max_payload: int = 1024


@dataclass(frozen=True, slots=True)
class Box:
    """A box robots can push: ``length`` × ``width`` m centred on (x, y) at heading ``yaw``
    (rad), ``mass`` kg, sliding on the floor against a friction of ``friction`` × its weight;
    ``color`` (0xRRGGBB, 0 unmarked) is what a blobfinder sees on it."""

    name: str
    x: float
    y: float
    yaw: float
    length: float
    width: float
    mass: float = 10.0
    friction: float = 0.5
    color: int = 0


@dataclass(frozen=True, slots=True)
class RobotKind:
    """One kind of robot: its body and drive (``model``) and its sensors; ``extra_lasers``
    are its ``laser:1``, ``laser:2``… (each with its own pose and configuration)."""

    name: str
    model: RobotModel
    laser: LaserConfig
    blobfinder: BlobfinderConfig
    fiducial: FiducialConfig
    extra_lasers: tuple[LaserConfig, ...] = ()
    odometry: OdometryConfig | None = None
    """Its own odometry error; None: the world's."""


@dataclass(frozen=True, slots=True)
class WorldSpec:
    """Everything a world file says, validated, in SI units."""

    source: str
    name: str
    dt_s: float
    physics_substeps: int
    seed: int | None
    arena_length: float
    arena_width: float
    walls: tuple[tuple[tuple[float, float], ...], ...]
    beacons: tuple[Beacon, ...]
    model: RobotModel
    robots: tuple[RobotPlacement, ...]
    laser: LaserConfig
    blobfinder: BlobfinderConfig
    fiducial: FiducialConfig
    odometry: OdometryConfig
    comms: CommsConfig
    walls_block: bool = True
    """Whether ``walls`` stop robots (the arena's boundary always does); False: sensors see
    them, robots pass through (Stage's ``obstacle_return 0`` on a floorplan)."""
    controller: str | None = None
    """The controller the world's robots ask for (a Stage world's ``ctrl "wander"``), used
    by ``pshal run`` when no ``--controller`` is given; None: the default."""
    quit_time: float = 0.0
    """Seconds after which the world's author meant the run to end (Stage's ``quit_time``;
    0: never), the duration of ``pshal run`` without ``--duration``."""
    boxes: tuple[Box, ...] = ()
    """Boxes robots can push (``boxes``); a world with any is sensed as one of several kinds
    (:mod:`sim_backend.sensing_kinds`), the boxes' sides moving with them."""
    types: tuple[RobotKind, ...] = ()
    """The ``robot_types`` of the file, in order; a robot's ``kind`` k ≥ 1 is ``types[k-1]``
    (kind 0 is the world's own: ``model``, ``laser``, ``blobfinder``, ``fiducial``)."""

    extra_lasers: tuple[LaserConfig, ...] = ()
    """The world's own kind's ``laser:1``, ``laser:2``… (``extra_lasers``)."""

    @property
    def kinds(self) -> tuple[RobotKind, ...]:
        """Every kind a robot may be: the world's own (index 0), then :attr:`types`."""
        own = RobotKind("default", self.model, self.laser, self.blobfinder, self.fiducial,
                        self.extra_lasers)
        return (own, *self.types)

    @property
    def mixed(self) -> bool:
        """Whether the robots differ (any is of a named type, or has its own colour), or
        boxes move among them: what the compiled sensing of one kind cannot hold."""
        return (bool(self.boxes) or bool(self.extra_lasers)
                or any(r.kind or r.color is not None for r in self.robots))

    def kind_of(self, index: int) -> RobotKind:
        """The kind of robot ``index``."""
        k = self.robots[index].kind
        return self.kinds[k]

    @property
    def arena_size(self) -> tuple[float, float]:
        return (self.arena_length, self.arena_width)

    def wall_segments(self) -> npt.NDArray[np.float64]:
        """Arena boundary and extra walls as an (S, 4) array of x0, y0, x1, y1 (m)."""
        hx, hy = self.arena_length / 2.0, self.arena_width / 2.0
        segs = [(-hx, -hy, hx, -hy), (hx, -hy, hx, hy), (hx, hy, -hx, hy), (-hx, hy, -hx, -hy)]
        for line in self.walls:
            segs.extend((a[0], a[1], b[0], b[1]) for a, b in itertools.pairwise(line))
        return np.array(segs, dtype=np.float64).reshape(-1, 4)

    def start_poses(self) -> npt.NDArray[np.float64]:
        """(N, 3) start poses x, y (m), yaw (rad) in file order."""
        return np.array([(r.x, r.y, r.yaw) for r in self.robots], dtype=np.float64).reshape(-1, 3)


def default_world_path() -> Path:
    """Path of the built-in world: the paper's 8 × 6 m arena, source and sink, 5 Pioneers."""
    return Path(str(resources.files("pshal.sim_backend") / "worlds" / "default.yaml"))


def shipped_world_path(name: str) -> Path:
    """Path of a world shipped with pshal by its name (``"default"``, ``"sonar_demo"``: the
    default arena with sonar, bumpers and power on)."""
    return Path(str(resources.files("pshal.sim_backend") / "worlds" / f"{name}.yaml"))


def load_world(path: str | Path | None = None, *, seed: int = 0) -> WorldSpec:
    """Read and validate a world file (``None``: the built-in default world): pshal's YAML,
    or a Stage world file (``.world``, see :mod:`sim_backend.stage`; ``seed`` draws its
    random colours)."""
    return parse_world(world_node(path, seed=seed))


def is_stage_world(path: str | Path) -> bool:
    """Whether ``path`` names a Stage world file (``.world``) rather than pshal's YAML."""
    return Path(path).suffix == ".world"


def world_run_hints(path: str | Path | None) -> tuple[str | None, float]:
    """What a world file asks of a run without being validated whole: the controller its
    robots run (``controller:``, a Stage world's ``ctrl``; None: none named) and how long to
    run (``quit_time``, s; 0: not said). The built-in world names neither."""
    if path is None:
        return None, 0.0
    if is_stage_world(path):
        from pshal.sim_backend.stage import load_stage_world

        values: Any = load_stage_world(path, quiet=True).world
    else:
        values = load_yaml(path).value
    if not isinstance(values, dict):
        return None, 0.0
    asked, quit_time = values.get("controller"), values.get("quit_time", 0.0)
    ok = isinstance(quit_time, int | float) and not isinstance(quit_time, bool) \
        and math.isfinite(quit_time) and quit_time > 0
    return (asked if isinstance(asked, str) else None), (float(quit_time) if ok else 0.0)


def world_node(path: str | Path | None = None, *, seed: int = 0) -> ConfigNode:
    """A world file as a parsed node (``None``: the built-in default world); a Stage
    ``.world`` is read and translated (its warnings logged, :mod:`sim_backend.stage`)."""
    if path is None:
        return load_yaml(default_world_path())
    if is_stage_world(path):
        from pshal.sim_backend.stage import load_stage_world

        return load_stage_world(path, seed=seed).node
    return load_yaml(path)


# -- parsing --------------------------------------------------------------------------------

def parse_world(node: ConfigNode) -> WorldSpec:
    """Validate a parsed world file; every error names the file, key path and expectation."""
    node.check_keys(WORLD_KEYS)
    interval_ms = node.number("interval_sim", 100.0, positive=True)
    substeps = node.integer("physics_substeps", 2, min=1, max=100)
    seed_node = node.child("seed", None)
    seed: int | None = None
    if seed_node.value is not None:
        seed = node.integer("seed", min=0)
    name = node.string("name", Path(node.source).stem or "world")

    arena = node.child("arena")
    arena.check_keys({"size"})
    length, width = arena.vector("size", 2, positive=True, what="[x_length, y_width] in metres")

    walls = tuple(_polyline(w) for w in node.sequence("walls", []))
    model = _robot_model(node.child("pioneer2dx", {}))
    laser = _laser(node.child("laser", {}))
    blobfinder = _blobfinder(node.child("blobfinder", {}))
    fiducial = _fiducial(node.child("fiducial", {}))
    types = _robot_types(node)
    beacons = _beacons(node, length, width)
    robot_nodes = node.sequence("robots")
    if not robot_nodes:
        raise node.error([], "at least one robot", "robots")
    type_index = {t.name: k + 1 for k, t in enumerate(types)}
    robots = tuple(_placement(r, i, type_index) for i, r in enumerate(robot_nodes))
    seen: set[str] = set()
    for i, r in enumerate(robots):
        if r.name in seen:
            raise robot_nodes[i].error(r.name, "a robot name not used before", "name")
        seen.add(r.name)

    spec = WorldSpec(
        source=node.source, name=name, dt_s=interval_ms / 1000.0, physics_substeps=substeps,
        seed=seed, arena_length=length, arena_width=width, walls=walls, beacons=beacons,
        model=model, robots=robots, laser=laser, blobfinder=blobfinder, fiducial=fiducial,
        odometry=_odometry(node.child("odometry", {})),
        comms=_comms(node.child("comms", {})),
        walls_block=node.boolean("walls_block", True),
        controller=_controller(node),
        quit_time=node.number("quit_time", 0.0, min=0.0),
        types=types,
        boxes=_boxes(node, length, width),
        extra_lasers=_extra_lasers(node),
    )
    _check_placements(spec, robot_nodes)
    return spec


def _controller(node: ConfigNode) -> str | None:
    if node.get("controller") is None:
        return None
    return node.string("controller")


def _polyline(node: ConfigNode) -> tuple[tuple[float, float], ...]:
    v = node.value
    if not isinstance(v, list) or len(v) < 2:
        raise node.error(v, "a polyline: a list of at least 2 points [x, y]")
    points = []
    for i, item in enumerate(v):
        ok = (isinstance(item, list) and len(item) == 2
              and all(isinstance(c, int | float) and not isinstance(c, bool)
                      and math.isfinite(c) for c in item))
        if not ok:
            raise node.error(item, "a point [x, y] of two finite numbers", i)
        points.append((float(item[0]), float(item[1])))
    return tuple(points)


def _color(node: ConfigNode, key: str, default: int | None) -> int | None:
    return _parse_color(node.child(key, default))


def _parse_color(child: ConfigNode) -> int | None:
    v = child.value
    if v is None:
        return None
    if isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= 0xFFFFFF:
        return v
    if isinstance(v, str):
        if v.lower() in COLOR_NAMES:
            return COLOR_NAMES[v.lower()]
        if v.startswith("#") and len(v) == 7:
            try:
                return int(v[1:], 16)
            except ValueError:
                pass
    raise child.error(v, "a colour: 0xRRGGBB, '#RRGGBB', null or one of "
                      + ", ".join(sorted(COLOR_NAMES)))


def _robot_model(node: ConfigNode) -> RobotModel:
    d = RobotModel()
    node.check_keys({"size", "origin_x", "mass", "max_speed", "max_turn", "max_force",
                     "max_torque", "stall_ratio", "color_front", "color_left", "color_right",
                     "color_rear", "sonar", "bumper", "power", "drive", "max_speed_y"})
    length, width = node.vector("size", 2, [d.length, d.width], positive=True,
                                what="[length, width] in metres")
    return RobotModel(
        length=length, width=width,
        origin_x=node.number("origin_x", d.origin_x),
        mass=node.number("mass", d.mass, positive=True),
        max_speed=node.number("max_speed", d.max_speed, positive=True),
        max_turn=math.radians(node.number("max_turn", math.degrees(d.max_turn), positive=True)),
        max_force=node.number("max_force", d.max_force, positive=True),
        max_torque=node.number("max_torque", d.max_torque, positive=True),
        stall_ratio=node.number("stall_ratio", d.stall_ratio, min=0.0, max=1.0),
        color_front=_color(node, "color_front", d.color_front),
        color_left=_color(node, "color_left", d.color_left),
        color_right=_color(node, "color_right", d.color_right),
        color_rear=_color(node, "color_rear", d.color_rear),
        sonar=_opt_in(node, "sonar", _sonar),
        bumper=_opt_in(node, "bumper", _bumper),
        power=_opt_in(node, "power", _power),
        drive=node.string("drive", d.drive, choices=("diff", "omni")),
        max_speed_y=node.number("max_speed_y", d.max_speed_y, min=0.0),
    )


def _opt_in(node: ConfigNode, key: str, parse: Callable[[ConfigNode], T]) -> T | None:
    """An opt-in device: absent, ``false`` or ``null`` → None; ``true`` → its defaults
    (``parse`` of an empty mapping); a mapping → ``parse`` of it."""
    child = node.child(key, None)
    v = child.value
    if v is None or v is False:
        return None
    if v is True:
        return parse(ConfigNode({}, child.source, child.path))
    if not isinstance(v, dict):
        raise child.error(v, f"true, false or a mapping of {key} settings")
    return parse(child)


def _sonar(node: ConfigNode) -> SonarConfig:
    d = SonarConfig()
    node.check_keys({"poses", "range_max", "rays", "beam"})
    poses = d.poses
    pn = node.child("poses", "p2dx")
    if pn.value != "p2dx":
        if not isinstance(pn.value, list) or not pn.value:
            raise pn.error(pn.value, "'p2dx' or a non-empty list of [x, y, yaw_deg] on the "
                           "robot")
        poses = tuple(_robot_pose(item) for item in node.sequence("poses"))
    return SonarConfig(
        poses=poses,
        range_max=node.number("range_max", d.range_max, positive=True),
        rays=node.integer("rays", d.rays, min=1, max=64),
        beam=math.radians(node.number("beam", math.degrees(d.beam), min=0.0, max=180.0)),
    )


def _robot_pose(item: ConfigNode) -> tuple[float, float, float]:
    v = item.value
    if not (isinstance(v, list) and len(v) == 3 and all(
            isinstance(c, int | float) and not isinstance(c, bool) and math.isfinite(c)
            for c in v)):
        raise item.error(v, "[x, y, yaw_deg] on the robot, three finite numbers")
    return (float(v[0]), float(v[1]), math.radians(float(v[2])))


def _bumper(node: ConfigNode) -> BumperConfig:
    node.check_keys({"bumpers"})
    if node.get("bumpers") is None:
        return BumperConfig()
    items = node.sequence("bumpers")
    if not items:
        raise node.error([], "a non-empty list of [x, y, yaw_deg, length]", "bumpers")
    out = []
    for item in items:
        v = item.value
        if not (isinstance(v, list) and len(v) == 4 and all(
                isinstance(c, int | float) and not isinstance(c, bool) and math.isfinite(c)
                for c in v) and v[3] > 0):
            raise item.error(v, "[x, y, yaw_deg, length] on the robot (m, m, °, m > 0)")
        out.append(BumperSegment(float(v[0]), float(v[1]), math.radians(float(v[2])),
                                 float(v[3])))
    return BumperConfig(tuple(out))


def _power(node: ConfigNode) -> PowerConfig:
    d = PowerConfig()
    node.check_keys({"volts", "discharge"})
    return PowerConfig(volts=node.number("volts", d.volts, positive=True),
                       discharge=node.number("discharge", d.discharge, min=0.0))


def _beacons(node: ConfigNode, length: float, width: float) -> tuple[Beacon, ...]:
    out: list[Beacon] = []
    for b in node.sequence("beacons", []):
        b.check_keys({"name", "id", "pose", "size", "reflect", "shared_id"})
        name = b.string("name")
        bid = b.integer("id", min=1)
        shared = b.boolean("shared_id", False)
        x, y = b.vector("pose", 2, what="[x, y] in metres")
        size = b.number("size", 0.15, positive=True)
        reflect = b.integer("reflect", 1, min=0, max=255)
        if any(o.name == name for o in out):
            raise b.error(name, "a beacon name not used before", "name")
        # Ids identify beacons, unless the file says several share one (Stage's
        # fiducial_return, which many models may return: shared_id on each of them).
        if any(o.id == bid for o in out) and not shared:
            raise b.error(bid, "a beacon id not used before (ids identify beacons; "
                          "shared_id: true lets several beacons share one)", "id")
        if abs(x) + size / 2 >= length / 2 or abs(y) + size / 2 >= width / 2:
            raise b.error([x, y], f"a position with the beacon inside the {length:g} × "
                          f"{width:g} m arena (centred on the origin)", "pose")
        out.append(Beacon(name, bid, x, y, size, reflect))
    return tuple(out)


def _extra_lasers(node: ConfigNode) -> tuple[LaserConfig, ...]:
    """``extra_lasers: [{samples, fov, range_max, range_noise, pose}, …]``: laser:1, …"""
    return tuple(_laser(item) for item in node.sequence("extra_lasers", []))


def _boxes(node: ConfigNode, length: float, width: float) -> tuple[Box, ...]:
    out: list[Box] = []
    for b in node.sequence("boxes", []):
        b.check_keys({"name", "pose", "size", "mass", "friction", "color"})
        name = b.string("name")
        if any(o.name == name for o in out):
            raise b.error(name, "a box name not used before", "name")
        x, y, yaw = b.vector("pose", 3, what="[x, y, yaw_deg]")
        bl, bw = b.vector("size", 2, positive=True, what="[length, width] in metres")
        if abs(x) + max(bl, bw) / 2 >= length / 2 or abs(y) + max(bl, bw) / 2 >= width / 2:
            raise b.error([x, y], f"a position with the box inside the {length:g} × "
                          f"{width:g} m arena (centred on the origin)", "pose")
        out.append(Box(name, x, y, math.radians(yaw), bl, bw,
                       mass=b.number("mass", 10.0, positive=True),
                       friction=b.number("friction", 0.5, min=0.0),
                       color=_color(b, "color", 0) or 0))
    return tuple(out)


def _robot_types(node: ConfigNode) -> tuple[RobotKind, ...]:
    """The file's named robot types: each the world's ``pioneer2dx`` and sensor sections with
    the type's own values over them (a type's ``laser: {samples: 90}`` keeps the world's
    laser's other values)."""
    types = node.child("robot_types", {})
    v = types.value
    if not isinstance(v, dict):
        raise types.error(v, "a mapping of type name → its robot type and sensors")
    out = []
    for name in v:
        t = types.child(name)
        if not isinstance(t.value, dict):
            raise t.error(t.value, "a mapping: the pioneer2dx keys, laser, blobfinder, fiducial")
        if name == "default":
            raise t.error(name, "a type name other than 'default' (the world's own kind)")
        own = {k: x for k, x in t.value.items() if k not in KIND_SENSOR_KEYS}
        base = node.get("pioneer2dx", {}) or {}
        model = _robot_model(ConfigNode({**base, **own}, t.source, t.path))
        sensors = []
        for key, parse in (("laser", _laser), ("blobfinder", _blobfinder),
                           ("fiducial", _fiducial)):
            world_part = node.get(key, {})
            mine = t.get(key, {})
            if key == "blobfinder" and isinstance(mine, bool):   # on or off for this type
                merged: Any = mine if mine is False else (
                    world_part if isinstance(world_part, dict) else True)
            else:
                if mine is None:
                    mine = {}
                if not isinstance(mine, dict):
                    raise t.child(key).error(mine, f"a mapping of {key} settings"
                                             + (" or false" if key == "blobfinder" else ""))
                merged = {**(world_part if isinstance(world_part, dict) else {}), **mine}
            sensors.append(parse(ConfigNode(merged, t.source, (*t.path, key))))
        laser, blob, fid = sensors
        assert isinstance(laser, LaserConfig) and isinstance(blob, BlobfinderConfig)
        assert isinstance(fid, FiducialConfig)
        extra = (_extra_lasers(t) if t.has("extra_lasers")
                 else _extra_lasers(node))       # the world's, unless the type says
        odometry = None
        if t.has("odometry"):                    # over the world's, as the sensors
            world_odo = node.get("odometry", {}) or {}
            mine = t.get("odometry") or {}
            if not isinstance(mine, dict):
                raise t.child("odometry").error(mine, "a mapping of odometry settings")
            odometry = _odometry(ConfigNode({**world_odo, **mine}, t.source,
                                            (*t.path, "odometry")))
        out.append(RobotKind(str(name), model, laser, blob, fid, extra, odometry))
    return tuple(out)


def _placement(node: ConfigNode, index: int, types: dict[str, int]) -> RobotPlacement:
    node.check_keys({"name", "pose", "type", "color"})
    name = node.string("name", f"r{index}")
    x, y, yaw_deg = node.vector("pose", 3, what="[x, y, yaw_deg]")
    kind = 0
    if node.get("type") is not None:
        kind_name = node.string("type", choices=list(types))
        kind = types[kind_name]
    return RobotPlacement(name, x, y, math.radians(yaw_deg), kind, _color(node, "color", None))


def _mount(node: ConfigNode) -> tuple[float, float, float]:
    x, y, yaw = node.vector("pose", 3, [0.0, 0.0, 0.0], what="[x, y, yaw_deg] on the robot")
    return (x, y, math.radians(yaw))


def _laser(node: ConfigNode) -> LaserConfig:
    d = LaserConfig()
    node.check_keys({"samples", "fov", "range_max", "range_noise", "pose"})
    return LaserConfig(
        samples=node.integer("samples", d.samples, min=1, max=100_000),
        fov=math.radians(node.number("fov", math.degrees(d.fov), positive=True, max=360.0)),
        range_max=node.number("range_max", d.range_max, positive=True),
        range_noise=node.number("range_noise", d.range_noise, min=0.0),
        pose=_mount(node),
    )


def _blobfinder(node: ConfigNode) -> BlobfinderConfig:
    d = BlobfinderConfig()
    if node.value is False:
        return BlobfinderConfig(enabled=False)
    if node.value is True:
        node = ConfigNode({}, node.source, node.path)
    node.check_keys({"image", "fov", "pan", "range_max", "colors"})
    image = node.child("image", [d.image_width, d.image_height])
    v = image.value
    if (not isinstance(v, list) or len(v) != 2
            or not all(isinstance(p, int) and not isinstance(p, bool) and p > 0 for p in v)):
        raise image.error(v, "[width, height] in pixels, two positive integers")
    colors: tuple[int, ...] | None = None
    if node.get("colors") is not None:
        items = node.sequence("colors")
        parsed = []
        for item in items:
            c = _parse_color(item)
            if c is None or c == 0:
                raise item.error(item.value, "a colour other than black/null (0 is unmarked)")
            parsed.append(c)
        colors = tuple(parsed)
    return BlobfinderConfig(
        image_width=v[0], image_height=v[1],
        fov=math.radians(node.number("fov", math.degrees(d.fov), positive=True, max=359.0)),
        pan=math.radians(node.number("pan", math.degrees(d.pan), min=-180.0, max=180.0)),
        range_max=node.number("range_max", d.range_max, positive=True),
        colors=colors,
    )


def _fiducial(node: ConfigNode) -> FiducialConfig:
    d = FiducialConfig()
    node.check_keys({"range_min", "range_max", "range_max_id", "fov", "pose"})
    range_max = node.number("range_max", d.range_max, positive=True)
    x, yaw = node.vector("pose", 2, [0.0, 0.0], what="[x, yaw_deg] on the robot")
    return FiducialConfig(
        range_min=node.number("range_min", d.range_min, min=0.0, max=range_max),
        range_max=range_max,
        range_max_id=node.number("range_max_id", d.range_max_id, min=0.0),
        fov=math.radians(node.number("fov", math.degrees(d.fov), positive=True, max=360.0)),
        pose=(x, math.radians(yaw)),
    )


def _odometry(node: ConfigNode) -> OdometryConfig:
    d = OdometryConfig()
    node.check_keys({"trans_noise", "rot_noise", "drift_noise", "trans_bias", "rot_bias"})
    return OdometryConfig(
        trans_noise=node.number("trans_noise", d.trans_noise, min=0.0),
        rot_noise=node.number("rot_noise", d.rot_noise, min=0.0),
        drift_noise=node.number("drift_noise", d.drift_noise, min=0.0),
        trans_bias=node.number("trans_bias", d.trans_bias, min=-0.5, max=0.5),
        rot_bias=node.number("rot_bias", d.rot_bias, min=-0.5, max=0.5),
    )


def _comms(node: ConfigNode) -> CommsConfig:
    d = CommsConfig()
    node.check_keys({"radius", "inbox_size", "max_payload"})
    return CommsConfig(
        radius=node.number("radius", d.radius, min=0.0),
        inbox_size=node.integer("inbox_size", d.inbox_size, min=1),
        max_payload=node.integer("max_payload", d.max_payload, min=1),
    )


# -- placement checks -----------------------------------------------------------------------

def footprint(model: RobotModel, x: float, y: float, yaw: float) -> npt.NDArray[np.float64]:
    """The (4, 2) corners of a robot's footprint in the world frame, counter-clockwise."""
    hl, hw = model.length / 2.0, model.width / 2.0
    ox = model.origin_x
    local = np.array([[ox - hl, -hw], [ox + hl, -hw], [ox + hl, hw], [ox - hl, hw]])
    c, s = math.cos(yaw), math.sin(yaw)
    return local @ np.array([[c, s], [-s, c]]) + (x, y)


def _overlap(a: npt.NDArray[np.float64], b: npt.NDArray[np.float64]) -> bool:
    """Separating-axis test for two convex point sets (a segment is a 2-point set)."""
    for poly in (a, b):
        edges = np.roll(poly, -1, axis=0) - poly
        axes = np.stack([-edges[:, 1], edges[:, 0]], axis=1)
        pa, pb = a @ axes.T, b @ axes.T
        if np.any((pa.max(0) <= pb.min(0) + 1e-9) | (pb.max(0) <= pa.min(0) + 1e-9)):
            return False
    return True


def _check_placements(spec: WorldSpec, nodes: list[ConfigNode]) -> None:
    hx, hy = spec.arena_length / 2.0, spec.arena_width / 2.0
    models = [spec.kind_of(i).model for i in range(len(spec.robots))]
    prints = [footprint(m, r.x, r.y, r.yaw) for m, r in zip(models, spec.robots, strict=True)]
    # Broad phase: footprint centres and circumradii; exact tests only for near pairs.
    centres = np.array([fp.mean(axis=0) for fp in prints]).reshape(-1, 2)
    radii = np.array([math.hypot(m.length, m.width) / 2.0 for m in models])
    walls = spec.wall_segments()[4:]
    extra = [np.array(s).reshape(2, 2) for s in walls]
    # Each wall segment's midpoint and half length, for the broad phase against a robot.
    mids = (walls[:, :2] + walls[:, 2:]) / 2.0
    halves = np.hypot(*(walls[:, 2:] - walls[:, :2]).T) / 2.0
    boxes: list[tuple[Any, npt.NDArray[np.float64]]] = []
    for b in spec.beacons:
        h = b.size / 2.0
        boxes.append((b, np.array([[b.x - h, b.y - h], [b.x + h, b.y - h],
                                   [b.x + h, b.y + h], [b.x - h, b.y + h]])))
    for bx in spec.boxes:
        boxes.append((bx, footprint(RobotModel(length=bx.length, width=bx.width,
                                               origin_x=0.0), bx.x, bx.y, bx.yaw)))
    for i, (r, fp) in enumerate(zip(spec.robots, prints, strict=True)):
        where: Any = [r.x, r.y, round(math.degrees(r.yaw), 6)]
        if np.any(np.abs(fp[:, 0]) >= hx) or np.any(np.abs(fp[:, 1]) >= hy):
            raise nodes[i].error(where, f"robot {r.name!r} wholly inside the "
                                 f"{spec.arena_length:g} × {spec.arena_width:g} m arena "
                                 "(centred on the origin)", "pose")
        near_walls = np.flatnonzero(np.hypot(*(mids - centres[i]).T)
                                    <= halves + radii[i] + 1e-9)
        for w in near_walls.tolist():
            if _overlap(fp, extra[w]):
                raise nodes[i].error(where, f"robot {r.name!r} clear of the walls", "pose")
        for b, box in boxes:
            if _overlap(fp, box):
                what = "beacon" if isinstance(b, Beacon) else "box"
                raise nodes[i].error(where, f"robot {r.name!r} clear of {what} {b.name!r}",
                                     "pose")
        if i:
            near = np.flatnonzero(np.hypot(*(centres[:i] - centres[i]).T)
                                  < radii[:i] + radii[i])
            for j in near.tolist():
                if _overlap(fp, prints[j]):
                    raise nodes[i].error(where, f"robot {r.name!r} not overlapping robot "
                                         f"{spec.robots[j].name!r}", "pose")
