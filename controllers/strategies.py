"""The two communication strategies: fixed behaviours running beside the movement behaviours.

Neither moves the robot, and learning never chooses them. Each gets the received messages of
its kind and returns payloads to broadcast (the controller sends them through ``comms:0``).

* :class:`ExpressedBehaviourEvaluation` — broadcast (own id, current state, active behaviour,
  decision number) every ``period_ticks`` and at every decision. A listener judges each of B's
  decisions once: only if it has tried every action in s_B itself, and Q(s_B, a_B) beats every
  other action there by at least φ, it sends B a feedback message carrying B's id. B, on
  feedback addressed to it, backs up its current trace with δ = φ (:meth:`QLambda.backup`).
* :class:`Imitation` — remembers the state–action sequence of its fastest traversal and
  broadcasts it at exponential intervals (mean 5 s); a listener replays a received sequence
  through its learner with the sender's reward (:meth:`QLambda.replay`), without moving —
  with a budget, only as many per own traversal as ``replays_per_traversal`` allows.
  A semi-Markov learner (``discount_time_s`` > 0) also sends how long each decision lasted,
  so the receiver discounts the replay as it discounts its own experience.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from pshal.controllers import messages
from pshal.controllers.learner import QLambda


class ExpressedBehaviourEvaluation:
    def __init__(self, robot_id: int, learner: QLambda, *, phi: float, period_ticks: int,
                 feedback_per_traversal: float = 0.0) -> None:
        """``feedback_per_traversal`` > 0: back up at most that many feedbacks per own
        traversal, the one under way included (0: all)."""
        self.robot_id = robot_id
        self.feedback_per_traversal = feedback_per_traversal
        self.traversals = 0
        self.feedback_skipped = 0
        self.learner = learner
        self.phi = phi
        self.period = period_ticks
        self._judged: dict[int, int] = {}     # sender → last decision number judged
        self._ticks = 0
        self.feedback_sent = 0
        self.feedback_received = 0

    def broadcast(self, state: int, action: int, decision: int, decided: bool
                  ) -> bytes | None:
        """This tick's behaviour message, if one is due (periodically and at decisions)."""
        self._ticks += 1
        if decided or self._ticks >= self.period:
            self._ticks = 0
            return messages.encode_behaviour(self.robot_id, state, action, decision)
        return None

    def hear(self, msg: messages.Behaviour) -> bytes | None:
        """Judge robot B's expressed behaviour; a feedback payload if it deserves one."""
        if msg.sender == self.robot_id or self._judged.get(msg.sender) == msg.decision:
            return None
        self._judged[msg.sender] = msg.decision
        if not self.learner.all_tried(msg.state):
            return None
        if self.learner.margin(msg.state, msg.action) < self.phi:
            return None
        self.feedback_sent += 1
        return messages.encode_feedback(self.robot_id, msg.sender)

    def feedback(self, msg: messages.Feedback, state: int, action: int) -> None:
        """A feedback message: back up our current trace with δ = φ if it is for us."""
        if msg.target != self.robot_id or msg.sender == self.robot_id:
            return
        budget = self.feedback_per_traversal
        if budget and self.feedback_received >= budget * (self.traversals + 1):
            self.feedback_skipped += 1
            return
        self.feedback_received += 1
        self.learner.backup(state, action, self.phi)


class Imitation:
    def __init__(self, robot_id: int, learner: QLambda, rng: np.random.Generator, *,
                 mean_interval_s: float, max_pairs: int,
                 discount: Callable[[float], float] | None = None,
                 replays_per_traversal: float = 0.0) -> None:
        """``discount(duration_s)``: the receiver's discount for a decision that lasted that
        long (semi-Markov learners); ``None``: per decision, durations are not sent.
        ``replays_per_traversal`` > 0: a received sequence is replayed only while the replays
        stay within that many per own traversal, the one under way included (0: all)."""
        self.robot_id = robot_id
        self.learner = learner
        self.rng = rng
        self.mean_interval = mean_interval_s
        self.max_pairs = max_pairs
        self.discount = discount
        self.best_durations: tuple[float, ...] | None = None
        self.best_ticks: int | None = None
        self.best_reward = 0.0
        self.best_pairs: tuple[tuple[int, int], ...] = ()
        self._next_s: float | None = None
        self.replays_per_traversal = replays_per_traversal
        self.traversals = 0
        self.sent = 0
        self.replayed = 0
        self.skipped = 0

    def traversal_done(self, pairs: Sequence[tuple[int, int]], ticks: int, reward: float,
                       durations_s: Sequence[float] | None = None) -> None:
        """Keep the fastest traversal's decisions (and how long each lasted, if given)."""
        self.traversals += 1
        if pairs and (self.best_ticks is None or ticks < self.best_ticks):
            self.best_ticks = ticks
            self.best_reward = reward
            self.best_pairs = tuple(pairs)
            self.best_durations = None if durations_s is None else tuple(durations_s)

    def broadcast(self, now: float) -> bytes | None:
        """The best sequence, when the exponential timer is due (and there is one)."""
        if self._next_s is None:
            self._next_s = now + float(self.rng.exponential(self.mean_interval))
        if now < self._next_s:
            return None
        self._next_s = now + float(self.rng.exponential(self.mean_interval))
        if self.best_ticks is None:
            return None
        self.sent += 1
        durations = self.best_durations if self.discount is not None else None
        return messages.encode_imitation(self.robot_id, self.best_reward, self.best_ticks,
                                         self.best_pairs, self.max_pairs, durations)

    def hear(self, msg: messages.Imitation) -> None:
        if msg.sender == self.robot_id:
            return
        budget = self.replays_per_traversal
        if budget and self.replayed >= budget * (self.traversals + 1):
            self.skipped += 1
            return
        gammas = None
        if self.discount is not None and msg.durations_s is not None:
            gammas = [self.discount(d) for d in msg.durations_s]
        self.learner.replay(msg.pairs, msg.reward, gammas)
        self.replayed += 1
