"""`import irlkit` exports the public API, lazily; every estimator takes (problem, expert,
features) and accepts Demonstrations as the expert."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import irlkit
from irlkit.data import Demonstrations, Trajectory
from irlkit.envs.gridworld import nr00_gridworld
from irlkit.mdp import value_iteration


def test_every_public_name_resolves_and_is_listed() -> None:
    for name in irlkit.__all__:
        assert getattr(irlkit, name) is not None, name
    for name in ("FiniteLPIRL", "SampledLPIRL", "TrajectoryLPIRL", "MaxEntIRL", "FiniteMDP",
                 "StepGrid", "Demonstrations", "load_demonstrations", "planner_expert",
                 "behaviour", "epic_distance", "from_gymnasium"):  # fmt: skip
        assert name in irlkit.__all__
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        _ = irlkit.nope  # type: ignore[attr-defined]


def test_import_irlkit_loads_nothing_heavy() -> None:
    heavy = "('numpy', 'scipy', 'gymnasium')"
    code = f"import sys, irlkit; print(sorted(m for m in {heavy} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def _gridworld_demos(mdp, policy, n: int = 60, length: int = 12) -> Demonstrations:
    rng = np.random.default_rng(0)
    trajs = []
    for k in range(n):
        s = k % mdp.n_states
        obs, acts = [s], []
        for _ in range(length):
            a = int(policy[s])
            s = int(rng.choice(mdp.n_states, p=mdp.P[a, s]))
            obs.append(s)
            acts.append(a)
        trajs.append(Trajectory(np.array(obs, dtype=np.int64)[:, None], np.array(acts)))
    return Demonstrations(tuple(trajs))


def test_finite_estimators_accept_demonstrations() -> None:
    mdp = nr00_gridworld()
    policy = value_iteration(mdp).policy
    demos = _gridworld_demos(mdp, policy)
    lp = irlkit.FiniteLPIRL().fit(mdp, demos)
    tabular = irlkit.FiniteLPIRL().fit(mdp, policy)
    np.testing.assert_allclose(lp.reward_table_, tabular.reward_table_)
    eye = irlkit.FiniteLPIRL().fit(mdp, policy, np.eye(mdp.n_states))  # the same basis as a table
    np.testing.assert_allclose(eye.reward_table_, tabular.reward_table_, atol=1e-9)
    with pytest.raises(ValueError, match="takes state features"):
        irlkit.FiniteLPIRL().fit(mdp, policy, np.ones((mdp.n_states, mdp.n_actions, 2)))
    from irlkit.irl.inputs import finite_counts

    counts = finite_counts(demos, mdp.n_states, mdp.n_actions)
    assert counts.sum() == 60 * 12
    phi = np.eye(mdp.n_states)
    a = irlkit.MaxCausalEntIRL(max_iter=50).fit(mdp, demos, phi)
    b = irlkit.MaxCausalEntIRL(features=phi, max_iter=50).fit(mdp, counts)
    np.testing.assert_allclose(a.alpha_, b.alpha_)
    short = Demonstrations((Trajectory(np.array([[0], [1]]), np.array([0])),))
    partial = irlkit.FiniteLPIRL().fit(mdp, short)  # only state 0 is demonstrated
    np.testing.assert_array_equal(partial.free_states_, np.arange(1, mdp.n_states))
    with pytest.raises(ValueError, match="the demonstrations hold no episode"):
        irlkit.FiniteLPIRL().fit(mdp, Demonstrations(()))


def test_sampled_lp_takes_demonstrations_and_clones_them() -> None:
    env = irlkit.make("mountaincar")
    from irlkit.cloning import expert_trajectories
    from irlkit.policies import MountainCarEnergyPolicy

    demos = Demonstrations(
        tuple(expert_trajectories(env, MountainCarEnergyPolicy(), 5, rng=0)),
        env_id="MountainCar-v0",
    )
    features = irlkit.StepGrid.from_bounds(-1.2, 0.6, 6)
    irl = irlkit.SampledLPIRL(gamma=0.99, horizon=200).fit(env, demos, features, n_states=200)
    assert irl.successor_values_.shape == (200, 3, 6)
    assert irl.result_.max_violation <= 1e-7
    with pytest.raises(ValueError, match="pass states"):
        irlkit.SampledLPIRL().fit(env, MountainCarEnergyPolicy(), features)
