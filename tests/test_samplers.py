"""Tests of the S0 samplers."""

from __future__ import annotations

import numpy as np
import pytest

from irlkit.envs.acrobot import Acrobot
from irlkit.envs.mountaincar import MountainCar
from irlkit.irl.samplers import demonstration_states, on_policy_states, uniform_states
from irlkit.policies import AcrobotEnergyPolicy


def test_uniform_states_in_box_and_not_terminal() -> None:
    env = MountainCar()
    s = uniform_states(env, 3000, np.random.default_rng(0))
    assert s.shape == (3000, 2)
    assert np.all(s >= env.state_low) and np.all(s <= env.state_high)
    assert not env.is_terminal(s).any()
    again = uniform_states(env, 3000, np.random.default_rng(0))
    np.testing.assert_array_equal(s, again)


def test_on_policy_states_are_visited_distinct_states() -> None:
    env = Acrobot()
    s = on_policy_states(env, AcrobotEnergyPolicy(), 500, np.random.default_rng(1), epsilon=0.2)
    assert s.shape == (500, 4)
    assert np.unique(s, axis=0).shape[0] == 500
    assert not env.is_terminal(s).any()
    # visited states have velocities, unlike the near-rest starts
    assert np.abs(s[:, 2]).max() > 1.0


def test_demonstration_states_and_errors() -> None:
    env = MountainCar()
    obs = [np.array([[-0.5, 0.0], [-0.49, 0.01], [0.55, 0.02]])]
    s = demonstration_states(env, obs)
    assert s.shape == (2, 2)  # the terminal last state is dropped
    with pytest.raises(ValueError, match="distinct states"):
        demonstration_states(env, obs, 5, np.random.default_rng(0))
    with pytest.raises(ValueError, match="n must be"):
        uniform_states(env, 0, np.random.default_rng(0))
