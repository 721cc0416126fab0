"""Acrobot: bit-for-bit agreement with Gymnasium's Acrobot-v1, wrapping, resets, observations."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import irlkit.envs.acrobot
from irlkit.envs import Acrobot, make, run_episodes
from irlkit.envs._acrobot_kernel import _POW_DIRECT_SIZE
from irlkit.envs.acrobot import MAX_VEL_1, MAX_VEL_2, gym_square


def _gym_steps(states: np.ndarray, actions: np.ndarray):
    env = gym.make("Acrobot-v1").unwrapped
    env.reset(seed=0)
    nxt = np.empty_like(states)
    term = np.empty(len(states), dtype=bool)
    rew = np.empty(len(states))
    for i in range(len(states)):
        env.state = np.array(states[i])
        _, r, t, _, _ = env.step(int(actions[i]))
        nxt[i] = env.state
        term[i], rew[i] = t, r
    env.close()
    return nxt, term, rew


def _box(rng: np.random.Generator, n: int, speed: float = 1.0) -> np.ndarray:
    return np.column_stack(
        [
            rng.uniform(-np.pi, np.pi, (n, 2)),
            speed * rng.uniform(-MAX_VEL_1, MAX_VEL_1, n),
            speed * rng.uniform(-MAX_VEL_2, MAX_VEL_2, n),
        ]
    )


def _near_goal(rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` states from the last three steps before an energy-pumping episode's termination."""
    env = Acrobot()
    starts = env.reset(rng, n // 3 + 20)
    stats = run_episodes(env, lambda s: np.where(s[:, 3] > 0, 2, 0), starts, record=True)
    assert stats.states is not None
    cols = np.flatnonzero(stats.success & (stats.lengths >= 3))
    before = [stats.states[stats.lengths[cols] - k, cols] for k in (1, 2, 3)]
    return np.concatenate(before)[:n]


@pytest.mark.parametrize("backend", ["numba", "numpy", "numba-threads"])
def test_step_matches_gymnasium_bit_for_bit(backend: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """``numba-threads``: the compiled step in three threads of a third of the batch each."""
    threads = None
    if backend == "numba-threads":
        monkeypatch.setattr(irlkit.envs.acrobot, "THREAD_MIN_ROWS", 1000)
        backend, threads = "numba", 3
    rng = np.random.default_rng(0)
    states = np.concatenate(
        [_box(rng, 6000), _box(rng, 2000, speed=1.5), _near_goal(rng, 2000), _box(rng, 500, 0.01)]
    )
    actions = rng.integers(0, 3, len(states))
    result = Acrobot(backend=backend, threads=threads).step(states, actions)
    nxt, term, rew = _gym_steps(states, actions)
    assert np.max(np.abs(result.next_states - nxt)) <= 1e-12
    assert np.array_equal(result.next_states, nxt)  # in fact identical
    assert np.array_equal(result.terminated, term)
    assert np.array_equal(result.reward, rew)
    assert 300 < term[-2500:-500].sum() < 1700  # the near-goal states fall on both sides
    assert np.all(np.abs(nxt[:, :2]) <= np.pi)
    assert np.sum(np.abs(nxt[:, 3]) == MAX_VEL_2) > 10  # the velocity bound is exercised


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_wrap_loops_like_gymnasium_at_high_speed(backend: str) -> None:
    """States whose angle moves by more than 3 pi in one step need two or more 2 pi corrections."""
    from gymnasium.envs.classic_control.acrobot import AcrobotEnv, rk4

    rng = np.random.default_rng(1)
    states = _box(rng, 3000, speed=2.0)
    actions = rng.integers(0, 3, len(states))
    genv = AcrobotEnv()
    raw = np.array(
        [
            rk4(genv._dsdt, np.append(s, genv.AVAIL_TORQUE[a]), [0, genv.dt])
            for s, a in zip(states, actions, strict=True)
        ]
    )
    assert np.sum(np.abs(raw[:, :2]) > 3 * np.pi) > 100
    nxt, _, _ = _gym_steps(states, actions)
    assert np.array_equal(Acrobot(backend=backend).step(states, actions).next_states, nxt)


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_far_out_starts_step_like_gymnasium_row_by_row(backend: str) -> None:
    """|dtheta2| = 100, far outside the box: Gymnasium wraps the angles it reaches (about 1,000
    pi) by its loop, and so does the batch, row for row; only a row whose step goes past
    WRAP_LIMIT is refused, by an error that names it, its state and the angle."""
    rng = np.random.default_rng(7)
    states = _box(rng, 300)
    states[:, 3] = 100.0 * rng.choice([-1.0, 1.0], len(states))
    actions = rng.integers(0, 3, len(states))
    env = Acrobot(backend=backend)
    nxt, term, _ = _gym_steps(states, actions)
    result = env.step(states, actions)
    assert np.array_equal(result.next_states, nxt)
    assert np.array_equal(result.terminated, term)
    bad = states.copy()
    bad[17] = [0.0, 0.0, 1e6, 1e6]  # one step throws its angles far past 1e6 rad
    with pytest.raises(ValueError, match=r"row 17, the state \[0.0, 0.0, 1000000.0, 1000000.0\]"):
        env.step(bad, actions)


def test_reward_is_zero_on_the_terminating_step() -> None:
    states = np.array([[np.pi, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]])
    result = Acrobot().step(states, np.array([1, 1]))
    assert result.terminated.tolist() == [True, False]
    assert result.reward.tolist() == [0.0, -1.0]


def test_gym_square_is_numpy_scalar_power() -> None:
    rng = np.random.default_rng(2)
    x = np.concatenate([rng.uniform(-30, 30, 20000), rng.uniform(-1, 1, 5000) ** 5, [0.0, 2.0]])
    expected = np.array([np.float64(v) ** 2 for v in x])
    assert np.array_equal(gym_square(x), expected)
    assert np.sum(x * x != expected) > 5  # x * x alone would not do
    assert np.array_equal(gym_square(x.reshape(-1, 27).copy()), expected.reshape(-1, 27))
    assert np.array_equal(gym_square(x[::2]), expected[::2])
    tiny = np.array([0.0, -0.0, 1e-200, -3e-160, 2.0**-511, 1e-155, 1.0])  # subnormal squares
    assert np.array_equal(gym_square(tiny), np.array([np.float64(v) ** 2 for v in tiny]))
    # the same squares inside an array large enough to take the integer test, not pow outright
    padded = np.concatenate([tiny, rng.uniform(-30, 30, 1000)])
    assert padded.size > _POW_DIRECT_SIZE
    assert np.array_equal(gym_square(padded), np.array([np.float64(v) ** 2 for v in padded]))
    small = x[:100]  # squared by pow outright
    assert np.array_equal(gym_square(small), expected[:100])
    huge = rng.uniform(-1, 1, 2000) * 1e100  # past the integer shortcut's range
    assert np.array_equal(gym_square(huge), np.array([np.float64(v) ** 2 for v in huge]))


def test_reset_matches_gymnasium_reset_with_the_same_seed() -> None:
    env = gym.make("Acrobot-v1").unwrapped
    for seed in range(5):
        env.reset(seed=seed)
        ours = Acrobot().reset(np.random.default_rng(seed), 1)
        assert np.array_equal(ours[0], np.asarray(env.state, dtype=np.float64))


def test_reset_distribution_and_determinism() -> None:
    env = Acrobot()
    a = env.reset(np.random.default_rng(7), 3000)
    assert np.array_equal(a, env.reset(np.random.default_rng(7), 3000))
    assert not np.array_equal(a, env.reset(np.random.default_rng(8), 3000))
    assert a.shape == (3000, 4) and np.all(np.abs(a) <= 0.1)
    assert np.array_equal(a, a.astype(np.float32))  # float32 values, like Gymnasium's


def test_observations_match_gymnasium_and_round_trip() -> None:
    env = Acrobot()
    genv = gym.make("Acrobot-v1").unwrapped
    genv.reset(seed=0)
    rng = np.random.default_rng(3)
    states = _box(rng, 200)
    for s in states[:50]:
        genv.state = s.copy()
        assert np.array_equal(env.state_to_obs(s[None, :]).astype(np.float32)[0], genv._get_ob())
    back = env.obs_to_state(env.state_to_obs(states))
    assert np.max(np.abs(back - states)) < 1e-14
    obs, _ = genv.reset(seed=4)
    assert np.allclose(env.obs_to_state(obs[None, :]), np.asarray(genv.state)[None], atol=1e-6)


def test_is_terminal_agrees_with_step() -> None:
    rng = np.random.default_rng(6)
    states = np.concatenate([_near_goal(rng, 1500), _box(rng, 1000)])
    result = Acrobot().step(states, rng.integers(0, 3, len(states)))
    assert np.array_equal(Acrobot().is_terminal(result.next_states), result.terminated)
    expected = [bool(-math.cos(s[0]) - math.cos(s[1] + s[0]) > 1.0) for s in states]
    assert Acrobot().is_terminal(states).tolist() == expected


@settings(max_examples=40, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.floats(-np.pi, np.pi),
            st.floats(-np.pi, np.pi),
            st.floats(-MAX_VEL_1, MAX_VEL_1),
            st.floats(-MAX_VEL_2, MAX_VEL_2),
            st.integers(0, 2),
        ),
        min_size=1,
        max_size=30,
    )
)
def test_step_stays_in_the_state_box(rows: list[tuple[float, float, float, float, int]]) -> None:
    env = Acrobot()
    states = np.array([r[:4] for r in rows])
    nxt = env.step(states, np.array([r[4] for r in rows])).next_states
    assert np.all(nxt >= env.state_low) and np.all(nxt <= env.state_high)


def test_batch_results_do_not_depend_on_batch_size() -> None:
    rng = np.random.default_rng(9)
    states = _box(rng, 10000)
    actions = rng.integers(0, 3, len(states))
    whole = Acrobot().step(states, actions).next_states
    parts = np.concatenate(
        [Acrobot().step(states[i : i + 7], actions[i : i + 7]).next_states for i in range(0, 70, 7)]
    )
    assert np.array_equal(whole[:70], parts)


def test_make_and_errors() -> None:
    assert isinstance(make("Acrobot-v1"), Acrobot) and isinstance(make("acrobot"), Acrobot)
    with pytest.raises(ValueError, match=r"shape \(B, 4\)"):
        Acrobot().step(np.zeros((2, 6)), np.zeros(2, dtype=int))
    with pytest.raises(ValueError, match="too far out to wrap"):
        Acrobot().step(np.array([[0.0, 0.0, 1e6, 1e6]]), np.array([1]))
    with pytest.raises(ValueError, match=r"shape \(B, 6\)"):
        Acrobot().obs_to_state(np.zeros((2, 4)))
