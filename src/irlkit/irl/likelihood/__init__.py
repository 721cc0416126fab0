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
keys and late reactions with cell-by-cell rewards that do not carry to other episodes.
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
reward in units of its level, a cost per step where the demonstrations end at the goal
(:func:`fit_unit_level`; elsewhere the level left free by :func:`level_free_prior`), and the
prior's precision by Akaike's criterion, each precision scored under its own planned policy
(``l2="aic"``; ``l2="cv"``: :func:`cross_validate_l2`'s one-standard-error rule).

The package's modules: :mod:`~irlkit.irl.likelihood.logit` (the logit and Newton's method),
:mod:`~irlkit.irl.likelihood.lapse` (the logit with lapses), :mod:`~irlkit.irl.likelihood.priors`,
:mod:`~irlkit.irl.likelihood.cross_validation`, :mod:`~irlkit.irl.likelihood.unit_level` (the
reward in units of its level), :mod:`~irlkit.irl.likelihood.grid_basis` (the
value basis on the grid model), :mod:`~irlkit.irl.likelihood.events` (the decisions),
:mod:`~irlkit.irl.likelihood.likelihood_irl` (:class:`LikelihoodIRL`),
:mod:`~irlkit.irl.likelihood.grid_steps` and :mod:`~irlkit.irl.likelihood.grid_irl`
(:class:`GridLikelihoodIRL`).
"""

from __future__ import annotations

from irlkit.irl.likelihood.cross_validation import cross_validate_l2
from irlkit.irl.likelihood.events import CHOICES, DecisionEvents, decision_events
from irlkit.irl.likelihood.grid_basis import (
    grid_basis_q,
    grid_basis_values,
    interpolate_basis_q,
)
from irlkit.irl.likelihood.grid_irl import (
    AIC_L2_GRID,
    FIRST_KEYS,
    GOAL_SHARE,
    GOALS,
    GRID_PRIORS,
    LAG_GRID,
    GridLikelihoodIRL,
)
from irlkit.irl.likelihood.grid_steps import GridIterate
from irlkit.irl.likelihood.lapse import (
    LAPSE_START,
    LapseFit,
    fit_lapse_logit,
    lapse_log_likelihood,
    lapse_objective,
    mean_log_likelihood,
)
from irlkit.irl.likelihood.likelihood_irl import LikelihoodIRL
from irlkit.irl.likelihood.logit import (
    L2_GRID,
    LogitFit,
    fit_logit,
    logit_effective_df,
    logit_objective,
    logsumexp,
)
from irlkit.irl.likelihood.priors import (
    KEY_BIAS_PRIOR,
    PRIORS,
    SMOOTH_RIDGE,
    level_free_prior,
    prior_matrix,
)
from irlkit.irl.likelihood.unit_level import (
    UnitLevel,
    cross_validate_unit,
    fit_unit_level,
    unit_effective_df,
    unit_level,
)

#: ``mlirl`` (``--method mlirl``) is :class:`GridLikelihoodIRL`.
mlirl = GridLikelihoodIRL

__all__ = [
    "AIC_L2_GRID",
    "CHOICES",
    "FIRST_KEYS",
    "GOALS",
    "GOAL_SHARE",
    "GRID_PRIORS",
    "KEY_BIAS_PRIOR",
    "L2_GRID",
    "LAG_GRID",
    "LAPSE_START",
    "PRIORS",
    "SMOOTH_RIDGE",
    "DecisionEvents",
    "GridIterate",
    "GridLikelihoodIRL",
    "LapseFit",
    "LikelihoodIRL",
    "LogitFit",
    "UnitLevel",
    "cross_validate_l2",
    "cross_validate_unit",
    "decision_events",
    "fit_lapse_logit",
    "fit_logit",
    "fit_unit_level",
    "grid_basis_q",
    "grid_basis_values",
    "interpolate_basis_q",
    "lapse_log_likelihood",
    "lapse_objective",
    "level_free_prior",
    "logit_effective_df",
    "logit_objective",
    "logsumexp",
    "mean_log_likelihood",
    "mlirl",
    "prior_matrix",
    "unit_effective_df",
    "unit_level",
]
