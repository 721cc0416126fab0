"""The value basis of a node policy on the planner's grid model, its action values and their
interpolation (irlkit.irl.likelihood.grid_basis): what GridLikelihoodIRL's logit is built
from."""

from __future__ import annotations

import numpy as np
import pytest

from irlkit.envs import make
from irlkit.features import StepGrid
from irlkit.irl.likelihood import grid_basis_q, interpolate_basis_q
from irlkit.planning import GridModel, plan
from irlkit.rewards import LinearReward


def test_grid_basis_q_is_the_planners_q_under_its_policy() -> None:
    env = make("mountaincar")
    model = GridModel.build(env, (30, 30))
    feats = StepGrid.from_bounds((-1.2,), (0.6,), 9, dims=(0,))
    alpha = np.random.default_rng(0).uniform(0.2, 1.0, 9)
    planned = plan(model, LinearReward(feats, alpha), gamma=0.99, tol=1e-10)
    greedy = np.argmax(planned.q, axis=0)
    qb = grid_basis_q(model, feats, greedy, gamma=0.99)
    assert qb.shape == (3, model.n_nodes, 9)
    assert np.allclose(qb @ alpha, planned.q, atol=1e-6)
    states = np.array([[-0.5, 0.0], [-1.0, 0.03]])
    x = interpolate_basis_q(model.grid, qb, states)
    assert np.allclose(x @ alpha, planned.policy.q_values(states), atol=1e-6)
    with pytest.raises(ValueError, match="policy"):
        grid_basis_q(model, feats, greedy[:5], gamma=0.99)


def test_grid_basis_q_iterative_solver_agrees_with_the_lu(monkeypatch: pytest.MonkeyPatch) -> None:
    import irlkit.irl.likelihood.grid_basis as lik

    env = make("mountaincar")
    model = GridModel.build(env, (25, 25))
    feats = StepGrid.from_bounds((-1.2,), (0.6,), 5, dims=(0,))
    pol = np.random.default_rng(0).integers(0, 3, model.n_nodes)
    lu = grid_basis_q(model, feats, pol, gamma=0.99)
    import irlkit.planning.evaluation as evaluation

    monkeypatch.setattr(evaluation, "LU_MAX_DIMS", 0)  # as on a large 4-D grid
    monkeypatch.setattr(evaluation, "LU_MAX_NODES", 0)
    it = grid_basis_q(model, feats, pol, gamma=0.99)
    assert np.allclose(it, lu, atol=1e-6)
    # started from the basis of a policy that differs at a few nodes: the same answer
    other = pol.copy()
    other[::50] = (other[::50] + 1) % 3
    guess = lik.grid_basis_values(model, feats, other, gamma=0.99)
    warm = lik.grid_basis_values(model, feats, pol, gamma=0.99, guess=guess)
    assert np.allclose(lik.grid_basis_q(model, feats, pol, gamma=0.99, values=warm), lu, atol=1e-6)
    with pytest.raises(ValueError, match="guess"):
        lik.grid_basis_values(model, feats, pol, gamma=0.99, guess=guess[:3])


def test_the_value_basis_is_solved_iteratively_on_a_small_4d_grid() -> None:
    """On a 4-D grid small enough for the LU (solver_for's choice), the value basis, with a
    right-hand side per basis function, is solved by BiCGSTAB, to the LU's answer."""
    import irlkit.irl.likelihood.grid_basis as lik
    from irlkit.experiments.demos import task_features, task_model
    from irlkit.planning.evaluation import PolicyEvaluation, solver_for

    env = make("acrobot")
    model = task_model(env, 5)
    feats = task_features(env, 4)
    assert solver_for(model.grid) == "lu"
    assert lik.basis_solver(model.grid) == "bicgstab"
    assert lik.basis_solver(GridModel.build(make("mountaincar"), (10, 10)).grid) == "lu"
    pol = np.random.default_rng(1).integers(0, model.n_actions, model.n_nodes)
    lu = PolicyEvaluation(model, pol, 0.99, solver="lu").solve(model.node_features(feats))
    got = lik.grid_basis_values(model, feats, pol, gamma=0.99)
    assert np.allclose(got, lu, rtol=0, atol=1e-6 * np.max(np.abs(lu)))
