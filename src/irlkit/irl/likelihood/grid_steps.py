"""The steps of :class:`~irlkit.irl.likelihood.GridLikelihoodIRL`'s fit: the decisions and the
prior it fits (:class:`GridProblem`), the logit features under a node policy, the candidates of
one iteration and the one kept (:class:`Candidate`), and the record of each iteration
(:class:`GridIterate`)."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from irlkit._arrays import FloatArray, IntArray
from irlkit.envs.base import run_episodes
from irlkit.irl.demo_methods import (
    DemoPairs,
    check_grid_model,
    demonstrated_pairs,
    demonstrated_starts,
)
from irlkit.irl.likelihood.cross_validation import cross_validate_l2
from irlkit.irl.likelihood.events import DecisionEvents, decision_events
from irlkit.irl.likelihood.grid_basis import grid_basis_q, grid_basis_values, interpolate_basis_q
from irlkit.irl.likelihood.lapse import LapseFit, fit_lapse_logit, mean_log_likelihood
from irlkit.irl.likelihood.logit import L2_GRID, BoolArray, logit_effective_df
from irlkit.irl.likelihood.priors import KEY_BIAS_PRIOR, level_free_prior
from irlkit.irl.likelihood.unit_level import (
    UnitLevel,
    cross_validate_unit,
    fit_unit_level,
    unit_effective_df,
    unit_level,
)
from irlkit.rewards import LinearReward

__all__ = [
    "GOAL_SHARE",
    "LAG_GRID",
    "Candidate",
    "GridIterate",
    "GridProblem",
    "Under",
    "choose_candidate",
    "features_under",
    "grid_problem",
    "iterate_record",
    "logit_features",
    "score_candidates",
    "select_iterate",
    "stalled",
    "with_own_scores",
]

#: The reaction delays (in steps) ``lag="cv"`` chooses from.
LAG_GRID = tuple(range(11))
#: More than this share of episodes reaching the goal is "mostly" (:class:`GridLikelihoodIRL`'s
#: ``goal="prefer"``, and of ``irlkit.experiments.demos.explains_demonstrated_success``).
GOAL_SHARE = 0.5


@dataclass(frozen=True, eq=False)
class GridProblem:
    """What every iteration of one fit shares.

    Attributes:
        model, features: the grid model and the reward basis.
        pairs, events: the demonstrated pairs and the decisions among them.
        actions, mask: the decisions' actions ``(m,)`` and open actions ``(m, A)`` (or None).
        lags: the reaction delays tried.
        prior: the ``(d + b, d + b)`` prior matrix (None: the identity).
        n_bias: the key-bias columns ``b`` (``A`` with ``first_key="bias"``, else 0).
        first_rows: ``(m,)`` True on each episode's first decision.
        kinds: ``(m,)`` the kind of each decision (with ``first_key="lapse"``), or None.
        lapse: the lapse spec of :func:`fit_lapse_logit` (a rate, None, or one per kind).
        demonstrated_goal_share: the share of the demonstrated episodes that reach the goal.
        check_goal: whether candidates are checked for reaching the goal.
        starts: the demonstrated episodes' starts ``(E, n)``.
        unit: the unit-level parametrisation (``prior="unit-level"`` on demonstrations that
            mostly reach the goal), or None (the prior matrix ``prior``).
    """

    model: Any
    features: Any
    pairs: DemoPairs
    events: DecisionEvents
    actions: IntArray
    mask: BoolArray | None
    lags: tuple[int, ...]
    prior: FloatArray | None
    n_bias: int
    first_rows: Any
    kinds: IntArray | None
    lapse: Any
    demonstrated_goal_share: float
    check_goal: bool
    starts: FloatArray
    unit: UnitLevel | None = None

    @property
    def n_features(self) -> int:
        return int(self.features.n_features)

    def reaches(self, policy: Any) -> float:
        """The share of the demonstrated starts from which ``policy`` reaches the goal (NaN
        when the goal is not checked)."""
        if not self.check_goal:
            return float("nan")
        stats = run_episodes(self.model.env, policy, self.starts, rng=np.random.default_rng(0))
        return float(stats.success_rate)


def _prior(est: Any, problem_model: Any, features: Any, n_bias: int) -> FloatArray | None:
    """The prior matrix of ``alpha`` (and of the key biases after it)."""
    live = _live_nodes(problem_model)
    P = level_free_prior(features, live) if est.prior != "ridge" else None
    if not n_bias:
        return P
    # first_key="bias": the first keys' logit gets one column per key, 1 for that key on an
    # episode's first decision (0 elsewhere): a preference for the key an episode is started
    # with that the reward does not have to explain (alternative-specific constants)
    d = int(features.n_features)
    base = np.eye(d) if P is None else P
    out = np.zeros((d + n_bias, d + n_bias))
    out[:d, :d] = base
    out[d:, d:] = KEY_BIAS_PRIOR * np.eye(n_bias)
    return out


def grid_problem(est: Any, model: Any, demos: Any, features: Any) -> GridProblem:
    """The decisions, prior and goal check of ``est`` (a :class:`GridLikelihoodIRL`) on
    ``demos`` of ``model``'s env; ValueError when there is nothing to fit."""
    check_grid_model(model)
    pairs = demonstrated_pairs(demos, model.env)
    events = decision_events(pairs, est.choices, first=est.first_key != "free")
    if len(events) == 0:
        raise ValueError(
            "the demonstrations hold no decision to fit: no episode changes its key after "
            "the first step (first_key='choice' counts the first keys too)"
        )
    A = model.n_actions
    lags = LAG_GRID if isinstance(est.lag, str) else (int(est.lag),)
    first_rows = np.r_[True, events.episode[1:] != events.episode[:-1]]
    n_bias = A if est.first_key == "bias" else 0
    change_lapse = None if isinstance(est.lapse, str) else float(est.lapse)
    kinds: IntArray | None = None
    lapse: Any = change_lapse
    if est.first_key == "lapse":  # kind 1: the first keys, with a rate of their own
        kinds = first_rows.astype(np.int64)
        lapse = [change_lapse, None]
    cv = isinstance(est.l2, str) or len(lags) > 1
    if cv and np.unique(events.episode).size < 2:
        raise ValueError(
            "choosing l2 or lag by cross-validation needs decisions from at least 2 "
            "episodes; give l2 and lag values"
        )
    share = reached_goal_share(demos, model.env)
    unit = None
    if est.prior == "unit-level" and share > GOAL_SHARE and lapse == 0.0 and kinds is None:
        unit = unit_level(features, _live_nodes(model))
    return GridProblem(
        model=model, features=features, pairs=pairs, events=events, actions=events.actions,
        mask=events.mask(A), lags=lags, prior=_prior(est, model, features, n_bias),
        n_bias=n_bias, first_rows=first_rows, kinds=kinds, lapse=lapse,
        demonstrated_goal_share=share, check_goal=est.goal == "prefer" and share > GOAL_SHARE,
        starts=demonstrated_starts(demos.trajectories, model.env), unit=unit,
    )  # fmt: skip


def reached_goal_share(demos: Any, env: Any) -> float:
    """The share of the demonstrated episodes that reach the goal: that end by the env's
    termination, or (on a fixed horizon, where the goal absorbs) whose last state is terminal."""
    ends = []
    for t in demos.trajectories:
        last = env.obs_to_state(np.asarray(t.observations[-1:], dtype=np.float64))
        ends.append(bool(t.terminated) or bool(np.asarray(env.is_terminal(last))[0]))
    return float(np.mean(ends))


def _live_nodes(model: Any) -> FloatArray:
    """The grid's nodes that are not terminal."""
    live = model.grid.nodes()
    if model.terminal_nodes is not None:
        live = live[~np.asarray(model.terminal_nodes, dtype=bool)]
    return np.asarray(live, dtype=np.float64)


def logit_features(
    pb: GridProblem, policy: FloatArray, gamma: float, guess: FloatArray | None
) -> tuple[dict[int, FloatArray], FloatArray]:
    """``({lag: x}, V_b)``: the logit features ``(m, A, d + b)`` at each lag under the node
    ``policy`` (centred over the actions: the logit is blind to per-state shifts), and the value
    basis they came from (the warm start of the next solve, ``guess`` this one's)."""
    model, A = pb.model, pb.model.n_actions
    Vb = grid_basis_values(model, pb.features, policy, gamma=gamma, guess=guess)
    qb = grid_basis_q(model, pb.features, policy, gamma=gamma, values=Vb)
    out = {}
    for lag in pb.lags:
        x = interpolate_basis_q(model.grid, qb, pb.events.states_at(pb.pairs, lag))
        if pb.n_bias:
            keys = np.zeros((x.shape[0], A, pb.n_bias))
            keys[pb.first_rows] = np.eye(A)
            x = np.concatenate([x, keys], axis=2)
        out[lag] = x - x.mean(axis=1, keepdims=True)
    return out, Vb


#: The logit features under one node policy: ``(policy, {lag: x}, V_b)``.
Under = tuple[Any, dict[int, FloatArray], FloatArray]


def features_under(
    pb: GridProblem, policy: Any, gamma: float, last: Under | None
) -> tuple[Under, bool]:
    """The logit features under ``policy`` (:func:`logit_features`, its solve started from the
    value basis of ``last``), and whether they are ``last``'s: reused, not solved again, when
    ``policy`` is ``last``'s exactly."""
    if last is not None and np.shape(policy) == np.shape(last[0]):
        if np.array_equal(policy, last[0]):
            return last, True
    xs, values = logit_features(pb, policy, gamma, None if last is None else last[2])
    return (policy, xs, values), False


def score_candidates(
    est: Any, pb: GridProblem, xs: dict[int, FloatArray]
) -> list[tuple[float, float, int]]:
    """``[(held-out score, l2, lag)]``, one per lag: the prior precision of each lag by
    cross-validation (NaN score when ``l2`` and the lag are both given)."""
    found = []
    for lag in pb.lags:
        if isinstance(est.l2, str) or len(pb.lags) > 1:
            grid_l2 = L2_GRID if isinstance(est.l2, str) else (float(est.l2),)
            if pb.unit is not None:
                l2c, scores = cross_validate_unit(
                    xs[lag], pb.actions, pb.events.episode, grid=grid_l2, unit=pb.unit,
                    folds=est.cv_folds, gtol=est.gtol, max_iter=est.max_iter, mask=pb.mask,
                    rule=est.l2_rule,
                )  # fmt: skip
                found.append((max(scores), l2c, lag))
                continue
            l2c, scores = cross_validate_l2(
                xs[lag], pb.actions, pb.events.episode, grid=grid_l2, folds=est.cv_folds,
                prior=pb.prior, gtol=est.gtol, max_iter=est.max_iter, mask=pb.mask,
                rule=est.l2_rule, lapse=pb.lapse, kinds=pb.kinds,
            )  # fmt: skip
            score = max(scores)
        else:
            l2c, score = float(est.l2), float("nan")
        found.append((score, l2c, lag))
    return found


@dataclass(frozen=True, eq=False)
class Candidate:
    """One ``(l2, lag)`` fitted and planned: its held-out score, logit fit, plan, the share of
    the demonstrated starts its plan reaches the goal from, and how many were tried to find it."""

    cv_score: float
    l2: float
    lag: int
    fit: LapseFit
    planned: Any
    reach: float
    tried: int


def choose_candidate(
    est: Any,
    pb: GridProblem,
    xs: dict[int, FloatArray],
    found: list[tuple[float, float, int]],
    warm: FloatArray | None = None,
) -> Candidate:
    """The candidates in the order of their held-out scores (ties to the smaller lag, as
    listed): the first whose planned policy reaches the goal (any, when not checked), or the
    best-scored when none does. ``warm``: values to start each plan's value iteration from
    (the last kept candidate's: the same fixed point within the same stopping test)."""
    from irlkit.planning import plan

    d = pb.n_features
    first: Candidate | None = None
    for tried, i in enumerate(sorted(range(len(found)), key=lambda i: -found[i][0]), start=1):
        cv_score, l2, lag = found[i]
        fit = _fit(est, pb, xs[lag], l2)
        reward = LinearReward(pb.features, fit.alpha[:d])
        planned = plan(pb.model, reward, gamma=est.gamma, initial_values=warm)
        cand = Candidate(cv_score, l2, lag, fit, planned, pb.reaches(planned.policy), tried)
        if not pb.check_goal or cand.reach > GOAL_SHARE:
            return cand
        if first is None:
            first = cand
    assert first is not None  # there is a candidate per lag, and at least one lag
    return Candidate(
        first.cv_score, first.l2, first.lag, first.fit, first.planned, first.reach, len(found)
    )


def _fit(est: Any, pb: GridProblem, x: FloatArray, l2: float) -> LapseFit:
    """The logit (unit-level or with lapses) fitted on ``x`` at prior precision ``l2``."""
    if pb.unit is not None:
        return fit_unit_level(
            x, pb.actions, l2=l2, unit=pb.unit, gtol=est.gtol, max_iter=est.max_iter,
            mask=pb.mask,
        )  # fmt: skip
    return fit_lapse_logit(
        x, pb.actions, l2=l2, prior=pb.prior, lapse=pb.lapse, kinds=pb.kinds, gtol=est.gtol,
        max_iter=est.max_iter, mask=pb.mask,
    )  # fmt: skip


@dataclass(frozen=True, eq=False)
class GridIterate:
    """One iteration of the fit: the candidate kept and how it scores.

    Attributes:
        iteration: 1, 2, ...
        alpha: ``(d,)`` the reward's weights.
        key_bias: the first keys' key biases (``first_key="bias"``), or None.
        l2, lag: the prior precision and reaction delay of the candidate.
        lapse: the lapse rates (of the key changes, then of the first keys with
            ``first_key="lapse"``).
        cv_score: its held-out mean log-likelihood (None when not cross-validated).
        fit_log_likelihood: its mean log-likelihood on the features it was fitted on.
        converged: whether its logit fit converged.
        policy_changed: the share of nodes whose planned action changed (1 at the first).
        own_log_likelihood, own_accuracy: the mean log-likelihood and the share of decisions
            whose action is the likeliest under the iterate's own ``Q*`` (None until the next
            iteration's features are computed).
        goal_share: the share of the demonstrated starts from which its planned policy reaches
            the goal (NaN when not checked).
        candidates_tried: candidates fitted and planned in this iteration.
        effective_df: the effective number of parameters of its logit on the features of its
            own ``Q*`` (None until they are computed): ``l2="aic"`` charges it.
    """

    iteration: int
    alpha: FloatArray
    key_bias: list[float] | None
    l2: float
    lag: int
    lapse: list[float]
    cv_score: float | None
    fit_log_likelihood: float
    converged: bool
    policy_changed: float
    own_log_likelihood: float | None
    own_accuracy: float | None
    goal_share: float
    candidates_tried: int
    effective_df: float | None = None

    def coefficients(self) -> FloatArray:
        """The logit's coefficients: ``alpha``, then the key biases when there are any."""
        alpha = np.asarray(self.alpha, dtype=np.float64)
        if self.key_bias is None:
            return alpha
        return np.r_[alpha, np.asarray(self.key_bias, dtype=np.float64)]

    def as_dict(self) -> dict[str, Any]:
        """The fields by name (``alpha`` as a list), as ``metrics.json`` records them."""
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        out["alpha"] = np.asarray(self.alpha).tolist()
        return out


def iterate_record(
    pb: GridProblem, it: int, c: Candidate, xs: dict[int, FloatArray], changed: float
) -> GridIterate:
    """The :class:`GridIterate` of candidate ``c`` kept at iteration ``it``."""
    d, fit = pb.n_features, c.fit
    return GridIterate(
        iteration=it,
        alpha=fit.alpha[:d],
        key_bias=fit.alpha[d:].tolist() if pb.n_bias else None,
        l2=c.l2,
        lag=c.lag,
        lapse=fit.lapse.tolist(),
        cv_score=None if np.isnan(c.cv_score) else c.cv_score,
        fit_log_likelihood=mean_log_likelihood(
            xs[c.lag], pb.actions, fit.alpha, pb.mask, fit.lapse, pb.kinds
        )[0],
        converged=fit.converged,
        policy_changed=changed,
        own_log_likelihood=None,
        own_accuracy=None,
        goal_share=c.reach,
        candidates_tried=c.tried,
    )


def with_own_scores(pb: GridProblem, h: GridIterate, xs: dict[int, FloatArray]) -> GridIterate:
    """``h`` scored on ``xs``, the logit features under its own planned policy (its ``Q*``)."""
    from dataclasses import replace

    x, coef = xs[h.lag], h.coefficients()
    ll, acc = mean_log_likelihood(x, pb.actions, coef, pb.mask, h.lapse, pb.kinds)
    if pb.unit is not None:
        df = unit_effective_df(x, pb.actions, coef, l2=h.l2, unit=pb.unit, mask=pb.mask)
    else:  # with lapses: the plain logit's count at the same coefficients
        df = logit_effective_df(x, pb.actions, coef, l2=h.l2, prior=pb.prior, mask=pb.mask)
    return replace(h, own_log_likelihood=ll, own_accuracy=acc, effective_df=df)


def stalled(history: list[GridIterate], tol: float) -> bool:
    """Whether the newest iterate of a run (``history``, all scored) beats the best earlier one
    by less than ``tol`` in own mean log-likelihood (False with fewer than two)."""
    if len(history) < 2:
        return False
    own = [float(np.nan if h.own_log_likelihood is None else h.own_log_likelihood) for h in history]
    return bool(own[-1] < max(own[:-1]) + tol)


def select_iterate(pb: GridProblem, history: list[GridIterate], aic: bool = False) -> int:
    """The index of the iterate of the highest own likelihood (with ``aic``: the highest own
    mean log-likelihood less its effective number of parameters per decision, Akaike's
    criterion over ``-2 n``), among those that reach the goal when the goal is checked and any
    does."""
    own = np.array([h.own_log_likelihood for h in history], dtype=np.float64)
    if aic:
        own = own - np.array([h.effective_df for h in history], dtype=np.float64) / len(pb.events)
    if pb.check_goal:
        ok = np.array([h.goal_share > GOAL_SHARE for h in history])
        if ok.any():
            own = np.where(ok, own, -np.inf)
    return int(np.argmax(own))
