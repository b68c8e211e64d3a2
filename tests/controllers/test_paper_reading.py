"""The open points of the paper as configuration values, and the named readings of them."""

from __future__ import annotations

import numpy as np
import pytest
from controller_fakes import BEACONS, fake_robot

from pshal.controllers import messages as m
from pshal.controllers import state
from pshal.controllers.learner import QLambda
from pshal.controllers.params import CONFIGURATIONS, TransportParams
from pshal.controllers.strategies import Imitation
from pshal.controllers.transport import Transport, make_transport
from pshal.hal.errors import ConfigError
from pshal.hal.geometry import Pose2d
from pshal.tools import cmd_experiment


def controller(**options: object) -> tuple[Transport, dict]:
    robot, dev = fake_robot(0)
    dev["position2d:0"].pose = Pose2d(-2.0, 0.0, 0.0)
    c = make_transport(robot, np.random.default_rng(1), {"beacons": BEACONS, **options})
    return c, dev


def test_state_change_is_todays_defaults_value_for_value() -> None:
    assert TransportParams.from_options({"configuration": "state-change"}) == \
        TransportParams.from_options({})


def test_a_named_configuration_sets_its_values_and_explicit_options_win() -> None:
    p = TransportParams.from_options({"configuration": "paper"})
    for key, value in CONFIGURATIONS["paper"].items():
        assert getattr(p, key) == value, key
    q = TransportParams.from_options({"configuration": "paper", "discount_time_s": 0.0})
    assert q.discount_time_s == 0.0 and q.tau_schedule == p.tau_schedule


def test_an_unknown_configuration_is_named() -> None:
    with pytest.raises(ConfigError, match="configuration.*paper"):
        TransportParams.from_options({"configuration": "papr"})


def test_the_command_lists_exactly_the_named_configurations() -> None:
    assert sorted(cmd_experiment.CONFIGURATION_NAMES) == sorted(CONFIGURATIONS)
    assert cmd_experiment.DEFAULT_CONFIGURATION in CONFIGURATIONS


@pytest.mark.parametrize("schedule, args", [("traversal", (50, 1e9)), ("time", (10**6, 50.0))])
def test_tau_anneals_geometrically_to_its_end_value(schedule: str,
                                                   args: tuple[int, float]) -> None:
    p = TransportParams(tau=0.4, tau_schedule=schedule, tau_end=0.01, tau_anneal=100.0)
    assert p.tau_at(0, 0.0) == pytest.approx(0.4)
    assert p.tau_at(*args) == pytest.approx((0.4 * 0.01) ** 0.5)   # halfway: geometric mean
    assert p.tau_at(10**6, 1e9) == pytest.approx(0.01)             # held at the end value


def test_a_constant_tau_ignores_the_schedule_values() -> None:
    p = TransportParams(tau=0.1, tau_end=0.05)
    assert p.tau_at(10**6, 1e9) == 0.1


def test_the_controller_decides_with_the_annealed_temperature() -> None:
    c, dev = controller(tau=0.5, tau_schedule="traversal", tau_end=0.05, tau_anneal=2.0)
    c.step(0.0)
    assert c.tau(0.0) == pytest.approx(0.5)
    dev["fiducial:0"].see(2, 0.5)                 # arrive at the sink
    c.step(0.1)
    assert c.traversals == 1 and c.tau(0.1) == pytest.approx((0.5 * 0.05) ** 0.5)


def test_tau_end_above_tau_is_refused_when_annealing() -> None:
    with pytest.raises(ConfigError, match="tau_end"):
        TransportParams.from_options({"tau_schedule": "traversal", "tau": 0.1, "tau_end": 0.2})


@pytest.mark.parametrize("target_bit, expected", [("current", 0), ("either", state.TARGET)])
def test_the_target_bit_reads_the_current_target_or_either_beacon(target_bit: str,
                                                                   expected: int) -> None:
    c, dev = controller(target_bit=target_bit, policy="direct")
    c.step(0.0)                                   # first target: the sink (id 2)
    dev["fiducial:0"].see(1, 2.0)                 # the source, 2 m away
    c.step(0.1)
    assert c.state & state.TARGET == expected
    dev["fiducial:0"].see(2, 3.0)                 # the target itself: the bit either way
    c.step(0.2)
    assert c.state & state.TARGET


def test_random_duty_sets_the_share_of_time_the_bit_is_on() -> None:
    p = TransportParams(random_duty=0.2)
    bit = state.RandomBit(np.random.default_rng(4), (1.0, 30.0), (1.0, 30.0),
                          off_mean_s=p.random_off_mean_s())
    on = sum(bit.update(0.5 * k) for k in range(400_000))   # 200 000 s
    assert on / 400_000 == pytest.approx(0.2, abs=0.02)


def test_paper_seconds_as_ticks_shorten_the_random_bits_periods() -> None:
    c, _ = controller(paper_second_s=0.1)
    periods, last, was = [], 0.0, False
    for k in range(20_000):
        now = 0.01 * k
        v = c.random_bit.update(now)
        if v != was:
            periods.append(now - last)
            last, was = now, v
    assert min(periods[1:]) >= 0.09 and max(periods) <= 3.02   # U(0.1, 3) s, sampled 10 ms
    assert c.imitation is None and c.p.paper_second_s == 0.1


def imitation_message() -> m.Imitation:
    msg = m.decode(m.encode_imitation(3, 2.0, 250, [(0, 2), (1, 1)]))
    assert isinstance(msg, m.Imitation)
    return msg


def test_the_replay_budget_allows_this_many_replays_per_own_traversal() -> None:
    im = Imitation(0, QLambda(), np.random.default_rng(0), mean_interval_s=5.0,
                   max_pairs=500, replays_per_traversal=1.0)
    msg = imitation_message()
    for _ in range(3):
        im.hear(msg)
    assert (im.replayed, im.skipped) == (1, 2)    # the traversal under way: one
    im.traversal_done([(0, 2)], 300, 1.8)
    for _ in range(3):
        im.hear(msg)
    assert (im.replayed, im.skipped) == (2, 4)


def test_without_a_budget_every_sequence_heard_is_replayed() -> None:
    im = Imitation(0, QLambda(), np.random.default_rng(0), mean_interval_s=5.0, max_pairs=500)
    for _ in range(5):
        im.hear(imitation_message())
    assert (im.replayed, im.skipped) == (5, 0)


@pytest.mark.parametrize("key, value", [("tau_schedule", "linear"), ("target_bit", "both"),
                                        ("random_duty", 1.0), ("paper_second_s", 0.0),
                                        ("imitation_replays_per_traversal", -1.0),
                                        ("tau_anneal", 0.0)])
def test_bad_values_of_the_open_points_name_the_option(key: str, value: object) -> None:
    with pytest.raises(ConfigError, match=key):
        TransportParams.from_options({key: value})


def test_the_feedback_budget_allows_this_many_backups_per_own_traversal() -> None:
    from pshal.controllers.strategies import ExpressedBehaviourEvaluation

    ql = QLambda()
    ebe = ExpressedBehaviourEvaluation(0, ql, phi=0.1, period_ticks=5,
                                       feedback_per_traversal=2.0)
    msg = m.decode(m.encode_feedback(4, 0))
    assert isinstance(msg, m.Feedback)
    for _ in range(5):
        ebe.feedback(msg, 3, 0)
    assert (ebe.feedback_received, ebe.feedback_skipped) == (2, 3)
    assert ql.q[3, 0] == pytest.approx(2 * 0.1 * 0.1)      # two backups of α·φ
    ebe.traversals = 1
    ebe.feedback(msg, 3, 0)
    assert ebe.feedback_received == 3


def test_the_controller_counts_its_traversals_for_the_feedback_budget() -> None:
    c, dev = controller(condition="ebe", ebe_feedback_per_traversal=1.0)
    c.step(0.0)
    dev["fiducial:0"].see(2, 0.5)
    c.step(0.1)
    assert c.ebe is not None and c.ebe.traversals == 1
    assert "feedback skipped" in c.summary()
