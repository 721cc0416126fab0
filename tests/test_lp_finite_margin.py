"""The finite LP's most-margin optimum: among the LP's optimal solutions, one whose smallest
margin of the expert over a deviation is largest, so the recovered reward leaves no tie a reward
could break."""

from __future__ import annotations

import numpy as np
import pytest

from irlkit.envs.gridworld import nr00_gridworld
from irlkit.experiments.gridworld import expert_policy
from irlkit.irl.lp_finite import FACE_RTOL, FiniteLPIRL, margin_matrix, solve_finite_lp
from irlkit.mdp import FiniteMDP, value_iteration
from irlkit.metrics import expected_value_difference, maximisers, policy_agreement


def objectworld(n: int, seed: int, *, wind: float = 0.3, gamma: float = 0.9) -> FiniteMDP:
    """An objectworld-like MDP: an ``n x n`` grid, 5 actions (stay, up, down, left, right) that
    go astray with probability ``wind`` (to a uniformly random one of the 5), ``2 n`` objects of
    two colours at seeded cells, and a reward nonlinear in the distances to them: +1 within
    distance 3 (Chebyshev) of colour 0 and 2 of colour 1, -1 within 3 of colour 0 only, else 0."""
    rng = np.random.default_rng(seed)
    S, A = n * n, 5
    xy = np.stack(np.divmod(np.arange(S), n), axis=1)
    moves = np.array([[0, 0], [-1, 0], [1, 0], [0, -1], [0, 1]])
    nxt = np.clip(xy[None, :, :] + moves[:, None, :], 0, n - 1)
    target = nxt[..., 0] * n + nxt[..., 1]  # (A, S)
    intended = np.zeros((A, S, S))
    intended[np.arange(A)[:, None], np.arange(S)[None, :], target] = 1.0
    P = (1 - wind) * intended + wind * intended.mean(axis=0, keepdims=True)
    cells = rng.choice(S, size=2 * n, replace=False)
    colour = np.arange(2 * n) % 2
    dist = np.stack(
        [
            np.abs(xy[:, None, :] - xy[cells[colour == c]][None]).max(axis=2).min(axis=1)
            for c in (0, 1)
        ],
        axis=1,
    )
    near0, near1 = dist[:, 0] <= 3, dist[:, 1] <= 2
    reward = np.where(near0 & near1, 1.0, np.where(near0, -1.0, 0.0))
    return FiniteMDP(P, gamma, reward=reward)


def lowest_optimal(mdp: FiniteMDP) -> np.ndarray:
    """The optimal policy for the MDP's reward, ties broken to the lowest action."""
    return np.argmax(maximisers(value_iteration(mdp).Q), axis=1).astype(np.int64)


def random_mdp(seed: int, S: int = 8, A: int = 3) -> FiniteMDP:
    rng = np.random.default_rng(seed)
    P = rng.random((A, S, S)) ** 4
    P /= P.sum(axis=2, keepdims=True)
    return FiniteMDP(P, 0.9, reward=rng.normal(size=S))


def strict_gaps(mdp: FiniteMDP, R: np.ndarray, pi: np.ndarray) -> np.ndarray:
    """``Q(s, pi(s)) - Q(s, a)`` under ``R`` for every deviation a reward can separate."""
    M, owner = margin_matrix(mdp, pi)
    separable = np.abs(M).max(axis=1) > 1e-12
    Q = value_iteration(mdp, R).Q
    actions = np.broadcast_to(np.arange(mdp.n_actions)[:, None], (mdp.n_actions, mdp.n_states))
    other = actions[actions != pi[None, :]]  # the same order as M's rows
    gaps = Q[owner, pi[owner]] - Q[owner, other]
    return gaps[separable]


@pytest.fixture(scope="module")
def grid() -> tuple[FiniteMDP, np.ndarray]:
    mdp = nr00_gridworld()
    return mdp, expert_policy(mdp, np.random.default_rng(0))


def test_grid_world_at_lambda_zero_leaves_the_expert_strictly_optimal(grid) -> None:
    mdp, pi = grid
    vertex = FiniteLPIRL(lam=0.0, max_margin=False).fit(mdp, pi)
    # the first LP's vertex leaves the expert only weakly optimal in some states
    assert expected_value_difference(mdp, vertex.reward_table_, pi, ties="worst") > 0.5
    est = FiniteLPIRL(lam=0.0).fit(mdp, pi)
    R = est.reward_table_
    assert policy_agreement(mdp, R, pi) == 1.0
    assert expected_value_difference(mdp, R, pi) == 0.0
    assert expected_value_difference(mdp, R, pi, ties="worst") == 0.0
    assert expected_value_difference(mdp, R, pi, ties="first") == 0.0
    assert strict_gaps(mdp, R, pi).min() > 1e-7
    assert est.result_.smallest_margin > 1e-7 >= est.result_.first_smallest_margin
    assert np.all(np.abs(R) <= 1.0 + 1e-9)


def test_the_objective_is_kept_to_the_stated_tolerance_and_both_certificates_reported(
    grid,
) -> None:
    mdp, pi = grid
    vertex = solve_finite_lp(mdp, pi, lam=0.0, max_margin=False)
    res = solve_finite_lp(mdp, pi, lam=0.0)
    assert res.first_objective == vertex.objective == vertex.first_objective
    assert res.face_tolerance == pytest.approx(FACE_RTOL * abs(res.first_objective))
    assert res.face_tolerance > 0
    # HiGHS's feasibility tolerance (1e-7) comes on top of the stated one
    assert res.first_objective - res.face_tolerance - 1e-7 <= res.objective
    assert res.objective <= res.first_objective + 1e-7
    assert res.sum_min_margin == pytest.approx(res.objective, abs=1e-9)  # lam = 0
    assert res.max_violation <= 1e-7 and res.first_max_violation <= 1e-7
    assert vertex.face_tolerance == 0.0


def test_a_face_point_that_separates_nothing_better_is_not_taken(grid) -> None:
    """Above lambda0 the zero reward is the answer; at the auto lambda the face adds nothing."""
    mdp, pi = grid
    zero = solve_finite_lp(mdp, pi, lam=100.0)
    assert zero.l1_norm == 0.0 and zero.face_tolerance == 0.0
    auto = FiniteLPIRL(lam="auto").fit(mdp, pi)
    first = solve_finite_lp(mdp, pi, lam=auto.lam_, max_margin=False)
    if auto.result_.face_tolerance == 0.0:
        np.testing.assert_array_equal(auto.reward_table_, first.reward)
    else:
        assert auto.result_.smallest_margin > max(first.smallest_margin, 0.0)


@pytest.mark.parametrize("seed", range(5))
def test_random_mdps_get_a_reward_with_no_breakable_tie(seed: int) -> None:
    mdp = random_mdp(seed)
    pi = lowest_optimal(mdp)
    est = FiniteLPIRL(lam=0.0).fit(mdp, pi)
    R = est.reward_table_
    assert strict_gaps(mdp, R, pi).min() > 0.0
    assert expected_value_difference(mdp, R, pi, ties="worst") == pytest.approx(0.0, abs=1e-12)
    res = est.result_
    assert res.objective >= res.first_objective - res.face_tolerance - 1e-7
    assert res.max_violation <= 1e-7


@pytest.mark.parametrize("seed", range(3))
def test_objectworld_ties_to_the_lowest_action_lose_nothing(seed: int) -> None:
    mdp = objectworld(10, seed)
    pi = lowest_optimal(mdp)
    est = FiniteLPIRL(lam=0.0).fit(mdp, pi)
    assert expected_value_difference(mdp, est.reward_table_, pi, ties="first") <= 1e-9
    assert est.result_.smallest_margin > 0.0


def test_objectworld_vertex_leaves_ties_that_cost_value() -> None:
    """The first LP alone (a vertex) leaves ties on these instances: the change is needed."""
    evd = [
        expected_value_difference(
            mdp, FiniteLPIRL(lam=0.0, max_margin=False).fit(mdp, pi).reward_table_, pi, ties="first"
        )
        for mdp, pi in ((m, lowest_optimal(m)) for m in (objectworld(10, s) for s in range(3)))
    ]
    assert min(evd) > 1e-4


def test_a_feature_table_basis_solves_the_same_lp_in_its_weights(grid) -> None:
    mdp, pi = grid
    eye = FiniteLPIRL(lam=0.0).fit(mdp, pi, np.eye(mdp.n_states))
    tab = FiniteLPIRL(lam=0.0).fit(mdp, pi)
    assert eye.result_.first_objective == pytest.approx(tab.result_.first_objective, rel=1e-9)
    # a basis holding the true reward and a constant: R = alpha_0 * goal + alpha_1
    phi = np.stack([mdp.reward, np.ones(mdp.n_states)], axis=1)
    est = FiniteLPIRL(lam=0.0).fit(mdp, pi, phi)
    assert est.alpha_.shape == (2,) and est.alpha_[0] > 0
    np.testing.assert_allclose(est.reward_table_, phi @ est.alpha_)
    assert policy_agreement(mdp, est.reward_table_, pi) == 1.0
