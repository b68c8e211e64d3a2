"""Rigid-body motion with pymunk: robots stop at walls, push each other and stall.

Each robot is a dynamic box (its footprint, offset by ``origin_x`` from the axle, which is the
body's origin and centre of rotation) pulled by a kinematic *control body* through a
``PivotJoint`` and a ``GearJoint``, both with ``max_bias = 0`` — pymunk's tank example. The
joints only ever correct velocity, never position, and only up to ``max_force`` /
``max_torque``: the control body says how fast the robot wants to go, the box gets there unless
something stronger (a wall, a heavier push) is in the way. Arena walls, extra walls and beacons
are static shapes.

Commands are applied once per tick. The control body's linear velocity points along the chord
of the arc the commanded (vx, va) drives in one tick (length scaled by sinc(va·dt/2),
direction the heading when the command takes effect + va·dt/2), so a free robot follows the
ideal differential-drive arc, whatever the number of sub-steps.

pymunk moves a body with the velocity solved in the *previous* sub-step, so a command takes
effect one sub-step late (50 ms at 2 sub-steps per 100 ms tick): a robot starting from rest
covers half a tick's distance in its first tick, and the motion a command produces is the
ideal motion delayed by one sub-step (the total displacement is exact).
``Physics.lag_fraction`` is that share of a tick; the world's stall test accounts for it.

Choice of ``physics_substeps`` (default 2), measured with a robot driven at 0.5 m/s into a
wall, two robots driven head-on into each other, and five robots given random full-speed
commands for 150 s in the default world (``collision_slop`` 2 mm, forces below): 1 sub-step
lets a robot sink 3 cm into a wall and two robots 6 cm into each other; 2 sub-steps: 5 mm and
1 cm at peak, 2 mm at rest, and ≤ 2 cm for a corner swung into a wall while turning; 4
sub-steps: 4.5 mm and 9 mm. Each extra sub-step costs one Chipmunk step (≈ 7–12 µs for five
robots, more with contacts). :data:`SOLVER_ITERATIONS` stays at Chipmunk's 10: 5 iterations
cut the contact step by ~40 % but let robots sink 2–5 cm into walls and each other.

The joint limits (``pioneer2dx.max_force`` 500 N, ``max_torque`` 100 N·m) still reach any
commanded speed within the first sub-step (23 kg to 0.5 m/s needs 230 N over 50 ms) but no
more: with 2000 N / 400 N·m the random-driving run above had corners 4.6 cm deep in walls.

pymunk is deterministic for identical insertion order and identical steps; this module adds
bodies in file order and never uses threads.

**Bumpers** (:meth:`Physics.bumpers_pressed`) read pymunk's contacts after a step: a bumper is
pressed while one of its robot's contacts (on the robot's own outline, from every arbiter on
its body: walls, beacons and other robots alike) lies within :data:`BUMPER_TOLERANCE_M` of the
bumper's segment and pushes on its face (normal within :data:`BUMPER_MAX_ANGLE` of it).
Reading contacts changes nothing in the simulation, and a world without bumpers never reads
them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt
import pymunk

from pshal.sim_backend.worldfile import WorldSpec

if TYPE_CHECKING:
    from pshal.sim_backend.worldfile import BumperSegment

F64 = npt.NDArray[np.float64]

#: Collision categories (``pymunk.ShapeFilter``): robots collide with everything.
CAT_STATIC = 0b01
CAT_ROBOT = 0b10

#: Standard gravity (m/s²): a box's floor friction is friction × mass × this.
GRAVITY = 9.81

#: Chipmunk solver iterations per sub-step (its default is 10; see the module docstring).
SOLVER_ITERATIONS = 10

#: Overlap pymunk tolerates before pushing shapes apart, metres.
COLLISION_SLOP_M = 0.002

#: How far (m) a contact point may lie from a bumper's segment and still press it: a contact
#: point lies on the outline up to the solver's overlap, a few millimetres.
BUMPER_TOLERANCE_M = 0.01

#: The largest angle (rad) between a contact's normal and a bumper's facing that presses it:
#: glancing blows press, a wall along the side (90°) does not.
BUMPER_MAX_ANGLE = math.radians(80.0)

# pymunk's property setters and ``Space.step`` wrap Chipmunk calls in Python (type-checking
# ``__setattr__``, removal queues, callbacks we never use), which costs more per tick than the
# physics itself at five robots. When pymunk exposes its cffi library as it does in 7.x, the
# hot loop calls the same Chipmunk functions directly; otherwise it uses the public API. Both
# give bit-identical results (tests/sim_backend/test_physics.py).
try:
    from pymunk._chipmunk_cffi import lib as _chipmunk
except ImportError:  # pragma: no cover - other pymunk builds
    _chipmunk = None
_FAST_NAMES = ("cpBodySetVelocity", "cpBodySetAngularVelocity", "cpBodyGetPosition",
               "cpBodyGetAngle", "cpSpaceStep")
FAST_PATH_AVAILABLE = _chipmunk is not None and all(hasattr(_chipmunk, n) for n in _FAST_NAMES)


class Physics:
    """The pymunk space of one world. Robots are indexed 0..N-1 in file order."""

    def __init__(self, spec: WorldSpec, start_poses: F64, *, fast: bool = True) -> None:
        self.spec = spec
        self.dt_s = spec.dt_s
        self.substeps = spec.physics_substeps
        space = pymunk.Space()
        space.iterations = SOLVER_ITERATIONS
        space.gravity = (0.0, 0.0)
        space.damping = 1.0
        # pymunk's defaults suit pixels (slop 0.1 = 10 cm here); allow 2 mm of overlap.
        space.collision_slop = COLLISION_SLOP_M
        self.space = space

        static_filter = pymunk.ShapeFilter(categories=CAT_STATIC)
        static = space.static_body
        shapes: list[pymunk.Shape] = []
        segments = spec.wall_segments()
        if not spec.walls_block:     # Stage's obstacle_return 0: seen, not felt
            segments = segments[:4]
        for x0, y0, x1, y1 in segments.tolist():
            seg = pymunk.Segment(static, (x0, y0), (x1, y1), 0.0)
            shapes.append(seg)
        for b in spec.beacons:
            h = b.size / 2.0
            verts = [(b.x - h, b.y - h), (b.x + h, b.y - h), (b.x + h, b.y + h),
                     (b.x - h, b.y + h)]
            shapes.append(pymunk.Poly(static, verts))
        for s in shapes:
            s.friction = 0.5
            s.elasticity = 0.0
            s.filter = static_filter
        space.add(*shapes)

        robot_filter = pymunk.ShapeFilter(categories=CAT_ROBOT)
        self.bodies: list[pymunk.Body] = []
        self.controls: list[pymunk.Body] = []
        for i, (x, y, yaw) in enumerate(np.asarray(start_poses, dtype=np.float64).tolist()):
            m = spec.kind_of(i).model          # each robot its own kind's body
            hl, hw, ox = m.length / 2.0, m.width / 2.0, m.origin_x
            verts = [(ox - hl, -hw), (ox + hl, -hw), (ox + hl, hw), (ox - hl, hw)]
            # Moment of the offset box about the axle (parallel-axis theorem).
            moment = pymunk.moment_for_box(m.mass, (m.length, m.width)) + m.mass * ox * ox
            body = pymunk.Body(m.mass, moment)
            body.position = (x, y)
            body.angle = yaw
            shape = pymunk.Poly(body, verts)
            shape.friction = 0.5
            shape.elasticity = 0.0
            shape.filter = robot_filter
            control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            control.position = (x, y)
            control.angle = yaw
            pivot = pymunk.PivotJoint(control, body, (0.0, 0.0), (0.0, 0.0))
            pivot.max_bias = 0.0
            pivot.max_force = m.max_force
            gear = pymunk.GearJoint(control, body, 0.0, 1.0)
            gear.max_bias = 0.0
            gear.max_force = m.max_torque
            space.add(body, shape, control, pivot, gear)
            self.bodies.append(body)
            self.controls.append(control)
        self.n = len(self.bodies)
        # Boxes to push: dynamic boxes held to the floor by a pivot and a gear joint to the
        # static body with no bias and a force of friction × weight — Chipmunk's top-down
        # friction — so a box slides only while pushed.
        self.boxes: list[pymunk.Body] = []
        for bx in spec.boxes:
            body = pymunk.Body(bx.mass, pymunk.moment_for_box(bx.mass, (bx.length, bx.width)))
            body.position = (bx.x, bx.y)
            body.angle = bx.yaw
            shape = pymunk.Poly.create_box(body, (bx.length, bx.width))
            shape.friction = 0.5
            shape.elasticity = 0.0
            shape.filter = robot_filter
            pull = bx.friction * bx.mass * GRAVITY
            pivot = pymunk.PivotJoint(space.static_body, body, (0.0, 0.0), (0.0, 0.0))
            pivot.max_bias = 0.0
            pivot.max_force = pull
            gear = pymunk.GearJoint(space.static_body, body, 0.0, 1.0)
            gear.max_bias = 0.0
            gear.max_force = pull * 0.5 * math.hypot(bx.length, bx.width)
            space.add(body, shape, pivot, gear)
            self.boxes.append(body)
        handles = [getattr(b, "_body", None) for b in self.bodies + self.controls]
        self._fast = (fast and FAST_PATH_AVAILABLE and None not in handles
                      and getattr(space, "_space", None) is not None)
        self._body_handles = handles[:self.n]
        self._control_handles = handles[self.n:]
        self._stepped = False
        #: Share of a tick a new command lags behind (one sub-step).
        self.lag_fraction = 1.0 / self.substeps

    def poses(self) -> list[tuple[float, float, float]]:
        """True poses x, y (m), yaw (rad, *not* wrapped: continuous across turns), one tuple
        per robot."""
        if self._fast:
            get_p, get_a = _chipmunk.cpBodyGetPosition, _chipmunk.cpBodyGetAngle
            return [(p.x, p.y, get_a(h)) for h in self._body_handles for p in (get_p(h),)]
        return [(*b.position, b.angle) for b in self.bodies]

    def box_poses(self) -> list[tuple[float, float, float]]:
        """Each box's x, y (m) and heading (rad), in file order."""
        return [(*b.position, b.angle) for b in self.boxes]

    def step(self, vx: Sequence[float], va: Sequence[float], yaw: Sequence[float],
             previous_va: Sequence[float], vy: Sequence[float] | None = None) -> None:
        """Advance one tick with robot-frame commands ``vx`` (m/s), ``va`` (rad/s); ``yaw``
        is each robot's current heading (rad), ``previous_va`` the turn rate commanded in the
        previous tick (still in force during the first sub-step). ``vy``: sideways speeds
        (m/s, to the robot's left) in a world with omni robots; None: none."""
        dt = self.dt_s
        hdt = 0.5 * dt
        lag_s = dt / self.substeps
        sin, cos = math.sin, math.cos
        sub = dt / self.substeps
        if vy is not None:
            # Omni: the same chord as below, of the robot-frame velocity (vx, vy), turned to
            # the heading at mid-arc. Only worlds with omni robots come here.
            for control, v, u, w, th, pw in zip(self.controls, vx, vy, va, yaw, previous_va,
                                                strict=True):
                half = w * hdt
                k = sin(half) / half if half else 1.0
                heading = th + pw * lag_s + half
                c, s = cos(heading), sin(heading)
                control.velocity = (k * (v * c - u * s), k * (v * s + u * c))
                control.angular_velocity = w
            for _ in range(self.substeps):
                self.space.step(sub)
            self._stepped = True
            return
        if self._fast and self._stepped:
            # The hot path: one pass per robot computes its control body's velocity (the
            # arithmetic below, written once more) and hands it straight to Chipmunk.
            set_v, set_w = _chipmunk.cpBodySetVelocity, _chipmunk.cpBodySetAngularVelocity
            for h, v, w, th, pw in zip(self._control_handles, vx, va, yaw, previous_va,
                                       strict=True):
                half = w * hdt
                speed = v * sin(half) / half if half else v
                heading = th + pw * lag_s + half
                set_v(h, (speed * cos(heading), speed * sin(heading)))
                set_w(h, w)
            step, space = _chipmunk.cpSpaceStep, self.space._space
            for _ in range(self.substeps):
                step(space, sub)
            return
        # One Python pass per robot is unavoidable (pymunk bodies are Python objects); the
        # arithmetic rides along in it, cheaper than numpy's per-call cost at small N.
        velocities = []
        for v, w, th, pw in zip(vx, va, yaw, previous_va, strict=True):
            half = w * hdt
            speed = v * sin(half) / half if half else v
            # The command acts from one sub-step on, when the heading is th + pw·lag.
            heading = th + pw * lag_s + half
            velocities.append((speed * cos(heading), speed * sin(heading)))
        for control, vel, w in zip(self.controls, velocities, va, strict=True):
            control.velocity = vel
            control.angular_velocity = w
        for _ in range(self.substeps):
            self.space.step(sub)  # the public step also validates bodies once
        self._stepped = True

    def stop(self) -> None:
        """Zero every velocity: control bodies and robot bodies."""
        for control, body in zip(self.controls, self.bodies, strict=True):
            control.velocity = (0.0, 0.0)
            control.angular_velocity = 0.0
            body.velocity = (0.0, 0.0)
            body.angular_velocity = 0.0

    def contact_patches(self, index: int) -> list[Patch]:
        """Robot ``index``'s contacts after the last step, in its body frame (m; the axle at
        the origin, x forward): one patch per touching shape, the segment between its contact
        points on the robot's outline (Chipmunk reports a flat face pressed on a flat wall by
        the two ends of the touching stretch; one point is a zero-length patch), and the
        contact's normal, pointing out of the robot."""
        body = self.bodies[index]
        angle = body.angle
        patches: list[Patch] = []

        def collect(arbiter: pymunk.Arbiter) -> None:
            # pymunk's normal points from the arbiter's first shape to its second.
            own_a = arbiter.shapes[0].body is body
            local = [body.world_to_local(cp.point_a if own_a else cp.point_b)
                     for cp in arbiter.contact_point_set.points]
            if local:
                n = arbiter.normal.rotated(-angle)
                sign = 1.0 if own_a else -1.0
                first, last = local[0], local[-1]
                patches.append(((first.x, first.y), (last.x, last.y),
                                (sign * n.x, sign * n.y)))

        body.each_arbiter(collect)
        return patches

    def bumpers_pressed(self, bumpers: Sequence[BumperSegment],
                        tolerance_m: float = BUMPER_TOLERANCE_M) -> list[tuple[bool, ...]]:
        """Per robot, which of ``bumpers`` (segments on the robot) a contact presses now:
        some contact patch comes within ``tolerance_m`` of the bumper's segment and pushes on
        its face (the contact's normal within :data:`BUMPER_MAX_ANGLE` of the bumper's
        facing: a wall along the robot's side touches the corner of a front bumper, but does
        not press it)."""
        return self.bumpers_pressed_each([bumpers] * self.n, tolerance_m)

    def bumpers_pressed_each(self, bumpers: Sequence[Sequence[BumperSegment]],
                             tolerance_m: float = BUMPER_TOLERANCE_M
                             ) -> list[tuple[bool, ...]]:
        """As :meth:`bumpers_pressed`, each robot ``i`` with its own ``bumpers[i]`` (robots
        of several kinds)."""
        min_cos = math.cos(BUMPER_MAX_ANGLE)
        out: list[tuple[bool, ...]] = []
        cache: dict[int, list[tuple[tuple[Point, Point], float, float]]] = {}
        for i in range(self.n):
            segs = bumpers[i]
            faces = cache.get(id(segs))
            if faces is None:
                faces = cache[id(segs)] = [(seg.ends(), math.cos(seg.yaw), math.sin(seg.yaw))
                                           for seg in segs]
            patches = self.contact_patches(i) if faces else []
            if not patches:
                out.append((False,) * len(faces))
                continue
            out.append(tuple(
                any(n[0] * fx + n[1] * fy > min_cos and _segments_near(p, q, a, b, tolerance_m)
                    for p, q, n in patches)
                for (a, b), fx, fy in faces))
        return out


Point = tuple[float, float]
#: A contact on a robot: the ends of its stretch on the outline and its outward normal, all in
#: the robot's body frame.
Patch = tuple[Point, Point, Point]


def _point_segment_d2(p: Point, a: Point, b: Point) -> float:
    """Squared distance from ``p`` to the segment ``a``–``b``."""
    ex, ey = b[0] - a[0], b[1] - a[1]
    wx, wy = p[0] - a[0], p[1] - a[1]
    length2 = ex * ex + ey * ey
    u = 0.0 if length2 == 0.0 else min(1.0, max(0.0, (wx * ex + wy * ey) / length2))
    dx, dy = wx - u * ex, wy - u * ey
    return dx * dx + dy * dy


def _cross(o: Point, a: Point, b: Point) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _segments_near(p: Point, q: Point, a: Point, b: Point, tolerance: float) -> bool:
    """Whether segments ``p``–``q`` and ``a``–``b`` come within ``tolerance`` of each other
    (they cross, or an end point of one is that close to the other)."""
    d1, d2 = _cross(a, b, p), _cross(a, b, q)
    d3, d4 = _cross(p, q, a), _cross(p, q, b)
    if ((d1 > 0 > d2) or (d1 < 0 < d2)) and ((d3 > 0 > d4) or (d3 < 0 < d4)):
        return True
    t2 = tolerance * tolerance
    return (_point_segment_d2(p, a, b) <= t2 or _point_segment_d2(q, a, b) <= t2
            or _point_segment_d2(a, p, q) <= t2 or _point_segment_d2(b, p, q) <= t2)
