"""Tests of NR00 section 3 LP IRL against ground truth."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from irlkit.envs.gridworld import nr00_gridworld
from irlkit.experiments.gridworld import expert_policy
from irlkit.irl.lp_finite import (
    ZERO_REWARD_NORM,
    FiniteLPIRL,
    find_phase_transition,
    margin_matrix,
    solve_finite_lp,
)
from irlkit.mdp import FiniteMDP, q_of_policy, value_iteration
from irlkit.metrics import expected_value_difference, maximisers, pearson, policy_agreement


@pytest.fixture(scope="module")
def grid() -> tuple[FiniteMDP, np.ndarray]:
    mdp = nr00_gridworld()
    return mdp, expert_policy(mdp, np.random.default_rng(0))


@pytest.mark.parametrize("lam", [0.0, "auto"])
def test_expert_optimal_under_recovered_reward(grid, lam) -> None:
    mdp, pi = grid
    est = FiniteLPIRL(lam=lam).fit(mdp, pi)
    assert policy_agreement(mdp, est.reward_table_, pi) == 1.0
    assert expected_value_difference(mdp, est.reward_table_, pi) <= 1e-6
    assert est.result_.max_violation <= 1e-7
    assert np.all(np.abs(est.reward_table_) <= 1.0 + 1e-9)


def test_auto_lambda_recovers_goal(grid) -> None:
    mdp, pi = grid
    est = FiniteLPIRL(lam="auto").fit(mdp, pi)
    R = est.reward_table_
    assert int(np.argmax(R)) == 24
    assert R[24] > R[:24].max()
    corr = pearson(R, mdp.reward)
    assert corr is not None and corr >= 0.9
    assert est.lambda0_ is not None and est.lam_ < est.lambda0_
    assert est.transition_ is not None
    assert est.transition_.hi - est.transition_.lo <= 1e-3 * est.transition_.hi


def test_phase_transition(grid) -> None:
    mdp, pi = grid
    est = FiniteLPIRL(lam="auto").fit(mdp, pi)
    lam0 = est.lambda0_
    assert lam0 is not None
    above = solve_finite_lp(mdp, pi, lam=lam0 * 1.01)
    assert above.l1_norm <= ZERO_REWARD_NORM
    below = solve_finite_lp(mdp, pi, lam=lam0 * 0.99)
    assert below.l1_norm > 1e-3


def test_phase_transition_search_gives_up_with_the_lambda_reached(grid) -> None:
    mdp, pi = grid  # lambda0 is about 7: 2 solves (lam = 0, 1) are not enough
    with pytest.raises(RuntimeError, match=r"no lambda up to 1\.0 makes the reward vanish in 2"):
        find_phase_transition(mdp, pi, max_evaluations=2)


def test_margin_matrix_matches_q_differences(grid) -> None:
    """M @ R equals Q^pi(s, pi(s)) - Q^pi(s, a) divided by gamma (NR00's theorem)."""
    mdp, pi = grid
    rng = np.random.default_rng(1)
    R = rng.normal(size=mdp.n_states)
    M, owner = margin_matrix(mdp, pi)
    Q = q_of_policy(mdp, pi, R)
    mask = np.arange(4)[:, None] != pi[None, :]
    actions = np.broadcast_to(np.arange(4)[:, None], (4, mdp.n_states))[mask]
    expected = (Q[owner, pi[owner]] - Q[owner, actions]) / mdp.gamma
    np.testing.assert_allclose(M @ R, expected, atol=1e-10)


def test_lambda_zero_objective_is_sum_of_min_margins(grid) -> None:
    mdp, pi = grid
    res = solve_finite_lp(mdp, pi, lam=0.0)
    assert res.objective == pytest.approx(res.sum_min_margin, abs=1e-8)
    lam = 0.5
    res = solve_finite_lp(mdp, pi, lam=lam)
    assert res.objective == pytest.approx(res.sum_min_margin - lam * res.l1_norm, abs=1e-8)


def test_fit_twice_equals_fit_once(grid) -> None:
    mdp, pi = grid
    est = FiniteLPIRL(lam=0.3)
    r1 = est.fit(mdp, pi).reward_table_.copy()
    r2 = est.fit(mdp, pi).reward_table_
    np.testing.assert_array_equal(r1, r2)


@pytest.mark.parametrize(
    ("kwargs", "policy", "message"),
    [
        ({}, np.zeros(24, dtype=int), "policy has 24 entries; the MDP has 25 states"),
        ({}, np.full(25, 4), r"policy\[0\] = 4 is not an action"),
        ({"r_max": 0.0}, None, "r_max"),
        ({"r_max": -1.0}, None, "r_max"),
        ({"lam": -0.1}, None, "lam"),
        ({"lam": "big"}, None, "lam"),
    ],
)
def test_bad_input(grid, kwargs, policy, message) -> None:
    mdp, pi = grid
    with pytest.raises(ValueError, match=message):
        FiniteLPIRL(**kwargs).fit(mdp, pi if policy is None else policy)


@st.composite
def random_problem(draw):
    S = draw(st.integers(2, 7))
    A = draw(st.integers(2, 4))
    seed = draw(st.integers(0, 2**32 - 1))
    gamma = draw(st.sampled_from([0.0, 0.5, 0.9, 0.99]))
    rng = np.random.default_rng(seed)
    sparse = rng.random((A, S, S)) < 0.5
    P = rng.random((A, S, S)) * sparse
    P[..., 0] += 1e-3  # every row reaches somewhere
    P /= P.sum(axis=2, keepdims=True)
    R = rng.normal(size=S)
    return FiniteMDP(P, gamma), R


@settings(max_examples=60, deadline=None)
@given(random_problem(), st.sampled_from([0.0, 0.1]))
def test_property_expert_optimal_for_some_reward(problem, lam) -> None:
    """For an expert optimal for some reward, the LP is feasible and makes the expert optimal."""
    mdp, R_true = problem
    pi = value_iteration(mdp, R_true).policy
    est = FiniteLPIRL(lam=lam, r_max=1.0).fit(mdp, pi)
    assert est.result_.max_violation <= 1e-7
    Q = value_iteration(mdp, est.reward_table_).Q
    assert maximisers(Q, rtol=1e-7)[np.arange(mdp.n_states), pi].all()


def _swap_mdp() -> tuple[FiniteMDP, np.ndarray]:
    """Two states; action 0 stays, action 1 moves to the other state. The expert always moves,
    which is optimal only when both states are worth the same (a constant reward)."""
    stay = np.eye(2)
    move = np.array([[0.0, 1.0], [1.0, 0.0]])
    return FiniteMDP(np.stack([stay, move]), 0.9), np.array([1, 1])


def test_a_constant_answer_is_flagged_degenerate() -> None:
    mdp, policy = _swap_mdp()
    est = FiniteLPIRL(lam=0.0).fit(mdp, policy)
    assert "Optimal" in est.result_.status
    assert np.ptp(est.reward_table_) < 1e-9  # every policy is optimal under this reward
    assert est.degenerate_ and est.result_.degenerate
    grid = nr00_gridworld(gamma=0.9)
    assert not FiniteLPIRL(lam=0.0).fit(grid, value_iteration(grid).policy).degenerate_


def test_auto_lambda_raises_when_no_non_degenerate_reward_exists() -> None:
    mdp, policy = _swap_mdp()
    with pytest.raises(ValueError, match="no non-degenerate reward exists"):
        FiniteLPIRL(lam="auto").fit(mdp, policy)
