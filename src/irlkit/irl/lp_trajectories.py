"""Trajectory-based LP IRL (NR00 section 5): only sampled trajectories, start states from D.

The value of a policy under basis ``phi_i`` from the start distribution, ``V_i(pi)``, is the mean
over ``m`` Monte Carlo trajectories of ``sum_{t<H} gamma^t phi_i(s_t)``. Starting from the expert
``pi*`` and a random policy, each iteration solves

    maximize  sum_j p( V(pi*) - V(pi_j) )   s.t. |alpha_i| <= 1,     V(pi) = sum_i alpha_i V_i(pi)

over the policies found so far (the sampled-state LP with one "state" per policy and one
alternative action, so the same solver and certificate apply), then asks the planner for the
policy optimal under the new reward and adds it.

Variance reduction (on by default, ``common_random_numbers``): every policy is evaluated from the
same ``m`` start states with the same noise stream, so the differences ``V(pi*) - V(pi_j)`` the LP
sees carry far less Monte Carlo noise than independent estimates would; the estimator of each
``V_i(pi)`` is unchanged.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from irlkit._progress import ProgressBar
from irlkit.envs.base import BatchedEnv, BatchedPolicy, FloatArray
from irlkit.features import FeatureMap
from irlkit.irl._estimator import Estimator, learned
from irlkit.irl.eq13 import SampledLPResult
from irlkit.irl.lp_sampled import solve_eq13
from irlkit.rewards import LinearReward

__all__ = [
    "Planner",
    "StartSampler",
    "TrajectoryLPIRL",
    "monte_carlo_values",
    "solve_trajectory_lp",
    "trajectory_beta",
]

StartSampler = Callable[[np.random.Generator, int], FloatArray]
Planner = Callable[[LinearReward], BatchedPolicy]


def monte_carlo_values(
    env: BatchedEnv,
    policy: BatchedPolicy,
    features: FeatureMap,
    starts: FloatArray,
    *,
    gamma: float,
    horizon: int,
    rng: np.random.Generator,
) -> FloatArray:
    """``(d,)``: the mean over trajectories from ``starts`` ``(m, n)`` of
    ``sum_{t<H} gamma^t phi(s_t)`` (one trajectory per start)."""
    from irlkit.values import rollout_values

    per_start = rollout_values(
        env, policy, features, starts, gamma=gamma, horizon=horizon, n_rollouts=1, rng=rng
    )
    return np.asarray(per_start.mean(axis=0), dtype=np.float64)


def trajectory_beta(values: FloatArray) -> FloatArray:
    """``(k - 1, 1, d)``: ``V(pi*) - V(pi_j)`` per basis, from values ``(k, d)`` (row 0 = expert).

    This is the sampled-state LP's ``beta`` with one "state" per compared policy and a single
    alternative, so :func:`irlkit.irl.lp_sampled.solve_eq13` solves NR00 section 5's LP.
    """
    V = np.asarray(values, dtype=np.float64)
    if V.ndim != 2 or V.shape[0] < 2:
        raise ValueError(
            f"values must have shape (k, d) with k >= 2 (the expert and one other policy); "
            f"got {V.shape}"
        )
    return (V[0][None, :] - V[1:])[:, None, :]


def solve_trajectory_lp(
    values: FloatArray, *, penalty: float = 2.0, solver: str = "structured"
) -> SampledLPResult:
    """NR00 section 5's LP over the policies with values ``(k, d)`` (row 0 the expert).

    ``result.margins[j, 0]`` is ``alpha @ (V(pi*) - V(pi_{j+1}))``; ``result.objective`` is
    ``sum_j p(margin_j)``. ``solver`` as in :func:`irlkit.irl.lp_sampled.solve_eq13`.
    """
    return solve_eq13(trajectory_beta(values), penalty=penalty, solver=solver)


@dataclass
class TrajectoryLPIRL(Estimator):
    """NR00 section 5 as an estimator.

    Args:
        gamma: discount (NR00's continuous grid: 0.9).
        horizon: steps per trajectory H (NR00: 30).
        n_trajectories: m, trajectories per policy evaluation (NR00: 5000).
        n_iterations: LP solves, each followed by one planner call (NR00's Fig. 5: 25).
        penalty: ``c`` of ``p(x) = min(x, c x)`` (NR00: 2).
        common_random_numbers: evaluate every policy from the same starts with the same noise
            stream (default); otherwise each evaluation draws fresh starts and noise.
        solver: ``"structured"`` (certified interior point, default) or ``"highs"``.
        seed: seeds start states, the dynamics' noise and the default random first policy.

    Attributes (after ``fit``):
        alpha_, reward_: the last LP's reward (its planner policy is ``policies_[-1]``).
        values_: ``(k, d)`` Monte Carlo value of every policy found (row 0 the expert, row 1 the
            random policy, then one row per iteration).
        policies_: the policies in the same order.
        history_: one dict per iteration: ``iteration``, ``alpha``, ``objective``,
            ``n_policies`` (policies compared with the expert in this LP), ``margins`` (their
            ``alpha @ (V(pi*) - V(pi_j))``), ``max_violation``, ``status``,
            ``new_policy_margin`` (the same for the planner's new policy: negative when it beats
            the expert under the LP's reward) and whatever ``callback`` returned.
        results_: the :class:`SampledLPResult` of every iteration.
    """

    gamma: float = 0.9
    horizon: int = 30
    n_trajectories: int = 5000
    n_iterations: int = 25
    penalty: float = 2.0
    common_random_numbers: bool = True
    solver: str = "structured"
    seed: int = 0

    alpha_: FloatArray = learned()
    reward_: LinearReward = learned()
    values_: FloatArray = learned()
    policies_: list[BatchedPolicy] = learned()
    history_: list[dict[str, Any]] = learned()
    results_: list[SampledLPResult] = learned()

    def _check(self) -> None:
        if not 0.0 < float(self.gamma) <= 1.0:
            raise ValueError(f"gamma must be in (0, 1]; got {self.gamma}")
        for name in ("horizon", "n_trajectories", "n_iterations"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1; got {value!r}")
        if not np.isfinite(self.penalty) or self.penalty < 1:
            raise ValueError(f"penalty must be a finite number >= 1; got {self.penalty}")

    def fit(
        self,
        env: BatchedEnv,
        expert: Any,
        features: FeatureMap,
        *,
        planner: Planner,
        start_sampler: StartSampler | None = None,
        initial_policy: BatchedPolicy | None = None,
        callback: Callable[[int, LinearReward, BatchedPolicy], dict[str, Any]] | None = None,
        progress: bool = False,
    ) -> TrajectoryLPIRL:
        """Run the iterations; ``planner(reward)`` returns a policy optimal for ``reward``.

        Args:
            env: the batched simulator the trajectories are drawn from.
            expert: the policy ``pi*`` whose reward is sought, or
                :class:`~irlkit.data.Demonstrations` (cloned into it, seeded by ``seed``).
            features: the reward basis ``phi`` (``d`` functions).
            planner: ``LinearReward -> policy`` optimal for that reward.
            start_sampler: ``(rng, m) -> (m, state_dim)`` start states from ``D``; default
                ``env.reset``.
            initial_policy: NR00's random first policy; default uniformly random actions seeded
                from ``seed`` (then fitting twice gives the same result).
            callback: ``(iteration, reward, new_policy) -> dict`` of extra per-iteration
                metrics (e.g. disagreement with the true optimal policy) stored in ``history_``.
            progress: show a rich progress bar over the iterations.
        """
        from irlkit.irl.inputs import behaviour_policy

        self._check()
        expert = behaviour_policy(env, expert, seed=self.seed)
        sampler: StartSampler = env.reset if start_sampler is None else start_sampler
        if initial_policy is None:
            from irlkit.policies import RandomPolicy

            initial_policy = RandomPolicy(env.n_actions, np.random.default_rng([self.seed, 1]))
        stream = np.random.default_rng(self.seed)

        def value_of(policy: BatchedPolicy) -> FloatArray:
            rng = np.random.default_rng(self.seed) if self.common_random_numbers else stream
            starts = np.asarray(sampler(rng, self.n_trajectories), dtype=np.float64)
            if starts.shape != (self.n_trajectories, env.state_dim):
                raise ValueError(
                    f"start_sampler returned shape {starts.shape}; expected "
                    f"({self.n_trajectories}, {env.state_dim})"
                )
            return monte_carlo_values(
                env, policy, features, starts, gamma=self.gamma, horizon=self.horizon, rng=rng
            )

        values = [value_of(expert), value_of(initial_policy)]
        self.policies_ = [expert, initial_policy]
        self.history_ = []
        self.results_ = []
        bar = ProgressBar(progress, "trajectory LP iterations", total=self.n_iterations)
        try:
            for it in range(1, self.n_iterations + 1):
                V = np.asarray(values)  # (k, d)
                res = solve_trajectory_lp(V, penalty=self.penalty, solver=self.solver)
                reward = LinearReward(features, res.alpha)
                new_policy = planner(reward)
                if not callable(new_policy):
                    raise ValueError(f"planner returned {new_policy!r}, which is not a policy")
                v_new = value_of(new_policy)
                record: dict[str, Any] = {
                    "iteration": it,
                    "alpha": res.alpha.tolist(),
                    "objective": res.objective,
                    "n_policies": V.shape[0] - 1,
                    "margins": res.margins[:, 0].tolist(),
                    "max_violation": res.max_violation,
                    "status": res.status,
                    "new_policy_margin": float((V[0] - v_new) @ res.alpha),
                }
                if callback is not None:
                    record.update(callback(it, reward, new_policy))
                self.history_.append(record)
                self.results_.append(res)
                self.policies_.append(new_policy)
                values.append(v_new)
                bar.step()
        finally:
            bar.close()
        self.values_ = np.asarray(values)
        self.alpha_ = self.results_[-1].alpha
        self.reward_ = LinearReward(features, self.alpha_)
        return self
