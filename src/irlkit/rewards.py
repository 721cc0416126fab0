"""Rewards: the linear reward every estimator returns, the task's own reward, and views of
rewards as feature maps (so that rollouts value them like any basis).

``RewardFn`` is the one type of a state reward: a batched map from states ``(B, n)`` to rewards
``(B,)``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from irlkit.envs.base import BatchedEnv, FloatArray
from irlkit.features import FeatureMap

#: A state reward: states ``(B, n)`` to rewards ``(B,)``.
RewardFn = Callable[[FloatArray], FloatArray]

__all__ = [
    "LinearReward",
    "ProjectedRewards",
    "RewardFeature",
    "RewardFn",
    "paid_reward",
    "reward_bound",
    "task_state_reward",
]


@dataclass(frozen=True, eq=False)
class LinearReward:
    """``R(s) = features(s) @ alpha``: a reward in the span of a feature basis, batched.

    Calling it maps states ``(B, n)`` to rewards ``(B,)``. ``max_abs`` bounds ``|R|`` (for
    horizons), from ``sum_i |alpha_i| * features.max_abs``.
    """

    features: FeatureMap
    alpha: FloatArray

    def __post_init__(self) -> None:
        a = np.asarray(self.alpha, dtype=np.float64)
        if a.shape != (self.features.n_features,):
            raise ValueError(
                f"alpha has shape {a.shape}; the basis has {self.features.n_features} functions"
            )
        object.__setattr__(self, "alpha", a)

    def __call__(self, states: FloatArray) -> FloatArray:
        return np.asarray(self.features(states) @ self.alpha, dtype=np.float64)

    @property
    def max_abs(self) -> float:
        return float(np.sum(np.abs(self.alpha)) * self.features.max_abs)

    def __neg__(self) -> LinearReward:
        return LinearReward(self.features, -self.alpha)


def task_state_reward(env: BatchedEnv) -> RewardFn:
    """The task's reward as a state reward: -1 in every non-terminal state, 0 in terminal ones.

    MountainCar and Acrobot pay -1 for every step until the episode terminates; as a reward of
    the state occupied, with terminal states absorbing and worth nothing, that is this function.
    """

    def reward(states: FloatArray) -> FloatArray:
        return np.where(env.is_terminal(states), 0.0, -1.0)

    return reward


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


def paid_reward(env: BatchedEnv, reward: RewardFn, states: FloatArray) -> FloatArray:
    """``reward`` at ``states`` as the MDP pays it: 0 in terminal states, which pay nothing.

    The landscapes (figures, ``pearson_true``, ``spearman_true``) compare rewards this way, as
    EPIC does: a reward's value in a terminal state is never paid, so it cannot be wrong there.
    """
    r = np.asarray(reward(states), dtype=np.float64)
    return np.where(np.asarray(env.is_terminal(states), dtype=bool), 0.0, r)
