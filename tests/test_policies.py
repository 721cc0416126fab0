"""Policies: the energy heuristics' measured success, random and epsilon-greedy policies."""

from __future__ import annotations

import numpy as np
import pytest

from irlkit.envs import Acrobot, MountainCar, run_episodes
from irlkit.policies import (
    AcrobotEnergyPolicy,
    EpsilonGreedy,
    MountainCarEnergyPolicy,
    RandomPolicy,
)


def test_mountaincar_energy_policy_actions_and_tie() -> None:
    states = np.array([[-0.5, 0.0], [-0.5, 0.01], [-0.5, -0.01]])
    assert MountainCarEnergyPolicy()(states).tolist() == [2, 2, 0]


def test_mountaincar_energy_policy_always_reaches_the_flag() -> None:
    env = MountainCar()
    stats = run_episodes(env, MountainCarEnergyPolicy(), env.reset(np.random.default_rng(0), 1000))
    assert stats.success_rate == 1.0
    assert 100 < stats.mean_length < 130  # about 119 steps


def test_acrobot_energy_policy_actions_and_ties() -> None:
    states = np.array([[0, 0, 0.0, 0.0], [0, 0, 0.0, 0.3], [0, 0, -0.2, -0.3], [0, 0, 0.2, 0.3]])
    assert AcrobotEnergyPolicy()(states).tolist() == [0, 2, 0, 2]
    assert AcrobotEnergyPolicy("dtheta1")(states).tolist() == [0, 0, 2, 0]
    with pytest.raises(ValueError, match="rule"):
        AcrobotEnergyPolicy("theta")  # type: ignore[arg-type]


def test_acrobot_energy_policies_success_over_1000_starts() -> None:
    env = Acrobot()
    starts = env.reset(np.random.default_rng(0), 1000)
    by_dtheta2 = run_episodes(env, AcrobotEnergyPolicy("dtheta2"), starts)
    by_dtheta1 = run_episodes(env, AcrobotEnergyPolicy("dtheta1"), starts)
    # Measured: 100% in 89.9 steps and 100% in 85.6 steps for these starts.
    assert by_dtheta2.success_rate >= 0.99 and 80 < by_dtheta2.mean_length < 100
    assert by_dtheta1.success_rate == 1.0 and 78 < by_dtheta1.mean_length < 92
    assert by_dtheta1.mean_length < by_dtheta2.mean_length


def test_random_policy_is_seeded_and_uniform() -> None:
    states = np.zeros((30000, 4))
    a = RandomPolicy(3, 11)(states)
    assert np.array_equal(a, RandomPolicy(3, np.random.default_rng(11))(states))
    assert not np.array_equal(a, RandomPolicy(3, 12)(states))
    counts = np.bincount(a, minlength=3)
    assert counts.sum() == 30000 and np.all(np.abs(counts - 10000) < 400)
    with pytest.raises(ValueError, match="n_actions"):
        RandomPolicy(0, 1)
    with pytest.raises(ValueError, match="rng"):
        RandomPolicy(3, None)  # type: ignore[arg-type]


def test_epsilon_greedy() -> None:
    base = MountainCarEnergyPolicy()
    states = np.column_stack([np.zeros(40000), np.full(40000, 0.01)])  # base action: 2
    assert np.array_equal(EpsilonGreedy(base, 0.0, 3, 0)(states), base(states))
    a = EpsilonGreedy(base, 0.3, 3, 5)(states)
    assert np.array_equal(a, EpsilonGreedy(base, 0.3, 3, 5)(states))
    # A random action differs from the base one with probability 2/3: 20% differ.
    assert abs(np.mean(a != 2) - 0.2) < 0.01
    assert abs(np.mean(EpsilonGreedy(base, 1.0, 3, 6)(states) == 0) - 1 / 3) < 0.01
    with pytest.raises(ValueError, match="epsilon"):
        EpsilonGreedy(base, 1.5, 3, 0)


def test_random_and_epsilon_greedy_declare_themselves_stochastic() -> None:
    base = MountainCarEnergyPolicy()
    assert RandomPolicy(3, 0).deterministic is False
    assert EpsilonGreedy(base, 0.1, 3, 0).deterministic is False
    assert EpsilonGreedy(base, 0.0, 3, 0).deterministic is True  # no attribute: deterministic
    assert EpsilonGreedy(RandomPolicy(3, 1), 0.0, 3, 0).deterministic is False
