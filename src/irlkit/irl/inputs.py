"""What an IRL estimator's ``fit`` accepts as the expert: demonstrations or a policy.

Every estimator's ``fit`` takes ``(problem, expert, features, ...)``: the MDP or batched env, the
expert's behaviour, and the reward basis, in that order. The expert may be
:class:`~irlkit.data.Demonstrations` for all of them; these helpers turn them into what each
method needs:

- finite MDPs (observations are state indices, actions action indices):
  :func:`finite_policy` (the most frequent action in each state, -1 where they never act, for
  the finite LP) and
  :func:`finite_counts` (``N(s, a, s')``, for MaxEnt and MCE);
- batched envs: :func:`behaviour_policy` clones them (:class:`irlkit.cloning.ClonedPolicy`,
  an MLP on Gymnasium observations) into a policy on internal states.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "behaviour_policy",
    "demonstrated_states",
    "finite_counts",
    "finite_coverage",
    "finite_policy",
    "is_demonstrations",
]


def is_demonstrations(expert: Any) -> bool:
    """Whether ``expert`` is a :class:`~irlkit.data.Demonstrations` (or a list of
    :class:`~irlkit.data.Trajectory`)."""
    from irlkit.data.trajectory import Demonstrations, Trajectory

    if isinstance(expert, Demonstrations):
        return True
    return (
        isinstance(expert, list | tuple)
        and len(expert) > 0
        and all(isinstance(t, Trajectory) for t in expert)
    )


def _trajectories(expert: Any) -> list[Any]:
    return list(getattr(expert, "trajectories", expert))


def _finite_steps(expert: Any, n_states: int, n_actions: int) -> tuple[NDArray[np.int64], ...]:
    s_all, a_all, t_all = [], [], []
    for k, traj in enumerate(_trajectories(expert)):
        obs = np.asarray(traj.observations)
        acts = np.asarray(traj.actions)
        flat = obs.reshape(obs.shape[0], -1)
        if flat.shape[1] != 1 or not np.all(flat == np.round(flat)):
            raise ValueError(
                f"episode {k}: a finite MDP's demonstrations observe integer state indices; "
                f"got observations of shape {obs.shape[1:]}"
            )
        states = flat[:, 0].astype(np.int64)
        for name, x, hi in (("state", states, n_states), ("action", acts, n_actions)):
            bad = (x < 0) | (x >= hi)
            if np.any(bad):
                i = int(np.argmax(bad))
                raise ValueError(f"episode {k}, step {i}: {name} {x[i]} is not in 0..{hi - 1}")
        s_all.append(states[:-1])
        a_all.append(acts.astype(np.int64))
        t_all.append(states[1:])
    if not s_all:
        raise ValueError("the demonstrations hold no episode")
    return np.concatenate(s_all), np.concatenate(a_all), np.concatenate(t_all)


def finite_counts(expert: Any, n_states: int, n_actions: int) -> NDArray[np.float64]:
    """``N(s, a, s')`` ``(S, A, S)`` of the demonstrations' steps."""
    s, a, t = _finite_steps(expert, n_states, n_actions)
    flat = (s * n_actions + a) * n_states + t
    counts = np.bincount(flat, minlength=n_states * n_actions * n_states)
    return counts.astype(np.float64).reshape(n_states, n_actions, n_states)


def finite_policy(expert: Any, n_states: int, n_actions: int) -> NDArray[np.int64]:
    """``(S,)`` the demonstrated action in every state the demonstrations act in: the most
    frequent one (lowest index on ties); ``-1`` (the finite LP's ``FREE``) in the states they
    never act in. ``ValueError`` when they hold no episode (every episode has an action)."""
    s, a, _ = _finite_steps(expert, n_states, n_actions)
    counts = np.zeros((n_states, n_actions))
    np.add.at(counts, (s, a), 1.0)
    seen = counts.sum(axis=1) > 0
    return np.where(seen, np.argmax(counts, axis=1), -1).astype(np.int64)


def finite_coverage(expert: Any, n_states: int, n_actions: int) -> dict[str, Any]:
    """What the finite LP constrains from these demonstrations, for a run's metrics: the
    number of states they act in and the free states (never acted in: no constraint)."""
    free = np.flatnonzero(finite_policy(expert, n_states, n_actions) < 0)
    return {
        "states_constrained": int(n_states - free.size),
        "free_states": free.tolist(),
        "note": "the finite LP constrains only the demonstrated states (their most "
        "demonstrated action); the free states hold no constraint",
    }


def behaviour_policy(env: Any, expert: Any, *, seed: int = 0) -> Any:
    """``expert`` as a batched policy on ``env``'s states: a policy is returned as it is;
    demonstrations are cloned (an MLP on their observations, seeded by ``seed``)."""
    if not is_demonstrations(expert):
        if not callable(expert):
            raise TypeError(
                f"expert must be Demonstrations or a batched policy; got {type(expert).__name__}"
            )
        return expert
    from irlkit.cloning import ClonedPolicy, trajectory_arrays
    from irlkit.envs.gymnasium_adapter import with_action_indices

    X, y = trajectory_arrays(with_action_indices(env, _trajectories(expert)))
    return ClonedPolicy(seed=seed).fit(X, y).as_policy(env)


def demonstrated_states(env: Any, expert: Any, n: int, seed: int) -> Any:
    """Up to ``n`` distinct non-terminal internal states the demonstrations visit."""
    from irlkit.irl.samplers import demonstration_states

    obs = [np.asarray(t.observations) for t in _trajectories(expert)]
    states = demonstration_states(env, obs)
    if states.shape[0] <= n:
        return states
    rng = np.random.default_rng(seed)
    return states[rng.choice(states.shape[0], size=n, replace=False)]
