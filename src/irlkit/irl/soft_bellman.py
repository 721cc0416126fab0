"""Soft Bellman backups of maximum-(causal-)entropy IRL: soft value iteration (MCE and MaxEnt),
finite-horizon partition functions, and state visitation (conventions of :mod:`irlkit.irl.maxent`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.linalg
from scipy.special import logsumexp

from irlkit._arrays import FloatArray, IntArray

__all__ = [
    "SPARSE_MAX_DENSITY",
    "SPARSE_MIN_STATES",
    "FloatArray",
    "IntArray",
    "Kind",
    "SoftSolution",
    "as_sa_reward",
    "discounted_visitation",
    "maxent_partition_fh",
    "maxent_soft_vi",
    "mce_partition_fh",
    "mce_soft_vi",
    "solve_discounted",
    "state_action_features",
    "visitation_fh",
]


Kind = Literal["mce", "maxent"]


@dataclass(frozen=True)
class SoftSolution:
    """Soft-optimal values. Discounted: ``V`` (S,), ``Q`` (S, A), ``pi`` (S, A); finite horizon:
    ``V`` (T+1, S), ``Q`` (T, S, A), ``pi`` (T, S, A). ``joint`` is MaxEnt's ``q(a, s'|s)``,
    ``(S, A, S)`` or ``(T, S, A, S)``, and None for MCE."""

    V: FloatArray
    Q: FloatArray
    pi: FloatArray
    joint: FloatArray | None = None


def as_sa_reward(reward: FloatArray, n_states: int, n_actions: int) -> FloatArray:
    """A state ``(S,)`` or state-action ``(S, A)`` reward as ``(S, A)``."""
    r = np.asarray(reward, dtype=np.float64)
    if r.shape not in ((n_states,), (n_states, n_actions)):
        raise ValueError(
            f"reward has shape {r.shape}; expected ({n_states},) or ({n_states}, {n_actions})"
        )
    if not np.all(np.isfinite(r)):
        raise ValueError("reward contains NaN or infinite entries")
    if r.ndim == 1:
        return np.broadcast_to(r[:, None], (n_states, n_actions)).copy()
    return r


def _check_P(P: FloatArray) -> FloatArray:
    P = np.asarray(P, dtype=np.float64)
    if P.ndim != 3 or P.shape[1] != P.shape[2]:
        raise ValueError(f"P must have shape (A, S, S); got {P.shape}")
    return P


def _pv(P: FloatArray, V: FloatArray) -> FloatArray:
    """``(S, A)`` expected next value ``sum_s' P[a, s, s'] V[s']``."""
    return np.asarray(P @ V, dtype=np.float64).T


def _policy_kernel(pi: FloatArray, P: FloatArray) -> FloatArray:
    """``(S, S)`` kernel ``sum_a pi[s, a] P[a, s, :]``."""
    out = pi[:, :1] * P[0]
    for a in range(1, P.shape[0]):
        out += pi[:, a : a + 1] * P[a]
    return out


def _row_mix(w: FloatArray, P: FloatArray) -> FloatArray:
    """``(S,)`` ``sum_{s, a} w[s, a] P[a, s, :]``."""
    return np.asarray(sum(w[:, a] @ P[a] for a in range(P.shape[0])), dtype=np.float64)


#: Kernels with at least this many states and at most this density are solved as sparse matrices.
SPARSE_MIN_STATES = 150
SPARSE_MAX_DENSITY = 0.05


def solve_discounted(
    kernel: FloatArray, gamma: float, b: FloatArray, *, transpose: bool = False
) -> FloatArray:
    """Solve ``(I - gamma K) x = b`` (or its transpose) for a ``(S, S)`` kernel ``K``.

    Large sparse kernels (the activity MDP has a few successors per state) use a sparse LU.
    """
    S = kernel.shape[0]
    if S >= SPARSE_MIN_STATES and np.count_nonzero(kernel) <= SPARSE_MAX_DENSITY * S * S:
        M = scipy.sparse.identity(S, format="csc") - gamma * scipy.sparse.csc_matrix(kernel)
        lu = scipy.sparse.linalg.splu(M.T.tocsc() if transpose else M, permc_spec="MMD_ATA")
        return np.asarray(lu.solve(np.asarray(b, dtype=np.float64)), dtype=np.float64)
    A = np.eye(S) - gamma * kernel
    return np.asarray(scipy.linalg.solve(A.T if transpose else A, b), dtype=np.float64)


def _log(x: FloatArray) -> FloatArray:
    with np.errstate(divide="ignore"):
        return np.log(x)


def mce_soft_vi(
    P: FloatArray,
    reward: FloatArray,
    gamma: float,
    *,
    tol: float = 1e-12,
    max_iter: int = 200,
    V0: FloatArray | None = None,
) -> SoftSolution:
    """Discounted MCE soft values by soft policy iteration (exact evaluation, softmax improvement).

    ``P`` (A, S, S), ``reward`` (S,) or (S, A), ``gamma`` in [0, 1). Each evaluation solves
    ``(I - gamma P_pi) V = sum_a pi (r - log pi)``; iteration stops when ``V`` moves by < ``tol``
    (relative). ``V0`` warm-starts the iteration (e.g. from the previous optimiser step).
    """
    P = _check_P(P)
    A, S, _ = P.shape
    r = as_sa_reward(reward, S, A)
    if not 0.0 <= gamma < 1.0:
        raise ValueError(f"gamma must be in [0, 1); got {gamma}")
    V = logsumexp(r, axis=1) if V0 is None else np.asarray(V0, dtype=np.float64)
    for _ in range(max_iter):
        Q = r + gamma * _pv(P, V)
        logpi = Q - logsumexp(Q, axis=1, keepdims=True)
        pi = np.exp(logpi)
        P_pi = _policy_kernel(pi, P)
        b = np.sum(pi * (r - logpi), axis=1)
        V_new = solve_discounted(P_pi, gamma, b)
        delta = float(np.max(np.abs(V_new - V)))
        V = V_new
        if delta <= tol * max(1.0, float(np.max(np.abs(V)))):
            break
    else:
        raise RuntimeError(f"soft policy iteration did not converge in {max_iter} iterations")
    Q = r + gamma * _pv(P, V)
    Vs = logsumexp(Q, axis=1)
    return SoftSolution(V=Vs, Q=Q, pi=np.exp(Q - Vs[:, None]))


def maxent_soft_vi(
    P: FloatArray,
    reward: FloatArray,
    gamma: float,
    *,
    tol: float = 1e-12,
    max_iter: int = 200,
    V0: FloatArray | None = None,
) -> SoftSolution:
    """Discounted MaxEnt (2008) log partition ``V`` (S,) and joint choice ``q(a, s'|s)`` (S, A, S).

    Soft policy iteration over joint choices ``(a, s')`` with log base measure ``log P``.
    ``Q`` (S, A) is ``r + gamma * log sum_s' P exp V`` and ``pi = sum_s' q``.
    """
    P = _check_P(P)
    A, S, _ = P.shape
    r = as_sa_reward(reward, S, A)
    if not 0.0 <= gamma < 1.0:
        raise ValueError(f"gamma must be in [0, 1); got {gamma}")
    logP = _log(P.transpose(1, 0, 2))  # (S, A, S)
    V = logsumexp(r, axis=1) if V0 is None else np.asarray(V0, dtype=np.float64)
    for _ in range(max_iter):
        logits = r[:, :, None] + logP + gamma * V[None, None, :]
        lse = logsumexp(logits, axis=(1, 2))
        q = np.exp(logits - lse[:, None, None])
        M = q.sum(axis=1)
        # log q - log P = r + gamma V(s') - lse is finite even where P = 0.
        ent = -np.sum(
            q * (r[:, :, None] + gamma * V[None, None, :] - lse[:, None, None]), axis=(1, 2)
        )
        b = np.sum(q.sum(axis=2) * r, axis=1) + ent
        V_new = solve_discounted(M, gamma, b)
        delta = float(np.max(np.abs(V_new - V)))
        V = V_new
        if delta <= tol * max(1.0, float(np.max(np.abs(V)))):
            break
    else:
        raise RuntimeError(f"soft policy iteration did not converge in {max_iter} iterations")
    logits = r[:, :, None] + logP + gamma * V[None, None, :]
    Vs = logsumexp(logits, axis=(1, 2))
    q = np.exp(logits - Vs[:, None, None])
    Q = logsumexp(logits, axis=2)
    return SoftSolution(V=Vs, Q=Q, pi=q.sum(axis=2), joint=q)


def mce_partition_fh(
    P: FloatArray, reward: FloatArray, horizon: int, gamma: float = 1.0
) -> SoftSolution:
    """Finite-horizon MCE backward pass (Ziebart 2010 eq. for the soft Bellman recursion).

    Returns ``V`` (T+1, S) with ``V[T] = 0``, ``Q`` (T, S, A), ``pi`` (T, S, A).
    """
    P = _check_P(P)
    A, S, _ = P.shape
    r = as_sa_reward(reward, S, A)
    T = _check_horizon(horizon)
    V = np.zeros((T + 1, S))
    Q = np.zeros((T, S, A))
    for t in range(T - 1, -1, -1):
        Q[t] = r + gamma * _pv(P, V[t + 1])
        V[t] = logsumexp(Q[t], axis=1)
    return SoftSolution(V=V, Q=Q, pi=np.exp(Q - V[:T, :, None]))


def maxent_partition_fh(
    P: FloatArray, reward: FloatArray, horizon: int, gamma: float = 1.0
) -> SoftSolution:
    """Finite-horizon MaxEnt (2008) backward pass, Algorithm 1 in log space.

    ``V[t](s) = log sum_a sum_s' P(s'|s, a) exp(r(s, a) + gamma V[t+1](s'))`` with ``V[T] = 0``;
    ``joint[t]`` (S, A, S) is ``q_t(a, s'|s)``; ``pi[t] = sum_s' joint[t]`` (their ``Z_a / Z_s``).
    """
    P = _check_P(P)
    A, S, _ = P.shape
    r = as_sa_reward(reward, S, A)
    T = _check_horizon(horizon)
    logP = _log(P.transpose(1, 0, 2))
    V = np.zeros((T + 1, S))
    Q = np.zeros((T, S, A))
    joint = np.zeros((T, S, A, S))
    for t in range(T - 1, -1, -1):
        logits = r[:, :, None] + logP + gamma * V[t + 1][None, None, :]
        V[t] = logsumexp(logits, axis=(1, 2))
        Q[t] = logsumexp(logits, axis=2)
        joint[t] = np.exp(logits - V[t][:, None, None])
    return SoftSolution(V=V, Q=Q, pi=joint.sum(axis=3), joint=joint)


def _check_horizon(horizon: int) -> int:
    T = int(horizon)
    if T < 1 or T != horizon:
        raise ValueError(f"horizon must be a positive integer; got {horizon}")
    return T


def visitation_fh(
    P: FloatArray, pi: FloatArray, initial: FloatArray, *, joint: FloatArray | None = None
) -> FloatArray:
    """Expected state-action visitation ``D`` (T, S, A) of a time-indexed policy from ``initial``.

    Forward pass of Ziebart 2008 Algorithm 1: ``D_0(s) = initial(s)``,
    ``D_t(s, a) = D_t(s) pi_t(a|s)``,
    ``D_{t+1}(s') = sum_{s, a} D_t(s, a) P(s'|s, a)``; with ``joint`` (T, S, A, S) the successor
    follows MaxEnt's tilted ``q_t(a, s'|s)`` instead.
    """
    P = _check_P(P)
    T, S, A = pi.shape
    D = np.zeros((T, S, A))
    d = np.asarray(initial, dtype=np.float64)
    for t in range(T):
        D[t] = d[:, None] * pi[t]
        if joint is None:
            d = _row_mix(D[t], P)
        else:
            d = np.einsum("s,sat->t", d, joint[t])
    return D


def discounted_visitation(kernel: FloatArray, start: FloatArray, gamma: float) -> FloatArray:
    """``d = start^T (I - gamma K)^-1``: discounted state visitation (S,) under ``K`` (S, S)."""
    return solve_discounted(kernel, gamma, start, transpose=True)


# ---------------------------------------------------------------------------------------------
# Objectives with exact gradients. ``phi`` is (S, A, d).


def state_action_features(features: FloatArray | None, n_states: int, n_actions: int) -> FloatArray:
    """Features as ``(S, A, d)``: None -> one-hot states; ``(S, d)`` state features broadcast."""
    if features is None:
        return np.broadcast_to(np.eye(n_states)[:, None, :], (n_states, n_actions, n_states)).copy()
    f = np.asarray(features, dtype=np.float64)
    if f.ndim == 2 and f.shape[0] == n_states:
        return np.broadcast_to(f[:, None, :], (n_states, n_actions, f.shape[1])).copy()
    if f.ndim == 3 and f.shape[:2] == (n_states, n_actions):
        return f
    raise ValueError(
        f"features have shape {f.shape}; expected ({n_states}, d) or ({n_states}, {n_actions}, d)"
    )
