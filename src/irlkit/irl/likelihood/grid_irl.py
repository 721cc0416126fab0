"""Maximum-likelihood IRL on the planner's grid model (:class:`GridLikelihoodIRL`, ``mlirl``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from irlkit._arrays import FloatArray
from irlkit.features import FeatureMap
from irlkit.irl._estimator import Estimator, learned
from irlkit.irl.demo_methods import DemoPairs
from irlkit.irl.likelihood.events import CHOICES, DecisionEvents
from irlkit.irl.likelihood.grid_steps import (
    GOAL_SHARE,
    LAG_GRID,
    GridIterate,
    GridProblem,
    Under,
    choose_candidate,
    features_under,
    grid_problem,
    iterate_record,
    score_candidates,
    select_iterate,
    stalled,
    with_own_scores,
)
from irlkit.irl.likelihood.logit import L2_GRID
from irlkit.rewards import LinearReward

__all__ = [
    "AIC_L2_GRID",
    "FIRST_KEYS",
    "GOALS",
    "GOAL_SHARE",
    "GRID_PRIORS",
    "LAG_GRID",
    "GridLikelihoodIRL",
]

#: How :class:`GridLikelihoodIRL` takes each episode's first key.
FIRST_KEYS = ("bias", "choice", "free", "lapse")
#: The priors of :class:`GridLikelihoodIRL` (its ``prior``).
GRID_PRIORS = ("level-free", "ridge", "unit-level")
#: How :class:`GridLikelihoodIRL` weighs reaching the goal (its ``goal``).
GOALS = ("prefer", "ignore")
#: The prior precisions ``l2="aic"`` runs: :data:`L2_GRID` and one ten times weaker, for a
#: basis as large as Acrobot's 144 cells, where at 0.1 a delayed reward far from the truth can
#: still beat the undelayed one by Akaike's criterion from the planner's demonstrations.
AIC_L2_GRID = (0.01, *L2_GRID)


@dataclass
class GridLikelihoodIRL(Estimator):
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
    largest entry), when they stall (an iterate's own likelihood beats the best earlier one by
    less than ``ll_tol`` per decision: the policy changes at a few nodes back and forth and
    ``alpha`` with it) or after ``n_iterations``; the reward returned is the iterate of the
    highest own likelihood (``selected_``). The iterations need not settle: the prior chosen by
    cross-validation can alternate between a smooth and a detailed reward, each best under the
    other's policy; the own likelihood then decides.

    **Prior.** ``prior="level-free"`` (:func:`level_free_prior`): a ridge on the part of
    ``alpha`` that varies the reward between states, the level (the intercept) almost free, as in
    a regression; ``"ridge"``: the whole of ``alpha``; ``"unit-level"`` (the default,
    :mod:`~irlkit.irl.likelihood.unit_level`): on demonstrations that mostly reach the goal
    (more than :data:`GOAL_SHARE` of their episodes end by the env's termination or, on a fixed
    horizon, in a terminal state), the reward written as a scale times ``-1`` per step plus a
    contrast in units of that step cost, the ridge on the contrast: the ends fix the level's
    sign (a level that pays makes the planner never finish), and a sharp demonstrator's pothole
    costs no more prior than a noisy one's. Elsewhere, and with lapses (which it does not
    model), ``"unit-level"`` fits the level-free prior (``prior_`` says which).

    **Choosing l2 by Akaike's criterion** (``l2="aic"``, the default). The iterations are run at
    every precision of :data:`AIC_L2_GRID` in turn, each from the uniformly random policy (a run
    started from a stronger precision's end instead, a continuation path, is faster but stays
    near that end, and missed the pothole from some of the planner's demonstrations), and the
    iterate kept is the one of the highest own mean log-likelihood less its effective number of
    parameters per decision (``tr(H (H + prior)^-1)``: Akaike's criterion with the ridge's
    degrees of freedom), among those that reach the goal. Unlike the cross-validation of step 2,
    which scores every ``l2`` on the features of the policy of the current iterate (exact only
    at that iterate's own reward), each precision is here scored under its own planned policy:
    the iterations at a strong prior settle on a near-constant reward whose policy favours the
    same reward again. With ``lag="cv"`` each precision is run twice: with the lag
    cross-validated at every iteration, and with no reaction delay (lag 0, the textbook model);
    Akaike's criterion chooses among the iterates of both. The lag cross-validated under the
    first iterations' policies, which are not yet the reward's own, can settle on a delay the
    demonstrator does not have: from the planner's Acrobot swing-up demonstrations it chose a
    delay of a few steps and a reward whose plan hangs the arm, where the undelayed runs recover
    the swing-up (the results' "Reward recovery by the default"). The criterion charges an
    iterate its reward's effective parameters, not the choice of its lag: a cross-validated
    run's iterates pay nothing more for the lag they were chosen among eleven for.

    **Lapses and first keys** (options; the defaults are the model above). ``lapse``: with that
    probability a decision is a lapse, uniform over its open keys, otherwise the Boltzmann
    choice (:func:`fit_lapse_logit`); ``"ml"`` estimates the rate with ``alpha`` in every fit
    (each cross-validation fold its own). ``first_key``: each episode's first key is a choice
    like the changes with a preference of its own for each key (``"bias"``, the default: one
    more logit coefficient per key, on the first decisions only, outside the reward: the
    alternative-specific constants of discrete choice (McFadden 1974); a person starts every
    episode with the key they always start with, and in ``irlkit record`` that key also starts
    play, so it need not be the reward's doing), a choice like the changes with no such
    preference (``"choice"``: the reward must then explain the first keys),
    is left out of the likelihood (``"free"``), or a choice with a lapse rate of its own,
    estimated (``"lapse"``). The key biases are held back by :data:`KEY_BIAS_PRIOR` times
    ``l2``, as nearly free as the reward's level; they change Q* nowhere, only the likelihood
    of the first keys (``key_bias_``). With ``"free"`` the level of the reward is left to the
    key changes alone, which ``"bias"`` keeps tied to the first keys through their differences
    in Q*.

    **Reaching the goal** (``goal="prefer"``, the default). When the demonstrations mostly reach
    the env's goal (more than :data:`GOAL_SHARE` of their episodes end by the env's own
    termination), a candidate reward should too: each iteration takes the cross-validated
    candidates (one ``(lag, l2)`` per lag) in the order of their held-out scores and keeps the
    first whose planned policy, run from the demonstrated episodes' starts, reaches the goal
    from more than that share of them (the best-scored candidate when none does), and the
    reward returned is the iterate of the highest own likelihood among those that reach it
    (among all when none does). Only the demonstrations and the env's termination are used,
    never the task's reward. Where the best-scored candidate reaches the goal, the fit is
    ``goal="ignore"``'s: the held-out score alone.

    Args:
        gamma: discount of the planner and of the values.
        l2: prior precision on the total log-likelihood, or ``"cv"`` or ``"aic"`` (from
            :data:`L2_GRID`, with "aic" :data:`AIC_L2_GRID`, above).
        lag: the reaction delay in steps, or ``"cv"`` (from :data:`LAG_GRID`).
        choices: ``"switches"`` or ``"all"`` (above).
        l2_rule: how cross-validation (``l2="cv"``) picks ``l2``: ``"1se"`` (default), the
            largest within one
            standard error of the best held-out score, or ``"best"`` (:func:`cross_validate_l2`).
        prior: ``"level-free"``, ``"ridge"`` or ``"unit-level"`` (above).
        cv_folds: folds of the cross-validation over episodes.
        n_iterations: at most this many logit fits (each followed by one plan).
        alpha_tol: the iterations stop when ``alpha`` moves by less (relative, above).
        ll_tol: the iterations also stop (stalled, not settled) when an iterate's own mean
            log-likelihood beats the best earlier one of its run by less than this (0: only
            when it is no better).
        gtol, max_iter: the Newton solver's tolerance and iteration limit.
        lapse: the lapse rate of the decisions, in ``[0, 1)`` (default 0: none), or ``"ml"``.
        first_key: ``"bias"``, ``"choice"``, ``"free"`` or ``"lapse"`` (above).
        goal: ``"prefer"`` or ``"ignore"`` (above).

    Attributes (after ``fit``): ``alpha_``, ``reward_``, ``selected_`` (index into
    ``history_``), ``history_`` (a :class:`~irlkit.irl.likelihood.grid_steps.GridIterate` per
    iteration), ``demonstrated_goal_share_``, ``converged_`` (True exactly when the selected
    logit fit converged and ``alpha`` settled), ``settled_`` (whether the selected iterate's
    run settled; a stalled run has not), ``l2_``, ``prior_`` (the
    prior fitted), ``lag_``, ``lapse_`` (the
    decisions' lapse rate), ``first_key_lapse_`` (the first keys', or None), ``key_bias_``
    (``(A,)`` the first keys' key biases with ``first_key="bias"``, else None),
    ``mean_log_likelihood_``, ``accuracy_``, ``n_iter_``, ``pairs_``, ``events_``.
    """

    gamma: float = 0.99
    l2: float | str = "aic"
    lag: int | str = "cv"
    l2_rule: str = "1se"
    choices: str = "switches"
    prior: str = "unit-level"
    cv_folds: int = 5
    n_iterations: int = 8
    alpha_tol: float = 1e-3
    ll_tol: float = 1e-3
    gtol: float = 1e-8
    max_iter: int = 100
    lapse: float | str = 0.0
    first_key: str = "bias"
    goal: str = "prefer"

    alpha_: FloatArray = learned()
    reward_: LinearReward = learned()
    history_: list[GridIterate] = learned()
    selected_: int = learned()
    demonstrated_goal_share_: float = learned()
    converged_: bool = learned()
    settled_: bool = learned()
    l2_: float = learned()
    prior_: str = learned()
    lag_: int = learned()
    lapse_: float = learned()
    first_key_lapse_: float | None = learned()
    key_bias_: FloatArray | None = learned()
    mean_log_likelihood_: float = learned()
    accuracy_: float = learned()
    n_iter_: int = learned()
    pairs_: DemoPairs = learned()
    events_: DecisionEvents = learned()

    def _check(self) -> None:
        if self.goal not in GOALS:
            raise ValueError(f"goal must be one of {GOALS}; got {self.goal!r}")
        if isinstance(self.l2, str):
            if self.l2 not in ("cv", "aic"):
                raise ValueError(f"l2 must be a number > 0, 'cv' or 'aic'; got {self.l2!r}")
        elif not self.l2 > 0:
            raise ValueError(f"l2 must be > 0 (it keeps the optimum finite); got {self.l2}")
        if not self.alpha_tol > 0:
            raise ValueError(f"alpha_tol must be > 0; got {self.alpha_tol}")
        if not self.ll_tol >= 0:
            raise ValueError(f"ll_tol must be >= 0; got {self.ll_tol}")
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
        if self.prior not in GRID_PRIORS:
            raise ValueError(f"prior must be one of {GRID_PRIORS}; got {self.prior!r}")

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
        self, problem: object, expert: object, features: FeatureMap, *, progress: bool = False
    ) -> GridLikelihoodIRL:
        """Fit from a ``GridModel`` (the ``problem``) and :class:`~irlkit.data.Demonstrations`
        of its env (the ``expert``); returns ``self``."""
        self._check()
        pb = grid_problem(self, problem, expert, features)
        if self.l2 == "aic":
            history, settled = self._path(pb, progress)
        else:
            history, done, _, _ = self._iterate(pb, progress)
            settled = [done] * len(history)
        self.history_ = history
        self.selected_ = select_iterate(pb, history, aic=self.l2 == "aic")
        self._keep(pb, history[self.selected_], settled[self.selected_])
        return self

    def _path(self, pb: GridProblem, progress: bool) -> tuple[list[GridIterate], list[bool]]:
        """``l2="aic"``: the iterations at each prior precision of :data:`AIC_L2_GRID`, from
        the largest to the smallest, each run from the uniformly random policy (whose features
        are solved once for all runs), and with ``lag="cv"`` a second run at each precision
        with no reaction delay (lag 0); every iterate, and whether its run settled."""
        from dataclasses import replace

        from irlkit.irl.likelihood.cross_validation import FitProgress

        history: list[GridIterate] = []
        settled: list[bool] = []
        # lag="cv": the textbook model (no delay) as a run of its own at every precision
        undelayed = replace(pb, lags=(0,)) if len(pb.lags) > 1 and 0 in pb.lags else None
        runs = len(AIC_L2_GRID)
        extra = runs * self.n_iterations if undelayed is not None else 0
        bar = FitProgress(progress, self, pb, runs=runs, extra=extra)  # one bar over every run
        A, N = pb.model.n_actions, pb.model.grid.n_nodes
        start, _ = features_under(pb, np.full((A, N), 1.0 / A), self.gamma, None)
        warm: FloatArray | None = None
        try:
            for l2 in sorted(AIC_L2_GRID, reverse=True):
                paths = [(replace(self, l2=l2), pb)]
                if undelayed is not None:
                    paths.append((replace(self, l2=l2, lag=0), undelayed))
                for est, problem in paths:
                    run, done, _, warm = est._iterate(problem, progress, bar, start, warm)
                    history += run
                    settled += [done] * len(run)
        finally:
            bar.close()
        return history, settled

    def _iterate(
        self,
        pb: GridProblem,
        progress: bool,
        shared: Any = None,
        start: Under | None = None,
        warm: FloatArray | None = None,
    ) -> tuple[list[GridIterate], bool, Under, FloatArray | None]:
        """The iterations (class docstring), each scored under its own planned policy; whether
        ``alpha`` settled; the features under the last node policy; and the last plan's values
        (each plan starts from the one before's, from ``warm`` at first). ``start``: the
        features under the policy to start from (default: the uniformly random policy's,
        solved here). ``shared``: the caller's bar (``l2="aic"``'s, over its runs), else one
        of its own."""
        from irlkit.irl.likelihood.cross_validation import FitProgress

        A, N = pb.model.n_actions, pb.model.grid.n_nodes
        node_policy: Any = np.full((A, N), 1.0 / A) if start is None else start[0]
        under = start  # the features under the last policy (their values: the next warm start)
        history: list[GridIterate] = []
        settled = False
        bar = FitProgress(progress, self, pb) if shared is None else shared
        try:
            for it in range(1, self.n_iterations + 1):
                under, same = features_under(pb, node_policy, self.gamma, under)
                if history:
                    history[-1] = with_own_scores(pb, history[-1], under[1])
                    # the policy the last iterate was fitted under, again: a fixed point
                    settled = settled or same
                    if settled or stalled(history, self.ll_tol):
                        break
                xs = under[1]
                cand = choose_candidate(self, pb, xs, score_candidates(self, pb, xs), warm)
                warm = cand.planned.values
                greedy = np.argmax(cand.planned.q, axis=0).astype(np.int64)
                changed = 1.0 if node_policy.ndim == 2 else float(np.mean(greedy != node_policy))
                history.append(iterate_record(pb, it, cand, xs, changed))
                if len(history) > 1:
                    last = history[-2].coefficients()
                    step = float(np.max(np.abs(cand.fit.alpha - last)))
                    settled = step <= self.alpha_tol * max(1e-12, float(np.max(np.abs(last))))
                node_policy = greedy
                bar.step(f"maximum-likelihood IRL: iteration {it}")
            if history[-1].own_log_likelihood is None:
                under, _ = features_under(pb, node_policy, self.gamma, under)
                history[-1] = with_own_scores(pb, history[-1], under[1])
        finally:
            if shared is None:
                bar.close()
        assert under is not None  # computed at the first iteration
        return history, settled, under, warm

    def _keep(self, pb: GridProblem, h: GridIterate, settled: bool) -> None:
        """The learned results of the selected iterate ``h``."""
        assert h.own_log_likelihood is not None and h.own_accuracy is not None
        self.demonstrated_goal_share_ = pb.demonstrated_goal_share
        self.alpha_ = np.asarray(h.alpha, dtype=np.float64)
        self.reward_ = LinearReward(pb.features, self.alpha_)
        self.l2_ = float(h.l2)
        # "unit-level" where it applies (the class docstring), else the prior matrix's
        self.prior_ = "unit-level" if pb.unit is not None else "level-free"
        if self.prior == "ridge":
            self.prior_ = "ridge"
        self.lag_ = int(h.lag)
        self.lapse_ = float(h.lapse[0])
        self.first_key_lapse_ = float(h.lapse[1]) if pb.kinds is not None else None
        self.key_bias_ = None if h.key_bias is None else np.asarray(h.key_bias)
        self.settled_ = settled
        self.converged_ = bool(h.converged and settled)
        self.mean_log_likelihood_ = float(h.own_log_likelihood)
        self.accuracy_ = float(h.own_accuracy)
        self.n_iter_ = len(self.history_)
        self.pairs_ = pb.pairs
        self.events_ = pb.events
