"""The unit-level logit of the grid likelihood (irlkit.irl.likelihood.unit_level: the reward in
units of its level, the level a cost) and the goal share of demonstrations on a fixed horizon."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.optimize import approx_fprime, check_grad

from irlkit.data import Demonstrations, Trajectory
from irlkit.envs import make
from irlkit.features import StepGrid
from irlkit.irl.likelihood import GridLikelihoodIRL
from irlkit.irl.likelihood.grid_steps import reached_goal_share
from irlkit.irl.likelihood.unit_level import (
    _objective,
    cross_validate_unit,
    fit_unit_level,
    unit_level,
)
from irlkit.planning import GridModel, plan


def _cells() -> tuple[StepGrid, np.ndarray]:
    feats = StepGrid.from_bounds((-1.2,), (0.6,), 9, dims=(0,))
    states = np.c_[np.linspace(-1.19, 0.59, 400), np.zeros(400)]
    return feats, states


def _choices(alpha: np.ndarray, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """``n`` Boltzmann choices among 3 actions of logit features ``(n, 3, 12)`` (9 reward
    columns, 3 key-bias columns) under the coefficients ``alpha``."""
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, 3, alpha.size))
    z = x @ alpha
    p = np.exp(z - z.max(axis=1, keepdims=True))
    p /= p.sum(axis=1, keepdims=True)
    actions = (rng.random(n)[:, None] > np.cumsum(p, axis=1)).sum(axis=1)
    return x, actions.astype(np.int64)


def test_the_unit_level_is_minus_one_everywhere_and_its_complement_orthonormal() -> None:
    feats, states = _cells()
    unit = unit_level(feats, states)
    assert unit is not None
    assert np.allclose(feats(states) @ unit.a1, -1.0)
    assert np.allclose(unit.B.T @ unit.B, np.eye(8))
    assert np.allclose(unit.a1 @ unit.B, 0.0)
    beta = np.arange(8.0)
    assert np.allclose(
        feats(states) @ unit.alpha(2.0, beta), 2.0 * (-1.0 + feats(states) @ unit.B @ beta)
    )


def test_a_basis_without_the_constant_has_no_unit_level() -> None:
    _, states = _cells()
    assert unit_level(lambda s: np.c_[s[:, 0], s[:, 0] ** 2], states) is None


def test_the_gradient_and_hessian_are_exact() -> None:
    feats, states = _cells()
    unit = unit_level(feats, states)
    assert unit is not None
    x, a = _choices(np.r_[unit.alpha(1.5, np.linspace(-1, 1, 8)), 0.2, 0.0, -0.3], 300, 0)
    xa, xb, keys = x[..., :9] @ unit.a1, x[..., :9] @ unit.B, x[..., 9:]
    theta = np.r_[1.3, np.linspace(0.5, -0.5, 8), 0.1, -0.1, 0.2]

    def f(t: np.ndarray) -> float:
        return _objective(t, xa, xb, keys, a, 0.7, None, False)[0]

    def g(t: np.ndarray) -> np.ndarray:
        return _objective(t, xa, xb, keys, a, 0.7, None, False)[1]

    assert check_grad(f, g, theta) < 1e-4 * max(1.0, float(np.linalg.norm(g(theta))))
    hessians = _objective(theta, xa, xb, keys, a, 0.7, None, True)[2]
    assert hessians is not None
    exact, fisher = hessians
    numeric = np.array([approx_fprime(theta, lambda t, i=i: g(t)[i], 1e-6) for i in range(12)])
    assert np.allclose(exact, numeric, atol=1e-3 * np.abs(numeric).max())
    np.linalg.cholesky(fisher)  # the fallback where the exact one is not positive definite
    assert not np.allclose(exact, fisher)


def test_the_fit_recovers_the_scale_and_contrast_of_simulated_choices() -> None:
    feats, states = _cells()
    unit = unit_level(feats, states)
    assert unit is not None
    beta = np.linspace(-0.6, 0.6, 8)
    true = np.r_[unit.alpha(2.0, beta), 0.3, -0.2, 0.1]
    x, a = _choices(true, 4000, 1)
    fit = fit_unit_level(x, a, l2=1e-3, unit=unit)
    assert fit.converged and fit.lapse.tolist() == [0.0]
    assert np.allclose(fit.alpha, true, atol=0.15)


def test_the_level_stays_a_cost_when_the_choices_prefer_a_gain() -> None:
    """Choices made under a reward whose level is a gain (+2 per step): the fit keeps the level
    a cost (``s > 0`` on the weights of -1 per step), as the demonstrations' ends require."""
    feats, states = _cells()
    unit = unit_level(feats, states)
    assert unit is not None
    gain = np.r_[-unit.alpha(2.0, np.zeros(8)), 0.0, 0.0, 0.0]
    x, a = _choices(gain, 2000, 2)
    fit = fit_unit_level(x, a, l2=1.0, unit=unit)
    level = float(np.mean(feats(states) @ fit.alpha[:9]))
    assert level < 0.0
    free = fit_unit_level(x, a, l2=1.0, unit=unit, max_iter=0)  # the start: s = 1, beta = 0
    assert np.allclose(feats(states) @ free.alpha[:9], -1.0)


def test_cross_validation_of_the_unit_level_prior_takes_the_rules() -> None:
    feats, states = _cells()
    unit = unit_level(feats, states)
    assert unit is not None
    x, a = _choices(np.r_[unit.alpha(1.0, np.linspace(-0.3, 0.3, 8)), 0.0, 0.0, 0.0], 600, 3)
    groups = np.repeat(np.arange(20), 30)
    grid = (0.1, 10.0, 1e3)
    best, scores = cross_validate_unit(x, a, groups, grid=grid, unit=unit, rule="best")
    one_se, scores_1se = cross_validate_unit(x, a, groups, grid=grid, unit=unit, rule="1se")
    assert scores == scores_1se and len(scores) == 3
    assert best == grid[int(np.argmax(scores))]
    assert one_se >= best
    with pytest.raises(ValueError, match="rule"):
        cross_validate_unit(x, a, groups, grid=grid, unit=unit, rule="min")
    with pytest.raises(ValueError, match="episodes"):
        cross_validate_unit(x, a, np.zeros(600, dtype=int), grid=grid, unit=unit)


@pytest.fixture(scope="module")
def human_play() -> Demonstrations:
    from irlkit.experts import human_trajectories

    env = make("mountaincar")
    trajs, meta = human_trajectories(env, 16, seed=0)
    return Demonstrations(tuple(trajs), env_id=env.gym_id, metadata=meta)


def test_the_grid_fit_with_the_unit_level_prior_keeps_a_cost_per_step(
    human_play: Demonstrations,
) -> None:
    env = make("mountaincar")
    model = GridModel.build(env, (30, 30))
    feats, states = _cells()
    est = GridLikelihoodIRL(prior="unit-level", n_iterations=2).fit(model, human_play, feats)
    assert est.prior_ == "unit-level"
    for h in est.history_:
        assert float(np.mean(feats(states) @ h.alpha)) < 0.0
    starts = env.reset(np.random.default_rng(1), 50)
    from irlkit.evaluation import behaviour

    found = behaviour(env, plan(model, est.reward_, gamma=0.99).policy, starts)
    assert found.success_rate >= 0.9
    lapsing = GridLikelihoodIRL(prior="unit-level", n_iterations=1, lapse=0.05)
    assert lapsing.fit(model, human_play, feats).prior_ == "level-free"  # it has no lapses
    assert (
        GridLikelihoodIRL(n_iterations=1, prior="ridge").fit(model, human_play, feats).prior_
        == "ridge"
    )


def _episode(positions: list[float], terminated: bool) -> Trajectory:
    obs = np.array([[p, 0.0] for p in positions], dtype=np.float32)
    n = len(positions) - 1
    return Trajectory(
        observations=obs,
        actions=np.full(n, 2, dtype=np.int64),
        rewards=np.full(n, -1.0),
        terminated=terminated,
        truncated=not terminated,
        action_space=3,
    )


def test_an_episode_reaches_the_goal_by_its_end_or_by_its_last_state() -> None:
    """On a fixed horizon the goal absorbs and no episode terminates: its last state says
    whether it reached the goal."""
    env = make("mountaincar")
    demos = Demonstrations(
        (
            _episode([-0.5, 0.2, 0.55, 0.55], terminated=False),  # absorbed at the goal
            _episode([-0.5, -0.4, -0.3], terminated=False),  # ran out of time
            _episode([-0.5, 0.3, 0.51], terminated=True),
            _episode([-0.5, -0.6, -0.7], terminated=False),
        ),
        env_id=env.gym_id,
    )
    assert reached_goal_share(demos, env) == 0.5


def test_the_effective_number_of_parameters_falls_with_the_prior() -> None:
    from irlkit.irl.likelihood.logit import logit_effective_df
    from irlkit.irl.likelihood.unit_level import unit_effective_df

    feats, states = _cells()
    unit = unit_level(feats, states)
    assert unit is not None
    x, a = _choices(np.r_[unit.alpha(1.0, np.linspace(-0.3, 0.3, 8)), 0.1, 0.0, 0.0], 500, 4)
    coef = fit_unit_level(x, a, l2=1.0, unit=unit).alpha
    plain = [logit_effective_df(x, a, coef, l2=l2) for l2 in (0.0, 1.0, 100.0, 1e4)]
    unit_df = [unit_effective_df(x, a, coef, l2=l2, unit=unit) for l2 in (1e-9, 1.0, 100.0, 1e4)]
    assert plain[0] == pytest.approx(12.0) and unit_df[0] == pytest.approx(12.0)
    assert all(b < a_ for a_, b in itertools.pairwise(plain))
    assert all(b < a_ for a_, b in itertools.pairwise(unit_df))
    assert unit_df[-1] < 5.0  # the contrast held back: about the scale and the key biases


def test_akaike_selection_charges_the_parameters_and_keeps_to_the_goal() -> None:
    from types import SimpleNamespace

    from irlkit.irl.likelihood.grid_steps import GridIterate, select_iterate

    def it(own: float, df: float, goal: float) -> GridIterate:
        return GridIterate(
            iteration=1, alpha=np.zeros(9), key_bias=None, l2=1.0, lag=0, lapse=[0.0],
            cv_score=None, fit_log_likelihood=own, converged=True, policy_changed=1.0,
            own_log_likelihood=own, own_accuracy=0.5, goal_share=goal, candidates_tried=1,
            effective_df=df,
        )  # fmt: skip

    pb = SimpleNamespace(events=np.zeros(100), check_goal=True)
    history = [it(-0.50, 2.0, 1.0), it(-0.45, 12.0, 1.0), it(-0.40, 12.0, 0.0)]
    assert select_iterate(pb, history) == 1  # type: ignore[arg-type]  # the likeliest that ends
    assert select_iterate(pb, history, aic=True) == 0  # type: ignore[arg-type]
    history[1] = it(-0.45, 6.0, 1.0)  # -0.45 - 0.06 beats -0.50 - 0.02
    assert select_iterate(pb, history, aic=True) == 1  # type: ignore[arg-type]


def test_l2_by_akaike_runs_every_precision_of_the_grid(human_play: Demonstrations) -> None:
    from irlkit.irl.likelihood import AIC_L2_GRID

    env = make("mountaincar")
    model = GridModel.build(env, (30, 30))
    feats, _ = _cells()
    est = GridLikelihoodIRL(l2="aic", prior="unit-level", n_iterations=1, lag=4)
    est.fit(model, human_play, feats)
    assert [h.l2 for h in est.history_] == sorted(AIC_L2_GRID, reverse=True)  # strong to weak
    m = len(est.events_)
    score = [h.own_log_likelihood - h.effective_df / m for h in est.history_]  # type: ignore[operator]
    ok = [h.goal_share > 0.5 for h in est.history_]
    assert any(ok)
    best = max((s, i) for i, s in enumerate(score) if ok[i])[1]
    assert est.selected_ == best and est.l2_ == sorted(AIC_L2_GRID, reverse=True)[best]
    assert all(h.effective_df is not None and 0 < h.effective_df <= 12 for h in est.history_)


def test_l2_by_akaike_with_the_lag_cross_validated_also_runs_each_precision_undelayed(
    human_play: Demonstrations,
) -> None:
    """lag="cv": at each precision the run with the lag cross-validated, then one at lag 0 (no
    cross-validation: one candidate per iteration); Akaike's criterion over both."""
    from irlkit.irl.likelihood import AIC_L2_GRID

    env = make("mountaincar")
    model = GridModel.build(env, (30, 30))
    feats, _ = _cells()
    est = GridLikelihoodIRL(l2="aic", prior="unit-level", n_iterations=1)
    est.fit(model, human_play, feats)
    runs = [(h.l2, h.lag, h.cv_score) for h in est.history_]
    assert [r[0] for r in runs] == [x for x in sorted(AIC_L2_GRID, reverse=True) for _ in (0, 1)]
    delayed, undelayed = runs[0::2], runs[1::2]
    assert all(r[1] == 0 and r[2] is None for r in undelayed)  # fixed lag: not cross-validated
    assert all(r[2] is not None for r in delayed) and any(r[1] != 0 for r in delayed)
    m = len(est.events_)
    score = [h.own_log_likelihood - h.effective_df / m for h in est.history_]  # type: ignore[operator]
    ok = [h.goal_share > 0.5 for h in est.history_]
    assert est.selected_ == max((s, i) for i, s in enumerate(score) if ok[i])[1]
    kept = est.history_[est.selected_]
    assert (est.lag_, est.l2_) == (kept.lag, kept.l2)


def test_every_precision_starts_from_the_uniform_policy_solved_once(
    human_play: Demonstrations, monkeypatch: pytest.MonkeyPatch
) -> None:
    """l2="aic": every run from the uniformly random policy, whose features are solved once
    and shared; each later feature solve under the greedy policy of the plan before; each
    plan's value iteration from the last kept plan's values, across the runs too."""
    from irlkit.irl.likelihood import AIC_L2_GRID, grid_irl, grid_steps

    calls: list[tuple[np.ndarray, bool]] = []
    solves: list[np.ndarray] = []
    planned: list[np.ndarray] = []
    warms: list[object] = []
    values: list[np.ndarray] = []
    real_under, real_choose = grid_steps.features_under, grid_steps.choose_candidate
    real_features = grid_steps.logit_features

    def under(pb, policy, gamma, last):  # type: ignore[no-untyped-def]
        out, same = real_under(pb, policy, gamma, last)
        calls.append((np.array(policy, copy=True), same))
        return out, same

    def features(pb, policy, gamma, guess):  # type: ignore[no-untyped-def]
        solves.append(np.array(policy, copy=True))
        return real_features(pb, policy, gamma, guess)

    def choose(est, pb, xs, found, warm=None):  # type: ignore[no-untyped-def]
        cand = real_choose(est, pb, xs, found, warm)
        planned.append(np.argmax(cand.planned.q, axis=0))
        warms.append(warm)
        values.append(cand.planned.values)
        return cand

    monkeypatch.setattr(grid_irl, "features_under", under)
    monkeypatch.setattr(grid_steps, "logit_features", features)
    monkeypatch.setattr(grid_irl, "choose_candidate", choose)
    env = make("mountaincar")
    model = GridModel.build(env, (30, 30))
    feats, _ = _cells()
    est = GridLikelihoodIRL(l2="aic", n_iterations=3, lag=4, ll_tol=0.0)
    est.fit(model, human_play, feats)
    its = [h.iteration for h in est.history_]
    firsts = [i for i, it in enumerate(its) if it == 1]
    assert len(firsts) == len(AIC_L2_GRID) and firsts[0] == 0 and len(planned) == len(its)
    assert all(est.history_[i].policy_changed == 1.0 for i in firsts)  # from the uniform policy
    uniform = [p.ndim == 2 for p in solves]
    assert uniform[0] and sum(uniform) == 1  # solved once for all the runs
    assert np.allclose(solves[0], 1 / 3)
    # every other solve is under the greedy policy of the plan just before it
    k = 0
    for p in solves[1:]:
        while not np.array_equal(p, planned[k]):
            k += 1
        assert k < len(planned)
    assert len(solves) == sum(not same for _, same in calls)  # a reused call solves nothing
    assert sum(same and p.ndim == 2 for p, same in calls) == len(AIC_L2_GRID)  # each start
    assert warms[0] is None
    assert all(w is v for w, v in zip(warms[1:], values[:-1], strict=True))


def test_a_run_stops_when_its_own_likelihood_stalls(human_play: Demonstrations) -> None:
    from irlkit.irl.likelihood.grid_steps import stalled

    env = make("mountaincar")
    model = GridModel.build(env, (30, 30))
    feats, _ = _cells()
    # no iterate can beat the one before by 10 nats per decision: each run stops at its second
    est = GridLikelihoodIRL(l2=1.0, n_iterations=5, lag=4, ll_tol=10.0)
    est.fit(model, human_play, feats)
    assert len(est.history_) == 2 and not est.settled_ and not est.converged_
    free = GridLikelihoodIRL(l2=1.0, n_iterations=3, lag=4, ll_tol=0.0, alpha_tol=1e-12)
    free.fit(model, human_play, feats)
    own = [h.own_log_likelihood for h in free.history_]
    # with ll_tol=0 a run goes on while every iterate is better than the best before it
    assert len(own) == 3 or own[len(own) - 1] <= max(own[:-1])  # type: ignore[type-var]

    def it(v: float | None):  # type: ignore[no-untyped-def]
        return type("H", (), {"own_log_likelihood": v})()

    assert not stalled([it(-0.5)], 1e-3)
    assert stalled([it(-0.5), it(-0.4995)], 1e-3)
    assert not stalled([it(-0.5), it(-0.498)], 1e-3)
    assert stalled([it(-0.5), it(-0.4), it(-0.45)], 0.0)
    with pytest.raises(ValueError, match="ll_tol"):
        GridLikelihoodIRL(ll_tol=-1.0).fit(model, human_play, feats)
