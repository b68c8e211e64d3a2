"""Expressed behaviour evaluation (the feedback rule) and imitation (a replay)."""

from __future__ import annotations

import numpy as np
import pytest

from pshal.controllers import messages as m
from pshal.controllers.learner import QLambda
from pshal.controllers.strategies import ExpressedBehaviourEvaluation, Imitation


def evaluator(q_row: list[float], tried: list[int]) -> ExpressedBehaviourEvaluation:
    ql = QLambda(0.5, 0.9, 0.5)
    ql.q[9] = q_row
    ql.tried[9] = tried
    return ExpressedBehaviourEvaluation(robot_id=0, learner=ql, phi=0.1, period_ticks=5)


def test_feedback_when_all_actions_tried_and_margin_met() -> None:
    ebe = evaluator([0.5, 0.3, 0.1], [1, 2, 1])
    reply = ebe.hear(m.Behaviour(sender=4, state=9, action=0, decision=1))
    assert reply is not None and m.decode(reply) == m.Feedback(0, 4)


def test_no_feedback_unless_every_action_was_tried() -> None:
    ebe = evaluator([0.5, 0.3, 0.1], [1, 0, 1])
    assert ebe.hear(m.Behaviour(4, 9, 0, 1)) is None


def test_no_feedback_when_the_margin_is_below_phi() -> None:
    ebe = evaluator([0.35, 0.3, 0.1], [1, 1, 1])      # margin 0.05 < φ = 0.1
    assert ebe.hear(m.Behaviour(4, 9, 0, 1)) is None


def test_no_feedback_for_an_action_that_is_not_the_best() -> None:
    ebe = evaluator([0.5, 0.3, 0.1], [1, 1, 1])
    assert ebe.hear(m.Behaviour(4, 9, 1, 1)) is None


def test_each_decision_of_a_robot_is_judged_once() -> None:
    ebe = evaluator([0.5, 0.3, 0.1], [1, 1, 1])
    assert ebe.hear(m.Behaviour(4, 9, 0, 7)) is not None
    assert ebe.hear(m.Behaviour(4, 9, 0, 7)) is None      # same decision, heard again
    assert ebe.hear(m.Behaviour(4, 9, 0, 8)) is not None  # its next decision


def test_feedback_for_us_backs_up_the_trace_with_phi() -> None:
    ebe = evaluator([0.0, 0.0, 0.0], [0, 0, 0])
    ql = ebe.learner
    ql.update(2, 1, 0.0, 3)          # δ = 0, e[2,1] = 0.45
    ebe.feedback(m.Feedback(sender=3, target=0), state=3, action=2)
    # Q += α·φ·(e + 1 at the active pair): 0.5·0.1·0.45 and 0.5·0.1·1
    assert ql.q[2, 1] == pytest.approx(0.0225)
    assert ql.q[3, 2] == pytest.approx(0.05)
    assert ebe.feedback_received == 1


def test_feedback_for_another_robot_is_ignored() -> None:
    ebe = evaluator([0.0, 0.0, 0.0], [0, 0, 0])
    ebe.feedback(m.Feedback(sender=3, target=2), state=3, action=2)
    assert not ebe.learner.q.any()


def test_behaviour_is_broadcast_periodically_and_at_decisions() -> None:
    ebe = evaluator([0.0, 0.0, 0.0], [0, 0, 0])
    sent = [ebe.broadcast(5, 1, 1, decided=(t == 2)) for t in range(12)]
    assert [i for i, s in enumerate(sent) if s is not None] == [2, 7]
    assert m.decode(sent[2]) == m.Behaviour(0, 5, 1, 1)  # type: ignore[arg-type]


def test_imitation_keeps_the_fastest_traversal() -> None:
    im = Imitation(1, QLambda(), np.random.default_rng(0), mean_interval_s=5.0, max_pairs=500)
    im.traversal_done([(1, 2)], 400, 1.625)
    im.traversal_done([(3, 1), (4, 2)], 300, 1.8333)
    im.traversal_done([(5, 0)], 900, 1.28)
    assert im.best_pairs == ((3, 1), (4, 2)) and im.best_ticks == 300


def test_imitation_broadcasts_at_exponential_intervals_averaging_the_mean() -> None:
    im = Imitation(1, QLambda(), np.random.default_rng(2), mean_interval_s=5.0, max_pairs=500)
    im.traversal_done([(1, 2)], 400, 1.625)
    times = [t * 0.1 for t in range(100_000)]
    sent = [t for t in times if im.broadcast(t) is not None]
    assert np.mean(np.diff(sent)) == pytest.approx(5.0, rel=0.1)


def test_imitation_message_replays_through_the_receivers_learner() -> None:
    ql = QLambda(0.5, 0.9, 0.5)
    im = Imitation(0, ql, np.random.default_rng(0), mean_interval_s=5.0, max_pairs=500)
    msg = m.decode(m.encode_imitation(3, 2.0, 250, [(0, 2), (1, 1)]))
    assert isinstance(msg, m.Imitation)
    im.hear(msg)
    assert ql.q[1, 1] == pytest.approx(1.0)      # α·r = 0.5·2
    assert ql.q[0, 2] == pytest.approx(0.45)     # α·γλ·r
    assert im.replayed == 1
