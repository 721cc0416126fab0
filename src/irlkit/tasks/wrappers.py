"""Env wrappers the tasks are built from: :class:`Unterminated` (an env whose episodes never end
by themselves, for fixed-horizon tasks whose reward is not a cost to the goal)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from irlkit.envs.base import BatchedEnv, FloatArray, IntArray, StepResult

__all__ = ["Unterminated"]


@dataclass(frozen=True, eq=False)
class Unterminated:
    """``env`` with termination removed: the same steps, ``terminated`` always False and no
    state terminal (the dynamics go on past the goal). Its name, spaces, starts and
    observations are ``env``'s; its reward is ``env``'s (a task judges by its own)."""

    env: BatchedEnv

    @property
    def name(self) -> str:
        return self.env.name

    @property
    def gym_id(self) -> str | None:
        return self.env.gym_id

    @property
    def state_dim(self) -> int:
        return self.env.state_dim

    @property
    def n_actions(self) -> int:
        return self.env.n_actions

    @property
    def state_low(self) -> FloatArray:
        return self.env.state_low

    @property
    def state_high(self) -> FloatArray:
        return self.env.state_high

    @property
    def max_episode_steps(self) -> int | None:
        return self.env.max_episode_steps

    @property
    def deterministic(self) -> bool:
        return self.env.deterministic

    def __getattr__(self, key: str) -> Any:
        if key.startswith("_") or key == "env":
            raise AttributeError(key)
        return getattr(self.env, key)  # periodic, planner defaults and the like

    def step(
        self, states: FloatArray, actions: IntArray, rng: np.random.Generator | None = None
    ) -> StepResult:
        res = self.env.step(states, actions, rng)
        return StepResult(res.next_states, np.zeros(res.next_states.shape[0], bool), res.reward)

    def reset(self, rng: np.random.Generator, n: int) -> FloatArray:
        return self.env.reset(rng, n)

    def is_terminal(self, states: FloatArray) -> np.ndarray:
        return np.zeros(np.asarray(states).shape[0], dtype=bool)

    def obs_to_state(self, obs: FloatArray) -> FloatArray:
        return self.env.obs_to_state(obs)

    def state_to_obs(self, states: FloatArray) -> FloatArray:
        return self.env.state_to_obs(states)
