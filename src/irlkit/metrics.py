"""Measures of a recovered reward: finite-MDP metrics and correlations with the true reward.

A recovered reward can look nothing like the true one and still be right (IRL cannot recover
potential shaping, scale, or choices the expert never faced), so the behavioural metrics (policy
agreement, expected value difference) are the test; correlations are reported beside them.
Undefined quantities (the correlation of a constant landscape) are ``None``, never NaN.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from irlkit._arrays import FloatArray
from irlkit.mdp import FiniteMDP, check_policy, check_reward, evaluate_policy, value_iteration

__all__ = [
    "TIE_RTOL",
    "FloatArray",
    "TransitionReward",
    "absorbing_mask",
    "epic_canonical",
    "epic_distance",
    "expected_value_difference",
    "maximisers",
    "optimal_policy_for",
    "pearson",
    "policy_agreement",
    "spearman",
    "state_reward_as_transition",
]


#: Q values within this relative distance of the maximum count as tied maximisers.
TIE_RTOL = 1e-9


def absorbing_mask(mdp: FiniteMDP) -> NDArray[np.bool_]:
    """``(S,)`` True for states every action keeps in place with probability 1."""
    idx = np.arange(mdp.n_states)
    return np.all(np.abs(mdp.P[:, idx, idx] - 1.0) <= 1e-12, axis=0)


def maximisers(Q: FloatArray, rtol: float = TIE_RTOL) -> NDArray[np.bool_]:
    """``(S, A)`` True where an action's Q is within ``rtol`` (relative) of its state's best."""
    Q = np.asarray(Q, dtype=np.float64)
    best = Q.max(axis=1, keepdims=True)
    scale = np.maximum(1.0, np.abs(Q).max())
    return np.asarray(Q >= best - rtol * scale)


def policy_agreement(mdp: FiniteMDP, reward: FloatArray, expert_policy: NDArray[np.int64]) -> float:
    """Fraction of non-absorbing states where acting greedily on ``reward`` agrees with the expert.

    A state agrees when the expert's action is among the maximisers of the optimal Q under
    ``reward`` (ties count as agreement only in that case).
    """
    pi = check_policy(expert_policy, mdp)
    R = check_reward(reward, mdp.n_states)
    Q = value_iteration(mdp, R).Q
    agree = maximisers(Q)[np.arange(mdp.n_states), pi]
    keep = ~absorbing_mask(mdp)
    if not keep.any():
        raise ValueError("every state is absorbing; policy agreement is undefined")
    return float(np.mean(agree[keep]))


def optimal_policy_for(
    mdp: FiniteMDP,
    reward: FloatArray,
    expert_policy: NDArray[np.int64],
    *,
    ties: Literal["expert", "worst", "first"] = "expert",
    true_reward: FloatArray | None = None,
) -> NDArray[np.int64]:
    """A policy optimal for ``reward``, with ties among its maximisers broken as asked.

    ``ties="expert"`` takes the expert's action wherever it is a maximiser (so the result is the
    expert itself whenever the expert is optimal for ``reward``); ``"first"`` takes the lowest
    action index; ``"worst"`` takes, among the maximisers, the actions whose policy is worst under
    the true reward (value iteration that minimises over the tied actions).
    """
    pi = check_policy(expert_policy, mdp)
    Q = value_iteration(mdp, check_reward(reward, mdp.n_states)).Q
    best = maximisers(Q)
    first = np.argmax(best, axis=1).astype(np.int64)
    if ties == "first":
        return first
    if ties == "expert":
        return np.where(best[np.arange(mdp.n_states), pi], pi, first).astype(np.int64)
    if ties != "worst":
        raise ValueError(f"ties must be 'expert', 'worst' or 'first'; got {ties!r}")
    R_true = _true_reward(mdp, true_reward)
    # Worst policy among the optimal ones: maximise -R_true over the tied actions only.
    V = np.zeros(mdp.n_states)
    for _ in range(100_000):
        Qw = -R_true[:, None] + mdp.gamma * np.einsum("ast,t->sa", mdp.P, V)
        Qw = np.where(best, Qw, -np.inf)
        V_new = Qw.max(axis=1)
        done = np.max(np.abs(V_new - V)) <= 1e-13 * max(1.0, float(np.abs(V_new).max()))
        V = V_new
        if done:
            break
    return np.argmax(np.where(best, Qw, -np.inf), axis=1).astype(np.int64)


def expected_value_difference(
    mdp: FiniteMDP,
    reward: FloatArray,
    expert_policy: NDArray[np.int64],
    true_reward: FloatArray | None = None,
    *,
    ties: Literal["expert", "worst", "first"] = "expert",
) -> float:
    """The expert's true value minus the true value of a policy optimal for ``reward``.

    Both values are averaged over ``mdp.initial``. Where ``reward`` leaves several actions optimal,
    ``ties`` says which one the learner takes (see :func:`optimal_policy_for`): by default the
    expert's, so the EVD is 0 exactly when the expert is optimal for ``reward``; ``"worst"`` gives
    the loss of the least favourable optimal policy, which exposes rewards that make the expert
    only weakly optimal. ``true_reward`` defaults to the MDP's own reward.
    """
    pi = check_policy(expert_policy, mdp)
    R_true = _true_reward(mdp, true_reward)
    learned = optimal_policy_for(mdp, reward, pi, ties=ties, true_reward=R_true)
    init = mdp.initial
    assert init is not None
    v_expert = evaluate_policy(mdp, pi, R_true)
    v_learned = evaluate_policy(mdp, learned, R_true)
    return float(init @ (v_expert - v_learned))


def _true_reward(mdp: FiniteMDP, true_reward: FloatArray | None) -> FloatArray:
    if true_reward is not None:
        return check_reward(true_reward, mdp.n_states)
    if mdp.reward is None:
        raise ValueError("the MDP has no true reward; pass true_reward")
    return mdp.reward


def pearson(a: FloatArray, b: FloatArray) -> float | None:
    """Pearson correlation of two equal-length arrays; ``None`` when either is constant."""
    x = np.asarray(a, dtype=np.float64).ravel()
    y = np.asarray(b, dtype=np.float64).ravel()
    if x.shape != y.shape:
        raise ValueError(f"pearson needs equal shapes; got {x.shape} and {y.shape}")
    if x.size < 2:
        raise ValueError("pearson needs at least two values")
    xc = x - x.mean()
    yc = y - y.mean()
    nx = float(np.sqrt(xc @ xc))
    ny = float(np.sqrt(yc @ yc))
    if nx <= 1e-12 * max(1.0, float(np.abs(x).max())) or ny <= 1e-12 * max(
        1.0, float(np.abs(y).max())
    ):
        return None
    return float(np.clip((xc @ yc) / (nx * ny), -1.0, 1.0))


def _ranks(x: FloatArray) -> FloatArray:
    """Average ranks (ties share the mean of their positions), 0-based."""
    order = np.argsort(x, kind="stable")
    sorted_x = x[order]
    ranks = np.empty(x.size)
    ranks[order] = np.arange(x.size, dtype=np.float64)
    # average over tie groups
    _, first, counts = np.unique(sorted_x, return_index=True, return_counts=True)
    group_mean = first + (counts - 1) / 2.0
    ranks[order] = np.repeat(group_mean, counts)
    return ranks


def spearman(a: FloatArray, b: FloatArray) -> float | None:
    """Spearman rank correlation (ties averaged); ``None`` when either is constant."""
    x = np.asarray(a, dtype=np.float64).ravel()
    y = np.asarray(b, dtype=np.float64).ravel()
    if x.shape != y.shape:
        raise ValueError(f"spearman needs equal shapes; got {x.shape} and {y.shape}")
    return pearson(_ranks(x), _ranks(y))


TransitionReward = Callable[[FloatArray, NDArray[np.int64], FloatArray], FloatArray]


def state_reward_as_transition(reward: Callable[[FloatArray], FloatArray]) -> TransitionReward:
    """Turn a state reward ``R(s)`` (paid for the state occupied) into ``R(s, a, s') = R(s)``."""

    def transition_reward(s: FloatArray, a: NDArray[np.int64], s_next: FloatArray) -> FloatArray:
        del a, s_next
        return np.asarray(reward(s), dtype=np.float64)

    return transition_reward


def epic_canonical(
    reward: TransitionReward,
    s: FloatArray,
    a: NDArray[np.int64],
    s_next: FloatArray,
    *,
    gamma: float,
    state_samples: FloatArray,
    next_state_samples: FloatArray,
    action_samples: NDArray[np.int64],
    chunk: int = 4096,
) -> FloatArray:
    """EPIC's canonically shaped reward (Gleave et al. 2021, eq. 4) at transitions ``(B,)``.

    ``C(R)(s, a, s') = R(s, a, s') + E[gamma R(s', A, S') - R(s, A, S') - gamma R(S, A, S')]`` with
    ``S, S' ~ D_S`` and ``A ~ D_A`` estimated from the ``M`` given samples (the same samples for
    every reward compared, so potential shaping cancels exactly). ``state_samples`` and
    ``next_state_samples`` are ``(M, n)``, ``action_samples`` ``(M,)``.
    """
    s = np.asarray(s, dtype=np.float64)
    s_next = np.asarray(s_next, dtype=np.float64)
    S = np.asarray(state_samples, dtype=np.float64)
    S2 = np.asarray(next_state_samples, dtype=np.float64)
    A = np.asarray(action_samples, dtype=np.int64)
    M = S.shape[0]
    if S2.shape != S.shape or A.shape != (M,):
        raise ValueError(
            f"state_samples {S.shape}, next_state_samples {S2.shape} and action_samples "
            f"{A.shape} must have M rows each"
        )
    base = np.asarray(reward(s, a, s_next), dtype=np.float64)
    if base.shape != (s.shape[0],):
        raise ValueError(f"reward returned shape {base.shape}; expected ({s.shape[0]},)")

    def mean_from(origins: FloatArray) -> FloatArray:
        out = np.empty(origins.shape[0])
        step = max(1, chunk // max(M, 1))
        for i in range(0, origins.shape[0], step):
            o = origins[i : i + step]
            rep = np.repeat(o, M, axis=0)
            vals = reward(rep, np.tile(A, o.shape[0]), np.tile(S2, (o.shape[0], 1)))
            out[i : i + step] = np.asarray(vals, dtype=np.float64).reshape(o.shape[0], M).mean(1)
        return out

    from_next = mean_from(s_next)
    from_here = mean_from(s)
    overall = float(np.mean(reward(S, A, S2)))
    return base + gamma * from_next - from_here - gamma * overall


def epic_distance(
    reward_a: TransitionReward,
    reward_b: TransitionReward,
    s: FloatArray,
    a: NDArray[np.int64],
    s_next: FloatArray,
    *,
    gamma: float,
    state_samples: FloatArray,
    next_state_samples: FloatArray,
    action_samples: NDArray[np.int64],
) -> float | None:
    """The EPIC pseudometric ``sqrt((1 - rho) / 2)`` between two rewards (Gleave et al. 2021).

    ``rho`` is the Pearson correlation of the canonicalised rewards over the coverage
    transitions ``(s, a, s_next)``. It is 0 for a reward and any potential-shaped, positively
    rescaled copy, and 1 for a reward and its negation. ``None`` when a canonicalised reward is
    constant over the coverage transitions (the distance is then undefined).
    """
    kw = {
        "gamma": gamma,
        "state_samples": state_samples,
        "next_state_samples": next_state_samples,
        "action_samples": action_samples,
    }
    ca = epic_canonical(reward_a, s, a, s_next, **kw)  # type: ignore[arg-type]
    cb = epic_canonical(reward_b, s, a, s_next, **kw)  # type: ignore[arg-type]
    rho = pearson(ca, cb)
    if rho is None:
        return None
    return float(np.sqrt(max(0.0, (1.0 - rho) / 2.0)))
