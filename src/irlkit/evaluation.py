"""Judging a recovered reward by the behaviour it produces on the true task, beside controls.

A reward is put to work two ways: the planner optimises a policy from scratch under it
(*re-optimised*), or the expert is improved by one step of policy improvement under it
(*improved*: at each state, the action whose successor has the highest value of the reward under
the expert, by rollouts). Either policy is then run on the true task. The same is done for the
negated reward and for random rewards from the same basis, which must do clearly worse for the
recovered reward to count as working.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from scipy.stats import binomtest

from irlkit.envs.base import BatchedEnv, BatchedPolicy, FloatArray, IntArray, run_episodes
from irlkit.improve import check_ties, improved_actions, improved_q
from irlkit.rewards import (
    LinearReward,
)

__all__ = [
    "Behaviour",
    "StepObserver",
    "behaviour",
    "improved_behaviours",
    "random_basis_rewards",
]

#: ``on_step(idx, states, q, actions, terminated)`` of :func:`improved_behaviours`.
StepObserver = Callable[[IntArray, FloatArray, FloatArray, IntArray, NDArray[np.bool_]], None]


@dataclass(frozen=True)
class Behaviour:
    """What a policy does on the true task from fixed starts."""

    success_rate: float
    mean_length: float
    mean_return: float
    n_episodes: int

    @property
    def n_successes(self) -> int:
        """Episodes that reached the goal."""
        return round(self.success_rate * self.n_episodes) if self.n_episodes else 0

    def success_interval(self, level: float = 0.95) -> tuple[float, float]:
        """Wilson score interval of the success rate at ``level``: how far a rate measured on
        this many episodes can be trusted (``(0, 1)`` for no episodes)."""
        if not 0.0 < level < 1.0:
            raise ValueError(f"level must be in (0, 1); got {level}")
        if self.n_episodes == 0:
            return (0.0, 1.0)
        ci = binomtest(self.n_successes, self.n_episodes).proportion_ci(level, method="wilson")
        return (float(ci.low), float(ci.high))


def behaviour(
    env: BatchedEnv,
    policy: BatchedPolicy,
    starts: FloatArray,
    *,
    seed: int = 0,
    max_steps: int | None = None,
) -> Behaviour:
    """Run ``policy`` from ``starts`` on the true task (Gymnasium's time limit by default)."""
    stats = run_episodes(env, policy, starts, rng=np.random.default_rng(seed), max_steps=max_steps)
    return Behaviour(stats.success_rate, stats.mean_length, stats.mean_return, stats.success.size)


def improved_behaviours(
    env: BatchedEnv,
    expert: BatchedPolicy,
    features: Any,
    alphas: FloatArray,
    starts: list[FloatArray],
    *,
    gamma: float,
    horizon: int | None = None,
    n_samples: int | None = None,
    seed: int = 0,
    max_steps: int | None = None,
    ties: Literal["index", "expert"] = "index",
    on_step: StepObserver | None = None,
) -> list[Behaviour]:
    """The one-step-improved policies of several linear rewards, run on the true task together.

    Reward ``k`` is ``features @ alphas[k]`` and its episodes start from ``starts[k]``. All
    episodes of all rewards step as one batch: at each step one
    :func:`~irlkit.values.successor_values` call values every reward at every live episode's
    successors under the expert, and each episode takes the action that is best for its own
    reward.

    ``ties`` says which of several best actions is taken. ``"index"`` (the default) takes the
    lowest action index, blind to the expert: a reward is then credited only with what its own
    values choose. ``"expert"`` keeps the expert's action wherever it ties for the best (the
    rollout algorithm's rule, as :class:`ImprovedPolicy`). That rule lends the expert's skill to
    every reward that ties: a constant reward's improved policy *is* the expert, and a control
    reward's improved policy takes the expert's action in all its tied states.

    ``on_step(idx, states, q, actions, terminated)``, if given, sees every step: the indices
    of the live episodes (into the concatenated ``starts``), their states, their ``(L, A)``
    action values, the actions taken and which of them ended the episode.

    Running the rewards together costs about as much as the slowest alone, since the rollouts'
    depth, not their number, sets the time; the rollouts carry the ``K`` rewards
    (:class:`ProjectedRewards`), not the ``d`` bases.
    """
    check_ties(ties)
    A = np.asarray(alphas, dtype=np.float64)
    if A.ndim != 2 or A.shape[1] != features.n_features or A.shape[0] != len(starts):
        raise ValueError(
            f"alphas must have shape ({len(starts)}, {features.n_features}); got {A.shape}"
        )
    states = np.concatenate([np.asarray(s, dtype=np.float64) for s in starts])
    owner = np.repeat(np.arange(len(starts)), [len(s) for s in starts])
    N = states.shape[0]
    limit = env.max_episode_steps if max_steps is None else max_steps
    if limit is None:
        raise ValueError(f"{env.name} has no time limit; pass max_steps")
    rng = np.random.default_rng(seed)
    live = np.ones(N, dtype=bool)
    lengths = np.zeros(N, dtype=np.int64)
    success = np.zeros(N, dtype=bool)
    returns = np.zeros(N)
    for _ in range(limit):  # loop over time steps; every live episode steps at once
        idx = np.flatnonzero(live)
        if idx.size == 0:
            break
        x = states[idx]
        q = improved_q(
            env,
            expert,
            features,
            A,
            x,
            owner[idx],
            gamma=gamma,
            horizon=horizon,
            n_samples=n_samples,
            rng=rng,
        )
        actions = improved_actions(q, ties, expert, x)
        res = env.step(x, actions, rng)
        states[idx] = res.next_states
        returns[idx] += res.reward
        lengths[idx] += 1
        done = np.asarray(res.terminated, dtype=bool)
        if on_step is not None:
            on_step(idx, x, q, actions, done)
        success[idx[done]] = True
        live[idx[done]] = False
    out = []
    for k in range(len(starts)):
        mine = owner == k
        out.append(
            Behaviour(
                float(np.mean(success[mine])),
                float(np.mean(lengths[mine])),
                float(np.mean(returns[mine])),
                int(np.sum(mine)),
            )
        )
    return out


def random_basis_rewards(features: Any, n: int, rng: np.random.Generator) -> list[LinearReward]:
    """``n`` rewards with weights uniform in ``[-1, 1]^d`` over ``features`` (the control)."""
    return [LinearReward(features, rng.uniform(-1.0, 1.0, features.n_features)) for _ in range(n)]
