"""The logit with lapses: each choice, with probability ``e``, uniform over its open actions,
otherwise the logit's Boltzmann choice (Wichmann & Hill 2001)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from irlkit._arrays import FloatArray, IntArray
from irlkit.irl.likelihood.logit import BoolArray, fit_logit, logsumexp

__all__ = [
    "LAPSE_START",
    "LapseFit",
    "fit_lapse_logit",
    "lapse_log_likelihood",
    "lapse_objective",
    "mean_log_likelihood",
]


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


def mean_log_likelihood(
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
