"""A parsed Stage world (:mod:`.syntax`) as pshal's world file (the YAML of
:mod:`sim_backend.worldfile`), with a warning for everything pshal does not simulate.

What becomes what:

* ``position`` models → robots. Their ``size``, ``origin``, ``mass``, ``velocity_bounds``
  (speed and turn limits), ``color`` (the markings every side shows the blobfinder),
  ``localization`` (``gps``: exact odometry; ``odom`` with ``odom_error``: that fixed scale
  error) and their children: a ``ranger`` whose sensor has many samples is the laser, one-sample
  sensors form the sonar ring, ``blobfinder`` and ``fiducial`` their own. ``ctrl "wander"``
  runs pshal's wander controller; any other ``ctrl`` is a warning.
* A model with a ``bitmap`` → walls: the image's dark pixels merged into rectangles
  (:mod:`sim_backend.bitmap`) scaled to the model's ``size`` at its ``pose``. A floorplan's
  ``boundary`` is pshal's arena. Stage's floorplans have ``obstacle_return 0`` (robots pass
  through their walls); pshal's walls block, unless the environment variable
  ``PSHAL_STAGE_OBSTACLE_RETURN=1`` asks for Stage's behaviour (walls seen, not felt).
* A model with a non-zero ``fiducial_return`` → a beacon with that id.
* Any other plain model → a fixed box (its ``block`` polygons scaled to its ``size``, or the
  box of its size), unless it is invisible to everything (a ``zone``).
* ``window``, GUI and Stage-scheduling properties are accepted and ignored; ``resolution``
  (the size of Stage's ray-tracing grid; pshal traces exact rays) too.

Robots of different kinds (size, drive limits, colour, sensors, localization) become
pshal's ``robot_types``, one per kind, named for the type the file wrote.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pshal.hal.errors import PshalError
from pshal.sim_backend.stage.colors import random_color, rgba_color, x11_color
from pshal.sim_backend.stage.syntax import Entity, Where, WorldFile

#: World properties pshal reads.
WORLD_PROPS = frozenset({"name", "interval_sim", "quit_time", "resolution", "unit_length",
                         "unit_angle"})
#: World properties that only steer Stage's GUI, threads or real-time pacing: accepted, ignored.
IGNORED_WORLD_PROPS = frozenset({
    "threads", "threadpool", "show_clock", "show_clock_interval", "speedup", "paused",
    "confirm_on_quit", "interval_real", "gui_interval", "size", "debug", "update_interval",
    "interval", "real_time", "log", "gui_disable"})
#: Model properties pshal reads, and those with no effect on a headless 2-D simulation
#: (GUI, energy, Stage's scheduling), accepted and ignored.
MODEL_PROPS = frozenset({
    "gui_nose", "gui_grid", "gui_outline", "gui_move", "gui_boundary", "gui_movemask",
    "boundary", "color_rgba", "trail_length", "trail_interval", "say", "alwayson",
    "stack_children", "update_interval", "map_resolution", "debug", "event_queue",
    "mass", "watts", "joules", "kjoules", "joules_capacity", "kjoules_capacity",
    "give_watts", "take_watts", "friction", "noblocks", "blob_return", "gripper_return",
    "localization_origin", "acceleration_bounds", "velocity", "obstacle_return",
    "ranger_return", "fiducial_return", "fiducial_key", "wheelbase", "name", "pose", "size",
    "origin", "color", "ctrl", "drive", "localization", "odom_error", "velocity_bounds",
    "bitmap", "laser_return", "laser.return", "fiducial.return"})
#: Model types pshal has nothing for.
UNSUPPORTED_TYPES = frozenset({"camera", "gripper", "actuator", "lightindicator",
                               "blinkenlight", "bumper", "wifi"})
#: Controller plugins pshal has its own of (Stage's ``ctrl`` name → pshal's controller).
CONTROLLERS = {"wander": "wander"}

UNITS_LENGTH = {"m": 1.0, "cm": 0.01, "mm": 0.001}

#: pshal's sensors of a robot whose Stage model has none (a laser:0 and blobfinder:0 every
#: pshal robot has), in the YAML's units: the world file's defaults.
DEFAULT_SENSORS: dict[str, dict[str, Any]] = {
    "laser": {"samples": 361, "fov": 180.0, "range_max": 8.0, "range_noise": 0.0,
              "pose": [0.0, 0.0, 0.0]},
    "blobfinder": {"image": [80, 60], "fov": 60.0, "pan": 0.0, "range_max": 12.0},
    "fiducial": {"range_min": 0.0, "range_max": 8.0, "range_max_id": 5.0, "fov": 180.0,
                 "pose": [0.0, 0.0]},
}

#: The longest physics sub-step (ms) of a translated world.
PHYSICS_SUBSTEP_MS = 50.0


@dataclass
class Mapped:
    """The pshal world (a YAML-ready mapping), what was dropped (one warning each), the
    controller the world's robots ask for (None: none) and Stage's ``quit_time`` (s; 0 =
    never)."""

    world: dict[str, Any]
    warnings: list[str] = field(default_factory=list)
    controller: str | None = None
    quit_time_s: float = 0.0


def stage_obstacle_return() -> bool:
    """Whether Stage's ``obstacle_return 0`` is honoured (``PSHAL_STAGE_OBSTACLE_RETURN=1``):
    floorplan walls then stop rays but not robots, as in Stage."""
    return os.environ.get("PSHAL_STAGE_OBSTACLE_RETURN", "") not in ("", "0")


class _Mapper:
    def __init__(self, wf: WorldFile, seed: int) -> None:
        self.wf = wf
        self.warnings: list[str] = []
        self.rng = np.random.default_rng(np.random.SeedSequence([0x57A6E, seed]))
        unit = self._world_str("unit_length", "m")
        if unit not in UNITS_LENGTH:
            self._warn(wf.props["unit_length"].where, "world", "unit_length",
                       f"{unit!r} is not m, cm or mm; metres assumed")
        self.metres = UNITS_LENGTH.get(unit, 1.0)
        angle = self._world_str("unit_angle", "degrees")
        self.radians = angle in ("radians", "rad")
        self.counts: dict[str, int] = {}

    # -- helpers ----------------------------------------------------------------------------
    def _warn(self, where: Where, model: str, prop: str, what: str) -> None:
        self.warnings.append(f"{where.file}:{where.line}: model {model!r}: {prop}: {what}")

    def _world_str(self, name: str, default: str) -> str:
        v = self.wf.value(name)
        return default if v is None else str(v[0])

    def _numbers(self, e: Entity, name: str, default: list[float] | None = None
                 ) -> list[float] | None:
        v = e.value(name)
        if v is None:
            return default
        out = []
        for x in v:
            if not isinstance(x, float):
                raise PshalError(f"{e.where_of(name)}: {name}: got {x!r}; expected numbers")
            out.append(x)
        return out

    def _number(self, e: Entity, name: str, default: float) -> float:
        v = self._numbers(e, name)
        if not v:
            return default
        return v[0]

    def _string(self, e: Entity, name: str, default: str) -> str:
        v = e.value(name)
        return default if not v else str(v[0])

    def _deg(self, value: float) -> float:
        """A file angle in degrees (pshal's YAML unit)."""
        return math.degrees(value) if self.radians else value

    def _pose(self, e: Entity) -> tuple[float, float, float]:
        """x, y (m), heading (degrees) of ``e``'s ``pose`` (4 values, or Stage 3's 3)."""
        v = self._numbers(e, "pose", [0.0, 0.0, 0.0, 0.0]) or [0.0]
        v = v + [0.0] * (4 - len(v))
        a = v[2] if len(e.value("pose") or ()) == 3 else v[3]
        return (v[0] * self.metres, v[1] * self.metres, self._deg(a))

    def _size(self, e: Entity, default: tuple[float, float] = (0.1, 0.1)) -> tuple[float, float]:
        v = self._numbers(e, "size", list(default)) or list(default)
        v = v + [default[1]] * (2 - len(v))
        return (v[0] * self.metres, v[1] * self.metres)

    def name_of(self, e: Entity) -> str:
        if e.has("name"):
            return self._string(e, "name", "")
        k = self.counts.get(e.base, 0)
        self.counts[e.base] = k + 1
        return f"{e.base}:{k}"

    def color(self, e: Entity, model: str, default: str = "red") -> int:
        if e.has("color_rgba") and not e.has("color"):
            v = self._numbers(e, "color_rgba", [1.0, 0.0, 0.0, 1.0]) or [1.0, 0.0, 0.0]
            return rgba_color(*[*v, 0.0, 0.0, 0.0][:3])
        name = self._string(e, "color", default)
        if name == "random":
            return random_color(self.rng)
        found = x11_color(name)
        if found is None:
            self._warn(e.where_of("color"), model, "color",
                       f"{name!r} is not an X11 colour name; black, as Stage does")
            return 0
        return found

    def _unknown(self, e: Entity, model: str, known: frozenset[str] | set[str]) -> None:
        for name, p in e.props.items():
            if name not in known and name not in MODEL_PROPS:
                self._warn(p.where, model, name, "not a property pshal reads; ignored")

    # -- the world --------------------------------------------------------------------------
    def world(self) -> Mapped:
        wf = self.wf
        for name, p in wf.props.items():
            if name not in WORLD_PROPS and name not in IGNORED_WORLD_PROPS:
                self._warn(p.where, "world", name, "not a world property pshal reads; ignored")
        interval = float(self._world_number("interval_sim", 100.0))
        quit_time = float(self._world_number("quit_time", 0.0))
        name = self._world_str("name", Path(wf.path).stem or "stage")

        walls: list[list[list[float]]] = []
        beacons: list[dict[str, Any]] = []
        robots: list[tuple[Entity, str]] = []
        extents: list[tuple[float, float]] = []
        bounds: list[tuple[float, float]] = []      # floorplans' half sizes and centres
        for e in wf.entities:
            if e.base in ("window", "gui"):
                continue
            if e.base == "position":
                robots.append((e, self.name_of(e)))
                continue
            model = self.name_of(e)
            if e.base in UNSUPPORTED_TYPES or e.base in ("ranger", "blobfinder", "fiducial",
                                                         "sensor", "laser", "block"):
                self._warn(e.where, model, e.base, "a model of this type on its own (not on "
                           "a robot) is not simulated; ignored")
                continue
            self._static(e, model, walls, beacons, extents, bounds)

        if not robots:
            raise PshalError(f"{wf.path}: no position model (robot) in the world: pshal "
                             "simulates worlds with at least one robot")
        robot_nodes, kinds, controller = self._robots(robots, extents)
        types = self._types(robots, kinds, robot_nodes)
        kind = kinds[0]
        extra_lasers = kind["pioneer2dx"].pop("extra_lasers", None)
        arena = self._arena(extents, bounds)
        world: dict[str, Any] = {
            "name": name,
            "interval_sim": interval,
            # pymunk sub-steps of at most 50 ms, as the built-in world's 2 per 100 ms tick
            # (a 20 ms tick needs no second one).
            "physics_substeps": max(1, math.ceil(interval / PHYSICS_SUBSTEP_MS - 1e-9)),
            "arena": {"size": arena},
            "walls": walls,
            "beacons": beacons,
            "pioneer2dx": kind["pioneer2dx"],
            "robots": robot_nodes,
            "odometry": kind["odometry"],
        }
        for key in ("laser", "blobfinder", "fiducial"):
            if kind.get(key) is not None:
                world[key] = kind[key]
        if extra_lasers:
            world["extra_lasers"] = extra_lasers
        if types:
            world["robot_types"] = types
        ids = [b["id"] for b in beacons]
        for b in beacons:
            if ids.count(b["id"]) > 1:     # Stage lets many models return one id
                b["shared_id"] = True
        if stage_obstacle_return() and walls:
            world["walls_block"] = False
        return Mapped(world, _grouped(self.warnings), controller, quit_time)

    def _world_number(self, name: str, default: float) -> float:
        v = self.wf.value(name)
        if v is None:
            return default
        if not isinstance(v[0], float):
            raise PshalError(f"{self.wf.props[name].where}: {name}: got {v[0]!r}; expected a "
                             "number")
        return v[0]

    def _arena(self, extents: list[tuple[float, float]], bounds: list[tuple[float, float]]
               ) -> list[float]:
        """pshal's arena is centred on the origin: the floorplans' bounding box, made
        symmetric, and wider where a model lies outside it (with a metre to spare, as for a
        world without a floorplan)."""
        hx = max((b[0] for b in bounds), default=0.0)
        hy = max((b[1] for b in bounds), default=0.0)
        ex = max((abs(x) for x, _ in extents), default=0.0)
        ey = max((abs(y) for _, y in extents), default=0.0)
        if ex >= hx:
            hx = max(ex + 1.0, 1.0)
        if ey >= hy:
            hy = max(ey + 1.0, 1.0)
        return [round(2.0 * hx, 9), round(2.0 * hy, 9)]

    # -- static models ----------------------------------------------------------------------
    def _static(self, e: Entity, model: str, walls: list[list[list[float]]],
                beacons: list[dict[str, Any]], extents: list[tuple[float, float]],
                bounds: list[tuple[float, float]]) -> None:
        x, y, a = self._pose(e)
        sx, sy = self._size(e)
        self._unknown(e, model, set())
        rad = math.radians(a)
        for c in e.children:
            if c.base == "model":
                # A part of a fixed model (a charging station's walls and its charging
                # block): a model of its own, at its pose in its parent's frame.
                cx, cy, ca = self._pose(c)
                world = (x + math.cos(rad) * cx - math.sin(rad) * cy,
                         y + math.sin(rad) * cx + math.cos(rad) * cy, a + ca)
                self._static(_placed(c, world), self.name_of(c), walls, beacons, extents,
                             bounds)
            elif c.base != "block":
                self._warn(c.where, model, c.kind, f"a {c.base} inside a fixed model is not "
                           "simulated; ignored")
        corners = _box(x, y, rad, sx, sy)
        extents.extend(corners)
        if e.has("ctrl"):
            self._warn(e.where_of("ctrl"), model, "ctrl", f"controller plugin "
                       f"{self._string(e, 'ctrl', '')!r} on a fixed model is not run")
        bitmap = self._string(e, "bitmap", "")
        if bitmap:
            self._bitmap(e, model, bitmap, (x, y), rad, (sx, sy), walls)
            if e.chain[-2:-1] == ("floorplan",) or self._number(e, "boundary", 0.0):
                bounds.append((abs(x) + sx / 2.0, abs(y) + sy / 2.0))
            return
        fid = int(self._number(e, "fiducial_return", 0.0))
        ranger_return = self._number(e, "ranger_return", 1.0)
        if fid:
            bright = self._number(e, "ranger_return", 1.0)
            beacons.append({"name": model, "id": fid, "pose": [x, y],
                            "size": max(sx, sy),
                            "reflect": int(min(255, max(1, round(bright))))})
            return
        if ranger_return < 0 and self._number(e, "obstacle_return", 1.0) == 0:
            return       # a zone: invisible to sensors and robots alike
        polygons = self._blocks(e, model) or [[(-sx / 2, -sy / 2), (sx / 2, -sy / 2),
                                               (sx / 2, sy / 2), (-sx / 2, sy / 2)]]
        cos_a, sin_a = math.cos(rad), math.sin(rad)
        for poly in polygons:
            pts = [[x + cos_a * px - sin_a * py, y + sin_a * px + cos_a * py]
                   for px, py in poly]
            walls.append([*pts, list(pts[0])])

    def _blocks(self, e: Entity, model: str) -> list[list[tuple[float, float]]]:
        """``e``'s blocks as polygons in its frame, scaled together to its size (m)."""
        raw = []
        for b in [c for c in e.children if c.base == "block"]:
            n = int(self._number(b, "points", 0.0))
            pts = []
            for i in range(n):
                p = self._numbers(b, f"point[{i}]")
                if p is None or len(p) < 2:
                    raise PshalError(f"{b.where}: block: point[{i}] missing (points {n})")
                pts.append((p[0], p[1]))
            z = self._numbers(b, "z")
            if z and z[0] > 0:
                self._warn(b.where_of("z"), model, "block z",
                           f"a block from {z[0]:g} m up: pshal is 2-D, it blocks from the "
                           "floor up")
            if len(pts) >= 3:
                raw.append(pts)
        if not raw:
            return []
        allp = np.array([p for poly in raw for p in poly])
        lo, hi = allp.min(axis=0), allp.max(axis=0)
        span = np.where(hi - lo > 0, hi - lo, 1.0)
        sx, sy = self._size(e)
        return [[(float((px - lo[0]) / span[0] * sx - sx / 2),
                  float((py - lo[1]) / span[1] * sy - sy / 2)) for px, py in poly]
                for poly in raw]

    def _bitmap(self, e: Entity, model: str, bitmap: str, centre: tuple[float, float],
                yaw: float, size: tuple[float, float], walls: list[list[list[float]]]) -> None:
        from pshal.sim_backend.bitmap import bitmap_rectangles, load_bitmap, scale_rectangles

        where = e.where_of("bitmap")
        path = Path(where.file).parent / bitmap
        if where.file.startswith("<builtin"):
            path = Path(self.wf.path).parent / bitmap
        dark = load_bitmap(path, source=f"{where}", key=f"model {model!r} bitmap")
        rects = bitmap_rectangles(dark)
        for corners in scale_rectangles(rects, dark.shape, size, centre, yaw):
            pts = [[float(px), float(py)] for px, py in corners]
            walls.append([*pts, list(pts[0])])

    # -- robots -----------------------------------------------------------------------------
    def _robots(self, robots: list[tuple[Entity, str]], extents: list[tuple[float, float]]
                ) -> tuple[list[dict[str, Any]], list[dict[str, Any]], str | None]:
        nodes, kinds = [], []
        controllers: set[str] = set()
        colours = [f"#{self.color(e, name):06X}" for e, name in robots]
        for e, name in robots:
            x, y, a = self._pose(e)
            nodes.append({"name": name, "pose": [x, y, a]})
            sx, sy = self._size(e, (0.44, 0.38))
            extents.extend(_box(x, y, math.radians(a), sx, sy))
            kinds.append(self._kind(e, name))
            if e.has("ctrl"):
                ctrl = self._string(e, "ctrl", "").split()
                plugin = ctrl[0] if ctrl else ""
                if plugin in CONTROLLERS:
                    controllers.add(CONTROLLERS[plugin])
                else:
                    self._warn(e.where_of("ctrl"), name, "ctrl",
                               f"controller plugin {plugin!r} is Stage's C++; pshal runs its "
                               "wander instead (another with --controller)")
        # Stage's controllers are C++ plugins pshal cannot run: its wander stands in for
        # them all (pshal run --controller chooses another).
        controller = next(iter(controllers)) if len(controllers) == 1 else "wander"
        # Stage's blobfinder sees a model's one colour on all its sides: the same colour for
        # every robot is their kind's; different ones are each robot's own.
        if len(set(colours)) == 1:
            sides = dict.fromkeys(("color_front", "color_left", "color_right", "color_rear"),
                                  colours[0])
            for kind in kinds:
                kind["pioneer2dx"].update(sides)
        else:
            for node, colour in zip(nodes, colours, strict=True):
                node["color"] = colour
        return nodes, kinds, controller

    def _kind(self, e: Entity, name: str) -> dict[str, Any]:
        """Everything pshal's robot type holds, from one robot."""
        self._unknown(e, name, set())
        sx, sy = self._size(e, (0.44, 0.38))
        origin = self._numbers(e, "origin", [0.0, 0.0, 0.0, 0.0]) or [0.0]
        origin = origin + [0.0] * (4 - len(origin))
        if origin[1] or origin[3]:
            self._warn(e.where_of("origin"), name, "origin",
                       "only its x offset is simulated (y and heading ignored)")
        bounds = self._numbers(e, "velocity_bounds", [-1.0, 1.0, -1.0, 1.0, -1.0, 1.0,
                                                      -90.0, 90.0]) or []
        bounds = bounds + [0.0] * (8 - len(bounds))
        if bounds[0] != -bounds[1] and bounds[0] != 0.0:
            self._warn(e.where_of("velocity_bounds"), name, "velocity_bounds",
                       f"x from {bounds[0]:g} to {bounds[1]:g}: pshal limits speed "
                       "symmetrically, to the larger")
        max_speed = max(abs(bounds[0]), abs(bounds[1])) * self.metres or 1.0
        max_turn = self._deg(max(abs(bounds[6]), abs(bounds[7]))) or 90.0
        drive = self._string(e, "drive", "diff")
        if drive not in ("diff", "omni"):
            self._warn(e.where_of("drive"), name, "drive",
                       f"{drive!r}: pshal drives it as a differential drive (vx, va)")
            drive = "diff"
        if e.has("bitmap"):
            self._warn(e.where_of("bitmap"), name, "bitmap",
                       "a robot's body is the box of its size; its bitmap is not used")
        pioneer: dict[str, Any] = {
            "size": [sx, sy], "origin_x": origin[0] * self.metres,
            "mass": self._number(e, "mass", 10.0) or 10.0,
            "max_speed": max_speed, "max_turn": max_turn,
        }
        if drive == "omni":
            pioneer["drive"] = "omni"
            pioneer["max_speed_y"] = max(abs(bounds[2]), abs(bounds[3])) * self.metres
        kind: dict[str, Any] = {"pioneer2dx": pioneer, "odometry": self._odometry(e, name)}
        lasers: list[dict[str, Any]] = []
        sonars: list[tuple[list[float], float, float]] = []
        for c, (ox_, oy_, oa_) in self._parts(e, name):
            if c.base in ("ranger", "laser"):
                self._ranger(c, name, lasers, sonars, (ox_, oy_, oa_))
            elif c.base == "blobfinder":
                kind["blobfinder"] = self._blobfinder(c, name)
            elif c.base == "fiducial":
                kind["fiducial"] = self._fiducial(c, name)
                fx, fy, fa = self._pose(c)
                cos_a, sin_a = math.cos(math.radians(oa_)), math.sin(math.radians(oa_))
                x_on = ox_ + cos_a * fx - sin_a * fy
                y_on = oy_ + sin_a * fx + cos_a * fy
                kind["fiducial"]["pose"] = [x_on, oa_ + fa]
                if abs(y_on) > 1e-9:
                    self._warn(c.where_of("pose"), name, "fiducial pose",
                               f"{y_on:g} m to the side: a fiducial finder sits on the "
                               "robot's axis in pshal (its x and heading are kept)")
            elif c.base in UNSUPPORTED_TYPES:
                self._warn(c.where, name, c.kind, f"a {c.base} is not simulated; ignored")
            elif c.base == "block":
                continue   # the body is the box of the size
            else:
                self._warn(c.where, name, c.kind, f"a {c.base} on a robot is not simulated; "
                           "ignored")
        # A Stage robot without a blobfinder model has none in pshal either (pshal computes
        # every sensor a robot has every tick; Stage only the subscribed ones).
        kind.setdefault("blobfinder", False)
        for laser in lasers:
            del laser["where"]
        if lasers:
            kind["laser"] = lasers[0]
        if len(lasers) > 1:           # laser:1, laser:2… in the order the file has them
            kind["pioneer2dx"]["extra_lasers"] = lasers[1:]
        if sonars:
            ranges = {r for _, r, _ in sonars}
            pioneer["sonar"] = {"poses": [p for p, _, _ in sonars], "range_max": max(ranges),
                                "rays": 1, "beam": min(180.0, max(b for _, _, b in sonars))}
        return kind

    def _odometry(self, e: Entity, name: str) -> dict[str, float]:
        loc = self._string(e, "localization", "gps")
        exact = {"trans_noise": 0.0, "rot_noise": 0.0, "drift_noise": 0.0}
        if loc == "gps":
            return exact
        if loc != "odom":
            self._warn(e.where_of("localization"), name, "localization",
                       f"{loc!r} is neither gps nor odom; gps assumed")
            return exact
        err = self._numbers(e, "odom_error")
        if err is None:
            return {"trans_noise": 0.01, "rot_noise": 0.02, "drift_noise": 0.0}
        err = err + [0.0] * (4 - len(err))
        return {**exact, "trans_bias": max(-0.5, min(0.5, err[0])),
                "rot_bias": max(-0.5, min(0.5, err[3]))}

    def _parts(self, e: Entity, robot: str) -> list[tuple[Entity, tuple[float, float, float]]]:
        """A robot's devices with the pose of their parent part (x, y m, heading °): its
        children, and those of the plain models on it (a body part carrying a sensor, as
        fasr.world's charging bump carries its fiducial), whose own bodies are warned
        about and not simulated."""
        out: list[tuple[Entity, tuple[float, float, float]]] = []
        for c in e.children:
            if c.base == "model":
                px, py, pa = self._pose(c)
                inner = self._parts(c, robot)
                if not any(k.base != "block" for k, _ in inner) or c.has("size"):
                    self._warn(c.where, robot, c.kind, "a model on a robot is not simulated "
                               "(the robot's body is the box of its size)")
                cos_a, sin_a = math.cos(math.radians(pa)), math.sin(math.radians(pa))
                for k, (qx, qy, qa) in inner:
                    out.append((k, (px + cos_a * qx - sin_a * qy, py + sin_a * qx + cos_a * qy,
                                    pa + qa)))
            else:
                out.append((c, (0.0, 0.0, 0.0)))
        return out

    def _ranger(self, r: Entity, robot: str, lasers: list[dict[str, Any]],
                sonars: list[tuple[list[float], float, float]],
                parent: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        x0, y0, a0 = self._pose(r)
        cos_p, sin_p = math.cos(math.radians(parent[2])), math.sin(math.radians(parent[2]))
        rx = parent[0] + cos_p * x0 - sin_p * y0
        ry = parent[1] + sin_p * x0 + cos_p * y0
        ra = parent[2] + a0
        legacy = {"samples", "fov", "range", "range_max", "range_min", "noise", "view",
                  "scount", "sview", "ssize"} | {f"spose[{i}]" for i in range(64)}
        self._unknown(r, robot, legacy)
        if r.has("ctrl"):
            self._warn(r.where_of("ctrl"), robot, "ctrl", f"controller plugin "
                       f"{self._string(r, 'ctrl', '')!r} on a ranger is Stage's C++; not run")
        sensors = [c for c in r.children if c.base == "sensor"]
        if r.has("scount"):        # Stage 3's ring: scount, spose[i], sview
            ring = self._numbers(r, "sview", [0.0, 5.0, 15.0]) or [0.0, 5.0, 15.0]
            ring = ring + [15.0] * (3 - len(ring))
            for i in range(int(self._number(r, "scount", 0.0))):
                p = self._numbers(r, f"spose[{i}]") or [0.0, 0.0, 0.0]
                p = p + [0.0] * (3 - len(p))
                px = rx + cos_p * p[0] - sin_p * p[1]
                py = ry + sin_p * p[0] + cos_p * p[1]
                sonars.append(([px, py, ra + p[2]], ring[1] * self.metres, ring[2]))
            return
        if not sensors:
            if not any(r.has(p) for p in legacy) and r.base == "ranger":
                return       # a ranger without sensors senses nothing
            sensors = [r]    # Stage 3's laser, or a ranger with its sensor's properties
        for c in r.children:
            if c.base not in ("sensor", "block"):
                self._warn(c.where, robot, c.kind, f"a {c.base} inside a ranger; ignored")
        for s in sensors:
            if s is not r:
                self._unknown(s, robot, {"samples", "fov", "range", "noise", "pose", "size",
                                         "view"})

            def get(prop: str, default: float, s: Entity = s) -> float:
                # Stage 3's laser properties on the ranger itself win over its sensor's.
                if r.has(prop) and s is not r:
                    return self._number(r, prop, default)
                return self._number(s, prop, default)

            view = self._numbers(s, "view")          # Stage 3: [range_min range_max fov]
            rng = self._numbers(s, "range", view[:2] if view and len(view) >= 2
                                else [0.0, 8.0 if s.base == "laser" else 5.0]) or [0.0, 5.0]
            rng = rng + [5.0] * (2 - len(rng))
            range_max = get("range_max", rng[1])
            samples = int(get("samples", 180.0 if s.base == "laser" else 1.0))
            fov_default = view[2] if view and len(view) >= 3 else (
                180.0 if s.base == "laser" else math.degrees(0.1))
            fov = self._deg(get("fov", fov_default if not self.radians
                                else math.radians(fov_default)))
            sx_, sy_, sa = self._pose(s) if s is not r else (0.0, 0.0, 0.0)
            cos_a, sin_a = math.cos(math.radians(ra)), math.sin(math.radians(ra))
            px = rx + cos_a * sx_ - sin_a * sy_
            py = ry + sin_a * sx_ + cos_a * sy_
            pa = ra + sa
            if samples > 1:
                noise = self._numbers(s, "noise", [0.0, 0.0, 0.0]) or [0.0]
                noise = noise + [0.0] * (3 - len(noise))
                if noise[1] or noise[2]:
                    self._warn(s.where_of("noise"), robot, "noise",
                               "only the range noise's constant term is simulated")
                lasers.append({"samples": samples, "fov": min(360.0, fov),
                               "range_max": range_max * self.metres,
                               "range_noise": math.sqrt(max(0.0, noise[0])),
                               "pose": [px, py, pa], "where": s.where})
            else:
                sonars.append(([px, py, pa], range_max * self.metres, fov))

    def _blobfinder(self, b: Entity, robot: str) -> dict[str, Any]:
        self._unknown(b, robot, {"colors_count", "colors", "image", "range", "range_max",
                                 "fov", "pan", "channel_count", "channels"})
        out: dict[str, Any] = {}
        image = self._numbers(b, "image")
        if image:
            out["image"] = [int(image[0]), int(image[1] if len(image) > 1 else 60)]
        out["range_max"] = self._number(b, "range", self._number(b, "range_max", 12.0)) \
            * self.metres
        out["fov"] = self._deg(self._number(b, "fov", 60.0 if not self.radians
                                            else math.pi / 3))
        out["pan"] = self._deg(self._number(b, "pan", 0.0))
        # Stage 3 named them channels and channel_count.
        names = b.value("colors") or b.value("channels")
        key = "colors" if b.has("colors") else "channels"
        if names:
            count = int(self._number(b, "colors_count",
                                     self._number(b, "channel_count", float(len(names)))))
            cols = []
            for n in names[:count]:
                col = x11_color(str(n))
                if col is None or col == 0:
                    self._warn(b.where_of(key), robot, key,
                               f"{n!r} is not an X11 colour a blob can have; dropped")
                    continue
                cols.append(f"#{col:06X}")
            if cols:
                out["colors"] = cols
        return out

    def _fiducial(self, f: Entity, robot: str) -> dict[str, Any]:
        self._unknown(f, robot, {"range_min", "range_max", "range_max_id", "fov",
                                 "ignore_zloc", "fiducial_key"})
        if self._number(f, "fiducial_key", 0.0):
            self._warn(f.where_of("fiducial_key"), robot, "fiducial_key",
                       "keys are not simulated: every beacon is seen")
        return {"range_min": self._number(f, "range_min", 0.0) * self.metres,
                "range_max": self._number(f, "range_max", 8.0) * self.metres,
                "range_max_id": self._number(f, "range_max_id", 5.0) * self.metres,
                "fov": min(360.0, self._deg(self._number(f, "fov", 180.0 if not self.radians
                                                         else math.pi)))}

    def _types(self, robots: list[tuple[Entity, str]], kinds: list[dict[str, Any]],
               nodes: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
        """Every kind of robot but the first robot's as a named robot type (named for the
        type the file wrote, ``autorob``, ``pioneer2dx``…), each robot's node given its
        ``type``. A type states all of its sections, so nothing of the world's first kind
        leaks into it (no sonar: ``sonar: false``; no laser: pshal's default laser)."""
        first = kinds[0]
        types: dict[str, dict[str, Any]] = {}
        seen: list[tuple[dict[str, Any], str]] = []
        for (e, _), kind, node in zip(robots, kinds, nodes, strict=True):
            if kind == first:
                continue
            name = next((n for k, n in seen if k == kind), None)
            if name is None:
                base = e.chain[0] if e.chain else e.kind
                name = base
                k = 2
                while name in types or name == "default":
                    name = f"{base}_{k}"
                    k += 1
                section = dict(kind["pioneer2dx"])
                section.setdefault("sonar", False)
                section.setdefault("extra_lasers", [])
                for key in ("laser", "blobfinder", "fiducial"):
                    section[key] = kind[key] if key in kind else dict(DEFAULT_SENSORS[key])
                section["odometry"] = kind["odometry"]
                types[name] = section
                seen.append((kind, name))
            node["type"] = name
        if types:
            # The first kind states its sections too, for the same reason.
            for key in ("laser", "blobfinder", "fiducial"):
                first.setdefault(key, dict(DEFAULT_SENSORS[key]))
        return types

def _grouped(warnings: list[str]) -> list[str]:
    """The warnings, one per place and complaint: the same line of a ``define`` warned for
    each of its twenty instances is one warning naming them (``models 'r0', 'r1' and 18
    more``), in the order they first came."""
    groups: dict[tuple[str, str], list[str]] = {}
    for w in warnings:
        where, rest = w.split(": model ", 1)
        model, complaint = rest.split(": ", 1)
        groups.setdefault((where, complaint), []).append(model)
    out = []
    for (where, complaint), models in groups.items():
        if len(models) == 1:
            out.append(f"{where}: model {models[0]}: {complaint}")
        else:
            shown = ", ".join(models[:3])
            more = f" and {len(models) - 3} more" if len(models) > 3 else ""
            out.append(f"{where}: models {shown}{more}: {complaint}")
    return out


def _differences(a: dict[str, Any], b: dict[str, Any], prefix: str = "") -> list[str]:
    out = []
    for key in sorted(set(a) | set(b)):
        va, vb = a.get(key), b.get(key)
        if isinstance(va, dict) and isinstance(vb, dict):
            out.extend(_differences(va, vb, f"{prefix}{key}."))
        elif va != vb:
            out.append(f"{prefix}{key}")
    return out


def _placed(e: Entity, pose: tuple[float, float, float]) -> Entity:
    """``e`` moved to ``pose`` (x, y m, heading °) in the world frame."""
    from pshal.sim_backend.stage.syntax import Property

    props = dict(e.props)
    props["pose"] = Property("pose", (pose[0], pose[1], 0.0, pose[2]), True, e.where_of("pose"))
    return Entity(e.kind, e.where, e.base, props, e.children, e.chain)


def _box(x: float, y: float, yaw: float, sx: float, sy: float) -> list[tuple[float, float]]:
    c, s = math.cos(yaw), math.sin(yaw)
    return [(x + c * px - s * py, y + s * px + c * py)
            for px, py in ((-sx / 2, -sy / 2), (sx / 2, -sy / 2), (sx / 2, sy / 2),
                           (-sx / 2, sy / 2))]


def map_world(wf: WorldFile, seed: int = 0) -> Mapped:
    """pshal's world for ``wf``; ``seed`` draws ``color "random"``."""
    return _Mapper(wf, seed).world()


__all__ = ["Mapped", "map_world", "stage_obstacle_return"]
