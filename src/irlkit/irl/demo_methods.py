"""What the IRL methods that start from demonstrations share: the demonstrated (state, action)
pairs as internal states, and the expert cloned from them."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from irlkit.envs.base import BatchedEnv, BatchedPolicy, FloatArray, IntArray

__all__ = ["DemoPairs", "check_demonstrations", "clone_expert", "demonstrated_pairs"]


@dataclass(frozen=True, eq=False)
class DemoPairs:
    """The demonstrated steps as internal states.

    Attributes:
        states: ``(N, n)`` the state each action was taken in (terminal states left out).
        actions: ``(N,)`` the demonstrated actions.
        episode: ``(N,)`` the index of the episode each step comes from.
        t: ``(N,)`` the step's time index within its episode.
    """

    states: FloatArray
    actions: IntArray
    episode: IntArray
    t: IntArray

    def __len__(self) -> int:
        return int(self.actions.shape[0])


def check_demonstrations(demos: Any, env: BatchedEnv) -> Any:
    """``demos`` as a :class:`~irlkit.data.Demonstrations` of ``env`` (ValueError otherwise)."""
    from irlkit.data import Demonstrations

    if not isinstance(demos, Demonstrations):
        raise ValueError(f"fit needs a Demonstrations object; got {type(demos).__name__}")
    if len(demos) == 0:
        raise ValueError("the demonstrations hold no episode")
    if demos.env_id is not None and env.gym_id is not None and demos.env_id != env.gym_id:
        raise ValueError(f"the demonstrations are of {demos.env_id}, not {env.gym_id}")
    return demos


def demonstrated_pairs(demos: Any, env: BatchedEnv) -> DemoPairs:
    """Every demonstrated step whose state is not terminal, as internal states (Gymnasium
    observations through ``env.obs_to_state``)."""
    check_demonstrations(demos, env)
    S, A, E, T = [], [], [], []
    for i, traj in enumerate(demos.trajectories):
        if len(traj) == 0:
            continue
        s = env.obs_to_state(np.asarray(traj.obs_t, dtype=np.float64))
        a = np.asarray(traj.actions, dtype=np.int64)
        if a.ndim != 1:
            raise ValueError(f"trajectories[{i}]: actions must be discrete (T,); got {a.shape}")
        bad = (a < 0) | (a >= env.n_actions)
        if bad.any():
            j = int(np.argmax(bad))
            raise ValueError(
                f"trajectories[{i}].actions[{j}] = {a[j]} is not an action of {env.name} "
                f"(0..{env.n_actions - 1})"
            )
        S.append(s)
        A.append(a)
        E.append(np.full(a.size, i, dtype=np.int64))
        T.append(np.arange(a.size, dtype=np.int64))
    if not S:
        raise ValueError("the demonstrations hold no step")
    states, actions = np.concatenate(S), np.concatenate(A)
    keep = ~np.asarray(env.is_terminal(states), dtype=bool)
    return DemoPairs(states[keep], actions[keep], np.concatenate(E)[keep], np.concatenate(T)[keep])


def clone_expert(
    demos: Any, env: BatchedEnv, *, hidden: tuple[int, ...] = (64, 64), seed: int = 0
) -> tuple[BatchedPolicy, float]:
    """A network cloned from ``demos`` (:class:`irlkit.cloning.ClonedPolicy`) as a batched
    policy of ``env``, and its held-out accuracy."""
    from irlkit.cloning import ClonedPolicy, trajectory_arrays

    check_demonstrations(demos, env)
    obs, acts = trajectory_arrays(demos.trajectories)
    cloned = ClonedPolicy(hidden, seed=seed).fit(obs, acts)
    return cloned.as_policy(env), float(cloned.test_accuracy_)
