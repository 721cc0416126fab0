"""The estimator contract on the LP and MaxEnt estimators: ``fit(problem, expert, features)``,
parameters read and written by name, equality on parameters, ``fit`` never writing a parameter,
fitting twice as fitting once, ``alpha_`` an array and ``reward_`` a :class:`LinearReward`."""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from chain_env import N_CHAIN
from chain_env import Chain as _Chain
from irlkit.features import Tabular
from irlkit.irl import FiniteLPIRL, MaxCausalEntIRL, MaxEntIRL, SampledLPIRL, TrajectoryLPIRL
from irlkit.irl._estimator import Estimator, FeatureTable, finite_basis, state_rows
from irlkit.irl.maxent import transition_counts
from irlkit.mdp import FiniteMDP, value_iteration
from irlkit.planning import GridModel, plan
from irlkit.rewards import LinearReward


def _right(states: np.ndarray) -> np.ndarray:
    return np.ones(states.shape[0], dtype=np.int64)


def _random_mdp(seed: int, S: int = 6, A: int = 3) -> FiniteMDP:
    rng = np.random.default_rng(seed)
    P = rng.random((A, S, S)) ** 3
    P /= P.sum(axis=2, keepdims=True)
    return FiniteMDP(P, 0.9, reward=rng.normal(size=S))


def _counts(mdp: FiniteMDP, seed: int) -> np.ndarray:
    """``N(s, a, s')`` of 400 steps of the optimal policy with 20% random actions."""
    rng = np.random.default_rng(seed)
    pi = value_iteration(mdp).policy
    s = rng.integers(0, mdp.n_states, size=400)
    a = np.where(rng.random(400) < 0.2, rng.integers(0, mdp.n_actions, size=400), pi[s])
    cdf = np.cumsum(mdp.P[a, s], axis=1)
    t = np.minimum((rng.random(400)[:, None] > cdf).sum(axis=1), mdp.n_states - 1)
    return transition_counts(s, a, t, mdp.n_states, mdp.n_actions)


Case = tuple[Callable[[], Estimator], Callable[[Estimator], Estimator], dict[str, Any]]


def _cases() -> dict[str, Case]:
    mdp = _random_mdp(0)
    pi = value_iteration(mdp).policy
    counts = _counts(mdp, 1)
    phi = np.random.default_rng(2).normal(size=(mdp.n_states, 3))
    env = _Chain()
    model = GridModel.build(env, (N_CHAIN,))
    feats = Tabular(N_CHAIN)
    chain_states = state_rows(N_CHAIN)

    def planner(reward: LinearReward) -> Any:
        return plan(model, reward, gamma=0.9).policy

    return {
        "finite_lp": (
            lambda: FiniteLPIRL(lam=0.1),
            lambda e: e.fit(mdp, pi),
            {"lam": 0.5, "r_max": 2.0},
        ),
        "finite_lp_features": (
            lambda: FiniteLPIRL(lam=0.0),
            lambda e: e.fit(mdp, pi, phi),
            {"max_margin": False},
        ),
        "mce": (
            lambda: MaxCausalEntIRL(l2=0.1, features=phi),
            lambda e: e.fit(mdp, counts, np.eye(mdp.n_states)),
            {"l2": 0.5, "features": None},
        ),
        "maxent": (
            lambda: MaxEntIRL(l2=0.1),
            lambda e: e.fit(mdp, counts, phi),
            {"max_iter": 50, "theta0": np.ones(3)},
        ),
        "sampled_lp": (
            lambda: SampledLPIRL(gamma=0.9, horizon=30),
            lambda e: e.fit(env, _right, feats, chain_states),
            {"penalty": 3.0, "solver": "highs"},
        ),
        "trajectory_lp": (
            lambda: TrajectoryLPIRL(horizon=10, n_trajectories=50, n_iterations=2),
            lambda e: e.fit(env, _right, feats, planner=planner),
            {"n_iterations": 3, "seed": 4},
        ),
    }


CASES = _cases()


@pytest.mark.parametrize("name", sorted(CASES))
def test_params_round_trip_and_equality(name: str) -> None:
    make, _fit, changes = CASES[name]
    est = make()
    params = est.get_params()
    assert all(not k.endswith("_") for k in params)
    assert est == make()  # before fit: no learned field takes part
    assert type(est)(**params) == est
    other = make().set_params(**changes)
    assert other != est
    assert {k: v for k, v in other.get_params().items() if k not in changes} == {
        k: v for k, v in params.items() if k not in changes
    }
    with pytest.raises(ValueError, match="no parameter"):
        make().set_params(not_a_parameter=1)


@pytest.mark.parametrize("name", sorted(CASES))
def test_fit_returns_self_writes_no_parameter_and_sets_alpha_and_reward(name: str) -> None:
    make, fit, _changes = CASES[name]
    est = make()
    before = copy.deepcopy(est.get_params())
    assert fit(est) is est
    after = est.get_params()
    assert type(est)(**after) == type(est)(**before)  # compared by value, arrays included
    assert est == make()  # the learned results do not take part in equality
    alpha = est.alpha_  # type: ignore[attr-defined]
    reward = est.reward_  # type: ignore[attr-defined]
    assert isinstance(alpha, np.ndarray) and alpha.ndim == 1 and alpha.dtype == np.float64
    assert isinstance(reward, LinearReward)
    np.testing.assert_array_equal(reward.alpha, alpha)
    assert "alpha_" not in repr(est)


@pytest.mark.parametrize("name", sorted(CASES))
def test_fitting_twice_equals_fitting_once(name: str) -> None:
    make, fit, _changes = CASES[name]
    once = fit(make())
    est = make()
    fit(est)
    twice = fit(est)
    np.testing.assert_array_equal(twice.alpha_, once.alpha_)  # type: ignore[attr-defined]


@pytest.mark.parametrize("name", ["finite_lp", "finite_lp_features", "mce", "maxent"])
def test_finite_reward_table_is_the_reward_on_the_states(name: str) -> None:
    make, fit, _changes = CASES[name]
    est: Any = fit(make())
    S = est.reward_table_.shape[0]
    np.testing.assert_allclose(est.reward_(state_rows(S)), est.reward_table_, atol=1e-12)


def test_maxent_fit_features_replace_the_constructors_without_writing_them() -> None:
    mdp = _random_mdp(3)
    counts = _counts(mdp, 4)
    phi = np.random.default_rng(5).normal(size=(mdp.n_states, 2))
    est = MaxCausalEntIRL(l2=0.1).fit(mdp, counts, phi)
    assert est.features is None and est.features_ is phi
    assert est.alpha_.shape == (2,)
    again = est.fit(mdp, counts)  # the constructor's basis (one weight per state) again
    assert again.alpha_.shape == (mdp.n_states,)
    assert isinstance(again.reward_.features, Tabular)


def test_state_action_features_give_a_reward_over_state_action_rows() -> None:
    mdp = _random_mdp(6)
    counts = _counts(mdp, 7)
    phi = np.random.default_rng(8).normal(size=(mdp.n_states, mdp.n_actions, 2))
    est = MaxCausalEntIRL(l2=0.1).fit(mdp, counts, phi)
    assert est.reward_table_.shape == (mdp.n_states, mdp.n_actions)
    rows = np.array([[s, a] for s in range(mdp.n_states) for a in range(mdp.n_actions)], float)
    np.testing.assert_allclose(est.reward_(rows), est.reward_table_.ravel(), atol=1e-12)


def test_feature_table_and_finite_basis_check_their_input() -> None:
    table = FeatureTable(np.arange(6.0).reshape(3, 2))
    np.testing.assert_array_equal(table(np.array([[2.0], [0.0]])), [[4.0, 5.0], [0.0, 1.0]])
    with pytest.raises(ValueError, match=r"states\[1, 0\] = 3.0 is not an index in 0..2"):
        table(np.array([[0.0], [3.0]]))
    with pytest.raises(ValueError, match=r"states\[0, 0\] = 0.5"):
        table(np.array([[0.5]]))
    with pytest.raises(ValueError, match="finite"):
        FeatureTable(np.array([[np.nan]]))
    basis, eye = finite_basis(None, 4)
    assert basis == Tabular(4)
    np.testing.assert_array_equal(eye, np.eye(4))
    _, from_map = finite_basis(Tabular(4), 4)
    np.testing.assert_array_equal(from_map, np.eye(4))
    with pytest.raises(ValueError, match=r"expected \(4, d\) or \(4, A, d\)"):
        finite_basis(np.ones((3, 2)), 4)


def test_array_parameters_compare_by_value() -> None:
    phi = np.ones((3, 2))
    assert MaxEntIRL(features=phi) == MaxEntIRL(features=phi.copy())
    assert MaxEntIRL(features=phi) != MaxEntIRL(features=2 * phi)
    assert MaxEntIRL(features=phi) != MaxEntIRL(features=np.ones((3, 3)))
    assert MaxEntIRL() != MaxCausalEntIRL()
