"""GridMCEIRL over a finite horizon (:mod:`irlkit.irl._soft_horizon`): the time-indexed soft
values and visitation, checked against closed forms, finite differences and the stationary
solution, and the fit on demonstrations cut at the horizon, where the stationary model has no
minimum."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
import scipy.sparse as sp

from irlkit.data import Demonstrations, Trajectory
from irlkit.envs import make
from irlkit.experts import human_trajectories


def _model(N: int, A: int, seed: int, terminal: np.ndarray | None = None) -> Any:
    """A random grid-model stand-in: ``(A N, N)`` row-stochastic sparse transitions."""
    rng = np.random.default_rng(seed)
    rows = np.repeat(np.arange(A * N), 3)
    cols = rng.integers(0, N, rows.size)
    w = rng.uniform(0.1, 1.0, rows.size)
    T = sp.csr_matrix((w, (rows, cols)), shape=(A * N, N))
    T = sp.csr_matrix(sp.diags(1.0 / np.asarray(T.sum(axis=1)).ravel()) @ T)
    return SimpleNamespace(
        grid=SimpleNamespace(n_nodes=N), n_actions=A, transitions=T, terminal_nodes=terminal
    )


def test_zero_reward_values_are_the_horizons_entropy_and_the_mass_its_discounted_length() -> None:
    from irlkit.irl._soft_horizon import SoftHorizon

    N, A, g, H = 7, 3, 0.9, 25
    mu0 = np.full(N, 1.0 / N)
    soft = SoftHorizon(_model(N, A, 0), np.eye(N), mu0, g, H)
    V, D = soft.solve(np.zeros(N))
    # every policy is uniform: each step is worth log A, for H steps
    assert np.allclose(V, np.log(A) * (1 - g**H) / (1 - g), rtol=1e-12)
    assert np.isclose(D.sum(), (1 - g**H) / (1 - g), rtol=1e-12)  # no terminal: no mass lost


def test_the_visitation_is_the_gradient_of_the_start_value() -> None:
    from irlkit.irl._soft_horizon import SoftHorizon

    N, A, g, H = 6, 2, 0.95, 12
    rng = np.random.default_rng(3)
    Phi = rng.normal(size=(N, 4))
    mu0 = rng.dirichlet(np.ones(N))
    terminal = np.zeros(N, dtype=bool)
    terminal[5] = True
    Phi[terminal] = 0.0
    mu0[terminal] = 0.0
    mu0 /= mu0.sum()
    soft = SoftHorizon(_model(N, A, 1, terminal), Phi, mu0, g, H)
    alpha = rng.normal(size=4)
    V, D = soft.solve(alpha)
    assert V[5] == 0.0 and D[5] == 0.0
    grad = Phi.T @ D
    eps = 1e-6
    for k in range(4):
        e = np.zeros(4)
        e[k] = eps
        fd = (mu0 @ soft.solve(alpha + e)[0] - mu0 @ soft.solve(alpha - e)[0]) / (2 * eps)
        assert np.isclose(grad[k], fd, rtol=1e-6, atol=1e-8)


def test_a_long_horizon_gives_the_stationary_soft_values_and_visitation() -> None:
    from scipy.special import logsumexp

    from irlkit.irl._soft_horizon import SoftHorizon

    N, A, g = 8, 3, 0.8
    model = _model(N, A, 2)
    rng = np.random.default_rng(4)
    r = rng.normal(size=N)
    mu0 = rng.dirichlet(np.ones(N))
    V, D = SoftHorizon(model, np.eye(N), mu0, g, 400).solve(r)  # g^400 ~ 1e-39
    # the stationary soft values by soft value iteration, the visitation by a dense solve
    T = model.transitions.toarray()
    Vs = np.zeros(N)
    for _ in range(2000):
        Vs = logsumexp(r[None, :] + g * (T @ Vs).reshape(A, N), axis=0)
    Q = r[None, :] + g * (T @ Vs).reshape(A, N)
    pi = np.exp(Q - Vs[None, :])
    P = np.einsum("ai,aij->ij", pi, T.reshape(A, N, N))
    Ds = np.linalg.solve(np.eye(N) - g * P.T, mu0)
    assert np.allclose(V, Vs, rtol=1e-10, atol=1e-10)
    assert np.allclose(D, Ds, rtol=1e-10, atol=1e-10)


def _cut(demos: Demonstrations, H: int) -> Demonstrations:
    """Each episode's first ``H`` steps, cut by a time limit (none reaches the goal by then)."""
    trajs = []
    for t in demos.trajectories:
        assert len(t.actions) > H
        trajs.append(
            Trajectory(
                observations=t.observations[: H + 1],
                actions=t.actions[:H],
                rewards=t.rewards[:H],
                terminated=False,
                truncated=True,
                action_space=t.action_space,
            )
        )
    return Demonstrations(trajs, env_id=demos.env_id, metadata=demos.metadata)


def _acrobot(H: int) -> tuple[Any, Any, Demonstrations]:
    """The swing-up task's model (Acrobot without termination) on a 4^4 grid, and a person's
    Acrobot episodes cut at ``H`` steps (none reaches the goal by then, so the dynamics agree)."""
    from dataclasses import replace

    from irlkit.planning import GridModel
    from irlkit.tasks import get_task

    task = get_task("acrobot-swingup")
    model = GridModel.from_spec(task.env, replace(task.planner, grid_shape=(4, 4, 4, 4)))
    trajs, meta = human_trajectories(make("acrobot"), 4, seed=0)
    demos = _cut(Demonstrations(trajs, env_id=task.env.gym_id, metadata=meta), H)
    return model, task.features, demos


def test_mce_on_episodes_cut_at_the_horizon_converges_with_it_and_not_without() -> None:
    from irlkit.irl.demo_methods import GridMCEIRL

    H = 40
    model, features, demos = _acrobot(H)
    fit = GridMCEIRL(horizon=H).fit(model, demos, features)
    assert fit.converged_, fit.message_
    # the basis (phi_k = 0 in cell k, -1 outside) sums to -(K - 1): alpha = c * ones is the
    # reward's level. Its gradient is -(K - 1) (mass_model - mass_demo) + l2 * sum(alpha).
    K = fit.alpha_.size
    demo_mass = (1 - fit.gamma**H) / (1 - fit.gamma)  # 33.1
    assert abs(fit.l2 * fit.alpha_.sum()) < 1e-6 * (K - 1)  # the masses agree: level pinned
    # without termination the stationary model's mass is 1 / (1 - gamma) = 100 whatever the
    # reward: no reward matches the episodes, and the level runs off until the prior stops it
    stationary = GridMCEIRL(max_iter=30).fit(model, demos, features)
    assert not stationary.converged_
    runaway = (K - 1) * (1 / (1 - fit.gamma) - demo_mass) / fit.l2  # 9.6e6
    assert np.isclose(stationary.alpha_.sum(), runaway, rtol=0.02)


def test_mce_refuses_episodes_the_horizon_does_not_describe() -> None:
    from irlkit.irl.demo_methods import GridMCEIRL

    model, features, demos = _acrobot(40)
    with pytest.raises(ValueError, match="episode 0 has 40 steps, more than the horizon 30"):
        GridMCEIRL(horizon=30).fit(model, demos, features)
    with pytest.raises(ValueError, match="episode 0 ends after 40 steps, before the horizon 50"):
        GridMCEIRL(horizon=50).fit(model, demos, features)
    with pytest.raises(ValueError, match="horizon must be >= 1"):
        GridMCEIRL(horizon=0).fit(model, demos, features)
