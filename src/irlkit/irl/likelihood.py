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

**Under the planner's values.** :class:`GridLikelihoodIRL` (``--method mlirl``) takes ``Q`` from
the planner's grid model under the reward being fitted instead of the clone's (maximum-likelihood
IRL, Babes-Vroman et al. 2011), the demonstrated key changes as the choices, a reaction delay, the
level of the reward left free by the prior (:func:`level_free_prior`) and the prior's precision
by the one-standard-error rule (:func:`cross_validate_l2`). Measured on 20 human-like MountainCar
episodes it gives a reward whose planner reaches the goal from every start, where the clone's
values gave none; with little data the prior leaves a nearly constant cost per step (the task's
own shape), with more data (100 episodes) the fit explains the demonstrator's systematic
departures from the optimum by cell-to-cell reward again.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from irlkit._arrays import FloatArray, IntArray
from irlkit.envs.base import BatchedEnv, BatchedPolicy, run_episodes
from irlkit.features import FeatureMap
from irlkit.irl.demo_methods import (
    DemoPairs,
    clone_expert,
    demonstrated_pairs,
    demonstrated_starts,
)
from irlkit.irl.profile import ProfileIntervals, profile_intervals
from irlkit.rewards import LinearReward

BoolArray = NDArray[np.bool_]

__all__ = [
    "CHOICES",
    "FIRST_KEYS",
    "GOALS",
    "KEY_BIAS_PRIOR",
    "L2_GRID",
    "LAG_GRID",
    "LAPSE_START",
    "LU_MAX_DIMS",
    "DecisionEvents",
    "GridLikelihoodIRL",
    "LapseFit",
    "LikelihoodIRL",
    "LogitFit",
    "cross_validate_l2",
    "decision_events",
    "fit_lapse_logit",
    "fit_logit",
    "grid_basis_q",
    "grid_basis_values",
    "interpolate_basis_q",
    "lapse_log_likelihood",
    "lapse_objective",
    "level_free_prior",
    "logit_objective",
    "prior_matrix",
]


def logsumexp(z: FloatArray, axis: int = -1, keepdims: bool = False) -> FloatArray:
    """``log sum exp`` along ``axis`` (entries of ``-inf`` allowed, not a whole row of them):
    scipy's without its per-call overhead, which dominates on the logit's small arrays."""
    m = np.max(z, axis=axis, keepdims=True)
    out = m + np.log(np.sum(np.exp(z - m), axis=axis, keepdims=True))
    return np.asarray(out if keepdims else np.squeeze(out, axis=axis), dtype=np.float64)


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
    mask: BoolArray | None = None,
    weights: FloatArray | None = None,
) -> tuple[float, FloatArray, FloatArray | None]:
    """The penalised negative log-likelihood of the logit, its gradient and its Hessian.

    ``x`` ``(n, A, d)`` are the logit features, ``actions`` ``(n,)`` the chosen actions; the
    penalty is ``l2 / 2 * alpha @ prior @ alpha`` (``prior`` the identity when None). ``mask``
    ``(n, A)``: the actions open to each choice (None: all; the chosen one must be open).
    ``weights`` ``(n,)``: each choice's weight in the log-likelihood (None: 1 each; e.g. the
    posterior weights of an EM step for a mixture). The Hessian is None when ``hessian`` is False.
    """
    n, A, d = x.shape
    P = np.eye(d) if prior is None else prior
    z = x @ alpha  # (n, A)
    if mask is not None:
        z = np.where(mask, z, -np.inf)
    lse = logsumexp(z, axis=1)
    p = np.exp(z - lse[:, None])
    rows = np.arange(n)
    chosen = x[rows, actions]  # (n, d)
    mean = np.einsum("na,nad->nd", p, x)
    if weights is None:
        f = float(np.sum(lse) - np.sum(z[rows, actions]) + 0.5 * l2 * alpha @ P @ alpha)
        g = mean.sum(axis=0) - chosen.sum(axis=0) + l2 * (P @ alpha)
    else:
        w = np.asarray(weights, dtype=np.float64)
        f = float(w @ (lse - z[rows, actions]) + 0.5 * l2 * alpha @ P @ alpha)
        g = w @ (mean - chosen) + l2 * (P @ alpha)
    if not hessian:
        return f, g, None
    flat = x.reshape(n * A, d)
    if weights is None:
        second = (flat * p.reshape(n * A, 1)).T @ flat
        H = second - mean.T @ mean + l2 * P
    else:
        second = (flat * (p * w[:, None]).reshape(n * A, 1)).T @ flat
        H = second - (mean * w[:, None]).T @ mean + l2 * P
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
    mask: BoolArray | None = None,
    weights: FloatArray | None = None,
    alpha0: FloatArray | None = None,
) -> LogitFit:
    """Minimise :func:`logit_objective` by damped Newton steps from ``alpha0`` (default 0).

    ``weights``: as :func:`logit_objective`; the gradient is scaled by their sum (by ``n``
    when None) in the convergence test."""
    n, _, d = x.shape
    alpha = np.zeros(d) if alpha0 is None else np.array(alpha0, dtype=np.float64)

    def objective(t: FloatArray, hessian: bool = True) -> tuple[float, FloatArray, Any]:
        return logit_objective(
            x, actions, t, l2, prior, hessian=hessian, mask=mask, weights=weights
        )

    f, g, H = _with_hessian(objective(alpha))
    scale = max(1.0, float(n) if weights is None else float(np.sum(weights)))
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
            fc = objective(cand, hessian=False)[0]
            if fc <= f + 1e-4 * t * slope or t < 1e-12:
                break
            t *= 0.5
        if t < 1e-12:
            break
        alpha = cand
        f, g, H = _with_hessian(objective(alpha))
    gn = float(np.max(np.abs(g)) / scale)
    return LogitFit(alpha=alpha, nll=f, grad_norm=gn, n_iter=it, converged=bool(gn <= gtol))


def _open_counts(mask: BoolArray | None, n: int, A: int) -> FloatArray:
    return np.full(n, float(A)) if mask is None else mask.sum(axis=1).astype(np.float64)


def _per_choice(lapse: Any, kinds: IntArray | None, n: int) -> FloatArray:
    """``(n,)`` each choice's lapse rate from one rate or one per kind."""
    rates = np.atleast_1d(np.asarray(lapse, dtype=np.float64))
    if kinds is None:
        if rates.size != 1:
            raise ValueError(f"{rates.size} lapse rates need kinds (the kind of each choice)")
        return np.full(n, float(rates[0]))
    k = np.asarray(kinds)
    if k.shape != (n,) or (n and (k.min() < 0 or k.max() >= rates.size)):
        raise ValueError(f"kinds must be ({n},) integers in range({rates.size})")
    return np.asarray(rates[k], dtype=np.float64)


def lapse_log_likelihood(
    x: FloatArray,
    actions: IntArray,
    alpha: FloatArray,
    lapse: Any,
    mask: BoolArray | None = None,
    kinds: IntArray | None = None,
) -> FloatArray:
    """``(n,)``: ``log P(a_i | s_i)`` of the logit with lapses,
    ``P = (1 - e_i) * softmax(x_i @ alpha)[a_i] + e_i / k_i`` over the ``k_i`` open actions
    (``mask`` as :func:`logit_objective`), ``e_i`` the lapse rate (one number, or one per kind
    with ``kinds`` ``(n,)`` the kind of each choice). A rate of 0 is the plain logit, exactly."""
    n, A, _ = x.shape
    z = x @ np.asarray(alpha, dtype=np.float64)
    if mask is not None:
        z = np.where(mask, z, -np.inf)
    logp = (z - logsumexp(z, axis=1, keepdims=True))[np.arange(n), actions]
    eps = _per_choice(lapse, kinds, n)
    if not np.any(eps):
        return np.asarray(logp, dtype=np.float64)
    k = _open_counts(mask, n, A)
    with np.errstate(divide="ignore"):
        out = np.logaddexp(np.log1p(-eps) + logp, np.log(eps / k))
    return np.asarray(out, dtype=np.float64)


@dataclass(frozen=True)
class LapseFit:
    """:func:`fit_lapse_logit`'s answer: ``alpha``, the lapse rate of each kind of choice
    (``(K,)``), the penalised negative log-likelihood, the scaled projected gradient,
    iterations, and whether it converged."""

    alpha: FloatArray
    lapse: FloatArray
    nll: float
    grad_norm: float
    n_iter: int
    converged: bool


#: The lapse rate an estimate starts from (inside ``(0, 1)``, where its gradient is informative).
LAPSE_START = 0.05


def lapse_objective(
    x: FloatArray,
    actions: IntArray,
    alpha: FloatArray,
    lapse: Any,
    l2: float,
    prior: FloatArray | None = None,
    *,
    mask: BoolArray | None = None,
    kinds: IntArray | None = None,
) -> tuple[float, FloatArray, FloatArray]:
    """``(f, df/dalpha, df/dlapse)``: the penalised negative log-likelihood of the logit with
    lapses (:func:`lapse_log_likelihood`) plus ``l2 / 2 * alpha @ prior @ alpha``; the last
    has one entry per lapse rate."""
    n, A, d = x.shape
    P = np.eye(d) if prior is None else prior
    rates = np.atleast_1d(np.asarray(lapse, dtype=np.float64))
    eps = _per_choice(rates, kinds, n)
    z = x @ alpha
    if mask is not None:
        z = np.where(mask, z, -np.inf)
    lse = logsumexp(z, axis=1)
    prob = np.exp(z - lse[:, None])
    rows = np.arange(n)
    logp = z[rows, actions] - lse
    p = np.exp(logp)
    k = _open_counts(mask, n, A)
    with np.errstate(divide="ignore"):  # in logs: a choice the logit all but rules out
        keep, lapsed = np.log1p(-eps) + logp, np.log(eps / k)
    loglike = np.logaddexp(keep, lapsed)
    f = float(-np.sum(loglike) + 0.5 * l2 * alpha @ P @ alpha)
    r = np.exp(keep - loglike)  # the posterior share of each choice that is not a lapse
    mean = np.einsum("na,nad->nd", prob, x)
    g = r @ (mean - x[rows, actions]) + l2 * (P @ alpha)
    per = -(1.0 / k - p) * np.exp(-loglike)
    g_lapse = (
        np.array([per.sum()])
        if kinds is None
        else np.bincount(np.asarray(kinds), weights=per, minlength=rates.size)
    )
    return f, g, np.asarray(g_lapse, dtype=np.float64)


def fit_lapse_logit(
    x: FloatArray,
    actions: IntArray,
    *,
    l2: float,
    prior: FloatArray | None = None,
    lapse: Any = None,
    kinds: IntArray | None = None,
    gtol: float = 1e-8,
    max_iter: int = 100,
    mask: BoolArray | None = None,
) -> LapseFit:
    """The logit with lapses: ``alpha`` and the lapse rates by penalised maximum likelihood.

    Each choice is, with probability ``e``, uniform over its open actions (a lapse of
    attention, a slip of the finger), and otherwise the logit's Boltzmann choice: the lapse
    model of psychophysics and of human choice data (Wichmann & Hill 2001, "The psychometric
    function: I. Fitting, sampling, and goodness of fit"). A choice no reward explains then
    costs at most ``log(e / k)`` instead of pulling ``alpha`` towards it.

    ``lapse``: one entry per kind of choice (``kinds`` ``(n,)`` integers in ``range(K)``; no
    ``kinds``: one kind), or one entry for all; ``None`` is estimated, a number in ``[0, 1)`` is
    held fixed. The estimated rates are found jointly with ``alpha`` by L-BFGS-B on the exact
    gradient, bounded to ``[0, 1]``, started from the plain logit's ``alpha``
    (:func:`fit_logit`) and :data:`LAPSE_START`. The mixture is not convex (a local optimum is
    possible; the start is the lapse-free answer, and when the other rates are 0 the answer is
    never worse than it: the lapse-free fit is returned if it is). Every rate fixed at 0 is
    :func:`fit_logit`
    itself (the same call, the same answer). ``converged`` is True exactly when the largest
    entry of the projected gradient (in ``alpha`` and the rates) divided by ``n`` is at most
    ``gtol``."""
    from scipy.optimize import minimize

    n, _, d = x.shape
    if isinstance(lapse, (list, tuple)):
        spec = list(lapse)
        K = len(spec) if kinds is not None else 1
    else:
        K = 1 if kinds is None else int(np.max(kinds, initial=-1)) + 1
        spec = [lapse] * K
    if len(spec) != K:
        raise ValueError(f"lapse has {len(spec)} entries for {K} kinds of choice")
    for e in spec:
        if e is not None and not 0.0 <= float(e) < 1.0:
            raise ValueError(f"a lapse rate must be in [0, 1) or None (estimated); got {e}")
    plain = fit_logit(x, actions, l2=l2, prior=prior, gtol=gtol, max_iter=max_iter, mask=mask)
    if all(e is not None and float(e) == 0.0 for e in spec):
        return LapseFit(
            plain.alpha, np.zeros(K), plain.nll, plain.grad_norm, plain.n_iter, plain.converged
        )
    free = np.array([e is None for e in spec])
    rates0 = np.array([LAPSE_START if e is None else float(e) for e in spec])
    scale = float(max(1, n))

    def unpack(theta: FloatArray) -> tuple[FloatArray, FloatArray]:
        rates = rates0.copy()
        rates[free] = theta[d:]
        return theta[:d], rates

    def fun(theta: FloatArray) -> tuple[float, FloatArray]:
        alpha, rates = unpack(theta)
        f, g, g_eps = lapse_objective(x, actions, alpha, rates, l2, prior, mask=mask, kinds=kinds)
        return f / scale, np.append(g, g_eps[free]) / scale

    res = minimize(
        fun, np.append(plain.alpha, rates0[free]), jac=True, method="L-BFGS-B",
        bounds=[(None, None)] * d + [(0.0, 1.0)] * int(free.sum()),
        options={"maxiter": 50 * max_iter, "ftol": 0.0, "gtol": 0.1 * gtol},
    )  # fmt: skip
    alpha, rates = unpack(np.asarray(res.x, dtype=np.float64))
    f, g, g_eps = lapse_objective(x, actions, alpha, rates, l2, prior, mask=mask, kinds=kinds)
    if not np.any(rates0[~free]) and plain.nll < f:  # never worse than no lapse at all
        alpha, rates = plain.alpha, np.where(free, 0.0, rates0)
        f, g, g_eps = lapse_objective(x, actions, alpha, rates, l2, prior, mask=mask, kinds=kinds)
    # projected: a rate at a bound counts only a push into the box; a fixed rate not at all
    g_eps = np.where(rates <= 0.0, np.minimum(g_eps, 0.0), g_eps)
    g_eps = np.where(rates >= 1.0, np.maximum(g_eps, 0.0), g_eps)
    g_eps = np.where(free, g_eps, 0.0)
    gn = float(max(np.max(np.abs(g)), np.max(np.abs(g_eps), initial=0.0)) / scale)
    return LapseFit(alpha, rates, f, gn, int(res.nit), bool(gn <= gtol))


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
    mask: BoolArray | None = None,
    rule: str = "best",
    lapse: Any = 0.0,
    kinds: IntArray | None = None,
) -> tuple[float, list[float]]:
    """``(chosen l2, held-out mean log-likelihood per grid value)``: ``folds``-fold
    cross-validation with whole groups (episodes) held out; fold ``k`` holds the groups whose
    rank among the distinct groups is ``k`` mod ``folds``. ``mask``: the actions open to each
    choice (:func:`logit_objective`).

    ``rule="best"``: the value of the best score (ties to the larger ``l2``). ``rule="1se"``:
    the largest ``l2`` whose score is within one standard error of the best (the standard error
    of the best value's mean over the folds, ``sd / sqrt(folds)`` of the folds' per-choice
    means): the one-standard-error rule (Breiman et al. 1984; Hastie, Tibshirani & Friedman
    2009, section 7.10; ``cv.glmnet``'s ``lambda.1se``), the most regularised fit the data
    cannot tell from the best.

    ``lapse``, ``kinds``: the logit with lapses (:func:`fit_lapse_logit`: None estimates a rate
    on each fold's training episodes, a number holds it fixed; 0, the default, is the plain
    logit), scored by its own held-out log-likelihood."""
    if rule not in ("best", "1se"):
        raise ValueError(f"rule must be 'best' or '1se'; got {rule!r}")
    uniq, rank = np.unique(groups, return_inverse=True)
    k = min(int(folds), uniq.size)
    if k < 2:
        raise ValueError(
            f"cross-validating l2 needs at least 2 episodes; got {uniq.size} (give l2 a value)"
        )
    fold = rank % k
    n = x.shape[0]
    scores, ses = [], []
    for l2 in grid:
        total = 0.0
        per_fold = []
        for j in range(k):
            test = fold == j
            keep = None if mask is None else mask[~test]
            fit = fit_lapse_logit(
                x[~test], actions[~test], l2=l2, prior=prior, lapse=lapse,
                kinds=None if kinds is None else kinds[~test], gtol=gtol, max_iter=max_iter,
                mask=keep,
            )  # fmt: skip
            held_kinds = None if kinds is None else kinds[test]
            held_mask = None if mask is None else mask[test]
            logp = lapse_log_likelihood(
                x[test], actions[test], fit.alpha, fit.lapse, held_mask, held_kinds
            )
            held = float(np.sum(logp))
            total += held
            per_fold.append(held / max(1, int(test.sum())))
        scores.append(total / n)
        ses.append(float(np.std(per_fold, ddof=1) / np.sqrt(k)))
    best = max(range(len(grid)), key=lambda i: (scores[i], grid[i]))
    if rule == "1se":
        ok = [i for i in range(len(grid)) if scores[i] >= scores[best] - ses[best]]
        best = max(ok, key=lambda i: grid[i])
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


def level_free_prior(features: Any, states: FloatArray, *, level: float = 1e-4) -> FloatArray:
    """The ``(d, d)`` matrix ``P`` of a ridge that leaves the reward's level (nearly) free.

    ``P = (I - U) + level * U`` with ``U`` the projector on the constant direction ``c`` of the
    basis over ``states`` (:func:`irlkit.features.constant_direction`: the weights whose reward
    is 1 everywhere). The penalty ``l2 / 2 * alpha @ P @ alpha`` is then the usual ridge on the
    part of ``alpha`` that varies the reward between states, and ``level`` times weaker on the
    part that shifts it by a constant: the intercept of a regression, left (almost) unpenalised
    as is customary (Hastie, Tibshirani & Friedman 2009, section 3.4.1), the small ``level``
    keeping the optimum finite when the choices are separable. A constant reward still has to
    be *chosen* by the data: in a task that ends, a constant cost per step makes the quicker
    actions the likelier ones, a constant gain the slower ones. A basis that cannot represent
    a constant (RMS residual above 1e-6) gets the plain ridge.
    """
    from irlkit.features import constant_direction

    d = int(features.n_features)
    if not level > 0:
        raise ValueError(f"level must be > 0; got {level}")
    c, residual = constant_direction(features, states)
    if residual > 1e-6 or not np.any(c):
        return np.eye(d)
    u = c / np.linalg.norm(c)
    U = np.outer(u, u)
    return np.asarray(np.eye(d) - U + level * U, dtype=np.float64)


#: ``grid_basis_q`` solves by sparse LU on grids of at most this many dimensions, otherwise by
#: BiCGSTAB (the LU's fill-in grows fast with the dimension: a 15^4 Acrobot grid needs gigabytes).
LU_MAX_DIMS = 2


def grid_basis_values(
    model: Any,
    features: Any,
    policy: FloatArray,
    *,
    gamma: float,
    rtol: float = 1e-10,
    guess: FloatArray | None = None,
) -> FloatArray:
    """``(N, d)``: the value basis ``V_b = phi + gamma T_pi V_b`` at the nodes of a
    ``GridModel`` under a node policy, solved exactly: one sparse LU on grids of at most
    :data:`LU_MAX_DIMS` dimensions, else BiCGSTAB per basis function to relative residual
    ``rtol`` (RuntimeError if it fails), started from ``guess`` (``(N, d)``, e.g. the basis under
    the last policy) when given. ``policy`` is ``(N,)`` actions or ``(A, N)`` probabilities.
    Terminal nodes pay nothing (``phi = 0`` there)."""
    import scipy.sparse as sp
    from scipy.sparse.linalg import bicgstab, splu

    grid = model.grid
    N = grid.n_nodes
    Phi = model.node_features(features)
    P = model.policy_transitions(policy)
    if guess is not None and np.shape(guess) != Phi.shape:
        raise ValueError(f"guess has shape {np.shape(guess)}; expected {Phi.shape}")
    M = sp.identity(N, format="csr") - gamma * P
    if len(grid.shape) <= LU_MAX_DIMS:
        return np.asarray(splu(M.tocsc()).solve(Phi), dtype=np.float64)
    Vb = np.zeros_like(Phi)
    for j in range(Phi.shape[1]):
        b = Phi[:, j]
        if not np.any(b):
            continue
        x0 = None if guess is None else np.asarray(guess[:, j], dtype=np.float64)
        Vb[:, j], info = bicgstab(M, b, x0=x0, rtol=rtol, atol=0.0, maxiter=10 * N)
        if info != 0:
            raise RuntimeError(f"BiCGSTAB did not converge for basis function {j} ({info})")
    return Vb


def grid_basis_q(
    model: Any,
    features: Any,
    policy: FloatArray,
    *,
    gamma: float,
    rtol: float = 1e-10,
    values: FloatArray | None = None,
) -> FloatArray:
    """``(A, N, d)``: the value basis's action values at the nodes of a ``GridModel`` under a
    node policy, ``Q_b(a, i) = phi(i) + gamma * (T V_b)(a N + i)``, ``V_b`` from
    :func:`grid_basis_values` (or ``values``, already computed for that policy). Terminal nodes
    pay nothing, so ``Q_b @ alpha`` is the planner's ``Q`` of the reward ``features @ alpha``
    under that policy."""
    Vb = (
        grid_basis_values(model, features, policy, gamma=gamma, rtol=rtol)
        if values is None
        else values
    )
    Phi = model.node_features(features)
    A, N = model.n_actions, model.grid.n_nodes
    return np.asarray(Phi[None] + gamma * (model.transitions @ Vb).reshape(A, N, -1))


def interpolate_basis_q(grid: Any, qb: FloatArray, states: FloatArray) -> FloatArray:
    """``(M, A, d)``: ``qb`` ``(A, N, d)`` interpolated at ``states`` ``(M, n)`` with the
    planner's multilinear weights (the Q a :class:`~irlkit.planning.GridPolicy` acts on)."""
    idx, w = grid.weights(states)  # (M, C)
    return np.asarray(np.einsum("mc,amcd->mad", w, qb[:, idx, :]), dtype=np.float64)


#: The reaction delays (in steps) ``lag="cv"`` chooses from.
LAG_GRID = tuple(range(11))
#: More than this share of episodes reaching the goal is "mostly" (:class:`GridLikelihoodIRL`'s
#: ``goal="prefer"``, and of ``irlkit.experiments.demos.explains_demonstrated_success``).
GOAL_SHARE = 0.5
#: The demonstrated steps taken as choices.
CHOICES = ("switches", "all")
#: How :class:`GridLikelihoodIRL` takes each episode's first key.
FIRST_KEYS = ("bias", "choice", "free", "lapse")
#: How :class:`GridLikelihoodIRL` weighs reaching the goal (its ``goal``).
GOALS = ("prefer", "ignore")
#: ``first_key="bias"``: the prior precision of the first keys' key biases relative to ``l2``,
#: the same factor as the reward's level gets (:func:`level_free_prior`'s ``level``): the biases
#: are as nearly free as the level, held back only enough to stay finite when every episode
#: starts with the same key.
KEY_BIAS_PRIOR = 1e-4


@dataclass(frozen=True, eq=False)
class DecisionEvents:
    """The demonstrated choices the likelihood is taken over.

    Attributes:
        actions: ``(m,)`` the chosen actions.
        step: ``(m,)`` index into the :class:`DemoPairs` of the step the action was taken at.
        episode: ``(m,)`` its episode.
        previous: ``(m,)`` the action held before (-1 at an episode's first step, or for
            ``choices="all"``): with ``"switches"`` it is the one action not open to the choice.
    """

    actions: IntArray
    step: IntArray
    episode: IntArray
    previous: IntArray

    def __len__(self) -> int:
        return int(self.actions.shape[0])

    def mask(self, n_actions: int) -> BoolArray | None:
        """``(m, A)`` the actions open to each choice (None when all are)."""
        if not np.any(self.previous >= 0):
            return None
        m = np.ones((len(self), n_actions), dtype=bool)
        held = self.previous >= 0
        m[np.flatnonzero(held), self.previous[held]] = False
        return m

    def states_at(self, pairs: DemoPairs, lag: int) -> FloatArray:
        """``(m, n)`` the state ``lag`` steps before each choice (the episode's first state when
        the episode is younger)."""
        first = np.searchsorted(pairs.episode, self.episode)  # pairs are grouped by episode
        return pairs.states[np.maximum(self.step - lag, first)]


def decision_events(pairs: DemoPairs, choices: str, *, first: bool = True) -> DecisionEvents:
    """The choices of ``pairs`` (grouped by episode, in time order, as
    :func:`~irlkit.irl.demo_methods.demonstrated_pairs` returns them).

    ``"all"``: every step. ``"switches"``: an episode's first step and every step whose action
    differs from the one before, each a choice among the actions *other than the one held* (a
    person holds a key for several steps and decides only now and then; a step that keeps the key
    may or may not be a decision, so only the changes are counted, and a change cannot pick the
    key already held: conditioning on the change is what the mask does).

    ``first=False`` leaves out each episode's first step (the key an episode starts with, a
    decision of another kind: :class:`GridLikelihoodIRL`'s ``first_key``)."""
    if choices not in CHOICES:
        raise ValueError(f"choices must be one of {CHOICES}; got {choices!r}")
    ep, a, t = pairs.episode, pairs.actions, pairs.t
    if ep.size > 1 and np.any(np.diff(ep) < 0):
        raise ValueError("the demonstrated pairs must be grouped by episode")
    new_episode = np.r_[True, ep[1:] != ep[:-1]]
    if np.any(~new_episode & (np.r_[0, t[:-1]] + 1 != t)):
        raise ValueError("the demonstrated pairs must be consecutive steps within an episode")
    prev = np.r_[-1, a[:-1]]
    prev[new_episode] = -1
    if choices == "all":
        keep = np.ones(a.size, dtype=bool)
        prev = np.full(a.size, -1, dtype=np.int64)
    else:
        keep = new_episode | (a != prev)
    if not first:
        keep &= ~new_episode
    idx = np.flatnonzero(keep)
    return DecisionEvents(a[idx], idx, ep[idx], prev[idx].astype(np.int64))


@dataclass
class GridLikelihoodIRL:
    """Maximum-likelihood IRL (Babes-Vroman, Marivate, Subramanian & Littman 2011) on the
    planner's grid model: the demonstrated decisions as Boltzmann choices under the *planned*
    action values of the reward, not the clone's.

    **Choice model.** A decision picks ``a`` with probability proportional to
    ``exp(Q*_alpha(s_{t - lag}, a))`` among the actions open to it, with ``Q*_alpha`` the
    optimal action values of ``R = features @ alpha`` on the
    :class:`~irlkit.planning.GridModel` (interpolated, as the planner acts), ``lag`` a reaction
    delay in steps (the decision is made on a state seen a little earlier) and the scale of
    ``alpha`` playing the temperature. With ``choices="switches"`` (the default) the decisions
    are the steps where the demonstrated action changes, each among the actions other than the
    one held (:func:`decision_events`): the way a person plays a keyboard, holding a key and
    changing it now and then. ``choices="all"``, ``lag=0`` is the textbook model, every step a
    fresh choice. A demonstrated mistake costs likelihood, it breaks no constraint.

    **Fitting.** The likelihood is not convex in ``alpha``, but with the policy held fixed ``Q``
    is linear in it (:func:`grid_basis_q`), so each iteration is a convex logit:

    1. ``pi_0`` is the uniformly random node policy;
    2. the basis action values under ``pi_k`` at the (lagged) decision states give the logit's
       features; ``alpha_{k+1}`` maximises the penalised likelihood on them, with the prior
       precision and the lag chosen by cross-validation over episodes when ``l2="cv"`` and
       ``lag="cv"`` (held-out log-likelihood; ties to the larger ``l2`` and the smaller lag);
    3. ``pi_{k+1}`` is the planner's greedy policy for ``alpha_{k+1}``, back to 2.

    Under ``pi_k = plan(alpha_k)`` those features give ``Q*_{alpha_k}`` exactly, so the mean
    log-likelihood of ``alpha_k`` on them is the model's own likelihood of ``alpha_k``. The
    iterations stop when ``alpha`` settles (no entry moves by more than ``alpha_tol`` times its
    largest entry) or after ``n_iterations``; the reward returned is the iterate of the highest
    own likelihood (``selected_``). The iterations need not settle: the prior chosen by
    cross-validation can alternate between a smooth and a detailed reward, each best under the
    other's policy; the own likelihood then decides.

    **Prior.** ``prior="level-free"`` (default, :func:`level_free_prior`): a ridge on the part of
    ``alpha`` that varies the reward between states, the level (the intercept) almost free, as in
    a regression; ``"ridge"``: the whole of ``alpha``.

    **Lapses and first keys** (options; the defaults are the model above). ``lapse``: with that
    probability a decision is a lapse, uniform over its open keys, otherwise the Boltzmann
    choice (:func:`fit_lapse_logit`); ``"ml"`` estimates the rate with ``alpha`` in every fit
    (each cross-validation fold its own). ``first_key``: each episode's first key is a choice
    like the changes with a preference of its own for each key (``"bias"``, the default: one
    more logit coefficient per key, on the first decisions only, outside the reward: the
    alternative-specific constants of discrete choice (McFadden 1974); a person starts every
    episode with the key they always start with, and in ``irlkit record`` that key also starts
    play, so it need not be the reward's doing), a choice like the changes with no such
    preference (``"choice"``, the default before: the reward must then explain the first keys),
    is left out of the likelihood (``"free"``), or a choice with a lapse rate of its own,
    estimated (``"lapse"``). The key biases are held back by :data:`KEY_BIAS_PRIOR` times
    ``l2``, as nearly free as the reward's level; they change Q* nowhere, only the likelihood
    of the first keys (``key_bias_``). Measured on 20 human-like MountainCar episodes (seeds 0,
    1, 2) the estimated lapse rate is 0 (the Boltzmann choice absorbs the slips); ``"choice"``
    explains the first keys, always "push right" from a start at rest, by a reward that varies
    with the position; ``"free"`` loses the level of the reward on a demonstrator that never
    finishes, which ``"bias"`` keeps (the first keys still carry Q* through their
    differences): see the README.

    **Reaching the goal** (``goal="prefer"``, the default). When the demonstrations mostly reach
    the env's goal (more than :data:`GOAL_SHARE` of their episodes end by the env's own
    termination), a candidate reward should too: each iteration takes the cross-validated
    candidates (one ``(lag, l2)`` per lag) in the order of their held-out scores and keeps the
    first whose planned policy, run from the demonstrated episodes' starts, reaches the goal
    from more than that share of them (the best-scored candidate when none does), and the
    reward returned is the iterate of the highest own likelihood among those that reach it
    (among all when none does). Only the demonstrations and the env's termination are used,
    never the task's reward. Where the best-scored candidate reaches the goal, as on every
    MountainCar fit measured, the fit is ``goal="ignore"``'s: the held-out score alone.

    Args:
        gamma: discount of the planner and of the values.
        l2: prior precision on the total log-likelihood, or ``"cv"`` (from :data:`L2_GRID`).
        lag: the reaction delay in steps, or ``"cv"`` (from :data:`LAG_GRID`).
        choices: ``"switches"`` or ``"all"`` (above).
        l2_rule: how cross-validation picks ``l2``: ``"1se"`` (default), the largest within one
            standard error of the best held-out score, or ``"best"`` (:func:`cross_validate_l2`).
        prior: ``"level-free"`` or ``"ridge"`` (above).
        cv_folds: folds of the cross-validation over episodes.
        n_iterations: at most this many logit fits (each followed by one plan).
        alpha_tol: the iterations stop when ``alpha`` moves by less (relative, above).
        gtol, max_iter: the Newton solver's tolerance and iteration limit.
        lapse: the lapse rate of the decisions, in ``[0, 1)`` (default 0: none), or ``"ml"``.
        first_key: ``"bias"``, ``"choice"``, ``"free"`` or ``"lapse"`` (above).
        goal: ``"prefer"`` or ``"ignore"`` (above).

    Attributes (after ``fit``): ``alpha_``, ``reward_``, ``selected_`` (index into
    ``history_``), ``history_`` (per iteration: ``alpha``, ``l2``, ``lag``, ``cv_score``,
    ``fit_log_likelihood``, ``own_log_likelihood`` and ``own_accuracy`` (the mean
    log-likelihood and the share of decisions whose action is the likeliest, under the
    iterate's own ``Q*``), ``converged``, ``policy_changed`` (share of nodes whose planned action
    changed), ``key_bias`` (the first keys' key biases, or None), ``lapse`` (the rates: of the
    key changes, then of the first keys with
    ``first_key="lapse"``), ``goal_share`` (the share of the demonstrated starts from which
    the iterate's planned policy reaches the goal; NaN when not checked), ``candidates_tried``);
    ``demonstrated_goal_share_``, ``converged_`` (True exactly when the selected logit fit converged
    and ``alpha`` settled), ``settled_``, ``l2_``, ``lag_``, ``lapse_`` (the decisions' lapse
    rate), ``first_key_lapse_`` (the first keys', or None), ``key_bias_`` (``(A,)`` the first
    keys' key biases with ``first_key="bias"``, else None), ``mean_log_likelihood_``,
    ``accuracy_``, ``n_iter_``, ``pairs_``, ``events_``.
    """

    gamma: float = 0.99
    l2: float | str = "cv"
    lag: int | str = "cv"
    l2_rule: str = "1se"
    choices: str = "switches"
    prior: str = "level-free"
    cv_folds: int = 5
    n_iterations: int = 8
    alpha_tol: float = 1e-3
    gtol: float = 1e-8
    max_iter: int = 100
    lapse: float | str = 0.0
    first_key: str = "bias"
    goal: str = "prefer"

    def _check(self) -> None:
        if self.goal not in GOALS:
            raise ValueError(f"goal must be one of {GOALS}; got {self.goal!r}")
        if isinstance(self.l2, str):
            if self.l2 != "cv":
                raise ValueError(f"l2 must be a number > 0 or 'cv'; got {self.l2!r}")
        elif not self.l2 > 0:
            raise ValueError(f"l2 must be > 0 (it keeps the optimum finite); got {self.l2}")
        if not self.alpha_tol > 0:
            raise ValueError(f"alpha_tol must be > 0; got {self.alpha_tol}")
        if isinstance(self.lag, str):
            if self.lag != "cv":
                raise ValueError(f"lag must be an integer >= 0 or 'cv'; got {self.lag!r}")
        elif int(self.lag) != self.lag or self.lag < 0:
            raise ValueError(f"lag must be an integer >= 0 or 'cv'; got {self.lag}")
        if self.choices not in CHOICES:
            raise ValueError(f"choices must be one of {CHOICES}; got {self.choices!r}")
        if self.l2_rule not in ("best", "1se"):
            raise ValueError(f"l2_rule must be 'best' or '1se'; got {self.l2_rule!r}")
        if not 0.0 < self.gamma < 1.0:
            raise ValueError(f"gamma must be in (0, 1); got {self.gamma}")
        if self.prior not in ("level-free", "ridge"):
            raise ValueError(f"prior must be 'level-free' or 'ridge'; got {self.prior!r}")
        if self.n_iterations < 1:
            raise ValueError(f"n_iterations must be >= 1; got {self.n_iterations}")
        if self.first_key not in FIRST_KEYS:
            raise ValueError(f"first_key must be one of {FIRST_KEYS}; got {self.first_key!r}")
        if isinstance(self.lapse, str):
            if self.lapse != "ml":
                raise ValueError(f"lapse must be a number in [0, 1) or 'ml'; got {self.lapse!r}")
        elif not 0.0 <= self.lapse < 1.0:
            raise ValueError(f"lapse must be a number in [0, 1) or 'ml'; got {self.lapse}")

    def fit(
        self, demos: Any, model: Any, features: FeatureMap, *, progress: bool = False
    ) -> GridLikelihoodIRL:
        """Fit from :class:`~irlkit.data.Demonstrations` and a ``GridModel`` of their env."""
        from irlkit._progress import ProgressBar
        from irlkit.planning import plan

        self._check()
        pairs = demonstrated_pairs(demos, model.env)
        events = decision_events(pairs, self.choices, first=self.first_key != "free")
        if len(events) == 0:
            raise ValueError(
                "the demonstrations hold no decision to fit: no episode changes its key after "
                "the first step (first_key='choice' counts the first keys too)"
            )
        grid = model.grid
        N, A = grid.n_nodes, model.n_actions
        a, mask = events.actions, events.mask(A)
        lags = LAG_GRID if isinstance(self.lag, str) else (int(self.lag),)
        live = grid.nodes()
        if model.terminal_nodes is not None:
            live = live[~np.asarray(model.terminal_nodes, dtype=bool)]
        P = level_free_prior(features, live) if self.prior == "level-free" else None
        d = int(features.n_features)
        # first_key="bias": the first keys' logit gets one column per key, 1 for that key on an
        # episode's first decision (0 elsewhere): a preference for the key an episode is started
        # with that the reward does not have to explain (alternative-specific constants)
        first_rows = np.r_[True, events.episode[1:] != events.episode[:-1]]
        n_bias = A if self.first_key == "bias" else 0
        if n_bias:
            base = np.eye(d) if P is None else P
            P = np.zeros((d + n_bias, d + n_bias))
            P[:d, :d] = base
            P[d:, d:] = KEY_BIAS_PRIOR * np.eye(n_bias)
        change_lapse = None if isinstance(self.lapse, str) else float(self.lapse)
        kinds: IntArray | None = None
        lapse: Any = change_lapse
        if self.first_key == "lapse":  # kind 1: the first keys, with a rate of their own
            kinds = first_rows.astype(np.int64)
            lapse = [change_lapse, None]
        cv = isinstance(self.l2, str) or len(lags) > 1
        if cv and np.unique(events.episode).size < 2:
            raise ValueError(
                "choosing l2 or lag by cross-validation needs decisions from at least 2 "
                "episodes; give l2 and lag values"
            )

        env = model.env
        starts = demonstrated_starts(demos.trajectories, env)
        self.demonstrated_goal_share_ = float(np.mean([t.terminated for t in demos.trajectories]))
        check_goal = self.goal == "prefer" and self.demonstrated_goal_share_ > GOAL_SHARE

        def reaches(policy: Any) -> float:  # the share of the demonstrated starts that do
            if not check_goal:
                return float("nan")
            stats = run_episodes(env, policy, starts, rng=np.random.default_rng(0))
            return float(stats.success_rate)

        last_values: list[FloatArray] = []  # warm start of the iterative solver

        def logit_features(policy: FloatArray) -> dict[int, FloatArray]:
            Vb = grid_basis_values(
                model, features, policy, gamma=self.gamma,
                guess=last_values[-1] if last_values else None,
            )  # fmt: skip
            last_values[:] = [Vb]
            qb = grid_basis_q(model, features, policy, gamma=self.gamma, values=Vb)
            out = {}
            for lag in lags:
                x = interpolate_basis_q(grid, qb, events.states_at(pairs, lag))
                if n_bias:
                    keys = np.zeros((x.shape[0], A, n_bias))
                    keys[first_rows] = np.eye(A)
                    x = np.concatenate([x, keys], axis=2)
                out[lag] = x - x.mean(axis=1, keepdims=True)  # blind to per-state shifts
            return out

        def score_last(xs: dict[int, FloatArray]) -> None:  # xs are Q* of the last iterate
            h = self.history_[-1]
            h["own_log_likelihood"], h["own_accuracy"] = _mean_log_likelihood(
                xs[h["lag"]], a, _coefficients(h), mask, h["lapse"], kinds
            )

        node_policy: FloatArray = np.full((A, N), 1.0 / A)
        self.history_: list[dict[str, Any]] = []
        settled = False
        bar = ProgressBar(progress, "maximum-likelihood IRL")
        try:
            for it in range(1, self.n_iterations + 1):
                xs = logit_features(node_policy)
                if self.history_:
                    score_last(xs)
                    if settled:
                        break
                found: list[tuple[float, float, int]] = []  # (cv score, l2, lag)
                for lag in lags:
                    if isinstance(self.l2, str) or len(lags) > 1:
                        grid_l2 = L2_GRID if isinstance(self.l2, str) else (float(self.l2),)
                        l2c, scores = cross_validate_l2(
                            xs[lag], a, events.episode, grid=grid_l2, folds=self.cv_folds,
                            prior=P, gtol=self.gtol, max_iter=self.max_iter, mask=mask,
                            rule=self.l2_rule, lapse=lapse, kinds=kinds,
                        )  # fmt: skip
                        score = max(scores)
                    else:
                        l2c, score = float(self.l2), float("nan")
                    found.append((score, l2c, lag))
                # the best held-out score first (ties to the smaller lag, as listed)
                order = sorted(range(len(found)), key=lambda i: -found[i][0])
                tried = 0
                first: tuple[Any, ...] | None = None
                for i in order:
                    cv_score, l2, lag = found[i]
                    fit = fit_lapse_logit(
                        xs[lag], a, l2=l2, prior=P, lapse=lapse, kinds=kinds, gtol=self.gtol,
                        max_iter=self.max_iter, mask=mask,
                    )  # fmt: skip
                    planned = plan(model, LinearReward(features, fit.alpha[:d]), gamma=self.gamma)
                    reach = reaches(planned.policy)
                    tried += 1
                    if first is None:
                        first = (cv_score, l2, lag, fit, planned, reach)
                    if not check_goal or reach > GOAL_SHARE:
                        break
                else:  # no candidate explains the demonstrated successes: the best score's
                    cv_score, l2, lag, fit, planned, reach = first  # type: ignore[misc]
                greedy = np.argmax(planned.q, axis=0).astype(np.int64)
                prev = None if node_policy.ndim == 2 else node_policy
                self.history_.append(
                    {
                        "iteration": it,
                        "alpha": fit.alpha[:d],
                        "key_bias": fit.alpha[d:].tolist() if n_bias else None,
                        "l2": l2,
                        "lag": lag,
                        "lapse": fit.lapse.tolist(),
                        "cv_score": None if np.isnan(cv_score) else cv_score,
                        "fit_log_likelihood": _mean_log_likelihood(
                            xs[lag], a, fit.alpha, mask, fit.lapse, kinds
                        )[0],
                        "converged": fit.converged,
                        "policy_changed": 1.0 if prev is None else float(np.mean(greedy != prev)),
                        "own_log_likelihood": None,
                        "own_accuracy": None,
                        "goal_share": reach,
                        "candidates_tried": tried,
                    }
                )
                if len(self.history_) > 1:
                    last = _coefficients(self.history_[-2])
                    step = float(np.max(np.abs(fit.alpha - last)))
                    settled = step <= self.alpha_tol * max(1e-12, float(np.max(np.abs(last))))
                node_policy = greedy
                bar.step(f"maximum-likelihood IRL: iteration {it}")
            if self.history_[-1]["own_log_likelihood"] is None:
                score_last(logit_features(node_policy))
        finally:
            bar.close()
        own = np.array([h["own_log_likelihood"] for h in self.history_], dtype=np.float64)
        if check_goal:  # the iterates that explain the demonstrated successes, when any do
            ok = np.array([h["goal_share"] > GOAL_SHARE for h in self.history_])
            if ok.any():
                own = np.where(ok, own, -np.inf)
        self.selected_ = int(np.argmax(own))
        h = self.history_[self.selected_]
        self.alpha_ = np.asarray(h["alpha"], dtype=np.float64)
        self.reward_ = LinearReward(features, self.alpha_)
        self.l2_ = float(h["l2"])
        self.lag_ = int(h["lag"])
        self.lapse_ = float(h["lapse"][0])
        self.first_key_lapse_ = float(h["lapse"][1]) if kinds is not None else None
        self.key_bias_ = None if h["key_bias"] is None else np.asarray(h["key_bias"])
        self.settled_ = settled
        self.converged_ = bool(h["converged"] and settled)
        self.mean_log_likelihood_ = float(h["own_log_likelihood"])
        self.accuracy_ = float(h["own_accuracy"])
        self.n_iter_ = len(self.history_)
        self.pairs_ = pairs
        self.events_ = events
        return self


def _coefficients(h: dict[str, Any]) -> FloatArray:
    """The logit's coefficients of one iteration's entry in ``history_``: ``alpha``, then the
    first keys' key biases when there are any."""
    alpha = np.asarray(h["alpha"], dtype=np.float64)
    bias = h.get("key_bias")
    return alpha if bias is None else np.r_[alpha, np.asarray(bias, dtype=np.float64)]


def _mean_log_likelihood(
    x: FloatArray,
    actions: IntArray,
    alpha: FloatArray,
    mask: BoolArray | None = None,
    lapse: Any = 0.0,
    kinds: IntArray | None = None,
) -> tuple[float, float]:
    """``(mean log P(a | s), share of choices whose action is the likeliest)`` of the logit
    (with lapses at rate ``lapse``: :func:`lapse_log_likelihood`; they change no argmax)."""
    z = x @ np.asarray(alpha, dtype=np.float64)
    if mask is not None:
        z = np.where(mask, z, -np.inf)
    logp = lapse_log_likelihood(x, actions, alpha, lapse, mask, kinds)
    return float(np.mean(logp)), float(np.mean(np.argmax(z, axis=1) == actions))
