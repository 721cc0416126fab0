"""Sampled-state LP IRL with a linear reward basis: NR00 section 4, the seed report's eq. 13.

With a reward ``R(s) = sum_i alpha_i phi_i(s)``, the expert's value is ``V = sum_i alpha_i V_i``
where ``V_i`` is its value under ``phi_i`` alone. For each sampled state ``s`` and non-expert action
``a``, ``beta_sa = V(next(s, pi(s))) - V(next(s, a))`` (a ``d``-vector; expectations over sampled
successors in stochastic envs), and the LP is

    maximize    sum_s b_s
    subject to  b_s <= c_k * (beta_sa @ alpha)   for a != pi(s), c = (1, penalty)
                |alpha_i| <= 1,  b_s free,

which is ``max sum_s min_a p(beta_sa @ alpha)`` with ``p(x) = min(x, penalty * x)`` (penalty 2 in
NR00 and the seed report). States whose rows are all zero constrain nothing and are dropped (and
counted). The LP is assembled as one sparse matrix and solved by HiGHS; ``alpha`` is read back by
index from the solution vector ``x = (alpha, b)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from irlkit.envs.base import BatchedEnv, BatchedPolicy
from irlkit.features import FeatureMap
from irlkit.irl._lp import solve_lp

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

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
    pi = _check_actions(expert_actions, n, A)
    others = non_expert_actions(pi, A)  # (n, A - 1)
    rows = np.arange(n)[:, None]
    return V[np.arange(n), pi][:, None, :] - V[rows, others]


def non_expert_actions(expert_actions: IntArray, n_actions: int) -> IntArray:
    """``(n, A - 1)`` the actions other than the expert's, in increasing order, per state."""
    pi = np.asarray(expert_actions, dtype=np.int64)
    grid = np.broadcast_to(np.arange(n_actions), (pi.shape[0], n_actions))
    keep = grid != pi[:, None]
    return grid[keep].reshape(pi.shape[0], n_actions - 1)


def _check_actions(actions: IntArray, n: int, n_actions: int) -> IntArray:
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


#: Solvers of eq. 13: the structured interior point method (certified; the default) and plain
#: HiGHS on the whole LP.
SOLVERS = ("structured", "highs")


def solve_eq13(
    beta: FloatArray,
    *,
    penalty: float = 2.0,
    solver: str = "structured",
    method: str = "highs",
) -> SampledLPResult:
    """Solve eq. 13 with ``solver``: ``"structured"`` (:mod:`irlkit.irl.sampled_solver`, which
    falls back to HiGHS if it cannot certify its answer) or ``"highs"`` (:func:`solve_sampled_lp`
    with HiGHS ``method``)."""
    if solver == "highs":
        return solve_sampled_lp(beta, penalty=penalty, method=method)
    if solver != "structured":
        raise ValueError(f"solver must be one of {SOLVERS}; got {solver!r}")
    from irlkit.irl.sampled_solver import solve_sampled_structured

    result, certificate = solve_sampled_structured(beta, penalty=penalty)
    return replace(result, certificate=certificate)


@dataclass(frozen=True, eq=False)
class LinearReward:
    """``R(s) = features(s) @ alpha``: a reward in the span of a feature basis, batched.

    Calling it maps states ``(B, n)`` to rewards ``(B,)``. ``max_abs`` bounds ``|R|`` (for
    horizons), from ``sum_i |alpha_i| * features.max_abs``.
    """

    features: FeatureMap
    alpha: FloatArray

    def __post_init__(self) -> None:
        a = np.asarray(self.alpha, dtype=np.float64)
        if a.shape != (self.features.n_features,):
            raise ValueError(
                f"alpha has shape {a.shape}; the basis has {self.features.n_features} functions"
            )
        object.__setattr__(self, "alpha", a)

    def __call__(self, states: FloatArray) -> FloatArray:
        return np.asarray(self.features(states) @ self.alpha, dtype=np.float64)

    @property
    def max_abs(self) -> float:
        return float(np.sum(np.abs(self.alpha)) * self.features.max_abs)

    def __neg__(self) -> LinearReward:
        return LinearReward(self.features, -self.alpha)


@dataclass
class SampledLPIRL:
    """NR00 section 4 / the seed's eq. 13 as an estimator.

    ``fit(env, policy, features, states)`` estimates the expert's value under every basis at
    every successor of every sampled state by exact batched rollouts
    (:func:`irlkit.values.successor_values`), forms ``beta``, and solves the LP.
    :meth:`fit_values` takes precomputed successor values instead (from TD, Monte Carlo, or a
    finite model).

    Args:
        gamma: discount of the value basis.
        penalty: ``c`` in ``p(x) = min(x, c x)`` (2 in NR00 and the seed report).
        horizon: rollout horizon; default NR00's ``H_eps`` for ``eps``.
        eps: tolerance of the default horizon.
        n_samples: successors sampled per (state, action) in stochastic envs (required there).
        solver: ``"structured"`` (the certified interior point method, default) or ``"highs"``.
        method: HiGHS method when ``solver="highs"``.
        seed: seeds the successor samples of stochastic envs.

    Attributes (after fitting):
        alpha_: ``(d,)`` reward weights.
        reward_: :class:`LinearReward` with ``alpha_``.
        result_: :class:`SampledLPResult` (objective, margins, certificate, counts).
        successor_values_: ``(n, A, d)`` the value basis at every successor.
        beta_: ``(n, A - 1, d)``.
        expert_actions_: ``(n,)``.
    """

    gamma: float = 0.99
    penalty: float = 2.0
    horizon: int | None = None
    eps: float = 1e-3
    n_samples: int | None = None
    solver: str = "structured"
    method: str = "highs"
    seed: int = 0

    alpha_: FloatArray = field(init=False, repr=False)
    reward_: LinearReward = field(init=False, repr=False)
    result_: SampledLPResult = field(init=False, repr=False)
    successor_values_: FloatArray = field(init=False, repr=False)
    beta_: FloatArray = field(init=False, repr=False)
    expert_actions_: IntArray = field(init=False, repr=False)

    def fit(
        self,
        env: BatchedEnv,
        policy: BatchedPolicy,
        features: FeatureMap,
        states: FloatArray,
        *,
        progress: bool = False,
    ) -> SampledLPIRL:
        """Estimate the value basis by rollouts at ``states`` ``(n, state_dim)`` and solve."""
        from irlkit.values import successor_values

        x = np.asarray(states, dtype=np.float64)
        succ = successor_values(
            env,
            policy,
            features,
            x,
            gamma=self.gamma,
            horizon=self.horizon,
            n_samples=self.n_samples,
            rng=np.random.default_rng(self.seed),
            eps=self.eps,
            progress=progress,
        )
        return self.fit_values(succ, policy(x), features)

    def fit_values(
        self, successor_values: FloatArray, expert_actions: IntArray, features: FeatureMap
    ) -> SampledLPIRL:
        """Solve from precomputed successor values ``(n, A, d)`` and expert actions ``(n,)``."""
        succ = np.asarray(successor_values, dtype=np.float64)
        if succ.ndim != 3 or succ.shape[2] != features.n_features:
            raise ValueError(
                f"successor_values has shape {succ.shape}; expected (n, A, "
                f"{features.n_features}) for this basis"
            )
        pi = _check_actions(expert_actions, succ.shape[0], succ.shape[1])
        beta = beta_from_successor_values(succ, pi)
        self.result_ = solve_eq13(
            beta, penalty=self.penalty, solver=self.solver, method=self.method
        )
        self.successor_values_ = succ
        self.beta_ = beta
        self.expert_actions_ = pi
        self.alpha_ = self.result_.alpha
        self.reward_ = LinearReward(features, self.alpha_)
        return self
