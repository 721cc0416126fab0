"""MountainCar: bit-for-bit agreement with Gymnasium's MountainCar-v0, resets, checks."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import irlkit.envs.mountaincar
from irlkit.envs import MountainCar, make
from irlkit.envs.mountaincar import MAX_SPEED, MIN_POSITION


def _gym_steps(states: np.ndarray, actions: np.ndarray):
    env = gym.make("MountainCar-v0").unwrapped
    env.reset(seed=0)
    nxt = np.empty_like(states)
    term = np.empty(len(states), dtype=bool)
    rew = np.empty(len(states))
    for i in range(len(states)):
        env.state = np.array(states[i])
        _, r, t, _, _ = env.step(int(actions[i]))
        nxt[i] = np.asarray(env.state, dtype=np.float64)
        term[i], rew[i] = t, r
    env.close()
    return nxt, term, rew


def _hard_states(rng: np.random.Generator) -> np.ndarray:
    """12,000 states: the whole box, the left wall, the speed limit and the goal edge."""
    box = np.column_stack([rng.uniform(-1.2, 0.6, 4000), rng.uniform(-0.07, 0.07, 4000)])
    wall = np.column_stack([rng.uniform(-1.2, -1.1, 3000), rng.uniform(-0.07, 0.0, 3000)])
    wall[:500, 0] = MIN_POSITION
    fast = np.column_stack([rng.uniform(-1.2, 0.6, 2000), rng.choice([-1, 1], 2000) * 0.07])
    fast[:, 1] -= np.sign(fast[:, 1]) * rng.uniform(0, 0.002, 2000)
    goal = np.column_stack([rng.uniform(0.45, 0.6, 3000), rng.uniform(-0.01, 0.01, 3000)])
    goal[:300, 0] = 0.5
    return np.concatenate([box, wall, fast, goal])


@pytest.mark.parametrize("backend", ["numba", "numpy", "numba-threads"])
def test_step_matches_gymnasium_bit_for_bit(backend: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """``numba-threads``: the compiled step in three threads of a third of the batch each."""
    threads = None
    if backend == "numba-threads":
        monkeypatch.setattr(irlkit.envs.mountaincar, "THREAD_MIN_ROWS", 1000)
        backend, threads = "numba", 3
    rng = np.random.default_rng(0)
    states = _hard_states(rng)
    actions = rng.integers(0, 3, len(states))
    result = MountainCar(backend=backend, threads=threads).step(states, actions)
    nxt, term, rew = _gym_steps(states, actions)
    assert np.max(np.abs(result.next_states - nxt)) <= 1e-12
    assert np.array_equal(result.next_states, nxt)  # in fact identical
    assert np.array_equal(result.terminated, term)
    assert np.array_equal(result.reward, rew)
    # The sample really exercises the special cases.
    assert np.sum((nxt[:, 0] == MIN_POSITION) & (nxt[:, 1] == 0)) > 500
    assert np.sum(np.abs(nxt[:, 1]) == MAX_SPEED) > 200
    assert 500 < term.sum() < len(states) - 500


def test_reward_is_minus_one_also_on_the_terminating_step() -> None:
    result = MountainCar().step(np.array([[0.49, 0.05]]), np.array([2]))
    assert result.terminated[0]
    assert result.reward[0] == -1.0


def test_reset_matches_gymnasium_reset_with_the_same_seed() -> None:
    env = gym.make("MountainCar-v0").unwrapped
    for seed in range(5):
        env.reset(seed=seed)
        ours = MountainCar().reset(np.random.default_rng(seed), 1)
        assert np.array_equal(ours[0], np.asarray(env.state, dtype=np.float64))


def test_reset_distribution_and_determinism() -> None:
    env = MountainCar()
    a = env.reset(np.random.default_rng(3), 2000)
    b = env.reset(np.random.default_rng(3), 2000)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, env.reset(np.random.default_rng(4), 2000))
    assert a.shape == (2000, 2)
    assert np.all((a[:, 0] >= -0.6) & (a[:, 0] <= -0.4)) and np.all(a[:, 1] == 0)


def test_observations_round_trip_and_match_gymnasium() -> None:
    env = MountainCar()
    genv = gym.make("MountainCar-v0").unwrapped
    obs, _ = genv.reset(seed=1)
    state = env.obs_to_state(obs[None, :])
    assert state.dtype == np.float64
    assert np.array_equal(env.state_to_obs(state).astype(np.float32)[0], obs)
    s = np.array([[-0.3, 0.01], [0.2, -0.05]])
    assert np.array_equal(env.obs_to_state(env.state_to_obs(s)), s)


def test_is_terminal_agrees_with_step() -> None:
    rng = np.random.default_rng(5)
    states = _hard_states(rng)
    result = MountainCar().step(states, rng.integers(0, 3, len(states)))
    assert np.array_equal(MountainCar().is_terminal(result.next_states), result.terminated)


@settings(max_examples=50, deadline=None)
@given(
    st.lists(
        st.tuples(st.floats(-1.2, 0.6), st.floats(-0.07, 0.07), st.integers(0, 2)),
        min_size=1,
        max_size=50,
    )
)
def test_step_stays_in_the_state_box(rows: list[tuple[float, float, int]]) -> None:
    env = MountainCar()
    states = np.array([[p, v] for p, v, _ in rows])
    actions = np.array([a for _, _, a in rows])
    nxt = env.step(states, actions).next_states
    assert np.all(nxt >= env.state_low) and np.all(nxt <= env.state_high)


def test_bad_input_raises_named_errors() -> None:
    env = MountainCar()
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros((3, 3)), np.zeros(3, dtype=int))
    with pytest.raises(ValueError, match=r"actions\[1\] = 3"):
        env.step(np.zeros((2, 2)), np.array([0, 3]))
    with pytest.raises(ValueError, match="integers"):
        env.step(np.zeros((2, 2)), np.array([0.0, 1.0]))
    with pytest.raises(ValueError, match="not finite"):
        env.step(np.array([[0.0, np.nan]]), np.array([1]))


def test_make_accepts_names_and_gym_ids() -> None:
    assert isinstance(make("mountaincar"), MountainCar)
    assert isinstance(make("MountainCar-v0"), MountainCar)
    assert make("MountainCar-v0").max_episode_steps == 200
    with pytest.raises(ValueError, match="unknown environment"):
        make("pinball")  # "cartpole" is a registered name now (envs/cartpole.py)
