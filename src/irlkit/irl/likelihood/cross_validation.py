"""The prior's precision by cross-validation over episodes (whole episodes held out).

**The fast path.** The ``folds x grid`` fits of one call are independent problems; they run in
:func:`irlkit._compiled.thread_count` threads with BLAS held to one thread (OpenBLAS's own
threads on these small matrices cost more than they save: on a loaded two-core machine a
147 x 147 solve took 60 ms on two BLAS threads against 0.4 ms on one). With no lapse (every
rate fixed at 0, where :func:`fit_lapse_logit` is :func:`fit_logit` itself) each fold's fits
run down the grid from the largest ``l2`` to the smallest, each started from the one before
(a regularisation path, as ``glmnet`` runs it), by :func:`_newton`: :func:`fit_logit`'s damped
Newton steps, line search and stopping test on the same objective, with the Hessian summed
over the *pairs* of open actions, ``sum_{a<b} p_a p_b (x_a - x_b)(x_a - x_b)^T`` (the same
matrix as ``sum_a p_a x_a x_a^T - mu mu^T``, on one row per decision with two open actions
where :func:`logit_objective` takes four). The objective is strictly convex, so every start
reaches the same optimum; the fits agree with :func:`fit_logit`'s to its stopping test
(``gtol``), and the held-out scores to rounding. :func:`reference_computations` turns the fast
path off (the straightforward loop, one cold :func:`fit_lapse_logit` per fit: the reference
of the tests and of ``benchmarks/bench_default_fit.py --reference``).
"""

from __future__ import annotations

import functools
import os
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from contextvars import ContextVar
from typing import Any

import numpy as np

from irlkit._arrays import FloatArray, IntArray
from irlkit.irl.likelihood.lapse import fit_lapse_logit, lapse_log_likelihood
from irlkit.irl.likelihood.logit import L2_GRID, BoolArray, logsumexp

__all__ = [
    "FitProgress",
    "chosen_l2",
    "cross_validate_l2",
    "episode_folds",
    "folds_chosen",
    "reference_computations",
    "step_fit_progress",
    "using_reference",
]

_REFERENCE: ContextVar[bool] = ContextVar("irlkit_likelihood_reference", default=False)
#: The step of the progress bar of the fit in this thread (:class:`FitProgress`), or None.
_STEP: ContextVar[Callable[[], object] | None] = ContextVar("irlkit_cv_step", default=None)


class FitProgress:
    """The progress bar of :class:`~irlkit.irl.likelihood.GridLikelihoodIRL`'s fit (shown when
    ``show``): one step per iteration and, while it is open, one per call of
    :func:`cross_validate_l2` in this thread (each cross-validated candidate, one per lag), out
    of ``est.n_iterations`` times both, for each of ``runs`` runs (``l2="aic"``: one per
    precision of the prior grid; the bar stops short when the iterations settle), and
    ``extra`` steps more (runs without cross-validation).
    ``step`` and ``close`` as :class:`irlkit._progress.ProgressBar`'s."""

    def __init__(self, show: bool, est: Any, pb: Any, runs: int = 1, extra: int = 0) -> None:
        from irlkit._progress import ProgressBar

        # as score_candidates decides; l2="aic" runs the iterations at fixed precisions
        cv = (isinstance(est.l2, str) and est.l2 != "aic") or len(pb.lags) > 1
        total = int(runs) * int(est.n_iterations) * (1 + (len(pb.lags) if cv else 0)) + extra
        self.bar = ProgressBar(show, "maximum-likelihood IRL", total)
        self._token: Any = _STEP.set(self.bar.step if show else None)

    def step(self, description: str | None = None) -> None:
        self.bar.step(description)

    def close(self) -> None:
        if self._token is not None:
            _STEP.reset(self._token)
            self._token = None
        self.bar.close()


@contextmanager
def reference_computations() -> Iterator[None]:
    """Within it (in this thread), :func:`cross_validate_l2` and the value basis of
    :func:`~irlkit.irl.likelihood.grid_basis_values` take their straightforward reference
    computations instead of their fast paths (the module docstrings)."""
    token = _REFERENCE.set(True)
    try:
        yield
    finally:
        _REFERENCE.reset(token)


def using_reference() -> bool:
    """Whether :func:`reference_computations` is in force in this thread."""
    return _REFERENCE.get()


@functools.cache
def _blas_controller() -> Any:
    """One threadpoolctl controller for the process (creating one inspects every library)."""
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


_pools: dict[int, ThreadPoolExecutor] = {}
_pool_lock = threading.Lock()


def _pool() -> ThreadPoolExecutor:
    """The process's pool of :func:`irlkit._compiled.thread_count` threads for the folds (one
    per process: after a ``fork`` a new one). Its jobs never wait on other jobs, so callers in
    several threads share it: their folds queue."""
    from irlkit._compiled import thread_count

    pid = os.getpid()
    with _pool_lock:
        if pid not in _pools:
            _pools.clear()
            _pools[pid] = ThreadPoolExecutor(thread_count(), "irlkit-cv")
        return _pools[pid]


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
    logit), scored by its own held-out log-likelihood. The fits run as the module docstring
    says (threads, warm starts), or one after another with :func:`reference_computations`.
    Inside a shown :class:`FitProgress` each call steps its bar once."""
    k, fold = episode_folds(groups, folds, rule)
    args = (x, actions, fold, tuple(grid), prior, gtol, max_iter, mask, lapse, kinds)
    return folds_chosen(
        fold, tuple(grid), rule, lambda j: _fold_scores(j, *args),
        lambda: _reference_scores(k, *args),
    )  # fmt: skip


def folds_chosen(
    fold: IntArray,
    grid: tuple[float, ...],
    rule: str,
    fast: Callable[[int], list[float]],
    reference: Callable[[], list[list[float]]],
) -> tuple[float, list[float]]:
    """``(chosen l2, held-out mean log-likelihood per grid value)`` of a cross-validation
    over the folds ``fold`` (each choice's, from :func:`episode_folds`): each fold's held-out
    log-likelihood sums per grid value by ``fast(j)``, in threads with BLAS on one thread (the
    module docstring), or all of them by ``reference()`` within :func:`reference_computations`;
    then the rule's choice (:func:`chosen_l2`) from the scores and their standard errors over
    the folds. Steps the open :class:`FitProgress` bar once."""
    from irlkit._compiled import thread_count

    k = int(fold.max()) + 1
    if using_reference():
        held = reference()
    else:
        with _blas_controller().limit(limits=1, user_api="blas"):
            if min(thread_count(), k) == 1:
                held = [fast(j) for j in range(k)]
            else:
                held = list(_pool().map(fast, range(k)))
    counts = np.array([max(1, int(np.sum(fold == j))) for j in range(k)], dtype=np.float64)
    total = np.array(held, dtype=np.float64)  # (k, len(grid)): each fold's held-out sum
    scores = [float(s) for s in total.sum(axis=0) / fold.size]
    per_fold = total / counts[:, None]
    ses = [float(np.std(per_fold[:, i], ddof=1) / np.sqrt(k)) for i in range(len(grid))]
    step_fit_progress()
    return chosen_l2(grid, scores, ses, rule), scores


def episode_folds(groups: Any, folds: int, rule: str) -> tuple[int, Any]:
    """``(k, fold)``: ``k = min(folds, episodes)`` folds and each choice's fold, whole
    episodes (``groups``) held out together; ValueError for an unknown ``rule`` or fewer than
    two episodes (the checks of every cross-validation of ``l2``)."""
    if rule not in ("best", "1se"):
        raise ValueError(f"rule must be 'best' or '1se'; got {rule!r}")
    uniq, rank = np.unique(groups, return_inverse=True)
    k = min(int(folds), uniq.size)
    if k < 2:
        raise ValueError(
            f"cross-validating l2 needs at least 2 episodes; got {uniq.size} (give l2 a value)"
        )
    return k, rank % k


def chosen_l2(grid: Any, scores: list[float], ses: list[float], rule: str) -> float:
    """The ``l2`` of ``grid`` that ``rule`` picks from the held-out ``scores`` and their
    standard errors ``ses`` (:func:`cross_validate_l2`'s docstring; ties to the larger)."""
    best = max(range(len(grid)), key=lambda i: (scores[i], grid[i]))
    if rule == "1se":
        ok = [i for i in range(len(grid)) if scores[i] >= scores[best] - ses[best]]
        best = max(ok, key=lambda i: grid[i])
    return float(grid[best])


def step_fit_progress() -> None:
    """One step of the open :class:`FitProgress` bar of this thread, if any: each
    cross-validation of a candidate (:func:`cross_validate_l2`, and the unit-level logit's)."""
    step = _STEP.get()
    if step is not None:
        step()


def _reference_scores(
    k: int, x: FloatArray, actions: IntArray, fold: IntArray, grid: tuple[float, ...],
    prior: FloatArray | None, gtol: float, max_iter: int, mask: BoolArray | None, lapse: Any,
    kinds: IntArray | None,
) -> list[list[float]]:  # fmt: skip
    """``[fold][grid value]``: the held-out log-likelihood sums, one cold
    :func:`fit_lapse_logit` per fold and grid value, one after another (the reference)."""
    held = [[0.0] * len(grid) for _ in range(k)]
    for i, l2 in enumerate(grid):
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
            held[j][i] = float(np.sum(logp))
    return held


def _no_lapse(lapse: Any) -> bool:
    """Whether every lapse rate of ``lapse`` is fixed at 0 (the plain logit)."""
    spec = list(lapse) if isinstance(lapse, (list, tuple)) else [lapse]
    return all(e is not None and float(e) == 0.0 for e in spec)


def _fold_scores(
    j: int, x: FloatArray, actions: IntArray, fold: IntArray, grid: tuple[float, ...],
    prior: FloatArray | None, gtol: float, max_iter: int, mask: BoolArray | None, lapse: Any,
    kinds: IntArray | None,
) -> list[float]:  # fmt: skip
    """Fold ``j``'s held-out log-likelihood (a sum) under the fit of each grid value on the
    other folds: down the grid by :func:`_newton` from the last fit (no lapse), or by a cold
    :func:`fit_lapse_logit` each."""
    test = fold == j
    tr_mask = None if mask is None else mask[~test]
    tr_kinds = None if kinds is None else kinds[~test]
    held_mask = None if mask is None else mask[test]
    held_kinds = None if kinds is None else kinds[test]
    xt, at = x[~test], actions[~test]
    pairs = _Pairs(xt, at, tr_mask) if _no_lapse(lapse) else None
    out = [0.0] * len(grid)
    alpha0: FloatArray | None = None
    order = sorted(range(len(grid)), key=lambda i: -grid[i]) if pairs else range(len(grid))
    for i in order:
        if pairs is not None:
            alpha = _newton(pairs, grid[i], prior, gtol, max_iter, alpha0)
            rates: Any = 0.0
            alpha0 = alpha
        else:
            fit = fit_lapse_logit(
                xt, at, l2=grid[i], prior=prior, lapse=lapse, kinds=tr_kinds, gtol=gtol,
                max_iter=max_iter, mask=tr_mask,
            )  # fmt: skip
            alpha, rates = fit.alpha, fit.lapse
        logp = lapse_log_likelihood(x[test], actions[test], alpha, rates, held_mask, held_kinds)
        out[i] = float(np.sum(logp))
    return out


class _Pairs:
    """The training choices of one fold as :func:`_newton` takes them: the features ``x``
    ``(n, A, d)`` flat, the chosen actions, the open actions, and each pair ``a < b`` of open
    actions of each choice with its feature difference ``x_a - x_b``."""

    def __init__(self, x: FloatArray, actions: IntArray, mask: BoolArray | None) -> None:
        n, A, d = x.shape
        self.x, self.n, self.A = x, n, A
        self.flat = x.reshape(n * A, d)
        self.rows = np.arange(n)
        self.actions = np.asarray(actions, dtype=np.int64)
        self.mask = mask
        self.onehot = np.zeros((n, A))
        self.onehot[self.rows, self.actions] = 1.0
        is_open = np.ones((n, A), dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        a, b = np.triu_indices(A, k=1)
        both = is_open[:, a] & is_open[:, b]  # (n, A(A-1)/2)
        self.pi, pair = np.nonzero(both)
        self.pa, self.pb = a[pair], b[pair]
        self.diff = x[self.pi, self.pa] - x[self.pi, self.pb]

    def logits(self, alpha: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``(z, lse)``: the logits (``-inf`` where closed) and their log-sum-exp per choice."""
        z = self.x @ alpha
        if self.mask is not None:
            z = np.where(self.mask, z, -np.inf)
        return z, logsumexp(z, axis=1)


#: :func:`_newton` takes one more Newton step once inside ``gtol``, unless already inside this
#: share of it. Near the optimum a Newton step squares the error, so a fit that stops just
#: inside ``gtol`` is still off, in the flattest directions (the reward's level, held back by
#: ``1e-4`` of the prior), by up to ``gtol`` over their curvature: on Acrobot's decisions
#: :func:`fit_logit` stopped once at a scaled gradient of 3e-9, 8e-4 from the optimum in
#: ``alpha``; the step more lands where the line search can no longer tell.
POLISH = 1e-3


def _newton(
    pairs: _Pairs,
    l2: float,
    prior: FloatArray | None,
    gtol: float,
    max_iter: int,
    alpha0: FloatArray | None,
) -> FloatArray:
    """:func:`fit_logit`'s answer (unweighted) on the choices of ``pairs`` from ``alpha0``
    (default 0): the same damped Newton steps and Armijo line search, on the Hessian summed
    over the pairs of open actions (module docstring), to ``gtol`` and one step more
    (:data:`POLISH`)."""
    d = pairs.flat.shape[1]
    P = np.eye(d) if prior is None else np.asarray(prior, dtype=np.float64)
    alpha = np.zeros(d) if alpha0 is None else np.array(alpha0, dtype=np.float64)
    rows, acts = pairs.rows, pairs.actions

    def value(t: FloatArray) -> float:
        z, lse = pairs.logits(t)
        return float(np.sum(lse) - np.sum(z[rows, acts]) + 0.5 * l2 * t @ P @ t)

    def full(t: FloatArray) -> tuple[float, FloatArray, FloatArray]:
        z, lse = pairs.logits(t)
        p = np.exp(z - lse[:, None])
        f = float(np.sum(lse) - np.sum(z[rows, acts]) + 0.5 * l2 * t @ P @ t)
        g = (p - pairs.onehot).reshape(-1) @ pairs.flat + l2 * (P @ t)
        w = p[pairs.pi, pairs.pa] * p[pairs.pi, pairs.pb]
        H = (pairs.diff * w[:, None]).T @ pairs.diff + l2 * P
        return f, g, H

    f, g, H = full(alpha)
    scale = max(1.0, float(pairs.n))
    it = polished = 0
    while it < max_iter:
        gn = np.max(np.abs(g)) / scale
        if gn <= POLISH * gtol or (gn <= gtol and polished):
            break
        polished += gn <= gtol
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
            fc = value(cand)
            if fc <= f + 1e-4 * t * slope or t < 1e-12:
                break
            t *= 0.5
        if t < 1e-12:
            break
        alpha = cand
        f, g, H = full(alpha)
    return alpha
