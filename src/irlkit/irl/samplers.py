"""Samplers of S0, the states whose constraints the sampled-state LP enforces.

Three sources: uniform over the state box (NR00's choice), the states an expert visits
(on-policy, optionally with random actions mixed in), and states from demonstrations. Every
sampler returns non-terminal internal states ``(n, state_dim)``: a terminal state has no
decision to make, so it gives no constraint.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from irlkit.envs.base import BatchedEnv, BatchedPolicy, FloatArray

__all__ = [
    "demonstration_states",
    "on_policy_states",
    "terminal_mask",
    "uniform_states",
]


def terminal_mask(env: BatchedEnv, states: FloatArray) -> np.ndarray:
    """``(B,)`` True where ``env`` says a state is terminal (all False if it never terminates)."""
    return np.asarray(env.is_terminal(np.asarray(states, dtype=np.float64)), dtype=np.bool_)


def uniform_states(
    env: BatchedEnv,
    n: int,
    rng: np.random.Generator,
    *,
    low: Sequence[float] | FloatArray | None = None,
    high: Sequence[float] | FloatArray | None = None,
) -> FloatArray:
    """``n`` states uniform over the box ``[low, high]`` (default the env's), terminal ones
    redrawn."""
    if n < 1:
        raise ValueError(f"n must be >= 1; got {n}")
    lo = np.asarray(env.state_low if low is None else low, dtype=np.float64)
    hi = np.asarray(env.state_high if high is None else high, dtype=np.float64)
    if lo.shape != (env.state_dim,) or hi.shape != (env.state_dim,):
        raise ValueError(f"low and high must have shape ({env.state_dim},)")
    if np.any(hi < lo):
        raise ValueError("the box has high < low in some dimension")
    out = np.empty((0, env.state_dim))
    for _ in range(100):
        draw = rng.uniform(lo, hi, size=(2 * (n - out.shape[0]) + 16, env.state_dim))
        draw = draw[~terminal_mask(env, draw)]
        out = np.concatenate([out, draw])[:n]
        if out.shape[0] == n:
            return out
    raise ValueError("almost every state of the box is terminal; cannot sample S0 there")


def on_policy_states(
    env: BatchedEnv,
    policy: BatchedPolicy,
    n: int,
    rng: np.random.Generator,
    *,
    epsilon: float = 0.0,
    n_episodes: int | None = None,
    max_steps: int | None = None,
) -> FloatArray:
    """``n`` distinct states visited by ``policy`` (with probability ``epsilon`` of a random
    action per step) from the env's start distribution, drawn without replacement.

    Episodes are run in one batch (``n_episodes``, default enough to visit ``2 n`` states).
    """
    if n < 1:
        raise ValueError(f"n must be >= 1; got {n}")
    if not 0.0 <= epsilon <= 1.0:
        raise ValueError(f"epsilon must be in [0, 1]; got {epsilon}")
    limit = max_steps if max_steps is not None else env.max_episode_steps
    if limit is None:
        raise ValueError(f"{env.name} has no time limit; pass max_steps")
    visited: list[FloatArray] = []
    total = 0
    rounds = 0
    while total < 2 * n and rounds < 50:
        rounds += 1
        B = n_episodes or max(16, -(-2 * n // max(1, limit // 2)))
        states = env.reset(rng, B)
        for _ in range(limit):
            visited.append(states)
            total += states.shape[0]
            actions = policy(states)
            if epsilon > 0:
                explore = rng.random(states.shape[0]) < epsilon
                actions = np.where(
                    explore, rng.integers(0, env.n_actions, states.shape[0]), actions
                )
            res = env.step(states, actions.astype(np.int64), rng)
            states = res.next_states[~res.terminated]
            if states.shape[0] == 0:
                break
    pool = np.unique(np.concatenate(visited), axis=0)
    if pool.shape[0] < n:
        raise ValueError(f"the policy visited only {pool.shape[0]} distinct states; asked for {n}")
    return pool[rng.choice(pool.shape[0], size=n, replace=False)]


def demonstration_states(
    env: BatchedEnv,
    observations: Sequence[FloatArray],
    n: int | None = None,
    rng: np.random.Generator | None = None,
) -> FloatArray:
    """Non-terminal internal states from demonstrations' Gymnasium observations.

    ``observations`` is one ``(T + 1, obs_dim)`` array per trajectory; with ``n``, ``n`` distinct
    states are drawn without replacement (``rng`` required), else all distinct ones are returned.
    """
    if not observations:
        raise ValueError("no demonstrations given")
    states = np.concatenate(
        [env.obs_to_state(np.asarray(o, dtype=np.float64)) for o in observations]
    )
    states = np.unique(states[~terminal_mask(env, states)], axis=0)
    if n is None:
        return states
    if rng is None:
        raise ValueError("drawing n states needs rng")
    if states.shape[0] < n:
        raise ValueError(
            f"the demonstrations hold {states.shape[0]} distinct states; asked for {n}"
        )
    return states[rng.choice(states.shape[0], size=n, replace=False)]
