"""What a task is: dynamics, a true reward of its own, a horizon rule, starts and a changed-
dynamics variant. The judge scores every recovered reward by the behaviour it produces here.

Two kinds share one vocabulary:

- :class:`ContinuousTask`: a batched env (:class:`~irlkit.envs.base.BatchedEnv`), a state reward
  ``true_reward`` (``(B, n) -> (B,)``, never read from the env), a reward basis ``features`` the
  methods fit over, the planner's :class:`~irlkit.planning.spec.PlannerSpec`, and a horizon rule.
  With ``fixed_horizon=False`` an episode ends when the env terminates or after ``horizon``
  steps; with ``fixed_horizon=True`` every episode lasts exactly ``horizon`` steps and terminal
  states are absorbing with reward 0 (seals' convention: no episode end leaks the reward).
- :class:`FiniteTask`: a :class:`~irlkit.mdp.FiniteMDP` with a true reward on its states
  ``(S,)``, features ``(S, d)`` and a start distribution; behaviour is scored exactly by the
  discounted value of the start distribution.

The true return of one episode is ``sum_t true_reward(s_t)`` over the states occupied before the
episode ends (undiscounted, ``t < horizon``), the convention of :mod:`irlkit.planning` (a state
reward is paid for the state occupied, 0 once terminal).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from irlkit.envs.base import BatchedEnv, FloatArray
from irlkit.features import FeatureMap
from irlkit.mdp import FiniteMDP
from irlkit.planning.spec import PlannerSpec
from irlkit.rewards import RewardFn

__all__ = ["ContinuousTask", "FiniteTask", "StartSampler"]

#: Start states of a task: ``(rng, n) -> (n, state_dim)``.
StartSampler = Callable[[np.random.Generator, int], FloatArray]


@dataclass(frozen=True, eq=False)
class ContinuousTask:
    """A batched-env task with a true reward of its own.

    Attributes:
        name: the task's name (``irlkit bench``, ``--task NAME``).
        env: the dynamics demonstrations are made and judged in.
        true_reward: the state reward the judge scores behaviour by.
        features: the reward basis the methods fit over.
        planner: the planner's grid, box and discount on this task.
        horizon: the judged episode's step limit (every episode's length if ``fixed_horizon``).
        fixed_horizon: True: terminal states absorb with reward 0 and every episode runs
            ``horizon`` steps; False: an episode also ends when the env terminates.
        changed_env: the same task under changed dynamics (transfer), or ``None``.
        starts: the start distribution; ``None`` takes ``env.reset``.
        truth_in_basis: whether ``true_reward`` is in the span of ``features`` (then the best
            representable reward is the truth itself).
        description: one line for tables and reports.
        reference_reward: where the truth is not in the basis, the best representable reward
            found for it (how: the task's documentation), or ``None``.
    """

    name: str
    env: BatchedEnv
    true_reward: RewardFn
    features: FeatureMap
    planner: PlannerSpec
    horizon: int
    fixed_horizon: bool = False
    changed_env: BatchedEnv | None = None
    starts: StartSampler | None = None
    truth_in_basis: bool = False
    description: str = ""
    reference_reward: RewardFn | None = None

    def __post_init__(self) -> None:
        if not self.name:
            raise ValueError("a task needs a name")
        if int(self.horizon) < 1:
            raise ValueError(f"task {self.name!r}: horizon must be >= 1; got {self.horizon}")
        if len(self.planner.grid_shape) != self.env.state_dim:
            raise ValueError(
                f"task {self.name!r}: the planner's grid has {len(self.planner.grid_shape)} "
                f"dimensions; env {self.env.name!r} has state_dim {self.env.state_dim}"
            )
        if self.changed_env is not None and self.changed_env.state_dim != self.env.state_dim:
            raise ValueError(
                f"task {self.name!r}: changed_env has state_dim {self.changed_env.state_dim}; "
                f"env has {self.env.state_dim}"
            )

    def sample_starts(self, rng: np.random.Generator, n: int) -> FloatArray:
        """``(n, state_dim)`` start states from the task's start distribution."""
        if self.starts is None:
            return self.env.reset(rng, n)
        return np.asarray(self.starts(rng, n), dtype=np.float64)


@dataclass(frozen=True, eq=False)
class FiniteTask:
    """A finite-MDP task with a true state reward.

    Attributes:
        name: the task's name.
        mdp: transitions ``P`` (``(A, S, S)``, rows summing to 1), discount and start
            distribution (``mdp.initial``); its own ``reward``, if any, is not used.
        true_reward: ``(S,)`` the reward the judge scores behaviour by.
        features: ``(S, d)`` the reward basis the methods fit over.
        changed_mdp: the same states and features under changed dynamics (transfer), or
            ``None``.
        truth_in_basis: whether ``true_reward`` is in the column span of ``features``.
        description: one line for tables and reports.
        changed_features, changed_true_reward: where the changed variant moves the reward
            rather than the dynamics (objectworld's new layout of the same colours), its
            features ``(S, d)`` and true reward ``(S,)``; ``None``: the same as ``features``
            and ``true_reward``.
    """

    name: str
    mdp: FiniteMDP
    true_reward: FloatArray
    features: FloatArray
    changed_mdp: FiniteMDP | None = None
    truth_in_basis: bool = False
    description: str = ""
    changed_features: FloatArray | None = None
    changed_true_reward: FloatArray | None = None

    def __post_init__(self) -> None:
        S = self.mdp.n_states
        r = np.asarray(self.true_reward, dtype=np.float64)
        if r.shape != (S,) or not np.all(np.isfinite(r)):
            raise ValueError(
                f"task {self.name!r}: true_reward must be {S} finite values; got shape {r.shape}"
            )
        phi = np.asarray(self.features, dtype=np.float64)
        if phi.ndim != 2 or phi.shape[0] != S:
            raise ValueError(
                f"task {self.name!r}: features must have shape ({S}, d); got {phi.shape}"
            )
        if self.changed_mdp is not None and self.changed_mdp.n_states != S:
            raise ValueError(
                f"task {self.name!r}: changed_mdp has {self.changed_mdp.n_states} states; "
                f"mdp has {S}"
            )
        object.__setattr__(self, "true_reward", r)
        object.__setattr__(self, "features", phi)
        if self.changed_features is not None:
            moved = np.asarray(self.changed_features, dtype=np.float64)
            if moved.shape != phi.shape:
                raise ValueError(
                    f"task {self.name!r}: changed_features must have shape {phi.shape}; got "
                    f"{moved.shape}"
                )
            object.__setattr__(self, "changed_features", moved)
        if self.changed_true_reward is not None:
            moved_r = np.asarray(self.changed_true_reward, dtype=np.float64)
            if moved_r.shape != (S,) or not np.all(np.isfinite(moved_r)):
                raise ValueError(
                    f"task {self.name!r}: changed_true_reward must be {S} finite values; got "
                    f"shape {moved_r.shape}"
                )
            object.__setattr__(self, "changed_true_reward", moved_r)
