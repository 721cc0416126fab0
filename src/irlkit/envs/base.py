"""The batched-environment interface every simulator in :mod:`irlkit.envs` implements."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]


@runtime_checkable
class BatchedPolicy(Protocol):
    """A policy over a batch of internal states: ``(B, state_dim) -> (B,)`` int64 actions."""

    def __call__(self, states: FloatArray) -> IntArray: ...


@dataclass(frozen=True)
class StepResult:
    """The outcome of one batched step.

    Attributes:
        next_states: ``(B, state_dim)`` internal states after the step.
        terminated: ``(B,)`` True where the step entered a terminal state (Gymnasium's
            ``terminated``; time limits are never reported here).
        reward: ``(B,)`` the true task reward Gymnasium pays for the step.
    """

    next_states: FloatArray
    terminated: BoolArray
    reward: FloatArray


class BatchedEnv(Protocol):
    """Pure, batched dynamics of one task.

    Internal states are float64 arrays of shape ``(B, state_dim)``; actions are int64 ``(B,)`` in
    ``range(n_actions)``. ``state_low``/``state_high`` bound the state box that samplers and planners
    use. ``max_episode_steps`` is Gymnasium's time limit (``None`` for none).
    """

    name: str
    gym_id: str | None
    state_dim: int
    n_actions: int
    state_low: FloatArray
    state_high: FloatArray
    max_episode_steps: int | None
    deterministic: bool

    def step(
        self, states: FloatArray, actions: IntArray, rng: np.random.Generator | None = None
    ) -> StepResult:
        """Advance every state by its action. ``rng`` is required when the env is stochastic."""
        ...

    def reset(self, rng: np.random.Generator, n: int) -> FloatArray:
        """``(n, state_dim)`` start states drawn from the task's start distribution."""
        ...

    def obs_to_state(self, obs: FloatArray) -> FloatArray:
        """Gymnasium observations ``(B, obs_dim)`` to internal states ``(B, state_dim)``."""
        ...

    def state_to_obs(self, states: FloatArray) -> FloatArray:
        """Internal states ``(B, state_dim)`` to Gymnasium observations ``(B, obs_dim)``."""
        ...
