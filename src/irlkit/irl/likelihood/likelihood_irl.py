"""The likelihood version of eq. 13 as an estimator: the demonstrated pairs as Boltzmann choices
under the value basis of the cloned expert (:class:`LikelihoodIRL`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from irlkit._arrays import FloatArray, IntArray
from irlkit.envs.base import BatchedEnv, BatchedPolicy
from irlkit.features import FeatureMap
from irlkit.irl._estimator import Estimator, learned
from irlkit.irl.demo_methods import DemoPairs, clone_expert, demonstrated_pairs
from irlkit.irl.likelihood.cross_validation import cross_validate_l2
from irlkit.irl.likelihood.logit import fit_logit, logit_objective, logsumexp
from irlkit.irl.likelihood.priors import PRIORS, prior_matrix
from irlkit.irl.profile import ProfileIntervals, profile_intervals
from irlkit.rewards import LinearReward

__all__ = ["LikelihoodIRL"]


@dataclass
class LikelihoodIRL(Estimator):
    """The likelihood version of eq. 13 as an estimator (module docstring).

    ``fit(env, demos, features)`` clones the expert from ``demos`` (unless ``policy`` is given),
    computes the value basis at every successor of every demonstrated state by exact rollouts,
    and fits the logit. :meth:`fit_values` takes precomputed successor values.

    Args:
        gamma: discount of the value basis.
        temperature: ``T`` of the Boltzmann choice model.
        l2: precision of the Gaussian prior on ``alpha`` on the total log-likelihood, or
            ``"cv"`` (default): chosen by cross-validation over episodes (module docstring).
        prior: ``"ridge"`` (``||alpha||^2``) or ``"smooth"`` (:func:`prior_matrix`).
        cv_folds: folds of that cross-validation.
        horizon: rollout horizon (default NR00's ``H_eps`` for ``eps``).
        eps: tolerance of the default horizon.
        max_states: use at most this many demonstrated pairs (drawn by ``seed``); None: all.
        hidden: the cloned network's hidden widths.
        intervals: compute profile-likelihood intervals of every ``alpha_i``.
        level: their level.
        gtol: convergence tolerance of the scaled gradient.
        max_iter: Newton iterations.
        seed: seeds the clone and the subsample.

    Attributes (after fitting):
        alpha_, reward_: the reward weights and the :class:`LinearReward`.
        l2_: the prior precision used; cv_scores_: held-out mean log-likelihood of each value
            of :data:`L2_GRID` (None when ``l2`` was given).
        converged_: True exactly when the scaled gradient is at most ``gtol``.
        grad_norm_, n_iter_, nll_: the final scaled gradient, Newton iterations, penalised NLL.
        intervals_: :class:`~irlkit.irl.profile.ProfileIntervals` of ``alpha`` (or None).
        accuracy_: share of demonstrated pairs whose action is the most likely under the fit.
        mean_log_likelihood_: mean log-probability of the demonstrated actions (no penalty).
        successor_values_, actions_, pairs_: the inputs, ``policy_`` the expert used,
        clone_accuracy_: the clone's held-out accuracy (None when ``policy`` was given).
    """

    gamma: float = 0.99
    temperature: float = 1.0
    l2: float | str = "cv"
    prior: str = "ridge"
    cv_folds: int = 5
    horizon: int | None = None
    eps: float = 1e-3
    max_states: int | None = None
    hidden: tuple[int, ...] = (64, 64)
    intervals: bool = True
    level: float = 0.9
    gtol: float = 1e-8
    max_iter: int = 100
    seed: int = 0

    alpha_: FloatArray = learned()
    l2_: float = learned()
    cv_scores_: list[float] | None = learned()
    reward_: LinearReward = learned()
    converged_: bool = learned()
    grad_norm_: float = learned()
    n_iter_: int = learned()
    nll_: float = learned()
    intervals_: ProfileIntervals | None = learned()
    accuracy_: float = learned()
    mean_log_likelihood_: float = learned()
    successor_values_: FloatArray = learned()
    actions_: IntArray = learned()
    pairs_: DemoPairs | None = learned()
    policy_: BatchedPolicy | None = learned()
    clone_accuracy_: float | None = learned()

    def _check(self) -> None:
        if not self.temperature > 0:
            raise ValueError(f"temperature must be > 0; got {self.temperature}")
        if isinstance(self.l2, str):
            if self.l2 != "cv":
                raise ValueError(f"l2 must be a number > 0 or 'cv'; got {self.l2!r}")
        elif not self.l2 > 0:
            raise ValueError(f"l2 must be > 0 (it keeps the optimum finite); got {self.l2}")
        if not 0.0 <= self.gamma <= 1.0:
            raise ValueError(f"gamma must be in [0, 1]; got {self.gamma}")
        if self.prior not in PRIORS:
            raise ValueError(f"prior must be one of {PRIORS}; got {self.prior!r}")
        if self.max_states is not None and self.max_states < 1:
            raise ValueError(f"max_states must be >= 1 or None; got {self.max_states}")

    def fit(
        self,
        problem: BatchedEnv,
        expert: Any,
        features: FeatureMap,
        *,
        policy: BatchedPolicy | None = None,
        progress: bool = False,
    ) -> LikelihoodIRL:
        """Fit from the env ``problem`` and :class:`~irlkit.data.Demonstrations` of it (the
        ``expert``); returns ``self``."""
        from irlkit.values import successor_values

        env, demos = problem, expert
        self._check()
        pairs = demonstrated_pairs(demos, env)
        rng = np.random.default_rng(self.seed)
        if self.max_states is not None and len(pairs) > self.max_states:
            pick = np.sort(rng.choice(len(pairs), self.max_states, replace=False))
            pairs = DemoPairs(
                pairs.states[pick], pairs.actions[pick], pairs.episode[pick], pairs.t[pick]
            )
        clone_acc: float | None = None
        if policy is None:
            policy, clone_acc = clone_expert(demos, env, hidden=self.hidden, seed=self.seed)
        succ = successor_values(
            env,
            policy,
            features,
            pairs.states,
            gamma=self.gamma,
            horizon=self.horizon,
            eps=self.eps,
            progress=progress,
        )
        self.fit_values(succ, pairs.actions, features, groups=pairs.episode)
        self.pairs_ = pairs
        self.policy_ = policy
        self.clone_accuracy_ = clone_acc
        return self

    def fit_values(
        self,
        successor_values: FloatArray,
        actions: IntArray,
        features: FeatureMap,
        *,
        groups: IntArray | None = None,
    ) -> LikelihoodIRL:
        """Fit from successor values ``(n, A, d)`` and the demonstrated actions ``(n,)``.

        ``groups`` ``(n,)``: the episode of each pair, needed by ``l2="cv"``."""
        self._check()
        succ = np.asarray(successor_values, dtype=np.float64)
        if succ.ndim != 3 or succ.shape[2] != features.n_features:
            raise ValueError(
                f"successor_values has shape {succ.shape}; expected (n, A, "
                f"{features.n_features}) for this basis"
            )
        if not np.all(np.isfinite(succ)):
            raise ValueError("successor_values has NaN or infinite entries")
        n, A, _ = succ.shape
        a = np.asarray(actions)
        if a.shape != (n,) or (n and not np.issubdtype(a.dtype, np.integer)):
            raise ValueError(f"actions must be ({n},) integers; got {a.dtype} {a.shape}")
        a = a.astype(np.int64)
        if n == 0:
            raise ValueError("no demonstrated pair to fit")
        if np.any((a < 0) | (a >= A)):
            i = int(np.argmax((a < 0) | (a >= A)))
            raise ValueError(f"actions[{i}] = {a[i]} is not in range({A})")
        x = self.gamma * succ / self.temperature
        x = x - x.mean(axis=1, keepdims=True)  # the logit is blind to per-state shifts
        P = prior_matrix(features, self.prior)
        self.cv_scores_ = None
        if isinstance(self.l2, str):
            if groups is None:
                raise ValueError("l2='cv' needs groups (the episode of each pair)")
            grp = np.asarray(groups)
            if grp.shape != (n,):
                raise ValueError(f"groups has shape {grp.shape}; expected ({n},)")
            l2, self.cv_scores_ = cross_validate_l2(
                x, a, grp, folds=self.cv_folds, prior=P, gtol=self.gtol, max_iter=self.max_iter
            )
        else:
            l2 = float(self.l2)
        self.l2_ = l2
        fit = fit_logit(x, a, l2=l2, prior=P, gtol=self.gtol, max_iter=self.max_iter)
        self.alpha_ = fit.alpha
        self.reward_ = LinearReward(features, fit.alpha)
        self.converged_ = fit.converged
        self.grad_norm_ = fit.grad_norm
        self.n_iter_ = fit.n_iter
        self.nll_ = fit.nll
        z = x @ fit.alpha
        logp = z - logsumexp(z, axis=1, keepdims=True)
        self.mean_log_likelihood_ = float(np.mean(logp[np.arange(n), a]))
        self.accuracy_ = float(np.mean(np.argmax(z, axis=1) == a))
        self.successor_values_ = succ
        self.actions_ = a
        self.pairs_ = None
        self.policy_ = None
        self.clone_accuracy_ = None
        self.intervals_ = None
        if self.intervals:

            def objective(alpha: FloatArray) -> tuple[float, FloatArray]:
                f, g, _ = logit_objective(x, a, alpha, l2, P, hessian=False)
                return f, g

            box = 10.0 * max(1.0, float(np.max(np.abs(fit.alpha))))
            self.intervals_ = profile_intervals(
                objective, fit.alpha, np.eye(fit.alpha.size), level=self.level, box=box
            )
        return self
