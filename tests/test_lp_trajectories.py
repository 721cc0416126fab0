"""Tests of the trajectory-based LP (NR00 section 5) on problems with known answers."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from chain_env import N_CHAIN, Chain
from irlkit.envs.continuous_grid import ContinuousGrid
from irlkit.features import GaussianGrid, Tabular
from irlkit.irl.eq13 import sampled_lp_objective
from irlkit.irl.lp_trajectories import (
    TrajectoryLPIRL,
    monte_carlo_values,
    solve_trajectory_lp,
    trajectory_beta,
)
from irlkit.planning import GridModel, plan
from irlkit.rewards import LinearReward


def always(action: int):
    def policy(states: np.ndarray) -> np.ndarray:
        return np.full(states.shape[0], action, dtype=np.int64)

    return policy


@pytest.fixture(scope="module")
def chain():
    env = Chain()
    model = GridModel.build(env, (N_CHAIN,))
    return env, model, Tabular(N_CHAIN)


def chain_fit(chain, **kwargs) -> TrajectoryLPIRL:
    env, model, feats = chain
    kw = {"gamma": 0.9, "horizon": 20, "n_trajectories": 200, "n_iterations": 3, **kwargs}
    est = TrajectoryLPIRL(**kw)
    return est.fit(
        env,
        always(1),
        feats,
        planner=lambda reward: plan(model, reward, gamma=0.9).policy,
    )


def test_trajectory_beta_and_lp_by_hand() -> None:
    V = np.array([[1.0, 0.0], [0.0, 1.0], [0.5, 0.5]])
    beta = trajectory_beta(V)
    np.testing.assert_array_equal(beta[:, 0, :], [[1.0, -1.0], [0.5, -0.5]])
    res = solve_trajectory_lp(V)
    # Both differences point the same way: alpha = (1, -1), margins 2 and 1, objective 3.
    np.testing.assert_allclose(res.alpha, [1.0, -1.0], atol=1e-9)
    np.testing.assert_allclose(res.margins[:, 0], [2.0, 1.0], atol=1e-9)
    assert res.objective == pytest.approx(3.0, abs=1e-9)
    # Opposed differences: p penalises the loser twice, so alpha trades them off.
    res2 = solve_trajectory_lp(np.array([[0.0, 0.0], [-1.0, 0.0], [1.0, -1.0]]))
    # maximise p(a0) + p(-a0 + a1): a1 = 1, a0 in [0, 1] gives a0 + 1 - a0 = 1 ... and a0 = 1
    # gives 1 + 0 = 1; every optimum has objective 1 and both margins >= 0.
    assert res2.objective == pytest.approx(1.0, abs=1e-9)
    assert res2.margins.min() >= -1e-9


@settings(max_examples=40, deadline=None)
@given(
    arrays(np.float64, st.tuples(st.integers(2, 5), st.integers(1, 4)), elements=st.floats(-3, 3)),
    st.integers(0, 2**31 - 1),
)
# A subnormal value once made the interior point's step bound overflow (found by this test).
@example(values=np.array([[2.22507386e-311, 1.0], [0.0, 0.0]]), seed=0)
def test_lp_is_optimal_over_the_box(values: np.ndarray, seed: int) -> None:
    """The LP's objective equals NR00's objective at its alpha and beats any alpha in the box."""
    res = solve_trajectory_lp(values)
    beta = trajectory_beta(values)
    assert np.all(np.abs(res.alpha) <= 1 + 1e-9)
    if res.n_states_used:
        assert res.objective == pytest.approx(sampled_lp_objective(beta, res.alpha), abs=1e-7)
    best = sampled_lp_objective(beta, res.alpha)
    trial = np.random.default_rng(seed).uniform(-1, 1, size=(64, values.shape[1]))
    trial = np.vstack([trial, np.sign(trial)])
    for alpha in trial:
        assert sampled_lp_objective(beta, alpha) <= best + 1e-7


def test_chain_recovers_a_reward_whose_optimal_policy_is_the_expert(chain) -> None:
    _, model, _ = chain
    est = chain_fit(chain)
    q = plan(model, est.reward_, gamma=0.9).q  # (A, N)
    # "right" is strictly best at every state under the recovered reward
    assert np.all(q[1] > q[0] + 1e-9)
    # the right end is rewarded, the left end penalised
    assert est.alpha_[N_CHAIN - 1] == pytest.approx(1.0)
    assert est.alpha_[0] == pytest.approx(-1.0)
    # The planner's first policy is the expert itself, so its row of values equals the expert's
    # exactly (common random numbers), and the LP drops that all-zero comparison.
    np.testing.assert_array_equal(est.values_[2], est.values_[0])
    assert est.results_[1].n_states_dropped == 1
    assert est.history_[0]["new_policy_margin"] == 0.0


def test_history_is_kept(chain) -> None:
    est = chain_fit(chain, seed=3)
    assert [h["iteration"] for h in est.history_] == [1, 2, 3]
    assert [h["n_policies"] for h in est.history_] == [1, 2, 3]
    assert len(est.policies_) == 5 and est.values_.shape == (5, N_CHAIN)
    assert len(est.results_) == 3
    for h, res in zip(est.history_, est.results_, strict=True):
        assert h["alpha"] == res.alpha.tolist()
        assert h["objective"] == res.objective
        assert len(h["margins"]) == h["n_policies"]
        assert h["max_violation"] <= 1e-7
    np.testing.assert_array_equal(est.alpha_, est.results_[-1].alpha)


def test_monte_carlo_values_match_exact_sums(chain) -> None:
    """Deterministic chain, policy 'right' from state 2: phi sums are exact discounted visits."""
    env, _, feats = chain
    starts = np.full((3, 1), 2.0)
    v = monte_carlo_values(
        env, always(1), feats, starts, gamma=0.5, horizon=4, rng=np.random.default_rng(0)
    )
    # visits 2 (t=0), 3 (t=1), 4 (t=2, 3)
    np.testing.assert_allclose(v, [0.0, 0.0, 1.0, 0.5, 0.25 + 0.125])


@pytest.fixture(scope="module")
def small_grid():
    from irlkit.envs.continuous_grid import continuous_grid_reward
    from irlkit.experiments.continuous_grid import expected_model

    model = expected_model(12, 2)
    true = plan(model, continuous_grid_reward, gamma=0.9)
    feats = GaussianGrid.from_bounds((0, 0), (1, 1), 4, dims=(0, 1), sigma=0.2)
    return model, true.policy, feats


def grid_fit(small_grid, **kwargs) -> TrajectoryLPIRL:
    model, expert, feats = small_grid
    kw = {"horizon": 10, "n_trajectories": 100, "n_iterations": 2, **kwargs}
    return TrajectoryLPIRL(**kw).fit(
        ContinuousGrid(), expert, feats, planner=lambda r: plan(model, r, gamma=0.9).policy
    )


def test_same_seed_same_result_and_seed_matters(small_grid) -> None:
    a, b = grid_fit(small_grid, seed=5), grid_fit(small_grid, seed=5)
    np.testing.assert_array_equal(a.values_, b.values_)
    np.testing.assert_array_equal(a.alpha_, b.alpha_)
    c = grid_fit(small_grid, seed=6)
    assert not np.array_equal(a.values_[:2], c.values_[:2])


def test_common_random_numbers(small_grid) -> None:
    """With CRN an identical policy gets identical values; without, the estimates differ."""
    _, expert, feats = small_grid
    planner_returns_expert = {"planner": lambda r: expert}
    env = ContinuousGrid()
    crn = TrajectoryLPIRL(horizon=10, n_trajectories=100, n_iterations=1).fit(
        env, expert, feats, **planner_returns_expert
    )
    np.testing.assert_array_equal(crn.values_[2], crn.values_[0])
    ind = TrajectoryLPIRL(
        horizon=10, n_trajectories=100, n_iterations=1, common_random_numbers=False
    ).fit(env, expert, feats, **planner_returns_expert)
    assert not np.array_equal(ind.values_[2], ind.values_[0])


def test_callback_metrics_are_stored(small_grid) -> None:
    model, expert, feats = small_grid
    seen: list[int] = []

    def cb(it: int, reward: LinearReward, policy) -> dict[str, float]:
        seen.append(it)
        assert isinstance(reward, LinearReward)
        return {"n_right": float(np.sum(policy(np.full((4, 2), 0.5)) == 1))}

    est = TrajectoryLPIRL(horizon=5, n_trajectories=50, n_iterations=2).fit(
        ContinuousGrid(), expert, feats, planner=lambda r: plan(model, r).policy, callback=cb
    )
    assert seen == [1, 2] and all("n_right" in h for h in est.history_)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_iterations": 0}, "n_iterations"),
        ({"horizon": 0}, "horizon"),
        ({"n_trajectories": 2.5}, "n_trajectories"),
        ({"gamma": 0.0}, "gamma"),
        ({"penalty": 0.5}, "penalty"),
    ],
)
def test_bad_settings(chain, kwargs, match) -> None:
    with pytest.raises(ValueError, match=match):
        chain_fit(chain, **{"n_iterations": 1, **kwargs})


def test_bad_inputs(chain) -> None:
    env, model, feats = chain
    est = TrajectoryLPIRL(horizon=5, n_trajectories=10, n_iterations=1)
    with pytest.raises(ValueError, match="start_sampler returned shape"):
        est.fit(
            env,
            always(1),
            feats,
            planner=lambda r: plan(model, r).policy,
            start_sampler=lambda rng, n: np.zeros((n, 2)),
        )
    with pytest.raises(ValueError, match="not a policy"):
        est.fit(env, always(1), feats, planner=lambda r: None)  # type: ignore[arg-type, return-value]
    with pytest.raises(ValueError, match="k >= 2"):
        trajectory_beta(np.zeros((1, 3)))
