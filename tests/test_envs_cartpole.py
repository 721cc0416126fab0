"""CartPole: bit-for-bit agreement with Gymnasium's CartPole-v1 and seals' seals/CartPole-v0."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from irlkit.envs import CartPole, FixedHorizonCartPole, make
from irlkit.envs.cartpole import THETA_THRESHOLD, X_THRESHOLD


def _hard_states(rng: np.random.Generator, n: int = 3000) -> np.ndarray:
    """States over and beyond the bounds: fast poles, the failure edges, large angles."""
    box = rng.uniform([-2.6, -3.0, -0.3, -3.5], [2.6, 3.0, 0.3, 3.5], size=(n, 4))
    edge = box[: n // 5].copy()
    edge[:, 0] = rng.choice([-1, 1], n // 5) * X_THRESHOLD
    edge[: n // 10, 2] = rng.choice([-1, 1], n // 10) * THETA_THRESHOLD
    wild = rng.uniform([-5, -10, -4, -20], [5, 10, 4, 20], size=(n // 5, 4))
    return np.concatenate([box, edge, wild])


def _gym_steps(env, states: np.ndarray, actions: np.ndarray):  # type: ignore[no-untyped-def]
    inner = env.unwrapped
    nxt = np.empty_like(states)
    term = np.empty(len(states), dtype=bool)
    for i in range(len(states)):
        inner.state = np.array(states[i])
        inner.steps_beyond_terminated = None
        _, _, t, _, _ = env.step(int(actions[i]))
        nxt[i] = np.asarray(inner.state, dtype=np.float64)
        term[i] = t
    return nxt, term


def test_step_matches_gymnasium_bit_for_bit() -> None:
    rng = np.random.default_rng(0)
    states = _hard_states(rng)
    actions = rng.integers(0, 2, len(states))
    env = gym.make("CartPole-v1").unwrapped
    env.reset(seed=0)
    nxt, term = _gym_steps(env, states, actions)
    res = CartPole().step(states, actions)
    assert np.array_equal(res.next_states, nxt)
    assert np.array_equal(res.terminated, term)
    assert np.all(res.reward == 1.0)
    assert 0.2 < term.mean() < 0.8  # both outcomes are exercised


@pytest.mark.parametrize(("masspole", "length"), [(0.1, 0.5), (0.3, 0.5), (0.1, 0.8)])
def test_changed_pole_matches_gymnasium_with_the_same_pole(masspole: float, length: float) -> None:
    rng = np.random.default_rng(1)
    states = _hard_states(rng, 500)
    actions = rng.integers(0, 2, len(states))
    env = gym.make("CartPole-v1").unwrapped
    env.reset(seed=0)
    env.masspole, env.length = masspole, length
    env.total_mass = env.masspole + env.masscart
    env.polemass_length = env.masspole * env.length
    nxt, _ = _gym_steps(env, states, actions)
    res = CartPole(masspole=masspole, length=length).step(states, actions)
    assert np.array_equal(res.next_states, nxt)


def test_episodes_match_gymnasium_from_its_reset() -> None:
    """Whole episodes from Gymnasium's seeded reset under random actions: the same states,
    float32 observations, ends and lengths."""
    env = gym.make("CartPole-v1")
    ours = CartPole()
    for seed in range(20):
        obs, _ = env.reset(seed=seed)
        s = ours.reset(np.random.default_rng(seed), 1)
        assert np.array_equal(s[0], env.unwrapped.state)
        assert np.array_equal(obs, ours.state_to_obs(s)[0].astype(np.float32))
        acts = np.random.default_rng(100 + seed).integers(0, 2, 500)
        for t in range(500):
            obs, r, term, trunc, _ = env.step(int(acts[t]))
            res = ours.step(s, acts[t : t + 1])
            s = res.next_states
            assert np.array_equal(s[0], env.unwrapped.state) and r == res.reward[0] == 1.0
            assert bool(res.terminated[0]) == term
            if term or trunc:
                break
    env.close()


@pytest.mark.filterwarnings("ignore:.*precision lowered.*")  # seals' own observation box
def test_seals_cartpole_step_for_step() -> None:
    """seals/CartPole-v0: theta wrapped, no termination, reward 1 while upright, 500 steps."""
    seals = pytest.importorskip("seals")
    assert seals is not None
    env = gym.make("seals/CartPole-v0")
    ours = FixedHorizonCartPole()
    zeros = 0
    for seed in range(4):
        obs, _ = env.reset(seed=seed)
        s = ours.reset(np.random.default_rng(seed), 1)
        assert np.array_equal(obs, s[0].astype(np.float32))
        acts = np.random.default_rng(seed).integers(0, 2, 600)
        for t in range(600):
            obs, r, term, trunc, _ = env.step(int(acts[t]))
            res = ours.step(s, acts[t : t + 1])
            s = res.next_states
            assert np.array_equal(np.asarray(env.unwrapped.state, dtype=np.float64), s[0])
            assert np.array_equal(obs, s[0].astype(np.float32))
            assert r == res.reward[0] == ours.upright(s)[0]
            assert not term and not res.terminated[0]
            zeros += r == 0.0
            if trunc:
                assert t + 1 == ours.max_episode_steps == 500
                break
    env.close()
    assert zeros > 1000  # the pole falls and swings around: the wrap and the zeros are tested


def test_make_knows_cartpole_and_gymnasiums_id_stays_the_adapter() -> None:
    assert isinstance(make("cartpole"), CartPole)
    assert isinstance(make("seals-cartpole"), FixedHorizonCartPole)
    assert not isinstance(make("CartPole-v1"), CartPole)  # the Gymnasium adapter, as before


def test_bad_input_is_named() -> None:
    with pytest.raises(ValueError, match=r"actions\[1\] = 2 is not in range\(2\)"):
        CartPole().step(np.zeros((2, 4)), np.array([0, 2]))
    with pytest.raises(ValueError, match=r"states must have shape \(B, 4\)"):
        CartPole().step(np.zeros((2, 3)), np.array([0, 1]))
    with pytest.raises(ValueError, match="length must be a positive"):
        CartPole(length=0.0)


def test_the_planner_balances_on_the_envs_own_box() -> None:
    """The planner on CartPole's box (the failure bounds, +-3 m/s, +-3.5 rad/s), for its own
    reward, keeps the pole up for all 500 steps from 100 starts on a coarse 7x7x15x15 grid."""
    from irlkit.envs import run_episodes
    from irlkit.planning import GridModel, plan

    env = CartPole()
    policy = plan(GridModel.build(env, (7, 7, 15, 15)), "task", gamma=0.99).policy
    starts = env.reset(np.random.default_rng(0), 100)
    stats = run_episodes(env, policy, starts, max_steps=500)
    assert np.all(stats.lengths == 500) and not np.any(stats.success)  # success: the pole fell
