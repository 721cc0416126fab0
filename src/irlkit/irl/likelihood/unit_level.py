"""The logit of a reward measured in units of its level (``prior="unit-level"`` of
:class:`~irlkit.irl.likelihood.GridLikelihoodIRL`).

A demonstrator who ends its episodes at the goal shows that the reward's level is a cost: with
the goal worth 0, a reward whose level is a gain makes the planner never finish. The reward is
then written ``R = s * (-1 + phi @ B @ beta)``: ``-1`` per step (the level, its sign fixed by
the ends), ``beta`` the contrast between states *in units of that step cost* (``B`` an
orthonormal basis of the weights orthogonal to the constant direction), and ``s > 0`` the scale,
which plays the inverse temperature of the choices. The prior ``l2 / 2 * |beta|^2`` shrinks the
contrast relative to the level, so a sharp demonstrator (a large ``s``) pays for a pothole no
more than a noisy one does; the level-free ridge instead charges the contrast's absolute size,
so the sharper the choices the more it pushes the reward towards a constant, or towards a large
positive level whose planner never ends. ``s`` and the first keys' key biases get the nearly
free precision :data:`~irlkit.irl.likelihood.KEY_BIAS_PRIOR` times ``l2``.

In ``theta = (s, beta, key biases)`` the logits ``z = s * (x @ a1 + x @ B @ beta) + K @ kb``
are bilinear, so the problem is convex in ``beta`` for each ``s`` but not jointly: Newton's
method on the exact gradient and Hessian (the Fisher matrix where the Hessian is not positive
definite), with a backtracking line search that keeps ``s > 0``, started from ``s = 1``,
``beta = 0`` (or from a given fit).

**The fast path** (:mod:`~irlkit.irl.likelihood._unit_fast`): the Newton steps by a Cholesky
solve, the objective evaluated without its waste (the line search takes the value alone, the
Fisher matrix summed over the pairs of open actions), and in :func:`cross_validate_unit` the
folds in threads with BLAS on one thread, each fold's fits down the grid from the largest
``l2``, each from the one before when that one converged: the plain logit's fast path of
:mod:`~irlkit.irl.likelihood.cross_validation`. Every fit takes one Newton step more once inside
``gtol``, so the fits agree with the cold ones to the stopping test and the held-out scores to
rounding. :func:`~irlkit.irl.likelihood.cross_validation.reference_computations` turns it off:
cold fits one after another, ``lstsq`` steps on :func:`_objective`'s straightforward formulas.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from irlkit._arrays import FloatArray, IntArray
from irlkit.irl.likelihood._unit_fast import UnitProblem, coefficients, fit_theta, fold_scores
from irlkit.irl.likelihood.lapse import LapseFit, lapse_log_likelihood
from irlkit.irl.likelihood.logit import BoolArray, logsumexp
from irlkit.irl.likelihood.priors import KEY_BIAS_PRIOR

__all__ = [
    "UnitLevel",
    "cross_validate_unit",
    "fit_unit_level",
    "unit_effective_df",
    "unit_level",
]


@dataclass(frozen=True, eq=False)
class UnitLevel:
    """The reward's parametrisation: ``a1`` ``(d,)`` the weights of ``-1`` everywhere, ``B``
    ``(d, d - 1)`` an orthonormal basis of the weights orthogonal to it."""

    a1: FloatArray
    B: FloatArray

    def alpha(self, scale: float, beta: FloatArray) -> FloatArray:
        """``(d,)`` the weights of ``scale * (-1 + phi @ B @ beta)``."""
        return np.asarray(scale * (self.a1 + self.B @ beta), dtype=np.float64)

    def theta(self, alpha: FloatArray) -> tuple[float, FloatArray]:
        """``(scale, beta)`` of the weights ``alpha`` (the inverse of :meth:`alpha`)."""
        a = np.asarray(alpha, dtype=np.float64)
        scale = float(a @ self.a1 / (self.a1 @ self.a1))
        return scale, np.asarray(self.B.T @ a / scale, dtype=np.float64)


def unit_level(features: Any, states: FloatArray) -> UnitLevel | None:
    """The :class:`UnitLevel` of ``features`` over ``states``, or None when the basis cannot
    represent a constant (RMS residual above 1e-6), as :func:`level_free_prior` decides."""
    from irlkit.features import constant_direction

    c, residual = constant_direction(features, states)
    if residual > 1e-6 or not np.any(c):
        return None
    d = c.size
    u = c / np.linalg.norm(c)
    q, _ = np.linalg.qr(np.c_[u, np.eye(d)])
    B = q[:, 1:d]
    B = B - np.outer(u, u @ B)  # exactly orthogonal to the constant
    return UnitLevel(np.asarray(-c, dtype=np.float64), np.asarray(B, dtype=np.float64))


def _objective(
    theta: FloatArray,
    xa: FloatArray,
    xb: FloatArray,
    keys: FloatArray,
    actions: IntArray,
    l2: float,
    mask: BoolArray | None,
    hessian: bool,
) -> tuple[float, FloatArray, tuple[FloatArray, FloatArray] | None]:
    """The penalised negative log-likelihood in ``theta = (s, beta, kb)``, its gradient and
    (with ``hessian``) its exact Hessian and its Fisher matrix (positive definite): the
    straightforward formulas, the reference's (the fast path's are
    :class:`~irlkit.irl.likelihood._unit_fast.UnitProblem`'s)."""
    n, A = xa.shape
    k = xb.shape[2]
    s, beta, kb = theta[0], theta[1 : 1 + k], theta[1 + k :]
    w = xa + xb @ beta
    z = s * w + keys @ kb
    if mask is not None:
        z = np.where(mask, z, -np.inf)
    lse = logsumexp(z, axis=1)
    p = np.exp(z - lse[:, None])
    rows = np.arange(n)
    pen = np.r_[KEY_BIAS_PRIOR, np.ones(k), np.full(kb.size, KEY_BIAS_PRIOR)] * l2
    f = float(np.sum(lse - z[rows, actions]) + 0.5 * pen @ theta**2)
    J = np.concatenate([w[:, :, None], s * xb, keys], axis=2)  # (n, A, 1 + k + b)
    mean = np.einsum("na,nad->nd", p, J)
    g = mean.sum(axis=0) - J[rows, actions].sum(axis=0) + pen * theta
    if not hessian:
        return f, g, None
    flat = J.reshape(n * A, -1)
    H = (flat * p.reshape(n * A, 1)).T @ flat - mean.T @ mean + np.diag(pen)
    resid = p.copy()
    resid[rows, actions] -= 1.0
    cross = np.einsum("na,nak->k", resid, xb)  # d2 z / ds dbeta = xb
    exact = H.copy()
    exact[0, 1 : 1 + k] += cross
    exact[1 : 1 + k, 0] += cross
    return f, g, (exact, H)


def _newton_matrix(hessians: tuple[FloatArray, FloatArray]) -> FloatArray:
    """The exact Hessian where it is positive definite, else the Fisher matrix."""
    exact, fisher = hessians
    try:
        np.linalg.cholesky(exact)
    except np.linalg.LinAlgError:
        return fisher
    return exact


def fit_unit_level(
    x: FloatArray,
    actions: IntArray,
    *,
    l2: float,
    unit: UnitLevel,
    gtol: float = 1e-8,
    max_iter: int = 100,
    mask: BoolArray | None = None,
    start: FloatArray | None = None,
) -> LapseFit:
    """Penalised maximum likelihood of the unit-level logit (module docstring) on the logit
    features ``x`` ``(n, A, d + b)`` (the reward's ``d``, then ``b`` key-bias columns). Returns
    a :class:`LapseFit` whose ``alpha`` is ``(alpha, key biases)`` in the features' own
    coordinates (so every scorer of the plain logit scores it) and whose lapse rate is 0.

    ``start``: the coefficients to start from, as this function returns them (default ``s =
    1``, ``beta = 0``, no key biases); their level must be a cost (``s > 0``). The Newton steps
    are Cholesky solves with BLAS on one thread, to ``gtol`` and one step more
    (:mod:`~irlkit.irl.likelihood._unit_fast`); within
    :func:`~irlkit.irl.likelihood.cross_validation.reference_computations`, the straightforward
    reference: ``lstsq`` steps on :func:`_objective`, stopped at ``gtol``."""
    from irlkit.irl.likelihood.cross_validation import _blas_controller, using_reference

    dd = x.shape[2]
    theta0 = None if start is None else _start_theta(start, unit, dd)
    if using_reference():
        theta, f, gn, it = _reference_newton(x, actions, l2, unit, gtol, max_iter, mask, theta0)
    else:
        with _blas_controller().limit(limits=1, user_api="blas"):  # small matrices: 1 thread
            problem = UnitProblem(x, actions, unit, mask)
            theta, f, gn, it = fit_theta(problem, l2, theta0, gtol, max_iter)
    coef = coefficients(unit, theta)
    assert coef.size == dd
    return LapseFit(coef, np.zeros(1), f, gn, it, bool(gn <= gtol))


def _start_theta(start: FloatArray, unit: UnitLevel, dd: int) -> FloatArray:
    """``theta = (s, beta, kb)`` of the coefficients ``start``; ValueError unless they are
    ``dd`` finite numbers whose level is a cost (``s > 0``)."""
    c = np.asarray(start, dtype=np.float64)
    if c.shape != (dd,) or not np.all(np.isfinite(c)):
        raise ValueError(f"start: expected {dd} finite coefficients; got shape {c.shape}")
    d = unit.a1.size
    s = float(c[:d] @ unit.a1 / (unit.a1 @ unit.a1))
    if not s > 0:
        raise ValueError(f"start: the reward's level must be a cost (scale s > 0); got s = {s}")
    return np.r_[s, unit.theta(c[:d])[1], c[d:]]


def _reference_newton(
    x: FloatArray, actions: IntArray, l2: float, unit: UnitLevel, gtol: float, max_iter: int,
    mask: BoolArray | None, theta0: FloatArray | None,
) -> tuple[FloatArray, float, float, int]:  # fmt: skip
    """``(theta, value, scaled gradient, iterations)``: the reference fit, damped Newton with
    ``lstsq`` on :func:`_newton_matrix`, from ``theta0`` (default ``s = 1``, the rest 0)."""
    n = x.shape[0]
    d = unit.a1.size
    xa = x[..., :d] @ unit.a1
    xb = x[..., :d] @ unit.B
    keys = x[..., d:]
    if theta0 is None:
        theta = np.zeros(1 + xb.shape[2] + keys.shape[2])
        theta[0] = 1.0
    else:
        theta = np.array(theta0, dtype=np.float64)

    def objective(t: FloatArray, hessian: bool = True) -> tuple[float, FloatArray, Any]:
        return _objective(t, xa, xb, keys, actions, l2, mask, hessian)

    f, g, H = objective(theta)
    scale = max(1.0, float(n))
    it = 0
    while it < max_iter and np.max(np.abs(g)) / scale > gtol:
        it += 1
        step = -np.linalg.lstsq(_newton_matrix(H), g, rcond=None)[0]
        slope = float(g @ step)
        if slope >= 0:
            step, slope = -g, -float(g @ g)
        t = 1.0
        while t >= 1e-12:  # backtrack: keep s > 0 and decrease enough (Armijo)
            cand = theta + t * step
            if cand[0] > 0 and objective(cand, hessian=False)[0] <= f + 1e-4 * t * slope:
                break
            t *= 0.5
        if t < 1e-12:
            break
        theta = cand
        f, g, H = objective(theta)
    return theta, f, float(np.max(np.abs(g)) / scale), it


def cross_validate_unit(
    x: FloatArray,
    actions: IntArray,
    groups: IntArray,
    *,
    grid: tuple[float, ...],
    unit: UnitLevel,
    folds: int = 5,
    gtol: float = 1e-8,
    max_iter: int = 100,
    mask: BoolArray | None = None,
    rule: str = "best",
) -> tuple[float, list[float]]:
    """:func:`~irlkit.irl.likelihood.cross_validate_l2` for the unit-level logit: ``(chosen
    l2, held-out mean log-likelihood per grid value)``, whole groups held out, the same folds
    and the same rules (``"best"``, ``"1se"``). As ``cross_validate_l2``'s fast path, the folds
    run in threads with BLAS on one thread, each fold's fits down the grid from the largest
    ``l2``, each from the one before (:func:`~irlkit.irl.likelihood._unit_fast.fold_scores`);
    within :func:`~irlkit.irl.likelihood.cross_validation.reference_computations`, one cold
    reference fit per fold and grid value, one after another."""
    from irlkit.irl.likelihood.cross_validation import episode_folds, folds_chosen

    k, fold = episode_folds(groups, folds, rule)
    grid = tuple(grid)
    args = (x, actions, fold, grid, unit, gtol, max_iter, mask)
    return folds_chosen(
        fold, grid, rule, lambda j: fold_scores(j, *args), lambda: _reference_held(k, *args)
    )


def _reference_held(
    k: int, x: FloatArray, actions: IntArray, fold: IntArray, grid: tuple[float, ...],
    unit: UnitLevel, gtol: float, max_iter: int, mask: BoolArray | None,
) -> list[list[float]]:  # fmt: skip
    """``[fold][grid value]``: the held-out log-likelihood sums, one cold
    :func:`fit_unit_level` per fold and grid value, one after another (the reference)."""
    held = [[0.0] * len(grid) for _ in range(k)]
    for i, l2 in enumerate(grid):
        for j in range(k):
            test = fold == j
            fit = fit_unit_level(
                x[~test], actions[~test], l2=l2, unit=unit, gtol=gtol, max_iter=max_iter,
                mask=None if mask is None else mask[~test],
            )  # fmt: skip
            held_mask = None if mask is None else mask[test]
            logp = lapse_log_likelihood(x[test], actions[test], fit.alpha, 0.0, held_mask)
            held[j][i] = float(np.sum(logp))
    return held


def unit_effective_df(
    x: FloatArray,
    actions: IntArray,
    coef: FloatArray,
    *,
    l2: float,
    unit: UnitLevel,
    mask: BoolArray | None = None,
) -> float:
    """The effective number of parameters of the unit-level logit at the coefficients ``coef``
    (``(alpha, key biases)``, as :func:`fit_unit_level` returns them): ``tr(F (F + L)^-1)``
    with ``F`` the Fisher matrix of the log-likelihood in ``theta`` and ``L`` the prior's
    precision (the ridge's degrees of freedom; Hastie, Tibshirani & Friedman 2009, eq. 7.34)."""
    d = unit.a1.size
    s, beta = unit.theta(coef[:d])
    theta = np.r_[s, beta, coef[d:]]
    xa, xb, keys = x[..., :d] @ unit.a1, x[..., :d] @ unit.B, x[..., d:]
    hessians = _objective(theta, xa, xb, keys, actions, l2, mask, True)[2]
    assert hessians is not None
    fisher = hessians[1]
    pen = l2 * np.r_[KEY_BIAS_PRIOR, np.ones(beta.size), np.full(keys.shape[2], KEY_BIAS_PRIOR)]
    return float(np.trace(np.linalg.solve(fisher, fisher - np.diag(pen))))
