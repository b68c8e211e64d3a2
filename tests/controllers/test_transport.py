"""The transport controller on hand-made fake devices: arrival, reward, decisions, messages."""

from __future__ import annotations

import numpy as np
import pytest
from controller_fakes import BEACONS, blob, fake_robot

from pshal.controllers import messages as m
from pshal.controllers.learner import DIRECT, QLambda
from pshal.controllers.params import TransportParams
from pshal.controllers.transport import Transport, make_transport, traversal_reward
from pshal.hal.errors import ConfigError
from pshal.hal.geometry import Pose2d


def controller(**options: object) -> tuple[Transport, dict]:
    robot, dev = fake_robot(0)
    dev["position2d:0"].pose = Pose2d(-2.0, 0.0, 0.0)
    c = make_transport(robot, np.random.default_rng(1), {"beacons": BEACONS, **options})
    return c, dev


def test_reward_is_one_plus_250_over_t() -> None:
    assert traversal_reward(250) == pytest.approx(2.0)
    assert traversal_reward(1000) == pytest.approx(1.25)
    assert traversal_reward(500, 100.0) == pytest.approx(1.2)
    with pytest.raises(ValueError):
        traversal_reward(0)


def test_first_target_is_the_farther_beacon() -> None:
    c, _ = controller()
    c.step(0.0)
    assert c._ends[c.target].name == "sink"


def test_arrival_by_fiducial_range_records_time_and_reward_and_flips_target() -> None:
    c, dev = controller(policy="direct")
    for k in range(9):
        c.step(k * 0.1)
    dev["fiducial:0"].see(2, 0.7)             # the sink, within 0.75 m
    c.step(0.9)
    (arrival,) = c.drain_arrivals()
    assert arrival.ticks == 10 and arrival.target == "sink" and arrival.index == 1
    assert arrival.reward == pytest.approx(1 + 250 / 10)
    assert c._ends[c.target].name == "source"


def test_arrival_by_estimate_when_the_target_is_not_seen() -> None:
    c, dev = controller(policy="direct")
    c.step(0.0)
    dev["position2d:0"].pose = Pose2d(2.5, 0.3, 0.0)   # 0.58 m from the sink
    c.step(0.1)
    assert len(c.drain_arrivals()) == 1


def test_seen_target_beyond_the_radius_is_not_an_arrival() -> None:
    c, dev = controller(policy="direct")
    dev["fiducial:0"].see(2, 0.8)
    c.step(0.0)
    c.step(0.1)
    assert c.drain_arrivals() == []


def test_arrival_is_a_terminal_update_and_resets_the_trace() -> None:
    c, dev = controller(alpha=0.5)
    c.step(0.0)
    s, a = c.state, c.action
    dev["fiducial:0"].see(2, 0.5)
    c.step(0.1)
    # terminal δ = r − 0 with r = 1 + 250/2, e(s, a) = 1 → Q = α·r
    assert c.learner.q[s, a] == pytest.approx(0.5 * (1 + 250 / 2))
    assert not c.learner.trace.any()


def test_a_new_decision_when_the_state_changes() -> None:
    c, dev = controller()
    c.step(0.0)
    before = c.decisions
    c.step(0.1)
    assert c.decisions == before                   # nothing changed
    dev["blobfinder:0"].blobs = (blob(0xFFFF00, 30, 40, 20, 1.0),)
    c.step(0.2)
    assert c.decisions == before + 1 and c.state & 16


def test_direct_policy_drives_toward_the_target() -> None:
    c, dev = controller(policy="direct", speed=0.25)
    c.step(0.0)
    vx, va = dev["position2d:0"].commands[-1]
    assert c.action == DIRECT
    assert vx == pytest.approx(0.25) and va == pytest.approx(0.0)


def test_stop_policy_holds_still() -> None:
    c, dev = controller(policy="stop")
    c.step(0.0)
    assert dev["position2d:0"].commands[-1] == (0.0, 0.0)


def test_bad_and_foreign_messages_are_dropped_and_counted() -> None:
    c, dev = controller(condition="ebe")
    comms = dev["comms:0"]
    comms.deliver(3, b"\xd5\x01")                      # our magic, truncated
    comms.deliver(3, b"not ours at all")
    comms.deliver(3, m.encode_behaviour(3, 40 % 32, 1, 1)[:-2])
    c.step(0.0)
    assert c.counters == {"malformed": 2, "foreign": 1}


def test_ebe_controller_broadcasts_its_state_and_behaviour() -> None:
    c, dev = controller(condition="ebe")
    c.step(0.0)
    msg = m.decode(dev["comms:0"].sent[-1])
    assert msg == m.Behaviour(0, c.state, c.action, c.decisions)


def test_ebe_feedback_addressed_to_us_changes_q() -> None:
    c, dev = controller(condition="ebe")
    c.step(0.0)
    dev["comms:0"].deliver(3, m.encode_feedback(3, 0))
    c.step(0.1)
    assert c.learner.q[c.state, c.action] == pytest.approx(0.1 * 0.1)


def test_imitation_controller_replays_received_sequences() -> None:
    c, dev = controller(condition="imitation", alpha=0.5)
    dev["comms:0"].deliver(2, m.encode_imitation(2, 2.0, 250, [(6, 1)]))
    c.step(0.0)
    assert c.learner.q[6, 1] == pytest.approx(1.0)


def test_initial_q_is_loaded_from_options() -> None:
    q = QLambda().q.copy()
    q[3, 2] = 0.7
    c, _ = controller(initial_q=q.tolist())
    assert c.learner.q[3, 2] == pytest.approx(0.7)


def test_unknown_option_is_a_config_error_with_a_suggestion() -> None:
    with pytest.raises(ConfigError, match="alpha"):
        controller(alpah=0.2)


def test_options_out_of_range_name_the_option() -> None:
    with pytest.raises(ConfigError, match="gamma"):
        TransportParams.from_options({"gamma": 1.5})
    with pytest.raises(ConfigError, match="condition"):
        TransportParams.from_options({"condition": "telepathy"})


def test_without_beacons_the_controller_refuses_to_start() -> None:
    robot, _ = fake_robot(0)
    with pytest.raises(ConfigError, match="beacons"):
        make_transport(robot, np.random.default_rng(0), {})


def test_a_state_change_must_hold_state_min_ticks_to_trigger_a_decision() -> None:
    c, dev = controller(state_min_ticks=3)
    c.step(0.0)
    before = c.decisions
    dev["blobfinder:0"].blobs = (blob(0xFFFF00, 30, 40, 20, 1.0),)
    c.step(0.1)
    c.step(0.2)
    assert c.decisions == before                   # held 2 ticks: not yet
    c.step(0.3)
    assert c.decisions == before + 1 and c.state & 16


def test_semi_markov_discount_grows_with_the_time_a_decision_lasted() -> None:
    c, _ = controller(discount_time_s=1.0, gamma=0.5, dt_s=0.1)
    c.step(0.0)                                 # decides
    for k in range(1, 21):
        c.step(k * 0.1)                         # 20 ticks of 0.1 s since: 2 s
    assert c._step_gamma() == pytest.approx(0.5 ** 2.0)
    plain, _ = controller()
    assert plain._step_gamma() is None


def test_semi_markov_imitation_records_how_long_each_decision_lasted() -> None:
    c, dev = controller(condition="imitation", discount_time_s=2.0, policy="learn")
    c.step(0.0)                                   # first decision
    dev["blobfinder:0"].blobs = (blob(0xFFFF00, 30, 40, 20, 1.0),)
    for k in range(1, 6):
        c.step(k * 0.1)                           # state change at tick 2: a decision
    dev["fiducial:0"].see(2, 0.5)
    c.step(0.6)                                   # arrival
    assert c.imitation is not None and c.imitation.best_durations is not None
    assert len(c.imitation.best_durations) == len(c.imitation.best_pairs) == 2
    assert sum(c.imitation.best_durations) == pytest.approx(0.5)
