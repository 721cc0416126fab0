"""Sampled-state LP IRL with a linear reward basis: NR00 section 4 ("eq. 13").

With a reward ``R(s) = sum_i alpha_i phi_i(s)``, the expert's value is ``V = sum_i alpha_i V_i``
where ``V_i`` is its value under ``phi_i`` alone. For each sampled state ``s`` and non-expert action
``a``, ``beta_sa = V(next(s, pi(s))) - V(next(s, a))`` (a ``d``-vector; expectations over sampled
successors in stochastic envs), and the LP is

    maximize    sum_s b_s
    subject to  b_s <= c_k * (beta_sa @ alpha)   for a != pi(s), c = (1, penalty)
                |alpha_i| <= 1,  b_s free,

which is ``max sum_s min_a p(beta_sa @ alpha)`` with ``p(x) = min(x, penalty * x)`` (penalty 2 in
NR00). States whose rows are all zero constrain nothing and are dropped (and
counted). The LP is assembled as one sparse matrix and solved by HiGHS; ``alpha`` is read back by
index from the solution vector ``x = (alpha, b)``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from irlkit.envs.base import BatchedEnv, FloatArray, IntArray
from irlkit.features import FeatureMap
from irlkit.irl._estimator import Estimator, learned
from irlkit.irl.eq13 import (
    SampledLPResult,
    beta_from_successor_values,
    check_actions,
    solve_sampled_lp,
)
from irlkit.irl.sampled_solver import solve_sampled_structured
from irlkit.rewards import LinearReward

__all__ = [
    "SOLVERS",
    "SampledLPIRL",
    "solve_eq13",
]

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
    result, certificate = solve_sampled_structured(beta, penalty=penalty)
    return replace(result, certificate=certificate)


@dataclass
class SampledLPIRL(Estimator):
    """NR00 section 4 (eq. 13) as an estimator.

    ``fit(env, policy, features, states)`` estimates the expert's value under every basis at
    every successor of every sampled state by exact batched rollouts
    (:func:`irlkit.values.successor_values`), forms ``beta``, and solves the LP.
    :meth:`fit_values` takes precomputed successor values instead (from TD, Monte Carlo, or a
    finite model).

    Args:
        gamma: discount of the value basis.
        penalty: ``c`` in ``p(x) = min(x, c x)`` (2 in NR00).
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
        degenerate_: ``result_.degenerate``: True when ``alpha_`` is 0 (no reward found that
            prefers the expert anywhere; every policy is optimal under it).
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

    alpha_: FloatArray = learned()
    reward_: LinearReward = learned()
    result_: SampledLPResult = learned()
    degenerate_: bool = learned()
    successor_values_: FloatArray = learned()
    beta_: FloatArray = learned()
    expert_actions_: IntArray = learned()
    policy_: Any = learned()

    def fit(
        self,
        env: BatchedEnv,
        expert: Any,
        features: FeatureMap,
        states: FloatArray | None = None,
        *,
        n_states: int = 2000,
        progress: bool = False,
    ) -> SampledLPIRL:
        """Estimate the value basis by rollouts at ``states`` ``(n, state_dim)`` and solve.

        ``expert`` is a batched policy, or :class:`~irlkit.data.Demonstrations`, which are
        cloned into one (:func:`irlkit.irl.inputs.behaviour_policy`, seeded by ``seed``; the
        clone is kept as ``policy_``). ``states`` default to up to ``n_states`` distinct states
        the demonstrations visit (required with a policy).
        """
        from irlkit.irl.inputs import behaviour_policy, demonstrated_states, is_demonstrations
        from irlkit.values import successor_values

        policy = behaviour_policy(env, expert, seed=self.seed)
        self.policy_ = policy
        if states is None:
            if not is_demonstrations(expert):
                raise ValueError("with a policy as the expert, pass states (the sampled S0)")
            states = demonstrated_states(env, expert, n_states, self.seed)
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
        pi = check_actions(expert_actions, succ.shape[0], succ.shape[1])
        beta = beta_from_successor_values(succ, pi)
        self.result_ = solve_eq13(
            beta, penalty=self.penalty, solver=self.solver, method=self.method
        )
        self.successor_values_ = succ
        self.beta_ = beta
        self.expert_actions_ = pi
        self.alpha_ = self.result_.alpha
        self.degenerate_ = self.result_.degenerate
        self.reward_ = LinearReward(features, self.alpha_)
        return self
