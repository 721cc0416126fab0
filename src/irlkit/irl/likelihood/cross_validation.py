"""The prior's precision by cross-validation over episodes (whole episodes held out)."""

from __future__ import annotations

from typing import Any

import numpy as np

from irlkit._arrays import FloatArray, IntArray
from irlkit.irl.likelihood.lapse import fit_lapse_logit, lapse_log_likelihood
from irlkit.irl.likelihood.logit import L2_GRID, BoolArray

__all__ = ["cross_validate_l2"]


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
