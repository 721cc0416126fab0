"""Tests of REINFORCE with a baseline: returns, features, learning on tiny problems, seeding."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from irlkit.envs.base import StepResult
from irlkit.reinforce import (
    RBFFeatures,
    Reinforce,
    SoftmaxPolicy,
    discounted_returns,
    softmax_probs,
)


class Bandit:
    """A 2-armed bandit: one step, arm 1 pays 1, arm 0 pays 0; the state is a constant."""

    name = "bandit"
    gym_id = None
    state_dim = 1
    n_actions = 2
    state_low = np.array([0.0])
    state_high = np.array([1.0])
    max_episode_steps = 5
    deterministic = True

    def step(self, states, actions, rng=None):
        return StepResult(
            states.copy(), np.ones(states.shape[0], dtype=bool), (actions == 1).astype(float)
        )

    def reset(self, rng, n):
        return np.full((n, 1), 0.5)

    def obs_to_state(self, obs):
        return obs

    def state_to_obs(self, states):
        return states


class Chain:
    """A chain 0..4 on [0, 1] (x = i / 4): action 1 moves right, 0 left; reaching 4 ends it.

    Reward -1 per step; the best policy always moves right (4 steps from the start at 0).
    """

    name = "chain"
    gym_id = None
    state_dim = 1
    n_actions = 2
    state_low = np.array([0.0])
    state_high = np.array([1.0])
    max_episode_steps = 20
    deterministic = True

    def step(self, states, actions, rng=None):
        x = np.clip(states[:, 0] + np.where(actions == 1, 0.25, -0.25), 0.0, 1.0)
        return StepResult(x[:, None], x >= 1.0 - 1e-9, np.full(x.shape, -1.0))

    def reset(self, rng, n):
        return np.zeros((n, 1))

    def obs_to_state(self, obs):
        return obs

    def state_to_obs(self, states):
        return states


def test_discounted_returns_by_hand():
    rewards = np.array([[1.0, 2.0], [1.0, 5.0], [1.0, 7.0]])
    alive = np.array([[True, True], [True, False], [True, False]])
    G = discounted_returns(rewards, alive, 0.5)
    np.testing.assert_allclose(G[:, 0], [1.75, 1.5, 1.0])
    np.testing.assert_allclose(G[:, 1], [2.0, 0.0, 0.0])


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000))
def test_softmax_probs_are_distributions(seed):
    rng = np.random.default_rng(seed)
    p = softmax_probs(rng.normal(size=(7, 4)), 50 * rng.normal(size=(4, 3)))
    assert np.all(p >= 0)
    np.testing.assert_allclose(p.sum(axis=1), 1.0)


def test_rbf_features_peak_at_centres_and_wrap():
    f = RBFFeatures(np.array([0.0]), np.array([1.0]), 5)
    phi = f(np.array([[0.0], [0.25], [1.0]]))
    assert phi.shape == (3, 6)
    np.testing.assert_allclose(phi[:, -1], 1.0)
    assert phi[1].argmax() == 1 and phi[1, 1] == 1.0
    per = RBFFeatures(np.array([-np.pi]), np.array([np.pi]), 4, periodic=np.array([True]))
    np.testing.assert_allclose(per(np.array([[-np.pi + 0.1]])), per(np.array([[np.pi + 0.1]])))
    with pytest.raises(ValueError, match="shape"):
        f(np.zeros((2, 2)))


def test_bandit_learns_the_better_arm():
    env = Bandit()
    feats = RBFFeatures(env.state_low, env.state_high, 2)
    agent = Reinforce(feats, learning_rate=0.1, batch_size=32, n_iterations=60, seed=0).fit(env)
    p_before = 0.5
    p_after = agent.policy().probs(np.array([[0.5]]))[0, 1]
    assert p_after > 0.9 > p_before
    assert agent.history_[-10:].mean() > agent.history_[:5].mean()


def test_chain_return_improves_and_greedy_policy_is_optimal():
    env = Chain()
    feats = RBFFeatures(env.state_low, env.state_high, 5)
    agent = Reinforce(feats, learning_rate=0.1, batch_size=32, n_iterations=80, seed=1).fit(env)
    assert agent.history_[-10:].mean() > agent.history_[:5].mean() + 2.0
    greedy = agent.policy(greedy=True)
    assert greedy.deterministic
    np.testing.assert_array_equal(greedy(np.array([[0.0], [0.25], [0.5], [0.75]])), 1)


def test_same_seed_same_training_and_sampling():
    env = Chain()
    feats = RBFFeatures(env.state_low, env.state_high, 5)
    a = Reinforce(feats, n_iterations=5, batch_size=8, seed=3).fit(env)
    b = Reinforce(feats, n_iterations=5, batch_size=8, seed=3).fit(env)
    c = Reinforce(feats, n_iterations=5, batch_size=8, seed=4).fit(env)
    np.testing.assert_array_equal(a.theta_, b.theta_)
    assert not np.array_equal(a.theta_, c.theta_)
    s = np.zeros((50, 1))
    np.testing.assert_array_equal(a.policy(rng=7)(s), b.policy(rng=7)(s))


def test_unfitted_and_bad_settings_raise():
    env = Chain()
    feats = RBFFeatures(env.state_low, env.state_high, 3)
    with pytest.raises(ValueError, match="not fitted"):
        Reinforce(feats).policy()
    with pytest.raises(ValueError, match="gamma"):
        Reinforce(feats, gamma=2.0).fit(env)
    pol = SoftmaxPolicy(feats, np.zeros((4, 2)), greedy=True)
    np.testing.assert_array_equal(pol(np.zeros((3, 1))), 0)  # ties to the lowest action


def test_sampling_policy_requires_a_seed_or_generator():
    env = Chain()
    feats = RBFFeatures(env.state_low, env.state_high, 3)
    agent = Reinforce(feats, n_iterations=2, batch_size=4, seed=0).fit(env)
    s = np.zeros((5, 1))
    with pytest.raises(ValueError, match="rng"):
        agent.policy()(s)
    with pytest.raises(ValueError, match="rng"):
        SoftmaxPolicy(feats, np.zeros_like(agent.theta_))(s)
    with pytest.raises(ValueError, match="rng"):
        SoftmaxPolicy(feats, np.zeros_like(agent.theta_), rng=1.5)  # type: ignore[arg-type]
    assert agent.policy().probs(s).shape == (5, 2)  # probabilities need no generator
    gen_a, gen_b = np.random.default_rng(11), np.random.default_rng(11)
    np.testing.assert_array_equal(agent.policy(rng=gen_a)(s), agent.policy(rng=gen_b)(s))
