"""The paper's controller: the transport task learned over three abstract behaviours.

A robot shuttles between the ``source`` and ``sink`` beacons. Each tick (``step(now)``):

1. estimate the pose (odometry + beacon fixes, :class:`~controllers.navigation.PoseEstimator`);
2. handle received messages (condition ``ebe`` or ``imitation``);
3. **arrival** — the traversal ends when the robot is within ``arrival_radius_m`` (0.75 m) of
   its target beacon: measured by the fiducial range when the target is identified this tick,
   else by the pose estimate. Reward ``r = 1 + reward_ticks / t`` for a traversal of ``t``
   ticks (controller steps since the previous arrival); terminal update, trace reset, the
   target flips and the arrival is appended to :attr:`Transport.arrivals`;
4. compute the 5-bit input state (:mod:`controllers.state`); on a state change, at the start
   of a traversal and (optionally) every ``decision_period_ticks``, do the TD step for the
   previous decision (reward 0) and choose a behaviour by softmax;
5. run the active behaviour (stop / wall-follow / direct approach) and command ``position2d``;
6. broadcast what the active strategy wants to say.

The first target is the beacon farther from the start (``first_target``), so the first
traversal is a full crossing like all later ones.

Options: see :class:`~controllers.params.TransportParams`; the simulator's context gives
``beacons`` and ``arena_size``. ``policy`` other than ``learn`` pins a behaviour (calibration)
or picks uniformly without learning (``random``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import structlog

from pshal.controllers import messages, state
from pshal.controllers.learner import ACTIONS, DIRECT, STOP, WALL_FOLLOW, QLambda
from pshal.controllers.navigation import LaserView, Mover, PoseEstimator
from pshal.controllers.params import TransportParams
from pshal.controllers.strategies import ExpressedBehaviourEvaluation, Imitation
from pshal.hal.decisions import DecisionSink
from pshal.hal.errors import ConfigError
from pshal.hal.geometry import Pose2d
from pshal.hal.interfaces.fiducial import FiducialItem
from pshal.hal.robot import Robot

log = structlog.get_logger(__name__)

_FIXED = {"stop": STOP, "wall_follow": WALL_FOLLOW, "direct": DIRECT}
_NOTHING_SEEN_YET = object()


def _find(items: tuple[FiducialItem, ...], beacon_id: int) -> FiducialItem | None:
    """The first item identifying ``beacon_id`` (None: not identified this tick)."""
    for item in items:
        if item.id == beacon_id:
            return item
    return None


def traversal_reward(ticks: int, shortest_ticks: float = 250.0) -> float:
    """The paper's reward after a traversal of ``ticks``: ``1 + shortest_ticks / ticks``.

    >>> traversal_reward(250), traversal_reward(1000)
    (2.0, 1.25)
    """
    if ticks < 1:
        raise ValueError(f"a traversal lasts at least one tick; got {ticks}")
    return 1.0 + shortest_ticks / ticks


@dataclass(frozen=True, slots=True)
class Arrival:
    """One completed traversal. ``tick`` counts this controller's steps since the start;
    ``ticks`` is the traversal time t (ticks of ``dt_s``, 100 ms by default)."""

    robot: int
    index: int          # 1 for the first traversal
    target: str
    ticks: int
    tick: int
    time_s: float
    reward: float


class Transport:
    #: Where each decision and arrival is reported (a log recorder); None: nowhere.
    decision_sink: DecisionSink | None = None
    #: What each entry of :meth:`summary` means (``pshal run`` prints it under the table).
    summary_legend: Mapping[str, str] = {
        "traversals": "trips completed between source and sink",
        "decisions": "behaviour choices the learner made",
        "beacon fixes": "position corrections from beacons seen",
        "first ticks": "mean time of the first traversals, in ticks of 100 ms (the first 10, "
                       "or the first half when there are fewer than 20)",
        "last ticks": "the same for the last traversals (learning shows as last < first)",
        "feedback sent": "approvals sent for other robots' expressed behaviour (ebe)",
        "feedback got": "approvals received from other robots (ebe)",
        "imitations sent": "own fastest traversals broadcast (imitation)",
        "replayed": "other robots' traversals replayed into the learner (imitation)",
        "feedback skipped": "approvals received but not backed up: over the budget per "
                            "traversal (ebe)",
        "replays skipped": "traversals heard but not replayed: over the replay budget per "
                           "traversal (imitation)",
        "dropped msgs": "messages refused as malformed or foreign",
    }

    def __init__(self, robot: Robot, rng: np.random.Generator, options: Mapping[str, Any]
                 ) -> None:
        p = TransportParams.from_options(options)
        if not p.beacons:
            raise ConfigError(
                "transport controller options", "beacons", [],
                "the known beacons (name, id, x, y): the simulator gives them; on real robots "
                "list them in the robot file's arena section (arena: {beacons: [{name: source, "
                "id: 1, x: -3.4, y: 0.0}, …]}, see drivers/robots/pioneer2dx.yaml) or pass "
                "--options FILE")
        self.p = p
        self.robot = robot
        self.rng = rng
        self.position = robot.position2d()
        self.laser = robot.laser()
        self.fiducial = robot.fiducial()
        self.blobfinder = robot.blobfinder()
        self.comms = robot.comms() if p.condition != "none" else None
        self.robot_id = self.comms.robot_id if self.comms is not None else robot.id
        self._ends = (p.beacon(p.source), p.beacon(p.sink))
        self.dt_s = float(options.get("dt_s", 0.1))
        self.learner = QLambda(p.alpha, p.gamma, p.lam, terminal_bootstrap=p.terminal_bootstrap,
                               initial_q=p.initial_q)
        unit = p.paper_second_s
        self.random_bit = state.RandomBit(
            rng, (p.random_on_min_s * unit, p.random_on_max_s * unit),
            (p.random_off_min_s * unit, p.random_off_max_s * unit),
            off_mean_s=p.random_off_mean_s())
        initial = Pose2d(*p.initial_pose) if p.initial_pose is not None else None
        self.estimator = PoseEstimator({b.id: (b.x, b.y) for b in p.beacons},
                                       gain=p.beacon_gain, yaw_gain=p.beacon_yaw_gain,
                                       min_fix_m=p.beacon_fix_min_m, initial=initial)
        self.view = LaserView(p.robot_width_m / 2.0 + p.side_margin_m)
        self.mover = Mover(speed=p.speed, turn=p.turn, heading_gain=p.heading_gain,
                           stop_m=p.stop_m, slow_m=p.slow_m, wall_side=p.wall_side,
                           wall_distance_m=p.wall_distance_m, wall_gain=p.wall_gain,
                           wall_capture_m=p.wall_capture_m)
        self.ebe = (ExpressedBehaviourEvaluation(
                        self.robot_id, self.learner, phi=p.phi, period_ticks=p.ebe_period_ticks,
                        feedback_per_traversal=p.ebe_feedback_per_traversal)
                    if p.condition == "ebe" else None)
        self.imitation = (Imitation(self.robot_id, self.learner, rng,
                                    mean_interval_s=p.imitation_mean_s * unit,
                                    max_pairs=p.imitation_max_pairs,
                                    replays_per_traversal=p.imitation_replays_per_traversal,
                                    discount=self._discount if p.discount_time_s > 0 else None)
                          if p.condition == "imitation" else None)
        #: Completed traversals not yet collected; the experiment tool drains this list.
        self.arrivals: list[Arrival] = []
        self.traversals = 0
        #: Every traversal's time in ticks, in order (the summary's learning curve).
        self.traversal_ticks: list[int] = []
        self.tick = 0
        self.target = -1            # index into (source, sink); chosen at the first step
        self.state = -1
        self.action = STOP
        self.decisions = 0
        self.counters = {"malformed": 0, "foreign": 0}
        self._traversal_start = 0
        self._pairs: list[tuple[int, int]] = []
        self._durations: list[float] = []      # seconds each of _pairs lasted (when done)
        self._since_decision = 0
        self._candidate = -1
        self._candidate_ticks = 0
        self._started = False
        # Read every tick: the parameters as plain attributes (p is frozen).
        self._blob_args = (p.blob_min_area, p.blob_same_robot_ratio, p.blob_same_robot_range_m)
        self._state_min_ticks = p.state_min_ticks
        self._period = p.decision_period_ticks
        self._radius = p.arrival_radius_m
        self._marks: object = _NOTHING_SEEN_YET     # the blob tuple _marks_bits is for
        self._marks_bits = 0
        #: target_bit "either": the ids whose sighting sets the target bit (None: the target's).
        self._either = (frozenset(b.id for b in self._ends) if p.target_bit == "either"
                        else None)

    # -- the tick -----------------------------------------------------------------------
    def step(self, now: float) -> None:
        odo = self.position.latest()
        scan = self.laser.latest()
        if not self._started:
            self.position.set_motor_power(True)
        if odo is None or scan is None:
            self.position.set_cmd_vel(0.0, 0.0)
            return
        fid = self.fiducial.latest()
        # The pose as plain floats (the estimator's Pose2d is built only when asked for).
        x, y, yaw = self.estimator.estimate(odo.pose, fid)
        if not self._started:
            self._started = True
            self.target = self._first_target(self.estimator.pose)
        self.tick += 1
        comms = self.comms
        if comms is not None:
            self._receive()
        items = fid.items if fid is not None else ()
        beacon = self._ends[self.target]
        seen = None                 # the first item identifying the target (_find, inline)
        for item in items:
            if item.id == beacon.id:
                seen = item
                break
        new_traversal = False
        # Arrival: by the fiducial range (item.range) when the target is identified this
        # tick, else by the estimate.
        if seen is not None:
            at = seen.pose
            distance = math.hypot(at.px, at.py)
        else:
            distance = math.hypot(beacon.x - x, beacon.y - y)
        if distance <= self._radius:
            self._arrive(now)
            beacon = self._ends[self.target]
            seen = _find(items, beacon.id)
            new_traversal = True
        # The markings seen: recomputed only for a new blob tuple (samples are immutable, and
        # a backend may hand on last tick's tuple when nothing changed; it is kept referenced,
        # so its identity cannot be reused by another).
        blobs = self.blobfinder.latest()
        marks = blobs.blobs if blobs is not None else None
        if marks is not self._marks:
            self._marks = marks
            self._marks_bits = state.robot_bits(blobs, *self._blob_args) & state.ROBOT_BITS
        either = self._either
        visible = seen is not None or (either is not None
                                       and any(item.id in either for item in items))
        # state.encode(state.target_visible(...), random bit, state.robot_bits(...))
        s = ((state.TARGET if visible else 0)
             | (state.RANDOM if self.random_bit.update(now) else 0)
             | self._marks_bits)
        self._since_decision += 1
        # A changed state counts once it has held for state_min_ticks (1: at once), so a
        # blob flickering at the edge of the camera's view does not trigger a decision.
        if s != self._candidate:
            self._candidate = s
            self._candidate_ticks = 0
        self._candidate_ticks += 1
        decided = False
        if (new_traversal or self.state < 0
                or (s != self.state and self._candidate_ticks >= self._state_min_ticks)
                or (self._period and self._since_decision >= self._period)):
            self._decide(s, continuing=not new_traversal and self.state >= 0, now=now)
            decided = True
        action = self.action
        if action == DIRECT:
            self.view.update(scan)
            vx, va = self.mover.direct_at(x, y, yaw, beacon.x, beacon.y, self.view)
        elif action == WALL_FOLLOW:
            self.view.update(scan)
            vx, va = self.mover.wall_follow_at(x, y, yaw, beacon.x, beacon.y, self.view)
        else:
            vx, va = 0.0, 0.0               # stop (Mover.stop); stopping needs no laser
        self.position.set_cmd_vel(vx, va)
        if comms is not None:
            self._send(now, decided)

    # -- the task -----------------------------------------------------------------------
    def _first_target(self, pose: Pose2d) -> int:
        if self.p.first_target == "source":
            return 0
        if self.p.first_target == "sink":
            return 1
        d = [math.hypot(b.x - pose.x, b.y - pose.y) for b in self._ends]
        return 0 if d[0] >= d[1] else 1

    def _arrive(self, now: float) -> None:
        t = self.tick - self._traversal_start
        reward = traversal_reward(max(t, 1), self.p.reward_ticks)
        delta = None
        if self.state >= 0 and self.p.policy == "learn":
            delta = self.learner.update(self.state, self.action, reward, None)
        if self.decision_sink is not None:
            self.decision_sink.decision(
                self.robot.name, now, event="arrival", traversal=self.traversals + 1,
                ticks=t, reward=reward, state=self.state, behaviour=ACTIONS[self.action],
                td_error=delta)
        self.learner.reset_trace()
        self.traversals += 1
        if self.ebe is not None:
            self.ebe.traversals = self.traversals
        self.traversal_ticks.append(t)
        self.arrivals.append(Arrival(self.robot_id, self.traversals, self._ends[self.target].name,
                                     t, self.tick, now, reward))
        if self.imitation is not None:
            durations = [*self._durations, self._since_decision * self.dt_s]
            self.imitation.traversal_done(self._pairs, t, reward,
                                          durations if len(durations) == len(self._pairs)
                                          else None)
        self._pairs = []
        self._durations = []
        self._traversal_start = self.tick
        self.target = 1 - self.target

    def tau(self, now: float) -> float:
        """The softmax temperature of a decision now (``tau_schedule``)."""
        if self.p.tau_schedule == "constant":
            return self.p.tau
        return self.p.tau_at(self.traversals, now)

    def _step_gamma(self) -> float | None:
        """The discount of the decision now ending (None: the learner's per-decision γ)."""
        if self.p.discount_time_s <= 0.0:
            return None
        return self._discount(self._since_decision * self.dt_s)

    def _discount(self, duration_s: float) -> float:
        return float(self.p.gamma ** (duration_s / self.p.discount_time_s))

    def _decide(self, s: int, continuing: bool, now: float = 0.0) -> None:
        p = self.p
        delta = None
        if p.policy == "learn":
            if continuing:
                delta = self.learner.update(self.state, self.action, 0.0, s,
                                            self._step_gamma())
            a = self.learner.choose(s, self.tau(now), self.rng)
        elif p.policy == "random":
            a = int(self.rng.integers(len(ACTIONS)))
        else:
            a = _FIXED[p.policy]
        if continuing and len(self._durations) < len(self._pairs):
            self._durations.append(self._since_decision * self.dt_s)
        if self.decision_sink is not None:
            self.decision_sink.decision(
                self.robot.name, now, event="decision", state=s, behaviour=ACTIONS[a],
                td_error=delta, reward=0.0, q=[float(v) for v in self.learner.q[s]])
        self.state = s
        self.action = a
        self.decisions += 1
        self._since_decision = 0
        self._pairs.append((s, a))

    # -- communication ------------------------------------------------------------------
    def _receive(self) -> None:
        assert self.comms is not None
        for incoming in self.comms.receive():
            try:
                msg = messages.decode(incoming.payload)
            except messages.ForeignMessage:
                self.counters["foreign"] += 1
                continue
            except messages.MessageError:
                self.counters["malformed"] += 1
                continue
            if self.ebe is not None:
                if isinstance(msg, messages.Behaviour):
                    reply = self.ebe.hear(msg)
                    if reply is not None:
                        self.comms.send(reply)
                elif isinstance(msg, messages.Feedback) and self.state >= 0:
                    self.ebe.feedback(msg, self.state, self.action)
            elif self.imitation is not None and isinstance(msg, messages.Imitation):
                self.imitation.hear(msg)

    def _send(self, now: float, decided: bool) -> None:
        assert self.comms is not None
        payload = None
        if self.ebe is not None:
            payload = self.ebe.broadcast(self.state, self.action, self.decisions, decided)
        elif self.imitation is not None:
            payload = self.imitation.broadcast(now)
        if payload is not None:
            self.comms.send(payload)

    # -- reporting ----------------------------------------------------------------------
    def drain_arrivals(self) -> list[Arrival]:
        out, self.arrivals = self.arrivals, []
        return out

    def summary(self) -> dict[str, Any]:
        done = self.traversals
        out: dict[str, Any] = {
            "traversals": done,
            "decisions": self.decisions,
            "beacon fixes": self.estimator.fixes,
        }
        times = self.traversal_ticks
        if len(times) >= 2:
            k = max(1, min(10, len(times) // 2))
            out["first ticks"] = float(np.mean(times[:k]))
            out["last ticks"] = float(np.mean(times[-k:]))
        if self.ebe is not None:
            out["feedback sent"] = self.ebe.feedback_sent
            out["feedback got"] = self.ebe.feedback_received
            if self.ebe.feedback_per_traversal:
                out["feedback skipped"] = self.ebe.feedback_skipped
        if self.imitation is not None:
            out["imitations sent"] = self.imitation.sent
            out["replayed"] = self.imitation.replayed
            if self.imitation.replays_per_traversal:
                out["replays skipped"] = self.imitation.skipped
        if self.counters["malformed"] or self.counters["foreign"]:
            out["dropped msgs"] = self.counters["malformed"] + self.counters["foreign"]
        return out


def make_transport(robot: Robot, rng: np.random.Generator, options: Mapping[str, Any]
                   ) -> Transport:
    """``factory(robot, rng, options)`` for the controller registry."""
    return Transport(robot, rng, options)
