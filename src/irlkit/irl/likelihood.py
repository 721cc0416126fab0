"""The likelihood version of eq. 13: demonstrated choices as Boltzmann-rational, a convex logit.

Eq. 13 asks that every demonstrated action be the best one under the expert's values; a person's
choices are not, and each mistake then breaks a constraint. Here each demonstrated pair
``(s, a)`` is a noisy choice instead::

    P(a | s) = exp(Q(s, a) / T) / sum_b exp(Q(s, b) / T),
    Q(s, a) = R(s) + gamma * V^pi(next(s, a)) = alpha @ (phi(s) + gamma * V_basis(next(s, a)))

with ``T`` the ``temperature`` and ``V_basis`` the value basis of the expert ``pi`` (the policy
cloned from the demonstrations unless one is given) at each action's successor, the very
``(n, A, d)`` array eq. 13 is built from (:func:`irlkit.values.successor_values`). ``R(s)`` is
common to every action of ``s`` and cancels, so the logits are ``alpha @ x_sa`` with
``x_sa = gamma * V_basis(next(s, a)) / T``: a multinomial logit, whose negative log-likelihood is
convex in ``alpha``. A demonstrated mistake then costs likelihood rather than feasibility.

**Regulariser.** ``alpha`` gets a Gaussian prior of precision ``l2`` on the *total*
log-likelihood, ``l2 / 2 * ||alpha||^2``: it keeps the optimum finite when the choices are
separable (a perfect demonstrator) and makes the objective strictly convex, so the optimum is
unique. ``l2="cv"`` (the default) chooses it from :data:`L2_GRID` by ``cv_folds``-fold
cross-validation over *episodes* (whole episodes are held out, since the steps of an episode are
not independent choices): the value with the best held-out mean log-likelihood, then refitted on
everything. On a person's play this matters: with a weak prior the fit explains the noise of held
keys and late reactions with cell-by-cell rewards that do not carry to other episodes (measured on
20 human-like MountainCar episodes: held-out log-likelihood -1.083 per step at ``l2 = 0.1``,
-0.939 at the chosen 1000, and only the latter's reward reaches the goal when re-optimised).
``temperature`` only rescales ``alpha`` (``alpha / T`` is what the data pin); it is kept for users
who want ``alpha`` in a known scale. Rewards are judged by behaviour and EPIC, both blind to
positive scale.

**Solver.** Newton's method on the exact gradient and Hessian (``sum_s Cov_p(x_s) + l2 I``) with
a backtracking line search (scipy's ``trust-exact`` would do the same with more bookkeeping).
``converged_`` is True exactly when the largest entry of the penalised gradient, divided by the
number of demonstrated pairs, is at most ``gtol``.

**Intervals.** With ``intervals=True`` (the default), ``intervals_`` holds profile-likelihood
intervals of every ``alpha_i`` at ``level`` (:func:`irlkit.irl.profile.profile_intervals`, as the
activity analysis computes them).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.special import logsumexp

from irlkit._arrays import FloatArray, IntArray
from irlkit.envs.base import BatchedEnv, BatchedPolicy
from irlkit.features import FeatureMap
from irlkit.irl.demo_methods import DemoPairs, clone_expert, demonstrated_pairs
from irlkit.irl.profile import ProfileIntervals, profile_intervals
from irlkit.rewards import LinearReward

__all__ = [
    "L2_GRID",
    "LikelihoodIRL",
    "LogitFit",
    "cross_validate_l2",
    "fit_logit",
    "logit_objective",
    "prior_matrix",
]

#: The prior precisions ``l2="cv"`` chooses from.
L2_GRID = (0.1, 1.0, 10.0, 100.0, 1e3, 1e4, 1e5)


def logit_objective(
    x: FloatArray,
    actions: IntArray,
    alpha: FloatArray,
    l2: float,
    prior: FloatArray | None = None,
    *,
    hessian: bool = True,
) -> tuple[float, FloatArray, FloatArray | None]:
    """The penalised negative log-likelihood of the logit, its gradient and its Hessian.

    ``x`` ``(n, A, d)`` are the logit features, ``actions`` ``(n,)`` the chosen actions; the
    penalty is ``l2 / 2 * alpha @ prior @ alpha`` (``prior`` the identity when None). The
    Hessian is None when ``hessian`` is False.
    """
    n, A, d = x.shape
    P = np.eye(d) if prior is None else prior
    z = x @ alpha  # (n, A)
    lse = logsumexp(z, axis=1)
    p = np.exp(z - lse[:, None])
    rows = np.arange(n)
    chosen = x[rows, actions]  # (n, d)
    f = float(np.sum(lse) - np.sum(z[rows, actions]) + 0.5 * l2 * alpha @ P @ alpha)
    mean = np.einsum("na,nad->nd", p, x)
    g = mean.sum(axis=0) - chosen.sum(axis=0) + l2 * (P @ alpha)
    if not hessian:
        return f, g, None
    flat = x.reshape(n * A, d)
    second = (flat * p.reshape(n * A, 1)).T @ flat
    H = second - mean.T @ mean + l2 * P
    return f, g, H


#: The priors on ``alpha``: its squared norm, or the squared differences of neighbouring cells.
PRIORS = ("ridge", "smooth")
#: The share of the ridge kept in the smooth prior (so the constant direction stays finite).
SMOOTH_RIDGE = 1e-2


def prior_matrix(features: Any, prior: str) -> FloatArray:
    """The ``(d, d)`` matrix ``P`` of the penalty ``l2 / 2 * alpha @ P @ alpha``.

    ``"ridge"``: the identity. ``"smooth"``: for a step grid (a feature map with ``edges``), the
    graph Laplacian of the cells' grid (``sum`` over neighbouring cells of ``(alpha_i -
    alpha_j)^2``) plus ``SMOOTH_RIDGE`` times the identity: a Gaussian Markov random field that
    lets the reward's level float and asks that it vary slowly from cell to cell. A constant
    reward is the smoothest of all, so on tasks whose reward is a constant per step (MountainCar,
    Acrobot) this prior leans towards the truth: say so when reporting with it. Other feature
    maps get the ridge.
    """
    d = int(features.n_features)
    if prior == "ridge":
        return np.eye(d)
    if prior != "smooth":
        raise ValueError(f"prior must be one of {PRIORS}; got {prior!r}")
    edges = getattr(features, "edges", None)
    if edges is None:
        return np.eye(d)
    shape = tuple(len(e) - 1 for e in edges)
    if int(np.prod(shape)) != d:
        return np.eye(d)
    idx = np.arange(d).reshape(shape)
    L = np.zeros((d, d))
    for axis in range(len(shape)):
        a = np.take(idx, np.arange(shape[axis] - 1), axis=axis).ravel()
        b = np.take(idx, np.arange(1, shape[axis]), axis=axis).ravel()
        np.add.at(L, (a, a), 1.0)
        np.add.at(L, (b, b), 1.0)
        np.add.at(L, (a, b), -1.0)
        np.add.at(L, (b, a), -1.0)
    return L + SMOOTH_RIDGE * np.eye(d)


@dataclass(frozen=True)
class LogitFit:
    """Newton's answer: ``alpha``, the objective, the scaled gradient norm, iterations."""

    alpha: FloatArray
    nll: float
    grad_norm: float
    n_iter: int
    converged: bool


def _with_hessian(
    out: tuple[float, FloatArray, FloatArray | None],
) -> tuple[float, FloatArray, FloatArray]:
    f, g, H = out
    assert H is not None
    return f, g, H


def fit_logit(
    x: FloatArray,
    actions: IntArray,
    *,
    l2: float,
    prior: FloatArray | None = None,
    gtol: float = 1e-8,
    max_iter: int = 100,
) -> LogitFit:
    """Minimise :func:`logit_objective` by damped Newton steps from ``alpha = 0``."""
    n, _, d = x.shape
    alpha = np.zeros(d)
    f, g, H = _with_hessian(logit_objective(x, actions, alpha, l2, prior))
    scale = max(1, n)
    it = 0
    while it < max_iter and np.max(np.abs(g)) / scale > gtol:
        it += 1
        try:
            step = -np.linalg.solve(H, g)
        except np.linalg.LinAlgError:
            step = -np.linalg.lstsq(H, g, rcond=None)[0]
        slope = float(g @ step)
        if slope >= 0:  # not a descent direction (numerically singular Hessian): gradient step
            step, slope = -g, -float(g @ g)
        t = 1.0
        while True:
            cand = alpha + t * step
            fc = logit_objective(x, actions, cand, l2, prior, hessian=False)[0]
            if fc <= f + 1e-4 * t * slope or t < 1e-12:
                break
            t *= 0.5
        if t < 1e-12:
            break
        alpha = cand
        f, g, H = _with_hessian(logit_objective(x, actions, alpha, l2, prior))
    gn = float(np.max(np.abs(g)) / scale)
    return LogitFit(alpha=alpha, nll=f, grad_norm=gn, n_iter=it, converged=bool(gn <= gtol))


def cross_validate_l2(
    x: FloatArray,
    actions: IntArray,
    groups: IntArray,
    *,
    grid: tuple[float, ...] = L2_GRID,
    folds: int = 5,
    prior: FloatArray | None = None,
    gtol: float = 1e-8,
    max_iter: int = 100,
) -> tuple[float, list[float]]:
    """``(best l2, held-out mean log-likelihood per grid value)``: ``folds``-fold
    cross-validation with whole groups (episodes) held out; fold ``k`` holds the groups whose
    rank among the distinct groups is ``k`` mod ``folds``. Ties go to the larger ``l2``."""
    uniq, rank = np.unique(groups, return_inverse=True)
    k = min(int(folds), uniq.size)
    if k < 2:
        raise ValueError(
            f"cross-validating l2 needs at least 2 episodes; got {uniq.size} (give l2 a value)"
        )
    fold = rank % k
    n = x.shape[0]
    scores = []
    for l2 in grid:
        total = 0.0
        for j in range(k):
            test = fold == j
            fit = fit_logit(
                x[~test], actions[~test], l2=l2, prior=prior, gtol=gtol, max_iter=max_iter
            )
            z = x[test] @ fit.alpha
            logp = z - logsumexp(z, axis=1, keepdims=True)
            total += float(np.sum(logp[np.arange(int(test.sum())), actions[test]]))
        scores.append(total / n)
    best = max(range(len(grid)), key=lambda i: (scores[i], grid[i]))
    return float(grid[best]), scores


@dataclass
class LikelihoodIRL:
    """The likelihood version of eq. 13 as an estimator (module docstring).

    ``fit(demos, env, features)`` clones the expert from ``demos`` (unless ``policy`` is given),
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

    alpha_: FloatArray = field(init=False, repr=False)
    l2_: float = field(init=False, repr=False)
    cv_scores_: list[float] | None = field(init=False, repr=False)
    reward_: LinearReward = field(init=False, repr=False)
    converged_: bool = field(init=False, repr=False)
    grad_norm_: float = field(init=False, repr=False)
    n_iter_: int = field(init=False, repr=False)
    nll_: float = field(init=False, repr=False)
    intervals_: ProfileIntervals | None = field(init=False, repr=False)
    accuracy_: float = field(init=False, repr=False)
    mean_log_likelihood_: float = field(init=False, repr=False)
    successor_values_: FloatArray = field(init=False, repr=False)
    actions_: IntArray = field(init=False, repr=False)
    pairs_: DemoPairs | None = field(init=False, repr=False)
    policy_: BatchedPolicy | None = field(init=False, repr=False)
    clone_accuracy_: float | None = field(init=False, repr=False)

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
        demos: Any,
        env: BatchedEnv,
        features: FeatureMap,
        *,
        policy: BatchedPolicy | None = None,
        progress: bool = False,
    ) -> LikelihoodIRL:
        """Fit from :class:`~irlkit.data.Demonstrations` of ``env``; returns ``self``."""
        from irlkit.values import successor_values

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
