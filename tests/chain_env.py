"""A deterministic five-state chain as a batched env, for the tests of the trajectory LP and of
the estimator contract."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from irlkit.envs.base import StepResult

N_CHAIN = 5


@dataclass(frozen=True)
class Chain:
    """A deterministic chain of 5 states 0..4 (held as floats): 0 left, 1 right, clipped."""

    name: str = "chain"
    gym_id: str | None = None
    state_dim: int = 1
    n_actions: int = 2
    state_low: np.ndarray = field(default_factory=lambda: np.zeros(1))
    state_high: np.ndarray = field(default_factory=lambda: np.full(1, N_CHAIN - 1.0))
    max_episode_steps: int | None = None
    deterministic: bool = True

    def step(self, states, actions, rng=None) -> StepResult:
        nxt = np.clip(states + np.where(actions == 1, 1.0, -1.0)[:, None], 0, N_CHAIN - 1)
        n = states.shape[0]
        return StepResult(nxt, np.zeros(n, dtype=bool), np.zeros(n))

    def reset(self, rng, n):
        return rng.integers(0, N_CHAIN, size=(n, 1)).astype(np.float64)

    def is_terminal(self, states):
        return np.zeros(states.shape[0], dtype=bool)

    def obs_to_state(self, obs):
        return np.asarray(obs, dtype=np.float64)

    def state_to_obs(self, states):
        return np.asarray(states, dtype=np.float64)
