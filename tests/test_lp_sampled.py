"""Tests of the sampled-state LP (NR00 section 4, seed eq. 13) on problems with known answers."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from irlkit.envs.gridworld import nr00_gridworld
from irlkit.experiments.gridworld import expert_policy
from irlkit.irl.eq13 import (
    beta_from_successor_values,
    non_expert_actions,
    penalised,
    sampled_lp_objective,
    solve_sampled_lp,
)
from irlkit.irl.lp_finite import solve_finite_lp
from irlkit.mdp import FiniteMDP, policy_transitions
from irlkit.metrics import policy_agreement


def finite_beta(mdp: FiniteMDP, pi: np.ndarray, basis: np.ndarray) -> np.ndarray:
    """Exact beta of a finite MDP for a reward basis (S, d): expected successor values."""
    P_pi = policy_transitions(mdp, pi)
    V = scipy.linalg.solve(np.eye(mdp.n_states) - mdp.gamma * P_pi, basis)  # (S, d)
    succ = np.einsum("ast,td->sad", mdp.P, V)
    return beta_from_successor_values(succ, pi)


@pytest.fixture(scope="module")
def grid():
    mdp = nr00_gridworld()
    return mdp, expert_policy(mdp, np.random.default_rng(0))


def test_beta_by_hand() -> None:
    V = np.arange(2 * 3 * 2, dtype=float).reshape(2, 3, 2)
    beta = beta_from_successor_values(V, np.array([1, 2]))
    # state 0: expert 1 vs actions 0, 2; state 1: expert 2 vs actions 0, 1
    np.testing.assert_array_equal(beta[0], [V[0, 1] - V[0, 0], V[0, 1] - V[0, 2]])
    np.testing.assert_array_equal(beta[1], [V[1, 2] - V[1, 0], V[1, 2] - V[1, 1]])
    np.testing.assert_array_equal(non_expert_actions(np.array([0, 2]), 3), [[1, 2], [0, 1]])


def test_finite_mdp_recast_gives_finite_lp_answer(grid) -> None:
    """A tabular basis makes eq. 13 NR00 section 3's LP; a large penalty enforces it."""
    mdp, pi = grid
    beta = finite_beta(mdp, pi, np.eye(mdp.n_states))
    finite = solve_finite_lp(mdp, pi, lam=0.0)
    sampled = solve_sampled_lp(beta, penalty=1000.0)
    assert sampled.objective == pytest.approx(finite.first_objective, rel=1e-9)  # the optimum
    assert sampled.margins.min() >= -1e-9
    assert sampled.max_violation <= 1e-9
    # the goal (absorbing, all rows zero) is dropped and counted
    assert sampled.n_states_dropped == 1 and sampled.n_states_used == 24
    assert sampled.n_rows == 2 * 24 * 3
    # With penalty 2 the LP may trade a small violation for a larger sum, never less than finite
    p2 = solve_sampled_lp(beta, penalty=2.0)
    assert p2.objective >= finite.first_objective - 1e-9


def test_basis_containing_true_reward_recovers_expert_optimal_reward(grid) -> None:
    """Step-like indicator bases (one of them the goal): eq. 13 with penalty 2 makes the expert
    optimal. With arbitrary extra bases penalty 2 may trade small violations for larger margins
    elsewhere, so the exact-penalty regime (a large penalty) is what guarantees it there."""
    mdp, pi = grid
    regions = np.zeros((mdp.n_states, 5))
    regions[np.arange(mdp.n_states), np.arange(mdp.n_states) % 4] = 1.0
    regions[24] = 0.0
    basis = np.column_stack([regions[:, :4], mdp.reward])
    result = solve_sampled_lp(finite_beta(mdp, pi, basis))
    assert policy_agreement(mdp, basis @ result.alpha, pi) == 1.0
    rng = np.random.default_rng(5)
    noisy = np.column_stack([rng.normal(size=(mdp.n_states, 4)), mdp.reward])
    strict = solve_sampled_lp(finite_beta(mdp, pi, noisy), penalty=1000.0)
    assert policy_agreement(mdp, noisy @ strict.alpha, pi) == 1.0
    assert strict.satisfied_fraction == 1.0


def test_objective_matches_penalised_sum_and_is_optimal(grid) -> None:
    mdp, pi = grid
    rng = np.random.default_rng(2)
    basis = rng.normal(size=(mdp.n_states, 6))
    beta = finite_beta(mdp, pi, basis)
    res = solve_sampled_lp(beta)
    assert res.objective == pytest.approx(sampled_lp_objective(beta, res.alpha), abs=1e-8)
    # no random feasible alpha beats the optimum
    trials = rng.uniform(-1, 1, size=(2000, 6))
    best = max(sampled_lp_objective(beta, t) for t in trials)
    assert best <= res.objective + 1e-9
    np.testing.assert_allclose(
        res.b[res.used], np.min(penalised(res.margins[res.used], 2.0), 1), atol=1e-8
    )
    assert np.all(np.abs(res.alpha) <= 1 + 1e-12)


def test_alpha_read_back_by_index() -> None:
    """With ten or more bases the order must be numeric (the seed read a0, a1, a10, ...)."""
    d = 12
    beta = np.zeros((d, 1, d))
    signs = np.array([1, -1] * (d // 2), dtype=float)
    beta[np.arange(d), 0, np.arange(d)] = signs  # state i rewards alpha_i * sign_i
    res = solve_sampled_lp(beta)
    np.testing.assert_allclose(res.alpha, signs, atol=1e-12)


def test_degenerate_inputs() -> None:
    res = solve_sampled_lp(np.zeros((5, 2, 3)))
    assert res.n_states_used == 0 and res.n_states_dropped == 5
    np.testing.assert_array_equal(res.alpha, 0.0)
    single = solve_sampled_lp(np.array([[[2.0]]]))
    assert single.alpha[0] == pytest.approx(1.0) and single.objective == pytest.approx(2.0)
    with pytest.raises(ValueError, match="shape"):
        solve_sampled_lp(np.zeros((5, 3)))
    with pytest.raises(ValueError, match="NaN"):
        solve_sampled_lp(np.full((2, 1, 1), np.nan))
    with pytest.raises(ValueError, match="penalty"):
        solve_sampled_lp(np.ones((2, 1, 1)), penalty=0.5)
    with pytest.raises(ValueError, match=r"expert_actions\[1\] = 3"):
        beta_from_successor_values(np.zeros((2, 3, 1)), np.array([0, 3]))


@pytest.mark.parametrize("solver", ["highs", "structured"])
def test_alpha_zero_is_flagged_degenerate(solver: str) -> None:
    from irlkit.irl.lp_sampled import solve_eq13

    # one state prefers the expert under alpha_0 > 0, another under alpha_0 < 0 (penalised
    # twice): the best weight is 0, a reward under which every policy is optimal
    beta = np.array([[[1.0]], [[-1.0]]])
    res = solve_eq13(beta, penalty=2.0, solver=solver)
    assert abs(res.alpha[0]) < 1e-9 and res.degenerate
    assert not solve_eq13(np.array([[[2.0]]]), solver=solver).degenerate
    assert solve_sampled_lp(np.zeros((5, 2, 3))).degenerate
