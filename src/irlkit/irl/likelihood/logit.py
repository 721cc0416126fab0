"""The multinomial logit of the demonstrated choices: its penalised negative log-likelihood and
Newton's method for it.

Each choice ``i`` picks one of ``A`` actions with probability ``softmax(x_i @ alpha)``, ``x``
``(n, A, d)`` the logit features. The penalty is a Gaussian prior ``l2 / 2 * alpha @ P @ alpha``
on the total log-likelihood (:mod:`irlkit.irl.likelihood.priors`), which keeps the optimum finite
and unique.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from irlkit._arrays import FloatArray, IntArray

BoolArray = NDArray[np.bool_]

__all__ = [
    "L2_GRID",
    "LogitFit",
    "fit_logit",
    "logit_effective_df",
    "logit_objective",
    "logsumexp",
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


def logit_effective_df(
    x: FloatArray,
    actions: IntArray,
    alpha: FloatArray,
    *,
    l2: float,
    prior: FloatArray | None = None,
    mask: BoolArray | None = None,
) -> float:
    """The effective number of parameters of the penalised logit at ``alpha``:
    ``tr(H (H + l2 P)^-1)`` with ``H`` the Hessian of the negative log-likelihood and ``P`` the
    prior matrix (the ridge's degrees of freedom; Hastie, Tibshirani & Friedman 2009, eq. 7.34):
    ``d`` without a prior, less the more the prior holds the coefficients back."""
    d = x.shape[2]
    P = np.eye(d) if prior is None else prior
    H = _with_hessian(logit_objective(x, actions, alpha, 0.0, None, mask=mask))[2]
    return float(np.trace(np.linalg.solve(H + l2 * P, H)))
