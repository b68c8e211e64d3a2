"""Naive Q(λ) with accumulating eligibility traces and Boltzmann softmax selection.

The learner of Dahl, Matarić & Sukhatme (IROS 2002), stated in ``PAPER.md``:

* one TD step for the pair ``(s, a)`` that led to ``s′`` with reward ``r``::

      δ = r + γ·max_b Q(s′, b) − Q(s, a)      (terminal: r + terminal_bootstrap − Q(s, a))
      e(s, a) ← e(s, a) + 1
      Q ← Q + α·δ·e                           (every pair)
      e ← γ·λ·e

  so the pair visited n decisions ago moves by α·(γλ)ⁿ·δ. Traces are *naive*: never cut on an
  exploratory action. :meth:`QLambda.reset_trace` starts a new trial (one traversal).
* :meth:`QLambda.backup` — the expressed-behaviour-evaluation backup: Q ← Q + α·φ·e′ with
  e′ = e + 1 at the current pair, without touching the trace (an independent estimate, so the
  learner's own next update is unchanged).
* :meth:`QLambda.replay` — imitation: run a received state–action sequence through the same
  updates on a separate, fresh trace (the receiver's own trial is not disturbed).
* :func:`softmax` — P(a|s) = exp(Q(s,a)/τ) / Σ_b exp(Q(s,b)/τ), max subtracted first.

States are ints 0–31, actions ints 0–2 (:data:`ACTIONS`). ``Q = 0`` at the start, so the first
choices are uniform: the paper's random baseline.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

#: The three abstract movement behaviours, by action index.
ACTIONS: tuple[str, ...] = ("stop", "wall_follow", "direct")
STOP, WALL_FOLLOW, DIRECT = 0, 1, 2
N_STATES = 32
N_ACTIONS = len(ACTIONS)

_max_reduce = np.maximum.reduce     # what ndarray.max calls, without its Python wrapper


def softmax(values: Sequence[float] | npt.NDArray[np.float64], tau: float) -> list[float]:
    """Boltzmann probabilities of ``values`` at temperature ``tau`` (> 0), computed stably.

    >>> [round(p, 4) for p in softmax([0.0, 0.0, math.log(2) * 0.1], 0.1)]
    [0.25, 0.25, 0.5]
    """
    if not tau > 0:
        raise ValueError(f"softmax temperature must be > 0; got {tau!r}")
    top = max(values)
    weights = [math.exp((float(v) - top) / tau) for v in values]
    total = sum(weights)
    return [w / total for w in weights]


def sample(probabilities: Sequence[float], rng: np.random.Generator) -> int:
    """Index drawn with the given probabilities (one uniform draw from ``rng``)."""
    u = float(rng.random())
    acc = 0.0
    for i, p in enumerate(probabilities):
        acc += p
        if u < acc:
            return i
    return len(probabilities) - 1


class QLambda:
    """A Q-table with its eligibility trace and a count of the actions tried per state."""

    def __init__(
        self,
        alpha: float = 0.1,
        gamma: float = 0.95,
        lam: float = 0.8,
        *,
        terminal_bootstrap: float = 0.0,
        n_states: int = N_STATES,
        n_actions: int = N_ACTIONS,
        initial_q: npt.ArrayLike | None = None,
    ) -> None:
        self.alpha = float(alpha)
        self.gamma = float(gamma)
        self.lam = float(lam)
        self.terminal_bootstrap = float(terminal_bootstrap)
        self.q = np.zeros((n_states, n_actions), dtype=np.float64)
        if initial_q is not None:
            q0 = np.asarray(initial_q, dtype=np.float64)
            if q0.shape != self.q.shape:
                raise ValueError(f"initial Q-table has shape {q0.shape}; expected "
                                 f"{self.q.shape}")
            self.q[:] = q0
        self.trace = np.zeros_like(self.q)
        #: Own decisions per (state, action): feedback needs "every action tried in s".
        self.tried = np.zeros(self.q.shape, dtype=np.int64)
        self.updates = 0

    # -- the TD step --------------------------------------------------------------------
    def update(self, s: int, a: int, r: float, s_next: int | None,
               gamma: float | None = None) -> float:
        """One naive Q(λ) step for ``(s, a)``; ``s_next=None`` marks a terminal (arrival).
        ``gamma`` overrides the discount for this step (a semi-Markov step that lasted
        longer: γ^duration); both the bootstrap and the trace decay use it. Returns δ."""
        return _td_step(self.q, self.trace, s, a, r, s_next, self.alpha,
                        self.gamma if gamma is None else gamma, self.lam,
                        self.terminal_bootstrap)

    def reset_trace(self) -> None:
        """A new trial: forget the eligibility of earlier pairs."""
        self.trace.fill(0.0)

    def backup(self, s: int, a: int, delta: float) -> None:
        """Q ← Q + α·δ·(e + 1 at (s, a)): a full backup over the current trace and the active
        pair with a given TD error (φ for behaviour feedback). The trace itself is unchanged."""
        self.q += (self.alpha * delta) * self.trace
        self.q[s, a] += self.alpha * delta

    def replay(self, pairs: Sequence[tuple[int, int]], reward: float,
               gammas: Sequence[float] | None = None) -> None:
        """Experience ``pairs`` (state, action), ending in an arrival worth ``reward``, as if
        they were one's own trial, on a fresh trace of its own. ``gammas`` (one per pair)
        override the discount of each step, as :meth:`update`'s ``gamma``."""
        if not pairs:
            return
        if gammas is not None and len(gammas) != len(pairs):
            raise ValueError(f"{len(gammas)} discounts for {len(pairs)} pairs")
        trace = np.zeros_like(self.q)
        last = len(pairs) - 1
        for i, (s, a) in enumerate(pairs):
            g = self.gamma if gammas is None else gammas[i]
            if i < last:
                _td_step(self.q, trace, s, a, 0.0, pairs[i + 1][0], self.alpha, g,
                         self.lam, self.terminal_bootstrap)
            else:
                _td_step(self.q, trace, s, a, reward, None, self.alpha, g,
                         self.lam, self.terminal_bootstrap)

    # -- policy -------------------------------------------------------------------------
    def probabilities(self, s: int, tau: float) -> list[float]:
        # Python floats: the same values as the float64 row, without numpy-scalar arithmetic.
        return softmax(self.q[s].tolist(), tau)

    def choose(self, s: int, tau: float, rng: np.random.Generator) -> int:
        """Draw an action for ``s`` by softmax and count it as tried."""
        a = sample(self.probabilities(s, tau), rng)
        self.tried[s, a] += 1
        return a

    def all_tried(self, s: int) -> bool:
        counts = self.tried[s].tolist()
        return not counts or min(counts) > 0      # every count > 0, without a generator

    def margin(self, s: int, a: int) -> float:
        """Q(s, a) minus the best other action's value in ``s``."""
        row = self.q[s].tolist()
        others = [row[b] for b in range(len(row)) if b != a]
        return row[a] - max(others)


def _td_step(q: npt.NDArray[np.float64], trace: npt.NDArray[np.float64], s: int, a: int,
             r: float, s_next: int | None, alpha: float, gamma: float, lam: float,
             terminal_bootstrap: float) -> float:
    bootstrap = terminal_bootstrap if s_next is None else gamma * _row_max(q, s_next)
    delta = r + bootstrap - q.item(s, a)
    trace[s, a] = trace.item(s, a) + 1.0
    q += (alpha * delta) * trace
    trace *= gamma * lam
    return delta


def _row_max(q: npt.NDArray[np.float64], s: int) -> float:
    """``float(q[s].max())``: a plain max over the row's floats, which is the same value
    unless the maximum is a zero (±0 ties may resolve differently) or a NaN is present
    (numpy propagates it; the sum is then NaN too) — then numpy's own maximum."""
    row = q[s].tolist()
    top = max(row)
    total = sum(row)
    if top == 0.0 or total != total:
        return float(_max_reduce(q[s]))
    return float(top)
