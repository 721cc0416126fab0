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
from irlkit.irl.lp_sampled import LinearReward

RewardFn = Callable[[FloatArray], FloatArray]

#: ``on_step(idx, states, q, actions, terminated)`` of :func:`improved_behaviours`.
StepObserver = Callable[[IntArray, FloatArray, FloatArray, IntArray, NDArray[np.bool_]], None]

#: Successor values within this relative distance of the best count as ties for the best.
TIE_RTOL = 1e-9


def task_state_reward(env: BatchedEnv) -> RewardFn:
    """The task's reward as a state reward, 0 in terminal states (absorbing, worth nothing).

    An env that states its reward on states (``env.state_reward(states)``, as the Gymnasium
    adapter does: the env's own step reward) gives that one. Otherwise the task pays -1 for every
    step until the episode terminates (MountainCar and Acrobot); as a reward of the state
    occupied that is -1 in every non-terminal state.
    """
    own = getattr(env, "state_reward", None)
    if callable(own):

        def paid(states: FloatArray) -> FloatArray:
            r = np.asarray(own(states), dtype=np.float64)
            return np.where(env.is_terminal(states), 0.0, r)

        return paid

    def reward(states: FloatArray) -> FloatArray:
        return np.where(env.is_terminal(states), 0.0, -1.0)

    return reward


def pays_unit_cost(env: BatchedEnv) -> bool:
    """Whether ``env``'s task pays -1 per step until termination (no own ``state_reward``)."""
    return not callable(getattr(env, "state_reward", None))


@dataclass(frozen=True, eq=False)
class RewardFeature:
    """A scalar reward seen as a one-function feature map, so rollouts value it directly."""

    reward: RewardFn
    state_dim: int
    bound: float

    @property
    def n_features(self) -> int:
        return 1

    @property
    def dims(self) -> tuple[int, ...]:
        return tuple(range(self.state_dim))

    @property
    def names(self) -> tuple[str, ...]:
        return ("R",)

    @property
    def max_abs(self) -> float:
        return max(self.bound, 1e-12)

    def __call__(self, states: FloatArray) -> FloatArray:
        return np.asarray(self.reward(states), dtype=np.float64)[:, None]


@dataclass(frozen=True, eq=False)
class ProjectedRewards:
    """``K`` linear rewards ``features @ alphas[k]`` seen as one ``K``-function feature map.

    Rollouts then accumulate ``(B, K)`` sums instead of the ``(B, d)`` basis. ``max_abs`` is the
    basis's own, so the default horizon is the one the value basis was estimated with. Feature
    maps with a ``project(states, W)`` method (step grids) skip the ``(B, d)`` array entirely.
    """

    features: Any
    alphas: FloatArray

    @property
    def n_features(self) -> int:
        return int(self.alphas.shape[0])

    @property
    def dims(self) -> tuple[int, ...]:
        return tuple(self.features.dims)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(f"R{k}" for k in range(self.n_features))

    @property
    def max_abs(self) -> float:
        return float(self.features.max_abs)

    def __call__(self, states: FloatArray) -> FloatArray:
        W = np.asarray(self.alphas, dtype=np.float64).T  # (d, K)
        project = getattr(self.features, "project", None)
        if project is not None:
            return np.asarray(project(states, W), dtype=np.float64)
        return np.asarray(self.features(states) @ W, dtype=np.float64)


def reward_bound(reward: RewardFn, env: BatchedEnv, rng: np.random.Generator) -> float:
    """``max |R|``: exact for a :class:`LinearReward`, else estimated on 4096 box samples."""
    if isinstance(reward, LinearReward):
        return reward.max_abs
    probe = rng.uniform(env.state_low, env.state_high, size=(4096, env.state_dim))
    return float(np.max(np.abs(reward(probe))))


class ImprovedPolicy:
    """One step of policy improvement over ``expert`` under ``reward`` (batched, deterministic).

    At state ``s`` it takes ``argmax_a E[V_R^expert(next(s, a))]`` (a terminating successor is
    worth 0; ``R(s)`` itself is common to every action). Values come from
    :func:`irlkit.values.successor_values` rollouts.

    ``ties="expert"`` (the default) keeps the expert's action wherever it ties for the best, the
    rule of policy iteration and of the rollout algorithm; ``ties="index"`` takes the lowest
    tied action index, the rule :func:`improved_behaviours` measures rewards with.
    """

    deterministic = True

    def __init__(
        self,
        env: BatchedEnv,
        expert: BatchedPolicy,
        reward: RewardFn,
        *,
        gamma: float,
        horizon: int | None = None,
        n_samples: int | None = None,
        seed: int = 0,
        bound: float | None = None,
        ties: Literal["expert", "index"] = "expert",
    ) -> None:
        _check_ties(ties)
        self.ties = ties
        self.env = env
        self.expert = expert
        rng = np.random.default_rng(seed)
        b = reward_bound(reward, env, rng) if bound is None else bound
        self.feature = RewardFeature(reward, env.state_dim, b)
        self.gamma = gamma
        self.horizon = horizon
        self.n_samples = n_samples
        self.rng = rng

    def q_values(self, states: FloatArray) -> FloatArray:
        """``(B, A)`` the reward's value under the expert at each action's successor."""
        from irlkit.values import successor_values

        succ = successor_values(
            self.env,
            self.expert,
            self.feature,
            states,
            gamma=self.gamma,
            horizon=self.horizon,
            n_samples=self.n_samples if not self.env.deterministic else None,
            rng=self.rng,
        )
        return succ[:, :, 0]

    def __call__(self, states: FloatArray) -> IntArray:
        x = np.asarray(states, dtype=np.float64)
        if x.shape[0] == 0:
            return np.zeros(0, dtype=np.int64)
        return _improved_actions(self.q_values(x), self.ties, self.expert, x)


def greedy_by_index(q: FloatArray) -> IntArray:
    """Argmax of ``q`` ``(B, A)`` per row, the lowest action index among the ties for the best.

    Ties are values within ``TIE_RTOL`` (relative) of the row's best, as in
    :func:`greedy_keep_expert`, but no action is preferred for being the expert's.
    """
    return np.argmax(tied_for_best(q), axis=1).astype(np.int64)


def tied_for_best(q: FloatArray) -> NDArray[np.bool_]:
    """``(B, A)``: the actions within ``TIE_RTOL`` (relative to the row's scale) of the best."""
    best = q.max(axis=1)
    scale = np.maximum(1.0, np.abs(q).max(axis=1))
    return np.asarray(q >= (best - TIE_RTOL * scale)[:, None])


def _check_ties(ties: str) -> None:
    if ties not in ("index", "expert"):
        raise ValueError(f"ties must be 'index' or 'expert'; got {ties!r}")


def _improved_actions(
    q: FloatArray, ties: str, expert: BatchedPolicy, states: FloatArray
) -> IntArray:
    """The improved policy's actions from ``q`` under the tie rule ``ties``."""
    if ties == "expert":
        return greedy_keep_expert(q, expert(states))
    return greedy_by_index(q)


def greedy_keep_expert(q: FloatArray, expert_actions: IntArray) -> IntArray:
    """Argmax of ``q`` ``(B, A)`` per row, the expert's action wherever it ties for the best."""
    ea = np.asarray(expert_actions, dtype=np.int64)
    keep = tied_for_best(q)[np.arange(q.shape[0]), ea]
    return np.where(keep, ea, np.argmax(q, axis=1)).astype(np.int64)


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


def improved_q(
    env: BatchedEnv,
    expert: BatchedPolicy,
    features: Any,
    alphas: FloatArray,
    states: FloatArray,
    owner: IntArray,
    *,
    gamma: float,
    horizon: int | None = None,
    n_samples: int | None = None,
    rng: np.random.Generator | None = None,
) -> FloatArray:
    """``(B, A)``: at each state, the value under the expert of every action's successor for the
    reward ``features @ alphas[owner[b]]`` (one rollout batch for all rewards; terminating
    successors are worth 0)."""
    from irlkit.values import successor_values

    rewards = ProjectedRewards(features, np.asarray(alphas, dtype=np.float64))
    succ = successor_values(
        env,
        expert,
        rewards,
        states,
        gamma=gamma,
        horizon=horizon,
        n_samples=n_samples,
        rng=rng,
    )  # (B, A, K): every reward's value at every successor
    return np.asarray(succ[np.arange(states.shape[0]), :, owner], dtype=np.float64)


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
    _check_ties(ties)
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
        actions = _improved_actions(q, ties, expert, x)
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
