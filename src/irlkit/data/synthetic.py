"""Synthetic demonstrations: episodes of a policy on a batched env, recorded as trajectories.

:func:`expert_trajectories` runs a policy (with optional random actions) as one batch and records
Gymnasium-style trajectories; :func:`trajectory_arrays` stacks their (observation, action) pairs
for a classifier such as :class:`irlkit.cloning.ClonedPolicy`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from irlkit.data.trajectory import Trajectory
from irlkit.envs.base import BatchedEnv, FloatArray, IntArray

__all__ = ["expert_trajectories", "trajectory_arrays"]


def expert_trajectories(
    env: BatchedEnv,
    policy: Callable[[FloatArray], IntArray],
    n_episodes: int,
    *,
    rng: np.random.Generator | int,
    epsilon: float = 0.0,
    max_steps: int | None = None,
) -> list[Trajectory]:
    """Run ``n_episodes`` of ``policy`` on ``env`` as one batch and record them as trajectories.

    At each step, with probability ``epsilon``, the action is replaced by a uniformly random one
    (the recorded action is the one taken). Episodes end when a step terminates
    (``terminated=True``) or at ``max_steps`` (default ``env.max_episode_steps``), where they are
    ``truncated`` as Gymnasium's ``TimeLimit`` does. Observations are Gymnasium observations
    (``env.state_to_obs``) in the dtype of the Gymnasium observation space (float32 for
    MountainCar and Acrobot, as Gymnasium returns them).
    """
    if n_episodes < 1:
        raise ValueError(f"n_episodes must be >= 1; got {n_episodes}")
    if not 0.0 <= epsilon <= 1.0:
        raise ValueError(f"epsilon must be in [0, 1]; got {epsilon}")
    horizon = env.max_episode_steps if max_steps is None else max_steps
    if horizon is None or horizon < 1:
        raise ValueError(f"env {env.name!r} has no time limit: pass max_steps >= 1")
    gen = np.random.default_rng(rng)
    states = env.reset(gen, n_episodes)
    obs_dtype = _observation_dtype(env)
    obs = [env.state_to_obs(states).astype(obs_dtype)]
    acts: list[IntArray] = []
    rews: list[FloatArray] = []
    running = np.ones(n_episodes, dtype=bool)
    length = np.zeros(n_episodes, dtype=np.int64)
    terminated = np.zeros(n_episodes, dtype=bool)
    for _ in range(horizon):  # loop over time steps of the batched rollout
        if not running.any():
            break
        a = np.asarray(policy(states), dtype=np.int64)
        explore = gen.random(n_episodes) < epsilon
        a = np.where(explore, gen.integers(0, env.n_actions, n_episodes), a)
        res = env.step(states, a, gen if not env.deterministic else None)
        states = np.where(running[:, None], res.next_states, states)
        acts.append(a)
        rews.append(np.asarray(res.reward, dtype=np.float64))
        obs.append(env.state_to_obs(states).astype(obs_dtype))
        length += running
        terminated |= running & np.asarray(res.terminated, dtype=bool)
        running &= ~np.asarray(res.terminated, dtype=bool)
    obs_all, act_all, rew_all = np.stack(obs), np.stack(acts), np.stack(rews)
    return [
        Trajectory(
            observations=obs_all[: length[i] + 1, i],
            actions=act_all[: length[i], i],
            rewards=rew_all[: length[i], i],
            terminated=bool(terminated[i]),
            truncated=bool(not terminated[i]),
            action_space=env.n_actions,
        )
        for i in range(n_episodes)
    ]


def _observation_dtype(env: BatchedEnv) -> type[np.floating[Any]]:
    """float32 where the env's Gymnasium observation space is float32, else float64."""
    if env.gym_id is None:
        return np.float64
    import gymnasium

    try:
        gym_env = gymnasium.make(env.gym_id)
    except Exception:  # an id that is not registered: keep full precision
        return np.float64
    try:
        dtype = getattr(gym_env.observation_space, "dtype", None)
    finally:
        gym_env.close()
    return np.float32 if dtype == np.float32 else np.float64


def trajectory_arrays(trajectories: Sequence[Trajectory]) -> tuple[FloatArray, IntArray]:
    """Stack the (observation, action) pairs of ``trajectories``: ``(M, n_in)`` and ``(M,)``."""
    if not trajectories:
        raise ValueError("no trajectories to learn from")
    X = np.concatenate([np.asarray(t.obs_t, dtype=np.float64) for t in trajectories])
    y = np.concatenate([np.asarray(t.actions) for t in trajectories])
    if X.ndim != 2:
        raise ValueError(f"observations must be vectors; got rows of shape {X.shape[1:]}")
    return X, y.astype(np.int64)
