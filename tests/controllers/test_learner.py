"""Naive Q(λ) with accumulating traces and Boltzmann softmax, against hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pshal.controllers.learner import QLambda, sample, softmax

# α = 0.5, γ = 0.9, λ = 0.5 → γλ = 0.45: easy to follow by hand.
ALPHA, GAMMA, LAM = 0.5, 0.9, 0.5


def learner() -> QLambda:
    q = np.zeros((32, 3))
    q[1, 0] = 1.0      # makes the first bootstrap non-zero
    q[1, 1] = 0.2
    return QLambda(ALPHA, GAMMA, LAM, initial_q=q)


def test_three_step_episode_matches_hand_computation() -> None:
    ql = learner()
    # step 1: (s0, a2) → s1, r 0: δ = 0.9·max(1.0, 0.2, 0) − 0 = 0.9; Q[0,2] = 0.5·0.9 = 0.45
    assert ql.update(0, 2, 0.0, 1) == pytest.approx(0.9)
    assert ql.q[0, 2] == pytest.approx(0.45)
    # step 2: (s1, a1) → s2, r 0: δ = 0.9·0 − 0.2 = −0.2
    #   Q[1,1] = 0.2 + 0.5·(−0.2)·1 = 0.1; Q[0,2] = 0.45 + 0.5·(−0.2)·0.45 = 0.405
    assert ql.update(1, 1, 0.0, 2) == pytest.approx(-0.2)
    assert ql.q[1, 1] == pytest.approx(0.1)
    assert ql.q[0, 2] == pytest.approx(0.405)
    # step 3: arrival, (s2, a0), r 1.5, terminal bootstrap 0: δ = 1.5
    #   Q[2,0] = 0.75; Q[1,1] = 0.1 + 0.75·0.45 = 0.4375; Q[0,2] = 0.405 + 0.75·0.2025
    assert ql.update(2, 0, 1.5, None) == pytest.approx(1.5)
    assert ql.q[2, 0] == pytest.approx(0.75)
    assert ql.q[1, 1] == pytest.approx(0.4375)
    assert ql.q[0, 2] == pytest.approx(0.556875)
    assert ql.q[1, 0] == pytest.approx(1.0)   # never visited: untouched


def test_trace_decays_by_gamma_lambda_after_each_step() -> None:
    ql = learner()
    ql.update(0, 2, 0.0, 1)
    ql.update(1, 1, 0.0, 2)
    assert ql.trace[0, 2] == pytest.approx(0.45 ** 2)
    assert ql.trace[1, 1] == pytest.approx(0.45)


def test_traces_accumulate_on_a_revisited_pair() -> None:
    ql = QLambda(ALPHA, GAMMA, LAM)
    ql.update(3, 1, 0.0, 4)
    ql.update(3, 1, 0.0, 4)
    # accumulating: (1·0.45 + 1)·0.45, where a replacing trace would give 1·0.45
    assert ql.trace[3, 1] == pytest.approx((0.45 + 1.0) * 0.45)


def test_reset_trace_starts_a_new_trial() -> None:
    ql = learner()
    ql.update(0, 2, 0.0, 1)
    ql.reset_trace()
    ql.update(2, 0, 1.0, None)
    assert ql.q[0, 2] == pytest.approx(0.45)       # earlier pair not credited
    assert ql.q[2, 0] == pytest.approx(0.5)


def test_terminal_bootstrap_is_configurable() -> None:
    ql = QLambda(ALPHA, GAMMA, LAM, terminal_bootstrap=0.4)
    assert ql.update(0, 0, 1.0, None) == pytest.approx(1.4)


def test_backup_adds_alpha_phi_over_trace_and_active_pair_without_touching_trace() -> None:
    ql = learner()
    ql.update(0, 2, 0.0, 1)             # Q[0,2] = 0.45, e[0,2] = 0.45
    trace_before = ql.trace.copy()
    ql.backup(1, 1, 0.1)
    assert ql.q[0, 2] == pytest.approx(0.45 + 0.5 * 0.1 * 0.45)
    assert ql.q[1, 1] == pytest.approx(0.2 + 0.5 * 0.1 * 1.0)
    np.testing.assert_array_equal(ql.trace, trace_before)


def test_replay_runs_the_sequence_on_its_own_trace() -> None:
    ql = QLambda(ALPHA, GAMMA, LAM)
    ql.update(5, 0, 0.0, 6)             # own trial in progress: e[5,0] = 0.45
    own_trace = ql.trace.copy()
    ql.replay([(0, 2), (1, 1)], 2.0)
    # (0,2)→1: δ = 0; (1,1) terminal: δ = 2 → Q[1,1] = 1.0, Q[0,2] = 0.5·2·0.45 = 0.45
    assert ql.q[1, 1] == pytest.approx(1.0)
    assert ql.q[0, 2] == pytest.approx(0.45)
    assert ql.q[5, 0] == pytest.approx(0.0)        # own trace not credited by the replay
    np.testing.assert_array_equal(ql.trace, own_trace)


def test_initial_q_of_wrong_shape_is_refused() -> None:
    with pytest.raises(ValueError, match="shape"):
        QLambda(initial_q=np.zeros((31, 3)))


def test_softmax_matches_hand_computation() -> None:
    e = math.e
    total = 1 + e + e * e
    assert softmax([0.0, 0.1, 0.2], 0.1) == pytest.approx([1 / total, e / total, e * e / total])


def test_softmax_of_equal_values_is_uniform() -> None:
    assert softmax([0.0, 0.0, 0.0], 0.1) == pytest.approx([1 / 3] * 3)


def test_softmax_is_stable_for_large_values() -> None:
    p = softmax([1000.0, 1000.0, 0.0], 0.1)
    assert p == pytest.approx([0.5, 0.5, 0.0])
    assert all(math.isfinite(x) for x in p)


def test_softmax_rejects_zero_temperature() -> None:
    with pytest.raises(ValueError, match="temperature"):
        softmax([0.0, 1.0], 0.0)


def test_sampling_follows_the_probabilities() -> None:
    rng = np.random.default_rng(3)
    draws = [sample([0.2, 0.3, 0.5], rng) for _ in range(20000)]
    freq = np.bincount(draws, minlength=3) / len(draws)
    np.testing.assert_allclose(freq, [0.2, 0.3, 0.5], atol=0.015)


def test_choose_counts_the_action_as_tried() -> None:
    ql = QLambda()
    a = ql.choose(7, 0.1, np.random.default_rng(0))
    assert ql.tried[7, a] == 1
    assert not ql.all_tried(7)


def test_margin_is_value_minus_best_other() -> None:
    ql = QLambda()
    ql.q[4] = [0.5, 0.3, 0.1]
    assert ql.margin(4, 0) == pytest.approx(0.2)
    assert ql.margin(4, 2) == pytest.approx(-0.4)


def test_a_step_may_override_the_discount_for_bootstrap_and_trace() -> None:
    ql = learner()
    # γ' = 0.5: δ = 0.5·1.0 − 0 = 0.5; Q[0,2] = 0.25; e[0,2] = 1·0.5·λ = 0.25
    assert ql.update(0, 2, 0.0, 1, gamma=0.5) == pytest.approx(0.5)
    assert ql.q[0, 2] == pytest.approx(0.25)
    assert ql.trace[0, 2] == pytest.approx(0.25)


def test_replay_may_discount_each_step_by_its_own_gamma() -> None:
    ql = QLambda(ALPHA, GAMMA, LAM)
    ql.q[1, 0] = 1.0
    # step 1 (0,2)→1 with γ' = 0.5: δ = 0.5·1.0 = 0.5, Q[0,2] = 0.25, e[0,2] = 0.5·0.5 = 0.25
    # step 2 (1,0) terminal r = 2 with γ' = 0.9: δ = 2 − 1 = 1; Q[1,0] = 1.5; Q[0,2] += 0.125
    ql.replay([(0, 2), (1, 0)], 2.0, gammas=[0.5, 0.9])
    assert ql.q[1, 0] == pytest.approx(1.5)
    assert ql.q[0, 2] == pytest.approx(0.375)


def test_the_bootstrap_row_maximum_is_numpys_even_for_signed_zeros_and_nan() -> None:
    from pshal.controllers.learner import _row_max

    rows = [[0.5, -1.0, 0.25], [-0.0, 0.0, -1.0], [0.0, -0.0, -2.0], [-0.0, -0.0, -0.5],
            [1.0, math.nan, 2.0], [-math.inf, -3.0, -math.inf], [7.0, 7.0, 1.0]]
    q = np.array(rows)
    for s in range(len(rows)):
        expected = float(q[s].max())
        got = _row_max(q, s)
        assert (got == expected or (math.isnan(got) and math.isnan(expected)))
        assert math.copysign(1.0, got) == math.copysign(1.0, expected)


def _dense_replay(q: np.ndarray, pairs: list[tuple[int, int]], reward: float,
                  gammas: list[float] | None, alpha: float = 0.1, gamma: float = 0.95,
                  lam: float = 0.8) -> None:
    """Replay as the module docstring states it, on whole numpy tables (the definition)."""
    trace = np.zeros_like(q)
    for i, (s, a) in enumerate(pairs):
        g = gamma if gammas is None else gammas[i]
        bootstrap = 0.0 if i == len(pairs) - 1 else g * float(q[pairs[i + 1][0]].max())
        r = reward if i == len(pairs) - 1 else 0.0
        delta = r + bootstrap - float(q[s, a])
        trace[s, a] += 1.0
        q += (alpha * delta) * trace
        trace *= g * lam


@pytest.mark.parametrize("case", ["few pairs", "many pairs", "negative zero", "huge", "nan",
                                  "discounts"])
def test_replay_is_the_dense_definition_byte_for_byte(case: str) -> None:
    rng = np.random.default_rng(9)
    for _ in range(20):
        n = int(rng.integers(1, 400))
        states = 4 if case == "few pairs" else 32
        pairs = [(int(s), int(a)) for s, a in zip(rng.integers(0, states, n),
                                                   rng.integers(0, 3, n), strict=True)]
        q0 = rng.normal(0.0, 1.0, (32, 3))
        q0[rng.integers(0, 32, 5), rng.integers(0, 3, 5)] = 0.0
        if case == "negative zero":
            q0[pairs[0][0], :] = -0.0
        if case == "huge":
            q0[rng.integers(0, 32, 3), 0] = 1e308
        if case == "nan":
            q0[rng.integers(0, 32), 1] = np.nan
        gammas = rng.uniform(0.5, 1.0, n).tolist() if case == "discounts" else None
        ql = QLambda()
        ql.q[:] = q0
        expected = q0.copy()
        with np.errstate(all="ignore"):
            ql.replay(pairs, 1.7, gammas)
            _dense_replay(expected, pairs, 1.7, gammas)
        assert ql.q.tobytes() == expected.tobytes()
