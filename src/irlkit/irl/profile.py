"""Profile-likelihood intervals for linear contrasts of a fitted parameter vector.

For a convex negative log-likelihood ``f`` (in nats, penalty included) with minimum ``f0`` at
``theta_hat``, the level-``L`` likelihood-ratio interval of a contrast ``c @ theta`` is the set of
values ``v`` whose profile ``min {f(theta) : c @ theta = v}`` is within ``q = chi2_1(L) / 2`` of
``f0``. Its ends are the smallest and largest ``c @ theta`` over the convex set
``{theta : f(theta) <= f0 + q}``, so each end is one smooth constrained problem (SLSQP) rather
than a root search over many refits.

Why not only the bootstrap: where the data pin a reward from one side only (nobody leaves a
state, so its reward only has to be "large enough"), the resampled estimates all land near the
original one and percentile intervals miss the truth; the likelihood ratio sees how far the flat
side reaches.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize
from scipy.stats import chi2

from irlkit._arrays import FloatArray

__all__ = [
    "FloatArray",
    "Objective",
    "ProfileIntervals",
    "profile_intervals",
]

Objective = Callable[[FloatArray], tuple[float, FloatArray]]


@dataclass(frozen=True)
class ProfileIntervals:
    """Likelihood-ratio intervals ``[lower[k], upper[k]]`` of ``contrasts[k] @ theta``.

    ``open_lower`` / ``open_upper`` mark ends that reached the search box (``theta_hat +- box``):
    the likelihood barely constrains that side, and the true end lies further out.
    ``stalled_lower`` / ``stalled_upper`` mark ends where SLSQP stopped at a feasible point
    (inside the likelihood-ratio region) without meeting its convergence test: the end shown is
    inside the interval, so the true interval is at least that wide. ``estimate`` is
    ``contrasts @ theta_hat``, ``f0`` the minimum and ``threshold`` the ``q`` above it.
    """

    estimate: FloatArray
    lower: FloatArray
    upper: FloatArray
    open_lower: NDArray[np.bool_]
    open_upper: NDArray[np.bool_]
    theta_hat: FloatArray
    f0: float
    threshold: float
    n_evals: int
    stalled_lower: NDArray[np.bool_] | None = None
    stalled_upper: NDArray[np.bool_] | None = None


class _Memo:
    """``fun`` with the last point remembered (SLSQP asks for value and gradient separately)."""

    def __init__(self, fun: Objective) -> None:
        self.fun = fun
        self.x: FloatArray | None = None
        self.value = 0.0
        self.grad: FloatArray = np.zeros(0)
        self.n_evals = 0

    def __call__(self, x: FloatArray) -> tuple[float, FloatArray]:
        if self.x is None or not np.array_equal(x, self.x):
            v, g = self.fun(x)
            self.x = np.array(x, dtype=np.float64)
            self.value, self.grad = float(v), np.asarray(g, dtype=np.float64)
            self.n_evals += 1
        return self.value, self.grad


def _quadratic_ends(
    fun: Objective, theta: FloatArray, C: FloatArray, q: float, box: float
) -> FloatArray:
    """``(2, K, d)`` starting points: each end of the quadratic approximation of ``fun`` at
    ``theta`` (Hessian by central differences of the gradient), clipped to the box. Starting
    SLSQP there rather than at ``theta`` saves most of its iterations."""
    d = theta.size
    h = 1e-5 * np.maximum(1.0, np.abs(theta))
    H = np.zeros((d, d))
    for i in range(d):
        e = np.zeros(d)
        e[i] = h[i]
        H[:, i] = (fun(theta + e)[1] - fun(theta - e)[1]) / (2.0 * h[i])
    H = 0.5 * (H + H.T)
    w, V = np.linalg.eigh(H)
    w = np.maximum(w, 1e-9 * max(1.0, float(w.max())))
    step = (C @ V / w) @ V.T  # rows H^-1 c
    var = np.einsum("kd,kd->k", step, C)
    step *= np.sqrt(2.0 * q / np.maximum(var, 1e-300))[:, None]
    ends = np.stack([theta - step, theta + step])
    return np.clip(ends, theta - box, theta + box)


def profile_intervals(
    fun: Objective,
    theta_hat: FloatArray,
    contrasts: FloatArray,
    *,
    level: float = 0.9,
    box: float = 20.0,
    max_iter: int = 500,
    on_step: Callable[[], None] | None = None,
) -> ProfileIntervals:
    """Likelihood-ratio intervals of ``contrasts @ theta`` (``(K, d)``) for a convex ``fun``.

    ``fun(theta)`` returns the negative log-likelihood in nats (with any penalty) and its
    gradient. ``theta_hat`` is polished first (L-BFGS-B to a tight tolerance), so ``f0`` is the
    minimum. ``box``: every coordinate stays within ``box`` of ``theta_hat``; an end that needs
    more is returned at the box and flagged open. ``on_step`` is called after each contrast.

    An end where SLSQP stops at a feasible point without converging is kept and flagged
    (``stalled_lower``/``stalled_upper``); RuntimeError (naming the contrast and side) where no
    answer is feasible.
    """
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1); got {level}")
    if box <= 0:
        raise ValueError(f"box must be > 0; got {box}")
    C = np.atleast_2d(np.asarray(contrasts, dtype=np.float64))
    th0 = np.asarray(theta_hat, dtype=np.float64)
    if C.shape[1] != th0.size:
        raise ValueError(f"contrasts have {C.shape[1]} columns; theta has {th0.size}")
    memo = _Memo(fun)
    polish = minimize(
        memo,
        th0,
        jac=True,
        method="L-BFGS-B",
        options={"maxiter": 10 * max_iter, "gtol": 1e-9, "ftol": 1e-15},
    )
    theta = np.asarray(polish.x, dtype=np.float64)
    f0 = float(memo(theta)[0])
    if f0 > memo(th0)[0]:  # the polish should never end worse than it started
        theta, f0 = th0, float(memo(th0)[0])
    q = float(chi2.ppf(level, 1)) / 2.0
    starts = _quadratic_ends(memo, theta, C, q, box)
    bounds = [(t - box, t + box) for t in theta]
    lo_box, hi_box = theta - box, theta + box
    K = C.shape[0]
    ends = np.zeros((2, K))
    open_ = np.zeros((2, K), dtype=bool)
    cons = {
        "type": "ineq",
        "fun": lambda th: np.array([f0 + q - memo(th)[0]]),
        "jac": lambda th: -memo(th)[1][None, :],
    }
    stalled = np.zeros((2, K), dtype=bool)
    for k in range(K):
        for side in (0, 1):  # minimise c @ theta, then maximise it
            x, stalled[side, k] = _profile_end(
                memo, C[k], side, (starts[side, k], theta), bounds, cons, (f0 + q, f0), max_iter, k
            )
            ends[side, k] = float(C[k] @ x)
            tol = 1e-6 * box
            open_[side, k] = bool(np.any((x <= lo_box + tol) | (x >= hi_box - tol)))
        if on_step is not None:
            on_step()
    return ProfileIntervals(
        estimate=C @ theta,
        lower=ends[0],
        upper=ends[1],
        open_lower=open_[0],
        open_upper=open_[1],
        theta_hat=theta,
        f0=f0,
        threshold=q,
        n_evals=memo.n_evals,
        stalled_lower=stalled[0],
        stalled_upper=stalled[1],
    )


def _profile_end(
    memo: _Memo,
    c: FloatArray,
    side: int,
    x0s: tuple[FloatArray, FloatArray],
    bounds: list[tuple[float, float]],
    cons: dict[str, object],
    levels: tuple[float, float],
    max_iter: int,
    k: int,
) -> tuple[FloatArray, bool]:
    """One end of contrast ``k``'s interval: ``(theta at the end, stalled)``.

    SLSQP minimises (``side`` 0) or maximises (1) ``c @ theta`` subject to
    ``memo(theta) <= levels[0]`` (``levels``: the region's level and the minimum), from each
    start of ``x0s`` in turn (the quadratic approximation's end, then the estimate: SLSQP can
    stall where its start is already optimal).
    The first converged and feasible answer is returned; else the best feasible one, flagged
    stalled; RuntimeError (naming the contrast and side) when no answer is feasible."""
    sign = 1.0 if side == 0 else -1.0
    level_f, f0 = levels
    best: FloatArray | None = None
    last = ""
    for x0 in x0s:
        res = minimize(
            lambda th: (sign * float(c @ th), sign * c),
            x0,
            jac=True,
            method="SLSQP",
            bounds=bounds,
            constraints=[cons],
            options={"maxiter": max_iter, "ftol": 1e-10},
        )
        slack = level_f - memo(res.x)[0]
        last = f"{res.message}; constraint slack {slack:.3g}"
        if slack >= -1e-6 * max(1.0, abs(f0)):  # feasible
            x = np.asarray(res.x, dtype=np.float64)
            if res.success:
                return x, False
            if best is None or sign * float(c @ x) < sign * float(c @ best):
                best = x
    if best is not None:
        return best, True
    which = "lower" if side == 0 else "upper"
    raise RuntimeError(
        f"profile interval of contrast {k} ({which} end): SLSQP did not converge ({last})"
    )
