"""Finite MDPs: the validated ``FiniteMDP`` type, value iteration and exact policy evaluation.

Conventions: ``P`` has shape ``(A, S, S)`` with ``P[a, s, s']`` the probability of moving from
``s`` to ``s'`` under action ``a``; rewards are state rewards ``R`` of shape ``(S,)`` paid in the
state the agent is in, so ``V = R + gamma * P_pi V`` (NR00's convention).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg

from irlkit._arrays import FloatArray, IntArray

__all__ = [
    "ROW_SUM_TOLERANCE",
    "FiniteMDP",
    "FloatArray",
    "IntArray",
    "ValueIterationResult",
    "check_policy",
    "check_reward",
    "evaluate_policy",
    "policy_transitions",
    "q_from_v",
    "q_of_policy",
    "row_sum_tolerance",
    "value_iteration",
]


ROW_SUM_TOLERANCE = 1e-9


def row_sum_tolerance(dtype: np.dtype[Any] | type) -> float:
    """How far a probability row stored in ``dtype`` may sum from 1: 1e-9 for float64, else
    eight units of that precision (float32: 9.5e-7), since storing each entry rounds it."""
    dt = np.dtype(dtype)
    if dt.kind != "f":
        return ROW_SUM_TOLERANCE
    return max(ROW_SUM_TOLERANCE, 8.0 * float(np.finfo(dt).eps))


@dataclass(frozen=True, eq=False)
class FiniteMDP:
    """A finite MDP with state rewards.

    Attributes:
        P: ``(A, S, S)`` transition tensor; every row ``P[a, s]`` sums to 1 within 1e-9 (for
            float64 input; lower precision gets :func:`row_sum_tolerance` of its dtype, and its
            rows are renormalised in float64).
        gamma: discount in ``[0, 1)``.
        initial: ``(S,)`` start distribution (uniform when not given).
        reward: ``(S,)`` state reward, optional (IRL problems have none).
    """

    P: FloatArray
    gamma: float
    initial: FloatArray | None = None
    reward: FloatArray | None = None
    state_names: tuple[str, ...] | None = field(default=None)

    def __post_init__(self) -> None:
        raw = np.asarray(self.P)
        tol = row_sum_tolerance(raw.dtype)
        P = raw.astype(np.float64)
        if P.ndim != 3 or P.shape[1] != P.shape[2]:
            raise ValueError(f"P must have shape (A, S, S); got {P.shape}")
        if P.shape[0] < 1 or P.shape[1] < 1:
            raise ValueError(f"P must have at least one action and one state; got {P.shape}")
        if not np.all(np.isfinite(P)):
            raise ValueError("P contains NaN or infinite entries")
        if np.any(P < 0):
            a, s, t = np.argwhere(P < 0)[0]
            raise ValueError(f"P[{a}, {s}, {t}] = {P[a, s, t]} is negative")
        sums = P.sum(axis=2)
        bad = np.abs(sums - 1.0) > tol
        if bad.any():
            a, s = np.argwhere(bad)[0]
            raise ValueError(f"P[{a}, {s}] sums to {sums[a, s]!r}, not 1 (tolerance {tol:.3g})")
        if tol > ROW_SUM_TOLERANCE:
            P = P / sums[:, :, None]
        gamma = float(self.gamma)
        if not 0.0 <= gamma < 1.0:
            raise ValueError(f"gamma must be in [0, 1); got {self.gamma}")
        S = P.shape[1]
        object.__setattr__(self, "P", P)
        object.__setattr__(self, "gamma", gamma)
        if self.initial is None:
            object.__setattr__(self, "initial", np.full(S, 1.0 / S))
        else:
            raw_init = np.asarray(self.initial)
            init = raw_init.astype(np.float64)
            if init.shape != (S,):
                raise ValueError(f"initial must have shape ({S},); got {init.shape}")
            init_tol = row_sum_tolerance(raw_init.dtype)
            if (
                not np.all(np.isfinite(init))
                or np.any(init < 0)
                or abs(init.sum() - 1.0) > init_tol
            ):
                raise ValueError("initial must be a probability distribution (>= 0, sums to 1)")
            object.__setattr__(self, "initial", init)
        if self.reward is not None:
            object.__setattr__(self, "reward", check_reward(self.reward, S))
        if self.state_names is not None and len(self.state_names) != S:
            raise ValueError(f"state_names has {len(self.state_names)} entries; MDP has {S} states")

    @property
    def n_states(self) -> int:
        return int(self.P.shape[1])

    @property
    def n_actions(self) -> int:
        return int(self.P.shape[0])

    def with_reward(self, reward: FloatArray) -> FiniteMDP:
        """A copy of this MDP with ``reward`` as its reward."""
        return FiniteMDP(self.P, self.gamma, self.initial, reward, self.state_names)


def check_reward(reward: FloatArray, n_states: int) -> FloatArray:
    """Validate a state reward of shape ``(S,)``; returns it as float64."""
    r = np.asarray(reward, dtype=np.float64)
    if r.shape != (n_states,):
        raise ValueError(f"reward has shape {r.shape}; the MDP has {n_states} states")
    if not np.all(np.isfinite(r)):
        raise ValueError("reward contains NaN or infinite entries")
    return r


def check_policy(policy: IntArray, mdp: FiniteMDP, *, free: int | None = None) -> IntArray:
    """Validate a deterministic policy: ``(S,)`` integers in ``range(A)`` (and ``free``, when
    given, the mark of a state whose action is unknown)."""
    pi = np.asarray(policy)
    if pi.shape != (mdp.n_states,):
        raise ValueError(f"policy has {pi.size} entries; the MDP has {mdp.n_states} states")
    if pi.size and not np.issubdtype(pi.dtype, np.integer):
        if not np.all(np.equal(np.mod(pi, 1), 0)):
            raise ValueError("policy must hold integer actions")
    pi = pi.astype(np.int64)
    out = ((pi < 0) if free is None else (pi < 0) & (pi != free)) | (pi >= mdp.n_actions)
    if out.any():
        s = int(np.argmax(out))
        marks = "" if free is None else f" ({free} marks a state whose action is unknown)"
        raise ValueError(
            f"policy[{s}] = {pi[s]} is not an action; the MDP has actions "
            f"0..{mdp.n_actions - 1}{marks}"
        )
    return pi


def policy_transitions(mdp: FiniteMDP, policy: IntArray) -> FloatArray:
    """``(S, S)`` transition matrix of a deterministic policy: row ``s`` is ``P[pi(s), s]``."""
    pi = check_policy(policy, mdp)
    return mdp.P[pi, np.arange(mdp.n_states)]


def evaluate_policy(
    mdp: FiniteMDP, policy: IntArray, reward: FloatArray | None = None
) -> FloatArray:
    """Exact ``V^pi`` of shape ``(S,)`` from ``(I - gamma P_pi) V = R`` by an LU solve."""
    R = _reward_of(mdp, reward)
    P_pi = policy_transitions(mdp, policy)
    M = np.eye(mdp.n_states) - mdp.gamma * P_pi
    return np.asarray(scipy.linalg.solve(M, R), dtype=np.float64)


def q_from_v(mdp: FiniteMDP, V: FloatArray, reward: FloatArray | None = None) -> FloatArray:
    """``(S, A)`` action values ``Q[s, a] = R[s] + gamma * sum_s' P[a, s, s'] V[s']``."""
    R = _reward_of(mdp, reward)
    return R[:, None] + mdp.gamma * np.einsum("ast,t->sa", mdp.P, V)


def q_of_policy(mdp: FiniteMDP, policy: IntArray, reward: FloatArray | None = None) -> FloatArray:
    """``(S, A)`` action values of a deterministic policy (act ``a`` once, then follow it)."""
    R = _reward_of(mdp, reward)
    return q_from_v(mdp, evaluate_policy(mdp, policy, R), R)


@dataclass(frozen=True)
class ValueIterationResult:
    """Optimal values: ``V`` (S,), ``Q`` (S, A), greedy ``policy`` (S,), sweeps used."""

    V: FloatArray
    Q: FloatArray
    policy: IntArray
    iterations: int


def value_iteration(
    mdp: FiniteMDP,
    reward: FloatArray | None = None,
    *,
    tol: float = 1e-10,
    max_iterations: int = 100_000,
) -> ValueIterationResult:
    """Optimal ``V``, ``Q`` and a greedy policy by value iteration.

    Stops when the sup-norm change falls below ``tol * (1 - gamma) / (2 gamma)``, which bounds the
    error of ``V`` by ``tol``. The greedy policy breaks ties toward the lowest action index. The
    values are then made exact for that policy by one policy evaluation, so ``V`` and ``Q`` are
    consistent to solver precision.
    """
    R = _reward_of(mdp, reward)
    gamma = mdp.gamma
    V = np.zeros(mdp.n_states)
    threshold = tol * (1 - gamma) / (2 * gamma) if gamma > 0 else np.inf
    it = 0
    for it in range(1, max_iterations + 1):  # noqa: B007 - iteration count is reported
        Q = q_from_v(mdp, V, R)
        V_new = Q.max(axis=1)
        delta = float(np.max(np.abs(V_new - V)))
        V = V_new
        if delta <= threshold:
            break
    else:
        raise RuntimeError(f"value iteration did not converge in {max_iterations} sweeps")
    policy = np.argmax(q_from_v(mdp, V, R), axis=1).astype(np.int64)
    V = evaluate_policy(mdp, policy, R)
    Q = q_from_v(mdp, V, R)
    return ValueIterationResult(V=V, Q=Q, policy=policy, iterations=it)


def _reward_of(mdp: FiniteMDP, reward: FloatArray | None) -> FloatArray:
    if reward is None:
        if mdp.reward is None:
            raise ValueError("no reward given and the MDP has none")
        return mdp.reward
    return check_reward(reward, mdp.n_states)
