"""The seals tasks step for step against seals' own environments (seals/MountainCar-v0,
seals/CartPole-v0), and the planner's boxes and grids that balance the pole."""

from __future__ import annotations

from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest

from irlkit.tasks import ContinuousTask, get_task, plan_reward, rollouts
from irlkit.tasks.separation import lowest_action

pytest.importorskip("seals")
pytestmark = pytest.mark.filterwarnings("ignore:.*precision lowered.*")


def _task(name: str, **planner: object) -> ContinuousTask:
    task = get_task(name)
    assert isinstance(task, ContinuousTask)
    if planner:
        task = replace(task, planner=replace(task.planner, **planner))
    return task


def _seals_episode(env_id: str, seed: int, actions: np.ndarray):  # type: ignore[no-untyped-def]
    env = gym.make(env_id)
    obs, _ = env.reset(seed=seed)
    out, rewards, ends = [obs], [], []
    for a in actions:
        obs, r, term, trunc, _ = env.step(int(a))
        out.append(obs)
        rewards.append(r)
        ends.append((term, trunc))
    env.close()
    return np.array(out), np.array(rewards), ends


@pytest.mark.parametrize("policy", ["planner", "lowest"])
def test_seals_mountaincar_step_for_step(policy: str) -> None:
    task = _task("seals-mountaincar")
    pol = plan_reward(task, task.true_reward).policy if policy == "planner" else lowest_action
    for seed in (0, 1, 2):
        starts = task.sample_starts(np.random.default_rng(seed), 1)
        ro = rollouts(task, pol, starts)
        assert ro.lengths[0] == 200
        obs, rew, ends = _seals_episode("seals/MountainCar-v0", seed, ro.actions[:, 0])
        np.testing.assert_array_equal(obs, ro.states[:, 0].astype(np.float32))
        np.testing.assert_array_equal(rew, ro.rewards[:, 0])
        assert all(not t for t, _ in ends) and ends[-1][1] and not any(u for _, u in ends[:-1])
        assert ro.terminated[0] == (policy == "planner")  # the planner reaches the goal, absorbed


def test_seals_cartpole_step_for_step() -> None:
    """The task pays the state occupied, seals the state entered: the same sequence shifted."""
    task = _task("seals-cartpole", grid_shape=(7, 7, 15, 15))
    pol = plan_reward(task, task.true_reward).policy
    for seed, policy in ((0, pol), (1, lowest_action)):
        starts = task.sample_starts(np.random.default_rng(seed), 1)
        ro = rollouts(task, policy, starts)
        obs, rew, ends = _seals_episode("seals/CartPole-v0", seed, ro.actions[:, 0])
        np.testing.assert_array_equal(obs, ro.states[:, 0].astype(np.float32))
        np.testing.assert_array_equal(rew[:-1], ro.rewards[1:, 0])
        assert ro.rewards[0, 0] == 1.0 and len(rew) == 500 and ends[-1][1]
        assert not any(t for t, _ in ends)


def test_the_cartpole_planner_balances() -> None:
    """The seals task's planner (its grid, and a coarse one) keeps the pole up for all 500 steps
    from 200 starts; the lowest action everywhere drops it within a few dozen."""
    for shape in (None, (7, 7, 15, 15)):
        task = _task("seals-cartpole", **({} if shape is None else {"grid_shape": shape}))
        starts = task.sample_starts(np.random.default_rng(3), 200)
        ro = rollouts(task, plan_reward(task, task.true_reward).policy, starts)
        assert np.all(ro.returns == 500.0)
    assert rollouts(task, lowest_action, starts).returns.max() < 50


def test_seals_demonstrations_observe_float32_whatever_was_imported() -> None:
    from irlkit.tasks import demonstrate

    task = _task("seals-cartpole", grid_shape=(5, 5, 5, 5))
    demos = demonstrate(task, "planner", 1, seed=0)
    assert demos.env_id == "seals/CartPole-v0"
    assert demos[0].observations.dtype == np.float32
