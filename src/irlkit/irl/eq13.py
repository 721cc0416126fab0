"""The sampled-state LP of NR00 section 4 ("eq. 13"), as a problem on ``beta``.

``beta`` ``(n, A - 1, d)`` holds, for each sampled state ``s`` and non-expert action ``a``,
``V(next(s, pi(s))) - V(next(s, a))`` in each of the ``d`` basis functions. The LP is

    maximize    sum_s b_s
    subject to  b_s <= c_k * (beta_sa @ alpha)   for a != pi(s), c = (1, penalty)
                |alpha_i| <= 1,  b_s free,

which is ``max sum_s min_a p(beta_sa @ alpha)`` with ``p(x) = min(x, penalty * x)``. This module
holds what every solver of it shares: forming and checking ``beta``, the objective, the result
type, and the plain HiGHS solve (:func:`solve_sampled_lp`). The structured solver is
:mod:`irlkit.irl.sampled_solver`; the estimator is :class:`irlkit.irl.lp_sampled.SampledLPIRL`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp

from irlkit.envs.base import BoolArray, FloatArray, IntArray
from irlkit.irl._lp import solve_lp

__all__ = [
    "ALPHA_ZERO_ATOL",
    "ZERO_ROW_ATOL",
    "SampledLPResult",
    "beta_from_successor_values",
    "check_actions",
    "check_beta",
    "non_expert_actions",
    "penalised",
    "sampled_lp_objective",
    "solve_sampled_lp",
]

#: A state's constraint rows count as zero when every |beta| entry is at or below this.
ZERO_ROW_ATOL = 1e-12


def beta_from_successor_values(
    successor_values: FloatArray, expert_actions: IntArray
) -> FloatArray:
    """``beta`` ``(n, A - 1, d)`` from values at every successor ``(n, A, d)``.

    ``beta[s, j] = V(next(s, pi(s))) - V(next(s, a_j))`` where ``a_j`` runs over the non-expert
    actions of ``s`` in increasing order.
    """
    V = np.asarray(successor_values, dtype=np.float64)
    if V.ndim != 3:
        raise ValueError(f"successor_values must have shape (n, A, d); got {V.shape}")
    n, A, _ = V.shape
    if A < 2:
        raise ValueError("successor_values has a single action; there is nothing to compare")
    pi = check_actions(expert_actions, n, A)
    others = non_expert_actions(pi, A)  # (n, A - 1)
    rows = np.arange(n)[:, None]
    return V[np.arange(n), pi][:, None, :] - V[rows, others]


def non_expert_actions(expert_actions: IntArray, n_actions: int) -> IntArray:
    """``(n, A - 1)`` the actions other than the expert's, in increasing order, per state."""
    pi = np.asarray(expert_actions, dtype=np.int64)
    grid = np.broadcast_to(np.arange(n_actions), (pi.shape[0], n_actions))
    keep = grid != pi[:, None]
    return grid[keep].reshape(pi.shape[0], n_actions - 1)


def check_actions(actions: IntArray, n: int, n_actions: int) -> IntArray:
    pi = np.asarray(actions)
    if pi.shape != (n,):
        raise ValueError(f"expert_actions has shape {pi.shape}; expected ({n},)")
    if n and not np.issubdtype(pi.dtype, np.integer):
        raise ValueError(f"expert_actions must be integers; got dtype {pi.dtype}")
    pi = pi.astype(np.int64)
    bad = (pi < 0) | (pi >= n_actions)
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(f"expert_actions[{i}] = {pi[i]} is not in range({n_actions})")
    return pi


#: Weights at or below this in absolute value count as zero for :attr:`SampledLPResult.degenerate`.
ALPHA_ZERO_ATOL = 1e-9


@dataclass(frozen=True)
class SampledLPResult:
    """The solution of the sampled-state LP.

    Attributes:
        alpha: ``(d,)`` reward weights, ``|alpha_i| <= 1``.
        objective: ``sum_s b_s`` at the optimum.
        margins: ``(n, A - 1)`` ``beta_sa @ alpha`` for every sampled state (dropped ones included).
        b: ``(n,)`` per-state penalised minimum margin (0 for dropped states).
        used: ``(n,)`` True for the states that gave constraints.
        n_states_used: how many states gave constraints.
        n_states_dropped: how many had all-zero rows and were dropped.
        n_rows: the LP's inequality rows.
        status: HiGHS's status message.
        max_violation: the certificate: the largest violation of any row or bound.
        penalty: the factor ``c`` of ``p(x) = min(x, c x)``.
        certificate: for the structured solver, its
            :class:`~irlkit.irl.sampled_solver.SampledLPCertificate` (exact lower and upper
            bounds on the optimum); None for plain HiGHS, whose status is its certificate.
    """

    alpha: FloatArray
    objective: float
    margins: FloatArray
    b: FloatArray
    used: BoolArray
    n_states_used: int
    n_states_dropped: int
    n_rows: int
    status: str
    max_violation: float
    penalty: float
    certificate: Any = None

    @property
    def degenerate(self) -> bool:
        """True when ``alpha`` is 0 (every entry at most ``ALPHA_ZERO_ATOL``): the reward is zero,
        every policy is optimal under it, and "Optimal" says nothing about the expert."""
        return bool(np.max(np.abs(self.alpha), initial=0.0) <= ALPHA_ZERO_ATOL)

    @property
    def satisfied_fraction(self) -> float:
        """Fraction of used states where every margin is ``>= 0`` (the expert is best there)."""
        if self.n_states_used == 0:
            return float("nan")
        ok = np.all(self.margins[self.used] >= -1e-9, axis=1)
        return float(np.mean(ok))


def penalised(x: FloatArray, penalty: float) -> FloatArray:
    """``p(x) = min(x, penalty * x)`` elementwise (NR00's penalty, the report's eq. 8)."""
    x = np.asarray(x, dtype=np.float64)
    return np.minimum(x, penalty * x)


def sampled_lp_objective(beta: FloatArray, alpha: FloatArray, penalty: float = 2.0) -> float:
    """``sum_s min_a p(beta_sa @ alpha)``: the LP's objective at any ``alpha``, for checks."""
    beta = np.asarray(beta, dtype=np.float64)
    if beta.shape[0] == 0:
        return 0.0
    return float(np.sum(np.min(penalised(beta @ alpha, penalty), axis=1)))


def check_beta(beta: FloatArray, penalty: float) -> FloatArray:
    """Validate eq. 13's inputs: ``beta`` ``(n, A - 1, d)`` finite with ``d >= 1``, penalty >= 1."""
    beta = np.asarray(beta, dtype=np.float64)
    if beta.ndim != 3:
        raise ValueError(f"beta must have shape (n, A - 1, d); got {beta.shape}")
    if not np.all(np.isfinite(beta)):
        i = int(np.argmax(~np.isfinite(beta).reshape(beta.shape[0], -1).all(axis=1)))
        raise ValueError(f"beta has NaN or infinite entries (first at state {i})")
    if not np.isfinite(penalty) or penalty < 1:
        raise ValueError(f"penalty must be a finite number >= 1; got {penalty}")
    if beta.shape[2] == 0:
        raise ValueError("beta has no basis functions (d = 0)")
    return beta


def solve_sampled_lp(
    beta: FloatArray,
    *,
    penalty: float = 2.0,
    method: str = "highs",
    time_limit: float | None = None,
) -> SampledLPResult:
    """Solve eq. 13 for ``beta`` of shape ``(n, A - 1, d)`` with plain HiGHS (module docstring)."""
    beta = check_beta(beta, penalty)
    n, K, d = beta.shape
    used = np.any(np.abs(beta) > ZERO_ROW_ATOL, axis=(1, 2))
    idx = np.flatnonzero(used)
    m = idx.size
    alpha = np.zeros(d)
    b = np.zeros(n)
    status = "no state gave a constraint: alpha = 0"
    viol = 0.0
    objective = 0.0
    n_rows = 0
    if m:
        rows = beta[idx].reshape(m * K, d)  # row (j, k): state idx[j], action k
        owner = np.repeat(np.arange(m), K)
        coefs = np.array([1.0, penalty]) if penalty != 1.0 else np.array([1.0])
        blocks = []
        for c in coefs:  # b_j - c * beta_jk @ alpha <= 0
            sel = sp.csr_matrix((np.ones(m * K), (np.arange(m * K), owner)), shape=(m * K, m))
            blocks.append(sp.hstack([sp.csr_matrix(-c * rows), sel]))
        A_ub = sp.vstack(blocks, format="csr")
        n_rows = A_ub.shape[0]
        c_obj = np.concatenate([np.zeros(d), np.ones(m)])
        lower = np.concatenate([np.full(d, -1.0), np.full(m, -np.inf)])
        upper = np.concatenate([np.full(d, 1.0), np.full(m, np.inf)])
        sol = solve_lp(
            c_obj,
            lower=lower,
            upper=upper,
            A_ub=A_ub,
            b_ub=np.zeros(n_rows),
            method=method,
            time_limit=time_limit,
        )
        alpha = sol.x[:d] + 0.0
        b[idx] = sol.x[d:]
        status = sol.status
        viol = sol.max_violation
        objective = sol.objective
    margins = beta @ alpha
    return SampledLPResult(
        alpha=alpha,
        objective=objective,
        margins=margins,
        b=b,
        used=used,
        n_states_used=int(m),
        n_states_dropped=int(n - m),
        n_rows=int(n_rows),
        status=status,
        max_violation=viol,
        penalty=float(penalty),
    )
