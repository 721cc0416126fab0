"""The Gymnasium adapter: the env's own step, bit for bit, as a batched env."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from irlkit.envs import from_gymnasium
from irlkit.envs.base import run_episodes
from irlkit.envs.gymnasium_adapter import StateNotSettableError


def _reference_steps(env_id: str, states: np.ndarray, actions: list, seed: int = 0):
    """Each state stepped by a fresh ``gymnasium.make`` env, wrappers and all."""
    env = gym.make(env_id)
    nxt, rew, term = [], [], []
    for i, (s, a) in enumerate(zip(states, actions, strict=True)):
        env.reset(seed=seed + i)
        env.unwrapped.state = np.array(s, dtype=np.float64)
        if hasattr(env.unwrapped, "steps_beyond_terminated"):
            env.unwrapped.steps_beyond_terminated = None
        _, r, t, _, _ = env.step(a)
        nxt.append(np.array(env.unwrapped.state, dtype=np.float64))
        rew.append(float(r))
        term.append(bool(t))
    return np.array(nxt), np.array(rew), np.array(term)


@pytest.mark.parametrize("env_id", ["CartPole-v1", "Pendulum-v1"])
def test_next_states_equal_the_envs_own_step_on_1000_states(env_id: str) -> None:
    env = from_gymnasium(env_id)
    rng = np.random.default_rng(1)
    # The whole box and beyond it (CartPole's terminating states included).
    span = env.state_high - env.state_low
    states = rng.uniform(
        env.state_low - 0.2 * span, env.state_high + 0.2 * span, size=(1000, env.state_dim)
    )
    actions = rng.integers(env.n_actions, size=1000)
    res = env.step(states, actions)
    ref_next, ref_rew, ref_term = _reference_steps(
        env_id, states, [env.actions[a] for a in actions]
    )
    np.testing.assert_array_equal(res.next_states, ref_next)
    np.testing.assert_array_equal(res.reward, ref_rew)
    np.testing.assert_array_equal(res.terminated, ref_term)
    if env_id == "CartPole-v1":
        assert 0 < ref_term.sum() < 1000  # both outcomes are exercised
        # The terminal test agrees with the env's own terminated flag on the successors.
        np.testing.assert_array_equal(env.is_terminal(res.next_states), ref_term)


def test_episodes_match_gymnasium_from_its_own_reset() -> None:
    env = from_gymnasium("CartPole-v1")
    starts = env.reset(np.random.default_rng(3), 5)
    stats = run_episodes(
        env, lambda s: (s[:, 2] + s[:, 3] > 0).astype(np.int64), starts, record=True
    )
    ref = gym.make("CartPole-v1")
    for b in range(5):
        ref.reset(seed=0)
        ref.unwrapped.state = starts[b].copy()
        total = 0.0
        for _ in range(stats.lengths[b]):
            s = ref.unwrapped.state
            _, r, term, trunc, _ = ref.step(int(s[2] + s[3] > 0))
            total += r
            if term or trunc:
                break
        assert total == stats.returns[b]
        np.testing.assert_array_equal(ref.unwrapped.state, stats.final_states[b])


def test_reset_draws_the_envs_start_distribution() -> None:
    env = from_gymnasium("CartPole-v1")
    seeds = np.random.default_rng(5).integers(2**31, size=4)
    starts = env.reset(np.random.default_rng(5), 4)
    ref = gym.make("CartPole-v1")
    for s, seed in zip(starts, seeds, strict=True):
        obs, _ = ref.reset(seed=int(seed))
        np.testing.assert_array_equal(s, ref.unwrapped.state)
        np.testing.assert_array_equal(obs, s.astype(np.float32))


def test_pendulum_torque_is_discretised_and_obs_maps_both_ways() -> None:
    env = from_gymnasium("Pendulum-v1", n_levels=7)
    assert env.n_actions == 7
    torques = [float(a[0]) for a in env.actions]
    np.testing.assert_allclose(torques, np.linspace(-2.0, 2.0, 7), rtol=1e-6)
    assert env.periodic.tolist() == [True, False]
    assert env.max_episode_steps == 200
    s = np.array([[0.3, -1.0], [-2.0, 5.0]])
    np.testing.assert_allclose(env.obs_to_state(env.state_to_obs(s)), s)
    # Pendulum's reward is a cost of the current state and torque; the state reward averages
    # the torques: -(theta^2 + 0.1 theta_dot^2 + 0.001 mean(u^2)).
    u2 = np.mean(np.linspace(-2.0, 2.0, 7).astype(np.float32).astype(np.float64) ** 2)
    expected = -(s[:, 0] ** 2 + 0.1 * s[:, 1] ** 2 + 0.001 * u2)
    np.testing.assert_allclose(env.state_reward(s), expected, rtol=1e-6)
    assert not env.is_terminal(s).any()


def test_cartpole_box_comes_from_the_env_where_it_is_finite() -> None:
    env = from_gymnasium("CartPole-v1")
    raw = gym.make("CartPole-v1")
    assert env.state_low[2] == raw.observation_space.low[2]  # theta: the env's own bound
    assert env.state_high[0] == 2.4  # the preset's, inside the env's 4.8
    with pytest.raises(ValueError, match=r"dimension\(s\) \[1, 3\] have no finite low bound"):
        from_gymnasium(
            "CartPole-v1",
            state_low=(None, float("-inf"), None, float("-inf")),
        )


def test_an_env_instance_is_copied_not_stepped() -> None:
    user = gym.make("CartPole-v1")
    user.reset(seed=11)
    before = np.array(user.unwrapped.state)
    env = from_gymnasium(user)
    env.step(np.zeros((3, 4)), np.array([0, 1, 0]))
    env.reset(np.random.default_rng(0), 3)
    np.testing.assert_array_equal(user.unwrapped.state, before)
    assert env.gym_id == "CartPole-v1"


class _Opaque(gym.Env):
    """An env that keeps no ``state`` attribute."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (1,))
    action_space = gym.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._hidden = 0.0
        return np.zeros(1, dtype=np.float32), {}

    def step(self, action):
        self._hidden += 0.1
        return np.array([self._hidden], dtype=np.float32), 0.0, False, False, {}


def test_env_without_settable_state_is_refused_clearly() -> None:
    with pytest.raises(StateNotSettableError, match="pass get_state= and set_state="):
        from_gymnasium(_Opaque())


def test_user_get_and_set_state_open_any_env() -> None:
    def get(env):
        return np.array([env._hidden])

    def put(env, s):
        env._hidden = float(s[0])

    env = from_gymnasium(_Opaque(), get_state=get, set_state=put, max_episode_steps=10)
    res = env.step(np.array([[0.0], [0.5]]), np.array([0, 1]))
    np.testing.assert_allclose(res.next_states[:, 0], [0.1, 0.6])
    assert env.name == "_Opaque"


def test_stochastic_env_needs_rng() -> None:
    env = from_gymnasium("CartPole-v1", deterministic=False)
    with pytest.raises(ValueError, match="needs rng"):
        env.step(np.zeros((1, 4)), np.array([0]))


def test_planner_balances_cartpole_and_swings_up_pendulum() -> None:
    """The planner works on the adapter from the env's own box, reward and terminal test."""
    from irlkit.experts import planner_expert

    cart = from_gymnasium("CartPole-v1")
    policy = planner_expert("CartPole-v1", env=cart, grid_shape=(7, 7, 15, 15))
    starts = cart.reset(np.random.default_rng(0), 20)
    planned = run_episodes(cart, policy, starts)
    pushed = run_episodes(cart, lambda s: np.zeros(len(s), dtype=np.int64), starts)
    assert planned.mean_return > 10 * pushed.mean_return  # always left falls in ~9 steps
    pend = from_gymnasium("Pendulum-v1")
    policy = planner_expert("Pendulum-v1", env=pend, grid_shape=(41, 41))
    starts = pend.reset(np.random.default_rng(0), 20)
    planned = run_episodes(pend, policy, starts)
    idle = run_episodes(pend, lambda s: np.full(len(s), 2, dtype=np.int64), starts)  # 0 torque
    assert planned.mean_return > 0.5 * idle.mean_return  # costs are negative: less than half


def test_planner_expert_accepts_an_env_it_does_not_know_by_name() -> None:
    from irlkit.experts import planner_expert

    env = from_gymnasium("CartPole-v1", name="my-cartpole", planner_defaults={})
    with pytest.raises(ValueError, match="pass grid_shape="):
        planner_expert("my-cartpole", env=env)
    policy = planner_expert("my-cartpole", env=env, grid_shape=(3, 3, 3, 3))
    assert policy(np.zeros((2, 4))).shape == (2,)
    with pytest.raises(ValueError, match="unknown environment 'pong'"):
        planner_expert("pong")


def test_task_reward_and_rollout_expert_follow_the_envs_reward() -> None:
    from irlkit.envs import MountainCar
    from irlkit.experts import rollout_expert
    from irlkit.improve import ImprovedPolicy, RolloutExpert
    from irlkit.rewards import task_state_reward

    cart = from_gymnasium("CartPole-v1")
    s = np.array([[0.0, 0.0, 0.0, 0.0], [3.0, 0.0, 0.0, 0.0]])  # the second is terminal
    np.testing.assert_array_equal(task_state_reward(cart)(s), [1.0, 0.0])
    np.testing.assert_array_equal(task_state_reward(MountainCar())(np.zeros((1, 2))), [-1.0])

    def base(x: np.ndarray) -> np.ndarray:
        return (x[:, 2] + x[:, 3] > 0).astype(np.int64)

    with pytest.raises(ValueError, match="assumes -1 per step"):
        RolloutExpert(cart, base)
    improved = rollout_expert(cart, base, horizon=30)
    assert isinstance(improved, ImprovedPolicy)
    # On a +1-per-step task the improvement keeps the pole up at least as long as its base.
    starts = cart.reset(np.random.default_rng(2), 5)
    mine = run_episodes(cart, improved, starts, max_steps=60)
    theirs = run_episodes(cart, base, starts, max_steps=60)
    assert mine.mean_return >= theirs.mean_return
