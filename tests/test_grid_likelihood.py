"""Maximum-likelihood IRL on the planner's grid model (irlkit.irl.likelihood.GridLikelihoodIRL)
and the pieces it adds to the logit: masked choices, the one-standard-error rule, the level-free
prior and decision events (the grid model's value basis: tests/test_grid_basis.py)."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
import pytest
import scipy.special
from scipy.optimize import check_grad

from irlkit.data import Demonstrations
from irlkit.envs import make
from irlkit.features import StepGrid
from irlkit.irl.demo_methods import DemoPairs, demonstrated_pairs
from irlkit.irl.likelihood import (
    GridLikelihoodIRL,
    cross_validate_l2,
    decision_events,
    fit_lapse_logit,
    fit_logit,
    lapse_log_likelihood,
    lapse_objective,
    level_free_prior,
    logit_objective,
    logsumexp,
)
from irlkit.planning import GridModel, plan
from irlkit.rewards import LinearReward


def _masked(n: int = 400, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Choices among the open actions (one of three closed at random per choice)."""
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, 3, 3))
    alpha = np.array([1.5, -1.0, 0.5])
    mask = np.ones((n, 3), dtype=bool)
    closed = rng.integers(-1, 3, n)  # -1: every action open
    mask[np.flatnonzero(closed >= 0), closed[closed >= 0]] = False
    z = np.where(mask, x @ alpha, -np.inf)
    p = np.exp(z - z.max(1, keepdims=True))
    p /= p.sum(1, keepdims=True)
    a = np.array([rng.choice(3, p=row) for row in p])
    return x, a, mask, alpha


def test_logsumexp_matches_scipy_with_closed_actions() -> None:
    rng = np.random.default_rng(0)
    z = rng.normal(size=(50, 3)) * 30
    z[::3, 1] = -np.inf
    assert np.allclose(logsumexp(z, axis=1), scipy.special.logsumexp(z, axis=1))
    assert logsumexp(z, axis=1, keepdims=True).shape == (50, 1)


def test_masked_gradient_and_hessian_are_exact() -> None:
    x, a, mask, _ = _masked(60)
    th = np.array([0.3, -0.2, 0.1])

    def f(t: np.ndarray) -> float:
        return logit_objective(x, a, t, 0.1, mask=mask)[0]

    def g(t: np.ndarray) -> np.ndarray:
        return logit_objective(x, a, t, 0.1, mask=mask)[1]

    assert check_grad(f, g, th) < 1e-5
    H = logit_objective(x, a, th, 0.1, mask=mask)[2]
    assert H is not None
    h = 1e-6
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        assert np.allclose(H[:, i], (g(th + e) - g(th - e)) / (2 * h), atol=1e-4)
    # a closed action counts for nothing: the same as dropping it from the choice
    keep = a < 2
    only = np.ones((int(keep.sum()), 3), dtype=bool)
    only[:, 2] = False
    assert np.isclose(
        logit_objective(x[keep], a[keep], th, 0.1, mask=only)[0],
        logit_objective(x[keep, :2], a[keep], th, 0.1)[0],
    )


def test_masked_choices_recover_alpha_and_unmasked_fits_do_not() -> None:
    x, a, mask, alpha = _masked(4000)
    fit = fit_logit(x, a, l2=0.1, mask=mask)
    assert fit.converged
    assert np.allclose(fit.alpha, alpha, atol=0.15)
    naive = fit_logit(x, a, l2=0.1)  # ignores which actions were open: biased
    assert np.max(np.abs(naive.alpha - alpha)) > 0.2


def test_one_standard_error_rule_takes_the_most_regularised_fit_it_cannot_tell_apart() -> None:
    x, a, mask, _ = _masked(300, seed=1)
    groups = np.repeat(np.arange(15), 20)
    grid = (0.1, 1.0, 10.0, 100.0, 1e3, 1e4)
    best, scores = cross_validate_l2(x, a, groups, grid=grid, mask=mask)
    one_se, scores_1se = cross_validate_l2(x, a, groups, grid=grid, mask=mask, rule="1se")
    assert scores == scores_1se
    assert one_se >= best
    assert scores[grid.index(one_se)] <= scores[grid.index(best)]
    # a strong signal: the largest values predict the held-out episodes far worse, so even the
    # one-SE rule keeps a weak prior
    assert one_se <= 100.0
    with pytest.raises(ValueError, match="rule"):
        cross_validate_l2(x, a, groups, rule="min")


def test_level_free_prior_leaves_only_the_constant_nearly_free() -> None:
    feats = StepGrid.from_bounds((-1.2,), (0.6,), 9, dims=(0,))
    states = np.linspace(-1.2, 0.6, 200)[:, None]
    P = level_free_prior(feats, states, level=1e-4)
    c = np.ones(9)  # the step basis's constant: -8 everywhere
    assert np.allclose(P @ c, 1e-4 * c)
    v = np.arange(9.0) - 4.0  # orthogonal to the constant: the plain ridge
    assert np.allclose(P @ v, v)
    assert np.allclose(P, P.T) and np.all(np.linalg.eigvalsh(P) > 0)
    # a basis that cannot make a constant (states beyond its cells) gets the plain ridge
    short = StepGrid.from_bounds((-1.2,), (0.0,), 6, dims=(0,))
    assert np.allclose(level_free_prior(short, states), np.eye(6))
    with pytest.raises(ValueError, match="level"):
        level_free_prior(feats, states, level=0.0)


def _pairs(actions: list[list[int]]) -> DemoPairs:
    a = np.concatenate([np.asarray(x) for x in actions])
    ep = np.concatenate([np.full(len(x), i) for i, x in enumerate(actions)])
    t = np.concatenate([np.arange(len(x)) for x in actions])
    states = np.stack([np.arange(a.size, dtype=float), np.zeros(a.size)], axis=1)
    return DemoPairs(states, a.astype(np.int64), ep.astype(np.int64), t.astype(np.int64))


def test_decision_events_are_the_key_changes_without_the_key_held() -> None:
    pairs = _pairs([[0, 0, 2, 2, 1], [1, 1, 1]])
    ev = decision_events(pairs, "switches")
    assert ev.step.tolist() == [0, 2, 4, 5]
    assert ev.actions.tolist() == [0, 2, 1, 1]
    assert ev.previous.tolist() == [-1, 0, 2, -1]
    m = ev.mask(3)
    assert m is not None
    assert m.tolist() == [[1, 1, 1], [0, 1, 1], [1, 1, 0], [1, 1, 1]]
    # the state lag steps earlier, never before the episode's first
    assert ev.states_at(pairs, 1)[:, 0].tolist() == [0, 1, 3, 5]
    assert ev.states_at(pairs, 3)[:, 0].tolist() == [0, 0, 1, 5]
    every = decision_events(pairs, "all")
    assert len(every) == 8 and every.mask(3) is None
    with pytest.raises(ValueError, match="choices"):
        decision_events(pairs, "keys")
    shuffled = DemoPairs(pairs.states[::-1], pairs.actions[::-1], pairs.episode[::-1], pairs.t)
    with pytest.raises(ValueError, match="grouped by episode"):
        decision_events(shuffled, "switches")


#: The cross-validated fit of the level-free reward (the defaults before the unit-level prior
#: and Akaike's criterion), for the tests of the cross-validation's candidates.
CV: dict[str, Any] = {"l2": "cv", "prior": "level-free"}


@pytest.fixture(scope="module")
def human_play() -> Demonstrations:
    from irlkit.experts import human_trajectories

    env = make("mountaincar")
    trajs, meta = human_trajectories(env, 16, seed=0)
    return Demonstrations(tuple(trajs), env_id=env.gym_id, metadata=meta)


def test_recovers_a_reward_that_reaches_the_goal_from_human_play(
    human_play: Demonstrations,
) -> None:
    env = make("mountaincar")
    model = GridModel.build(env, (60, 60))
    feats = StepGrid.from_bounds((-1.2,), (0.6,), 9, dims=(0,))
    est = GridLikelihoodIRL(n_iterations=4).fit(model, human_play, feats)
    assert len(est.events_) < len(demonstrated_pairs(human_play, env)) // 5  # keys are held
    assert est.prior_ == "unit-level"
    own = [h.own_log_likelihood for h in est.history_]
    assert all(v is not None and v <= 0 for v in own)
    aic = [v - h.effective_df / len(est.events_) for v, h in zip(own, est.history_, strict=True)]  # type: ignore[operator]
    reach = [h.goal_share > 0.5 for h in est.history_]
    assert est.selected_ == max((a, i) for i, a in enumerate(aic) if reach[i])[1]
    assert np.array_equal(est.alpha_, est.history_[est.selected_].alpha)
    assert est.mean_log_likelihood_ > np.log(0.5)  # better than a coin between the open keys
    assert not est.converged_ or est.settled_
    from irlkit.evaluation import behaviour

    starts = env.reset(np.random.default_rng(1), 100)
    found = behaviour(env, plan(model, est.reward_, gamma=0.99).policy, starts)
    negated = behaviour(env, plan(model, -est.reward_, gamma=0.99).policy, starts)
    assert found.success_rate >= 0.9
    assert negated.success_rate <= 0.1


def test_fixed_lag_and_prior_skip_cross_validation(human_play: Demonstrations) -> None:
    env = make("mountaincar")
    model = GridModel.build(env, (30, 30))
    feats = StepGrid.from_bounds((-1.2,), (0.6,), 9, dims=(0,))
    est = GridLikelihoodIRL(l2=10.0, lag=3, n_iterations=2, prior="ridge").fit(
        model, human_play, feats
    )
    assert est.l2_ == 10.0 and est.lag_ == 3
    assert all(h.cv_score is None for h in est.history_)


def test_a_fit_whose_candidates_reach_the_goal_is_what_it_was(
    human_play: Demonstrations,
) -> None:
    """goal="prefer" tries the next cross-validated candidate only when the best one's planned
    policy does not reach the goal from the demonstrated starts: here it does, and the fit is
    goal="ignore"'s."""
    env = make("mountaincar")
    model = GridModel.build(env, (30, 30))
    feats = StepGrid.from_bounds((-1.2,), (0.6,), 9, dims=(0,))
    prefer = GridLikelihoodIRL(n_iterations=2, **CV).fit(model, human_play, feats)
    ignore = GridLikelihoodIRL(n_iterations=2, goal="ignore", **CV).fit(model, human_play, feats)
    assert prefer.demonstrated_goal_share_ > 0.5  # 15 of the 16 episodes
    assert all(h.candidates_tried == 1 and h.goal_share > 0.5 for h in prefer.history_)
    assert all(np.isnan(h.goal_share) for h in ignore.history_)
    assert np.array_equal(prefer.alpha_, ignore.alpha_) and prefer.lag_ == ignore.lag_


@pytest.mark.parametrize("passes_after", [1, None])
def test_a_candidate_that_misses_the_goal_gives_way_to_the_next(
    human_play: Demonstrations, monkeypatch: pytest.MonkeyPatch, passes_after: int | None
) -> None:
    """The planned policy of the best-scored candidate is made to miss the goal: the next
    candidate by held-out score is taken; when every candidate misses, the best-scored one."""
    from irlkit.envs.base import EpisodeStats
    from irlkit.irl.likelihood import grid_steps as likelihood

    env = make("mountaincar")
    model = GridModel.build(env, (30, 30))
    feats = StepGrid.from_bounds((-1.2,), (0.6,), 9, dims=(0,))
    lags = (0, 3, 6)
    monkeypatch.setattr(likelihood, "LAG_GRID", lags)
    ignore = GridLikelihoodIRL(n_iterations=1, goal="ignore", **CV).fit(model, human_play, feats)
    calls: list[int] = []
    real = likelihood.run_episodes

    def fake(env_: Any, policy: Any, starts: Any, **kw: Any) -> EpisodeStats:
        stats = real(env_, policy, starts, **kw)
        calls.append(1)
        if passes_after is None or len(calls) <= passes_after:
            return replace(stats, success=np.zeros_like(stats.success))
        return stats

    monkeypatch.setattr(likelihood, "run_episodes", fake)
    est = GridLikelihoodIRL(n_iterations=1, **CV).fit(model, human_play, feats)
    (h,) = est.history_
    if passes_after is None:
        assert h.candidates_tried == len(lags) and h.goal_share == 0.0
        assert est.lag_ == ignore.lag_ and np.array_equal(est.alpha_, ignore.alpha_)
    else:
        assert h.candidates_tried == 2 and h.goal_share > 0.5
        assert est.lag_ != ignore.lag_


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"l2": -1.0}, "l2"),
        ({"l2": "bic"}, "l2"),
        ({"lag": -1}, "lag"),
        ({"lag": "auto"}, "lag"),
        ({"l2_rule": "min"}, "l2_rule"),
        ({"choices": "keys"}, "choices"),
        ({"prior": "smooth"}, "prior"),
        ({"n_iterations": 0}, "n_iterations"),
        ({"alpha_tol": 0.0}, "alpha_tol"),
        ({"gamma": 1.0}, "gamma"),
        ({"lapse": 1.0}, "lapse"),
        ({"lapse": "cv"}, "lapse"),
        ({"first_key": "drop"}, "first_key"),
        ({"goal": "require"}, "goal"),
    ],
)
def test_bad_settings_are_named(
    kwargs: dict[str, object], match: str, human_play: Demonstrations
) -> None:
    env = make("mountaincar")
    model = GridModel.build(env, (10, 10))
    feats = StepGrid.from_bounds((-1.2,), (0.6,), 9, dims=(0,))
    with pytest.raises(ValueError, match=match):
        GridLikelihoodIRL(**kwargs).fit(model, human_play, feats)  # type: ignore[arg-type]


def test_the_demonstration_estimators_are_in_irlkit_irl() -> None:
    import irlkit.irl as irl
    from irlkit.irl import demo_methods, likelihood

    assert irl.GridLikelihoodIRL is likelihood.GridLikelihoodIRL
    assert irl.LikelihoodIRL is likelihood.LikelihoodIRL
    assert irl.GridMCEIRL is demo_methods.GridMCEIRL
    assert irl.DemoTrajectoryLPIRL is demo_methods.DemoTrajectoryLPIRL


def test_the_reward_follows_the_demonstrations_not_the_prior() -> None:
    """A demonstrator that stays away from the flag (the planner for a reward that pays for
    every step, most in the leftmost cell) gives a reward whose planned policy stays away too:
    the defaults do not turn any demonstrations into "every step costs"."""
    from irlkit.data.synthetic import expert_trajectories
    from irlkit.evaluation import behaviour

    env = make("mountaincar")
    model = GridModel.build(env, (60, 60))
    feats = StepGrid.from_bounds((-1.2,), (0.6,), 9, dims=(0,))
    # features are -1 outside a cell and 0 inside: R = 0.5 + 1[leftmost cell] > 0 everywhere
    alpha = np.zeros(feats.n_features)
    alpha[0] = 1.0
    alpha -= 1.5 / (feats.n_features - 1)
    stay = LinearReward(feats, alpha)
    x = np.random.default_rng(0).uniform(env.state_low, env.state_high, (500, 2))
    assert np.all(stay(x) > 0)
    planned = plan(model, stay, gamma=0.99).policy
    demos = Demonstrations(tuple(expert_trajectories(env, planned, 16, rng=0)), env_id=env.gym_id)
    assert not any(t.terminated for t in demos.trajectories)  # the demonstrator never finishes
    est = GridLikelihoodIRL(n_iterations=4).fit(model, demos, feats)
    assert est.prior_ == "level-free"  # no end to fix the level's sign: the level left free
    starts = env.reset(np.random.default_rng(1), 100)
    found = behaviour(env, plan(model, est.reward_, gamma=0.99).policy, starts)
    assert found.success_rate <= 0.1
    # a step is worth having where the demonstrator goes (its planned policy stays there)
    visited = np.concatenate([t.observations for t in demos.trajectories])
    assert float(np.mean(est.reward_(visited))) > 0


def _lapsing(
    n: int, rates: tuple[float, ...], seed: int = 0
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Masked Boltzmann choices of which a share ``rates[kind]`` are lapses (uniform over the
    open actions); the kind of each choice drawn uniformly."""
    x, a, mask, alpha = _masked(n, seed)
    rng = np.random.default_rng(seed + 100)
    kinds = rng.integers(0, len(rates), n)
    lapsed = rng.random(n) < np.asarray(rates)[kinds]
    for i in np.flatnonzero(lapsed):
        a[i] = rng.choice(np.flatnonzero(mask[i]))
    return x, a, mask, alpha, kinds


@pytest.mark.parametrize("rate", [0.1, 0.3])
def test_the_lapse_estimate_recovers_a_known_lapse_rate(rate: float) -> None:
    x, a, mask, alpha, _ = _lapsing(4000, (rate,))
    fit = fit_lapse_logit(x, a, l2=0.1, mask=mask)
    assert fit.converged
    assert abs(float(fit.lapse[0]) - rate) < 0.05
    assert np.allclose(fit.alpha, alpha, atol=0.2)
    # the plain logit explains the lapses by a flatter choice: alpha shrinks towards 0
    plain = fit_logit(x, a, l2=0.1, mask=mask)
    assert np.linalg.norm(plain.alpha) < 0.9 * np.linalg.norm(alpha)
    # never worse than the lapse-free fit, which is a point of its model (the rate 0)
    assert fit.nll <= plain.nll
    # without lapses in the data the estimate stays near 0
    x0, a0, mask0, _ = _masked(4000)
    assert float(fit_lapse_logit(x0, a0, l2=0.1, mask=mask0).lapse[0]) < 0.03


def test_a_lapse_rate_per_kind_of_choice() -> None:
    x, a, mask, _, kinds = _lapsing(6000, (0.0, 0.4), seed=2)
    fit = fit_lapse_logit(x, a, l2=0.1, mask=mask, lapse=[None, None], kinds=kinds)
    assert fit.converged and fit.lapse.shape == (2,)
    assert fit.lapse[0] < 0.04 and abs(fit.lapse[1] - 0.4) < 0.07
    # one rate fixed, the other estimated
    half = fit_lapse_logit(x, a, l2=0.1, mask=mask, lapse=[0.0, None], kinds=kinds)
    assert half.lapse[0] == 0.0 and abs(half.lapse[1] - 0.4) < 0.07
    with pytest.raises(ValueError, match="entries"):
        fit_lapse_logit(x, a, l2=0.1, mask=mask, lapse=[None, None])  # no kinds
    with pytest.raises(ValueError, match="kinds"):
        fit_lapse_logit(x, a, l2=0.1, mask=mask, lapse=[None, None], kinds=kinds + 1)
    with pytest.raises(ValueError, match="lapse rate"):
        fit_lapse_logit(x, a, l2=0.1, mask=mask, lapse=1.0)


def test_the_lapse_gradient_is_exact() -> None:
    x, a, mask, _, kinds = _lapsing(80, (0.1, 0.3), seed=3)
    th = np.array([0.3, -0.2, 0.1, 0.2, 0.05])

    def f(t: np.ndarray) -> float:
        return lapse_objective(x, a, t[:3], t[3:], 0.1, mask=mask, kinds=kinds)[0]

    def g(t: np.ndarray) -> np.ndarray:
        _, ga, ge = lapse_objective(x, a, t[:3], t[3:], 0.1, mask=mask, kinds=kinds)
        return np.concatenate([ga, ge])

    assert check_grad(f, g, th) < 1e-5
    # the objective is the penalised negative sum of lapse_log_likelihood
    ll = lapse_log_likelihood(x, a, th[:3], th[3:], mask, kinds)
    assert np.isclose(f(th), -ll.sum() + 0.05 * th[:3] @ th[:3])
    # a lapse of 1 is the uniform choice among the open keys
    assert np.allclose(lapse_log_likelihood(x, a, th[:3], 1.0, mask), -np.log(mask.sum(1)))


def test_a_lapse_rate_of_zero_is_todays_likelihood_exactly() -> None:
    x, a, mask, _ = _masked(300, seed=4)
    th = np.array([0.7, -0.4, 0.2])
    z = np.where(mask, x @ th, -np.inf)
    logp = (z - logsumexp(z, axis=1, keepdims=True))[np.arange(300), a]
    assert np.array_equal(lapse_log_likelihood(x, a, th, 0.0, mask), logp)
    plain = fit_logit(x, a, l2=1.0, mask=mask)
    zero = fit_lapse_logit(x, a, l2=1.0, mask=mask, lapse=0.0)
    assert np.array_equal(zero.alpha, plain.alpha) and zero.nll == plain.nll
    assert zero.lapse.tolist() == [0.0] and zero.converged == plain.converged
    # unit weights are the unweighted objective
    f, g, H = logit_objective(x, a, th, 1.0, mask=mask)
    fw, gw, Hw = logit_objective(x, a, th, 1.0, mask=mask, weights=np.ones(300))
    assert np.isclose(f, fw) and np.allclose(g, gw) and H is not None and np.allclose(H, Hw)
    groups = np.repeat(np.arange(15), 20)
    assert cross_validate_l2(x, a, groups, mask=mask) == cross_validate_l2(
        x, a, groups, mask=mask, lapse=0.0
    )


def test_weighted_logit_counts_each_choice_by_its_weight() -> None:
    x, a, mask, _ = _masked(60, seed=5)
    th = np.array([0.3, -0.2, 0.1])
    w = np.random.default_rng(0).uniform(0, 2, 60)
    # weight 2 is the choice twice
    twice = np.r_[np.arange(60), np.arange(10)]
    w2 = np.r_[np.full(10, 2.0), np.ones(50)]
    assert np.isclose(
        logit_objective(x, a, th, 0.1, mask=mask, weights=w2)[0],
        logit_objective(x[twice], a[twice], th, 0.1, mask=mask[twice])[0],
    )
    _, _, H = logit_objective(x, a, th, 0.1, mask=mask, weights=w)
    assert H is not None
    h = 1e-6
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        num = (
            logit_objective(x, a, th + e, 0.1, mask=mask, weights=w)[1]
            - logit_objective(x, a, th - e, 0.1, mask=mask, weights=w)[1]
        ) / (2 * h)
        assert np.allclose(H[:, i], num, atol=1e-4)


def test_first_keys_can_be_left_out_of_the_decisions() -> None:
    pairs = _pairs([[0, 0, 2, 2, 1], [1, 1, 1]])
    ev = decision_events(pairs, "switches", first=False)
    assert ev.step.tolist() == [2, 4] and ev.previous.tolist() == [0, 2]
    assert decision_events(pairs, "all", first=False).step.tolist() == [1, 2, 3, 4, 6, 7]


def test_lapse_and_first_key_options_of_the_estimator(human_play: Demonstrations) -> None:
    env = make("mountaincar")
    model = GridModel.build(env, (30, 30))
    feats = StepGrid.from_bounds((-1.2,), (0.6,), 9, dims=(0,))
    kw = {"l2": 100.0, "lag": 4, "n_iterations": 2}
    base = GridLikelihoodIRL(first_key="choice", **kw).fit(  # type: ignore[arg-type]
        model, human_play, feats
    )
    assert base.lapse_ == 0.0 and base.first_key_lapse_ is None and base.key_bias_ is None
    assert all(h.key_bias is None for h in base.history_)
    zero = GridLikelihoodIRL(lapse=0.0, first_key="choice", **kw).fit(  # type: ignore[arg-type]
        model, human_play, feats
    )
    assert np.array_equal(zero.alpha_, base.alpha_)
    ml = GridLikelihoodIRL(lapse="ml", **kw).fit(model, human_play, feats)  # type: ignore[arg-type]
    assert 0.0 <= ml.lapse_ < 1.0
    assert all(len(h.lapse) == 1 for h in ml.history_)
    free = GridLikelihoodIRL(first_key="free", **kw).fit(  # type: ignore[arg-type]
        model, human_play, feats
    )
    assert len(free.events_) == len(base.events_) - len(human_play)
    assert np.all(free.events_.previous >= 0)
    own = GridLikelihoodIRL(first_key="lapse", **kw).fit(  # type: ignore[arg-type]
        model, human_play, feats
    )
    assert own.lapse_ == 0.0 and own.first_key_lapse_ is not None
    assert 0.0 <= own.first_key_lapse_ <= 1.0


def test_first_key_biases_take_the_key_every_episode_starts_with(
    human_play: Demonstrations,
) -> None:
    """The human-like player starts every episode at rest and pushes right (a slip aside): with
    first_key="bias" (the default) a key bias for "right" on the first decisions explains that,
    outside the reward, over the same decisions."""
    env = make("mountaincar")
    model = GridModel.build(env, (30, 30))
    feats = StepGrid.from_bounds((-1.2,), (0.6,), 9, dims=(0,))
    first = [int(t.actions[0]) for t in human_play.trajectories]
    assert first.count(2) >= len(first) - 2  # the habit the bias is for
    kw = {"l2": 100.0, "lag": 4, "n_iterations": 2}
    est = GridLikelihoodIRL(**kw).fit(model, human_play, feats)  # type: ignore[arg-type]
    choice = GridLikelihoodIRL(first_key="choice", **kw).fit(  # type: ignore[arg-type]
        model, human_play, feats
    )
    assert est.first_key == "bias"
    assert est.key_bias_ is not None and est.key_bias_.shape == (3,)
    assert est.key_bias_[2] > est.key_bias_[0] + 1.0 and est.key_bias_[2] > est.key_bias_[1] + 1.0
    assert all(len(h.key_bias) == 3 and len(h.alpha) == 9 for h in est.history_)
    assert est.alpha_.shape == (feats.n_features,)
    assert np.array_equal(est.events_.step, choice.events_.step)
    x = np.random.default_rng(0).uniform(env.state_low, env.state_high, (200, 2))
    assert np.allclose(est.reward_(x), LinearReward(feats, est.alpha_)(x))
