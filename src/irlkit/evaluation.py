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

from irlkit.envs.base import (
    BatchedEnv,
    BatchedPolicy,
    FloatArray,
    IntArray,
    StepResult,
    run_episodes,
)
from irlkit.features import constant_direction
from irlkit.improve import check_ties, improved_actions, improved_q
from irlkit.rewards import (
    LinearReward,
)

__all__ = [
    "Behaviour",
    "StepObserver",
    "behaviour",
    "centred_random_rewards",
    "constant_direction",
    "improved_behaviours",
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
    rng = np.random.default_rng(seed)
    policy = _ImprovedPolicies(
        env,
        expert,
        features,
        A,
        owner,
        gamma=gamma,
        horizon=horizon,
        n_samples=n_samples,
        rng=rng,
        ties=ties,
        on_step=on_step,
    )
    # The improved policies' rollouts and the true task's steps draw from the one generator.
    stats = run_episodes(env, policy, states, max_steps=max_steps, rng=rng, on_step=policy.observe)
    out = []
    for k in range(len(starts)):
        mine = owner == k
        out.append(
            Behaviour(
                float(np.mean(stats.success[mine])),
                float(np.mean(stats.lengths[mine])),
                float(np.mean(stats.returns[mine])),
                int(np.sum(mine)),
            )
        )
    return out


class _ImprovedPolicies:
    """The improved policies of several linear rewards as one batched policy: episode ``i``
    acts for reward ``owner[i]``. :meth:`observe`, run by :func:`run_episodes` after each step,
    tells it which episodes the next call is for."""

    def __init__(
        self,
        env: BatchedEnv,
        expert: BatchedPolicy,
        features: Any,
        alphas: FloatArray,
        owner: IntArray,
        *,
        gamma: float,
        horizon: int | None,
        n_samples: int | None,
        rng: np.random.Generator,
        ties: str,
        on_step: StepObserver | None,
    ) -> None:
        self.env, self.expert, self.features, self.alphas = env, expert, features, alphas
        self.owner = owner
        self.gamma, self.horizon, self.n_samples, self.rng = gamma, horizon, n_samples, rng
        self.ties = ties
        self.on_step = on_step
        self.live = np.arange(owner.shape[0])
        self.q = np.zeros((0, env.n_actions))

    def __call__(self, states: FloatArray) -> IntArray:
        if states.shape[0] != self.live.shape[0]:
            raise ValueError(
                f"called on {states.shape[0]} states; {self.live.shape[0]} episodes are live"
            )
        self.q = improved_q(
            self.env,
            self.expert,
            self.features,
            self.alphas,
            states,
            self.owner[self.live],
            gamma=self.gamma,
            horizon=self.horizon,
            n_samples=self.n_samples,
            rng=self.rng,
        )
        return improved_actions(self.q, self.ties, self.expert, states)

    def observe(
        self, live: IntArray, states: FloatArray, actions: IntArray, res: StepResult
    ) -> None:
        done = np.asarray(res.terminated, dtype=bool)
        if self.on_step is not None:
            self.on_step(live, states, self.q, actions, done)
        self.live = live[~done]


def random_basis_rewards(features: Any, n: int, rng: np.random.Generator) -> list[LinearReward]:
    """``n`` rewards with weights uniform in ``[-1, 1]^d`` over ``features``.

    Not a null over step bases: every step function is -1 outside its cell, so the weights' sum
    is a constant that dominates the reward (:func:`centred_random_rewards` is the control the
    experiments use)."""
    return [LinearReward(features, rng.uniform(-1.0, 1.0, features.n_features)) for _ in range(n)]


# Random rewards that are nulls.
#
# Random rewards that are nulls: drawn from the basis, centred so that no constant is left.
#
# Weights uniform in ``[-1, 1]^d`` are not a null over step bases. Every step function is -1 outside
# its cell, so ``R(s) = -sum(alpha) + alpha_cell(s)``: the constant ``-sum(alpha)`` dominates, and
# its sign alone (about half the draws each way) makes a draw the task's own shape ("every step
# costs") or the negated one's. A constant per step is exactly the MountainCar and Acrobot reward,
# so such draws "work".
#
# :func:`centred_random_rewards` draws the same uniform weights and then moves them along the
# basis's constant direction ``c`` (the least-squares solution of ``features(states) @ c = 1``)
# until the reward's mean over reference states is 0. What is left is the draw's shape over the
# state space, with no "every step costs" or "every step pays" in it.


def centred_random_rewards(
    features: Any, n: int, rng: np.random.Generator, states: FloatArray
) -> list[LinearReward]:
    """``n`` random rewards over ``features`` whose mean over ``states`` is 0 (the comment above).

    Each draw is ``alpha`` uniform in ``[-1, 1]^d`` minus ``t * c``, with ``c`` from
    :func:`constant_direction` and ``t`` chosen so that ``mean(features(states) @ alpha) = 0``.
    ValueError if the basis cannot represent a constant (then no draw can be centred).
    """
    if n < 0:
        raise ValueError(f"n must be >= 0; got {n}")
    x = np.asarray(states, dtype=np.float64)
    if x.ndim != 2 or x.shape[0] == 0:
        raise ValueError(f"states must be a non-empty (B, n) array; got shape {x.shape}")
    c, residual = constant_direction(features, x)
    Phi = np.asarray(features(x), dtype=np.float64)
    unit = float(np.mean(Phi @ c))
    if residual > 0.1 or abs(unit) < 1e-12:
        raise ValueError(
            f"the basis does not span the constant reward over these states (RMS residual "
            f"{residual:.3g}): its random rewards cannot be centred"
        )
    out = []
    for _ in range(n):
        alpha = rng.uniform(-1.0, 1.0, features.n_features)
        alpha = alpha - (float(np.mean(Phi @ alpha)) / unit) * c
        out.append(LinearReward(features, alpha))
    return out
