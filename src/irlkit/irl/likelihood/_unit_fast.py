"""The fast path of the unit-level logit (:mod:`~irlkit.irl.likelihood.unit_level`).

:class:`UnitProblem` holds one fit's choices in the coordinates of ``theta = (s, beta, kb)``
(the projections ``x @ a1`` and ``x @ B`` made once per fit, not once per evaluation) and
evaluates the same penalised objective as the reference's ``unit_level._objective`` more
cheaply: the line search takes the value alone (no gradient, no ``(n, A, 1 + k + b)``
Jacobian), the gradient is assembled from ``p - onehot`` without the Jacobian, and the Fisher
matrix is summed over the *pairs* of open actions, ``sum_{a<b} p_a p_b (J_a - J_b)(J_a -
J_b)^T`` (the same matrix as ``sum_a p_a J_a J_a^T - mu mu^T``, as
:mod:`~irlkit.irl.likelihood.cross_validation` sums the plain logit's; used when there are no
more pairs than entries, else the entries' form). The exact Hessian adds the bilinear term
``d2 z / ds dbeta = xb``, whose sum is the gradient's own ``(p - onehot) @ xb``.

:func:`fit_theta` is the reference's damped Newton (same line search, same stopping test) with
the step by a Cholesky solve of the Newton matrix (the exact Hessian where positive definite,
else the Fisher matrix; ``lstsq`` only when neither factorizes), from a given start, one step
more once inside ``gtol`` (:data:`~irlkit.irl.likelihood.cross_validation.POLISH`), and an
Armijo test that allows the value's rounding error (:data:`ROUNDING`).
:func:`fold_scores` runs one fold's fits down the prior grid, each from the one before (when
that one converged).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.linalg import cho_factor, cho_solve

from irlkit._arrays import FloatArray, IntArray
from irlkit.irl.likelihood.cross_validation import POLISH
from irlkit.irl.likelihood.lapse import lapse_log_likelihood
from irlkit.irl.likelihood.logit import BoolArray, logsumexp
from irlkit.irl.likelihood.priors import KEY_BIAS_PRIOR

__all__ = [
    "ROUNDING",
    "UnitProblem",
    "coefficients",
    "fit_theta",
    "fold_scores",
    "newton_step",
    "penalty",
]


def penalty(l2: float, k: int, b: int) -> FloatArray:
    """The prior's precisions of ``theta = (s, beta, kb)``: ``l2`` on ``beta``, the nearly free
    :data:`KEY_BIAS_PRIOR` times ``l2`` on ``s`` and the key biases."""
    return np.r_[KEY_BIAS_PRIOR, np.ones(k), np.full(b, KEY_BIAS_PRIOR)] * float(l2)


class UnitProblem:
    """The choices ``x`` ``(n, A, d + b)``, ``actions`` and ``mask`` of one fit, in the unit
    level ``unit``'s coordinates (module docstring)."""

    def __init__(self, x: FloatArray, actions: IntArray, unit: Any, mask: BoolArray | None):
        n, A, _ = x.shape
        d = unit.a1.size
        self.n, self.A = n, A
        self.xa = np.asarray(x[..., :d] @ unit.a1, dtype=np.float64)  # (n, A)
        self.xb = np.ascontiguousarray(x[..., :d] @ unit.B, dtype=np.float64)  # (n, A, k)
        self.keys = np.ascontiguousarray(x[..., d:], dtype=np.float64)  # (n, A, b)
        self.k, self.b = self.xb.shape[2], self.keys.shape[2]
        self.xb_flat = self.xb.reshape(n * A, self.k)
        self.keys_flat = self.keys.reshape(n * A, self.b)
        self.rows = np.arange(n)
        self.actions = np.asarray(actions, dtype=np.int64)
        self.mask = None if mask is None else np.asarray(mask, dtype=bool)
        self.onehot = np.zeros((n, A))
        self.onehot[self.rows, self.actions] = 1.0
        is_open = np.ones((n, A), dtype=bool) if mask is None else self.mask
        a, b = np.triu_indices(A, k=1)
        self.pi, pair = np.nonzero(is_open[:, a] & is_open[:, b])  # type: ignore[index]
        self.pa, self.pb = a[pair], b[pair]
        self.use_pairs = self.pi.size <= n * A
        if self.use_pairs:
            self.dxa = self.xa[self.pi, self.pa] - self.xa[self.pi, self.pb]
            self.dxb = self.xb[self.pi, self.pa] - self.xb[self.pi, self.pb]
            self.dkeys = self.keys[self.pi, self.pa] - self.keys[self.pi, self.pb]

    def _split(self, theta: FloatArray) -> tuple[float, FloatArray, FloatArray]:
        return float(theta[0]), theta[1 : 1 + self.k], theta[1 + self.k :]

    def _logits(self, theta: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(w, z, lse)``: ``xa + xb @ beta``, the logits (``-inf`` where closed), and their
        log-sum-exp per choice."""
        s, beta, kb = self._split(theta)
        w = self.xa + self.xb @ beta
        z = s * w + self.keys @ kb
        if self.mask is not None:
            z = np.where(self.mask, z, -np.inf)
        return w, z, logsumexp(z, axis=1)

    def value(self, theta: FloatArray, pen: FloatArray) -> float:
        """The penalised negative log-likelihood at ``theta``."""
        _, z, lse = self._logits(theta)
        return float(np.sum(lse) - np.sum(z[self.rows, self.actions]) + 0.5 * pen @ theta**2)

    def full(
        self, theta: FloatArray, pen: FloatArray
    ) -> tuple[float, FloatArray, FloatArray, FloatArray]:
        """``(value, gradient, exact Hessian, Fisher matrix)`` at ``theta``."""
        s, beta, _ = self._split(theta)
        w, z, lse = self._logits(theta)
        p = np.exp(z - lse[:, None])
        f = float(np.sum(lse) - np.sum(z[self.rows, self.actions]) + 0.5 * pen @ theta**2)
        r = (p - self.onehot).reshape(-1)
        cross = r @ self.xb_flat  # sum (p - onehot) d z / d beta / s = d2 z / ds dbeta summed
        g = np.r_[r @ w.reshape(-1), s * cross, r @ self.keys_flat] + pen * theta
        if self.use_pairs:
            dw = self.dxa + self.dxb @ beta
            D = np.concatenate([dw[:, None], s * self.dxb, self.dkeys], axis=1)
            q = p[self.pi, self.pa] * p[self.pi, self.pb]
            fisher = (D * q[:, None]).T @ D
        else:
            J = np.concatenate([w.reshape(-1, 1), s * self.xb_flat, self.keys_flat], axis=1)
            mean = (p[:, :, None] * J.reshape(self.n, self.A, -1)).sum(axis=1)
            fisher = (J * p.reshape(-1, 1)).T @ J - mean.T @ mean
        fisher[np.diag_indices_from(fisher)] += pen
        exact = fisher.copy()
        exact[0, 1 : 1 + self.k] += cross
        exact[1 : 1 + self.k, 0] += cross
        return f, g, exact, fisher


def newton_step(exact: FloatArray, fisher: FloatArray, g: FloatArray) -> FloatArray:
    """``-M^-1 g`` for ``M`` the exact Hessian where it is positive definite, else the Fisher
    matrix, by a Cholesky solve; by ``lstsq`` on the Fisher matrix when neither factorizes."""
    for m in (exact, fisher):
        try:
            factor = cho_factor(m, lower=True, check_finite=False)
        except np.linalg.LinAlgError:
            continue
        step = -cho_solve(factor, g, check_finite=False)
        if np.all(np.isfinite(step)):
            return np.asarray(step, dtype=np.float64)
    return np.asarray(-np.linalg.lstsq(fisher, g, rcond=None)[0], dtype=np.float64)


#: The relative rounding error :func:`fit_theta`'s line search allows the objective's value.
#: Near the optimum a Newton step lowers the value by less than its rounding error (on 400
#: choices, by 5e-14 of a value of 188, at a scaled gradient of 1e-5): the Armijo test on the
#: computed values then refuses it and halves it seven times, and the fit stops short of the
#: optimum by ``gtol`` over the flattest curvature (1e-8 of ``alpha``).
ROUNDING = 16 * float(np.finfo(np.float64).eps)


def fit_theta(
    problem: UnitProblem,
    l2: float,
    theta0: FloatArray | None,
    gtol: float,
    max_iter: int,
) -> tuple[FloatArray, float, float, int]:
    """``(theta, value, scaled gradient, iterations)``: the reference's damped Newton on
    ``problem`` at prior precision ``l2`` from ``theta0`` (default ``s = 1``, ``beta = 0``,
    ``kb = 0``), its steps by :func:`newton_step`, to ``gtol`` and one step more (module
    docstring)."""
    pen = penalty(l2, problem.k, problem.b)
    if theta0 is None:
        theta = np.zeros(1 + problem.k + problem.b)
        theta[0] = 1.0
    else:
        theta = np.array(theta0, dtype=np.float64)
    f, g, exact, fisher = problem.full(theta, pen)
    scale = max(1.0, float(problem.n))
    it = polished = 0
    while it < max_iter:
        gn = float(np.max(np.abs(g)) / scale)
        if gn <= POLISH * gtol or (gn <= gtol and polished):
            break
        polished += gn <= gtol
        it += 1
        step = newton_step(exact, fisher, g)
        slope = float(g @ step)
        if slope >= 0:
            step, slope = -g, -float(g @ g)
        t, noise = 1.0, ROUNDING * abs(f)
        while t >= 1e-12:  # backtrack: keep s > 0 and decrease enough (Armijo, to rounding)
            cand = theta + t * step
            if cand[0] > 0 and problem.value(cand, pen) <= f + 1e-4 * t * slope + noise:
                break
            t *= 0.5
        if t < 1e-12:
            break
        theta = cand
        f, g, exact, fisher = problem.full(theta, pen)
    return theta, f, float(np.max(np.abs(g)) / scale), it


def coefficients(unit: Any, theta: FloatArray) -> FloatArray:
    """``(alpha, key biases)`` in the features' own coordinates of ``theta``."""
    k = unit.B.shape[1]
    return np.r_[unit.alpha(float(theta[0]), theta[1 : 1 + k]), theta[1 + k :]]


def fold_scores(
    j: int, x: FloatArray, actions: IntArray, fold: IntArray, grid: tuple[float, ...],
    unit: Any, gtol: float, max_iter: int, mask: BoolArray | None,
) -> list[float]:  # fmt: skip
    """Fold ``j``'s held-out log-likelihood (a sum) under the fit of each grid value on the
    other folds, the fits run down the grid from the largest ``l2``, each from the last one's
    optimum if it converged, else cold (as the reference): the problem is not convex, and on
    choices that prefer a gain the fit at a large ``l2`` stalls at ``s`` near 0, a start
    from which the fits at every smaller ``l2`` stall as well (Acrobot's decisions, on the
    folds of :func:`~irlkit.irl.likelihood.cross_validation.episode_folds`). A warm-started fit
    that does not converge is run again cold."""
    test = fold == j
    problem = UnitProblem(x[~test], actions[~test], unit, None if mask is None else mask[~test])
    held_mask = None if mask is None else mask[test]
    out = [0.0] * len(grid)
    start: FloatArray | None = None
    for i in sorted(range(len(grid)), key=lambda i: -grid[i]):
        theta, _, gn, _ = fit_theta(problem, grid[i], start, gtol, max_iter)
        if start is not None and gn > gtol:  # stuck from the warm start: the cold fit's
            theta, _, gn, _ = fit_theta(problem, grid[i], None, gtol, max_iter)
        start = theta if gn <= gtol else None
        logp = lapse_log_likelihood(
            x[test], actions[test], coefficients(unit, theta), 0.0, held_mask
        )
        out[i] = float(np.sum(logp))
    return out
