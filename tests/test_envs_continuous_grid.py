"""NR00's continuous grid world: dynamics, reward convention, determinism, the Gymnasium env."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import given, settings
from hypothesis import strategies as st

import irlkit.envs
from irlkit.envs import ContinuousGrid, make, run_episodes
from irlkit.envs.continuous_grid import GYM_ID, continuous_grid_reward, register_gym_env


def test_moves_without_noise_are_the_compass_steps() -> None:
    """With the noise's draw known, the step is move + noise, clipped."""
    env = ContinuousGrid()
    states = np.array([[0.5, 0.5]] * 4 + [[0.05, 0.95]])
    actions = np.array([0, 1, 2, 3, 3])
    noise = np.random.default_rng(0).uniform(-0.1, 0.1, size=(5, 2))
    nxt = env.step(states, actions, np.random.default_rng(0)).next_states
    expected = np.array([[0.5, 0.7], [0.7, 0.5], [0.5, 0.3], [0.3, 0.5], [-0.15, 0.95]]) + noise
    assert np.allclose(nxt, np.clip(expected, 0.0, 1.0), atol=1e-15)
    assert nxt[4, 0] == 0.0  # clipped at the west wall


def test_reward_is_paid_for_the_state_left() -> None:
    env = ContinuousGrid()
    states = np.array([[0.9, 0.9], [0.8, 0.8], [0.79, 0.95], [0.7, 0.7], [1.0, 0.85]])
    result = env.step(states, np.array([2, 2, 0, 1, 0]), np.random.default_rng(1))
    assert result.reward.tolist() == [1.0, 1.0, 0.0, 0.0, 1.0]
    assert not result.terminated.any()
    assert continuous_grid_reward(states).tolist() == [1.0, 1.0, 0.0, 0.0, 1.0]


def test_noise_is_uniform_on_the_interval() -> None:
    env = ContinuousGrid()
    states = np.full((20000, 2), 0.5)
    nxt = env.step(states, np.ones(20000, dtype=int), np.random.default_rng(2)).next_states
    dx, dy = nxt[:, 0] - 0.7, nxt[:, 1] - 0.5
    assert np.all(np.abs(dx) <= 0.1) and np.all(np.abs(dy) <= 0.1)
    assert abs(dx.mean()) < 0.003 and abs(dy.std() - 0.2 / np.sqrt(12)) < 0.002
    assert abs(np.corrcoef(dx, dy)[0, 1]) < 0.03


def test_same_seed_same_trajectory() -> None:
    env = ContinuousGrid()

    def run(seed: int) -> np.ndarray:
        rng = np.random.default_rng(seed)
        s = env.reset(rng, 50)
        path = [s]
        for t in range(30):
            s = env.step(s, np.full(50, t % 4), rng).next_states
            path.append(s)
        return np.stack(path)

    assert np.array_equal(run(0), run(0))
    assert not np.array_equal(run(0), run(1))


def test_step_needs_rng() -> None:
    with pytest.raises(ValueError, match="needs rng"):
        ContinuousGrid().step(np.zeros((1, 2)), np.array([0]))
    with pytest.raises(ValueError, match="needs rng"):
        run_episodes(
            ContinuousGrid(), lambda s: np.zeros(len(s), dtype=int), np.zeros((1, 2)), max_steps=3
        )
    with pytest.raises(ValueError, match="max_steps"):
        run_episodes(
            ContinuousGrid(), lambda s: np.zeros(len(s), dtype=int), np.zeros((1, 2)), rng=0
        )


@settings(max_examples=50, deadline=None)
@given(
    st.lists(
        st.tuples(st.floats(0, 1), st.floats(0, 1), st.integers(0, 3)), min_size=1, max_size=40
    ),
    st.integers(0, 2**32 - 1),
)
def test_step_stays_in_the_square_and_moves_at_most_0_3(
    rows: list[tuple[float, float, int]], seed: int
) -> None:
    states = np.array([[x, y] for x, y, _ in rows])
    nxt = (
        ContinuousGrid()
        .step(states, np.array([a for *_, a in rows]), np.random.default_rng(seed))
        .next_states
    )
    assert np.all((nxt >= 0) & (nxt <= 1))
    assert np.all(np.abs(nxt - states) <= 0.3 + 1e-12)


def test_gymnasium_env_is_registered_and_passes_check_env() -> None:
    register_gym_env()  # a second registration is a no-op
    assert isinstance(irlkit.envs.make("irlkit/ContinuousGrid-v0"), ContinuousGrid)
    env = gym.make(GYM_ID)
    check_env(env.unwrapped)
    obs, _ = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    assert np.array_equal(obs, ContinuousGrid().reset(np.random.default_rng(3), 1)[0])


def test_gymnasium_env_steps_like_the_batched_env() -> None:
    env = gym.make(GYM_ID)
    obs, _ = env.reset(seed=5)
    rng = np.random.default_rng(5)
    state = ContinuousGrid().reset(rng, 1)
    assert np.array_equal(obs, state[0])
    for t in range(40):
        a = (t * 7) % 4
        obs, reward, terminated, truncated, _ = env.step(a)
        result = ContinuousGrid().step(state, np.array([a]), rng)
        assert reward == result.reward[0] and not terminated and not truncated
        state = result.next_states
        assert np.array_equal(obs, state[0])


def test_gymnasium_env_seeding_is_reproducible() -> None:
    def rollout(seed: int) -> list[float]:
        env = gym.make(GYM_ID, max_episode_steps=10)
        obs, _ = env.reset(seed=seed)
        out = list(obs)
        truncated = False
        while not truncated:
            obs, _, _, truncated, _ = env.step(1)
            out.extend(obs)
        return out

    assert rollout(4) == rollout(4)
    assert rollout(4) != rollout(5)


def test_make_names() -> None:
    assert isinstance(make("continuous-grid"), ContinuousGrid)
    assert make("continuous-grid").deterministic is False


def test_run_episodes_is_reproducible_with_a_seed() -> None:
    env = ContinuousGrid()
    starts = env.reset(np.random.default_rng(0), 200)
    policy = lambda s: np.where(s[:, 0] < 0.9, 1, 0)  # noqa: E731 - east, then north
    a = run_episodes(env, policy, starts, max_steps=30, rng=7, gamma=0.9)
    b = run_episodes(env, policy, starts, max_steps=30, rng=np.random.default_rng(7), gamma=0.9)
    assert np.array_equal(a.returns, b.returns) and np.array_equal(a.final_states, b.final_states)
    assert a.lengths.tolist() == [30] * 200 and not a.success.any()
    assert 0 < a.mean_return < sum(0.9**t for t in range(30))


@pytest.mark.parametrize("name", ["mountaincar", "acrobot", "continuous-grid"])
def test_empty_batches(name: str) -> None:
    env = make(name)
    result = env.step(
        np.zeros((0, env.state_dim)), np.zeros(0, dtype=int), np.random.default_rng(0)
    )
    assert result.next_states.shape == (0, env.state_dim) and result.terminated.shape == (0,)
    assert env.reset(np.random.default_rng(0), 0).shape == (0, env.state_dim)
