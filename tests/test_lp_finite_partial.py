"""The finite LP from an expert that misses states: only the states with a known action are
constrained, the others are free (no rows, no margin in the objective) and take the reward's
own greedy action, so every known action is optimal under the recovered reward."""

from __future__ import annotations

import numpy as np
import pytest

from irlkit.irl._lp_finite_core import _solve
from irlkit.irl.inputs import finite_coverage, finite_policy
from irlkit.irl.lp_finite import (
    FREE,
    FiniteLPIRL,
    find_phase_transition,
    margin_matrix,
    partial_policy,
    solve_finite_lp,
)
from irlkit.mdp import FiniteMDP, value_iteration
from irlkit.tasks import demonstrate
from irlkit.tasks.grids import gridworld_task


def random_mdp(seed: int, S: int = 8, A: int = 3) -> tuple[FiniteMDP, np.random.Generator]:
    rng = np.random.default_rng(seed)
    P = rng.random((A, S, S)) ** 4
    P /= P.sum(axis=2, keepdims=True)
    return FiniteMDP(P, 0.9, reward=rng.normal(size=S)), rng


def worst_known_gap(mdp: FiniteMDP, R: np.ndarray, pi: np.ndarray, known: np.ndarray) -> float:
    """``min_s Q*(s, pi(s)) - max_a Q*(s, a)`` over the known states (0: all optimal)."""
    Q = value_iteration(mdp, R).Q
    return float((Q[np.arange(mdp.n_states), pi] - Q.max(axis=1))[known].min())


def partial_expert(seed: int) -> tuple[FiniteMDP, np.ndarray, np.ndarray]:
    mdp, rng = random_mdp(seed)
    pi = value_iteration(mdp).policy
    part = pi.copy()
    part[rng.choice(mdp.n_states, 3, replace=False)] = FREE
    return mdp, pi, part


@pytest.mark.parametrize("seed", range(10))
def test_every_known_action_is_optimal_under_the_reward(seed: int) -> None:
    mdp, pi, part = partial_expert(seed)
    known = part != FREE
    res = solve_finite_lp(mdp, part)
    np.testing.assert_array_equal(res.free_states, np.flatnonzero(~known))
    assert np.isnan(res.min_margin[~known]).all() and np.isfinite(res.min_margin[known]).all()
    assert res.policy is not None and np.array_equal(res.policy[known], pi[known])
    assert worst_known_gap(mdp, res.reward, pi, known) >= -1e-9
    assert not res.degenerate and res.max_violation <= 1e-7


def test_the_free_states_actions_matter_and_are_completed_not_guessed() -> None:
    """Rows built on action 0 in the free states (no completion) leave some known action
    suboptimal on these instances; the completion's free actions are not all action 0."""
    naive_gaps, moved = [], 0
    for seed in range(10):
        mdp, pi, part = partial_expert(seed)
        known = part != FREE
        M, owner = margin_matrix(mdp, np.where(known, part, 0), known)
        naive = _solve(M, owner, mdp.n_states, lam=0.0, r_max=1.0, method="highs")
        naive_gaps.append(worst_known_gap(mdp, naive.reward, pi, known))
        res = solve_finite_lp(mdp, part)
        assert res.policy is not None
        moved += int(np.any(res.policy[~known] != 0))
    assert min(naive_gaps) < -1e-3
    assert moved >= 5


def test_a_free_state_whose_rows_tie_gives_the_full_policy_lp() -> None:
    """A state whose actions all move alike owns only zero rows (slack for every reward): the
    full policy's LP and the one that leaves it free are the same LP."""
    mdp, _ = random_mdp(3)
    P = mdp.P.copy()
    P[:, 2, :] = P[0, 2, :]  # every action of state 2 moves alike
    mdp = FiniteMDP(P, 0.9, reward=mdp.reward)
    pi = value_iteration(mdp).policy
    part = pi.copy()
    part[2] = FREE
    for max_margin in (False, True):
        full = solve_finite_lp(mdp, pi, max_margin=max_margin)
        free = solve_finite_lp(mdp, part, max_margin=max_margin)
        np.testing.assert_allclose(free.reward, full.reward, atol=1e-9)
        assert free.completed and free.free_states.tolist() == [2]
        assert full.min_margin[2] == 0.0 and np.isnan(free.min_margin[2])


def test_demonstrations_that_miss_states_fit_on_the_grid_world() -> None:
    """The bench's grid-world cell: four planner episodes never act in some states."""
    task = gridworld_task()
    demos = demonstrate(task, "planner", 4, 0)
    seen = finite_policy(demos, task.mdp.n_states, task.mdp.n_actions)
    assert (seen == FREE).any()
    est = FiniteLPIRL().fit(task.mdp, demos)
    np.testing.assert_array_equal(est.free_states_, np.flatnonzero(seen == FREE))
    known = seen != FREE
    assert worst_known_gap(task.mdp, est.reward_table_, seen, known) >= -1e-9
    auto = FiniteLPIRL(lam="auto").fit(task.mdp, demos)
    assert auto.lambda0_ is not None and 0 < auto.lam_ < auto.lambda0_
    assert auto.result_.l1_norm > 1e-6
    assert find_phase_transition(task.mdp, seen).lo == auto.transition_.lo  # type: ignore[union-attr]


@pytest.mark.parametrize(
    ("policy", "message"),
    [
        (np.array([0, -2, 0, 0, 0, 0, 0, 0]), r"policy\[1\] = -2 is not an action"),
        (np.full(8, FREE), "no state has a known action"),
        (np.zeros(7, dtype=int), "policy has 7 entries"),
    ],
)
def test_bad_partial_policies_are_named(policy: np.ndarray, message: str) -> None:
    mdp, _ = random_mdp(0)
    with pytest.raises(ValueError, match=message):
        partial_policy(policy, mdp)
    with pytest.raises(ValueError, match=message):
        FiniteLPIRL().fit(mdp, policy)


def test_rounds_must_be_positive() -> None:
    mdp, _, part = partial_expert(0)
    with pytest.raises(ValueError, match="rounds must be >= 1"):
        solve_finite_lp(mdp, part, rounds=0)


def test_a_cycle_of_completions_ends_with_the_free_states_held() -> None:
    """On this instance the completion cycles; the best round's free actions held as
    constraints make every known action optimal (the best round alone leaves one at -0.1)."""
    mdp, pi, part = partial_expert(0)
    res = solve_finite_lp(mdp, part)
    assert res.held and not res.completed
    known = part != FREE
    assert worst_known_gap(mdp, res.reward, pi, known) >= -1e-9
    assert res.policy is not None
    held_rows, _ = margin_matrix(mdp, res.policy)
    assert (held_rows @ res.reward).min() >= -1e-7  # the completed policy is optimal


def test_the_coverage_names_what_the_lp_leaves_free() -> None:
    task = gridworld_task()
    demos = demonstrate(task, "planner", 4, 0)
    cover = finite_coverage(demos, task.mdp.n_states, task.mdp.n_actions)
    est = FiniteLPIRL().fit(task.mdp, demos)
    assert cover["free_states"] == est.free_states_.tolist() != []
    assert cover["states_constrained"] == task.mdp.n_states - len(cover["free_states"])
    assert "constrains only the demonstrated states" in cover["note"]
