"""NR00's grid worlds as tasks: the 5x5 grid world (finite) and the continuous grid, as they are.

Their changed-dynamics variants: the 5x5 world's random direction comes with probability
:data:`CHANGED_GRIDWORLD_NOISE` instead of 0.3; the continuous grid has a current
(:class:`CurrentContinuousGrid`) that carries the agent :data:`CHANGED_CURRENT` further after
every move, 0.18 south against a move's 0.2. A wider noise (:class:`NoisyContinuousGrid`,
+-0.2 instead of +-0.1) was this task's variant first and is not a test of a reward over a
policy: the clone of the planner's demonstrations stays as good as the truth re-planned there
(measured, 500 starts, three clones of 20 episodes: 25.0 against 25.1 at +-0.2, 18.3 against
18.2 at +-0.3). Under the current it falls 19% below the re-planned truth (2.6 against 3.2;
the constant null 2.1) and loses 90% of its own return (``scripts/task_separation.py``
measures the chosen variant); a current of 0.12 or 0.15 south leaves the clone within 3% and
10% of the re-planned truth.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from irlkit.envs import ContinuousGrid
from irlkit.envs.base import FloatArray, IntArray, StepResult
from irlkit.envs.continuous_grid import continuous_grid_reward
from irlkit.envs.gridworld import nr00_gridworld
from irlkit.features import GaussianGrid
from irlkit.planning.spec import PlannerSpec
from irlkit.tasks.base import ContinuousTask, FiniteTask

__all__ = [
    "CHANGED_CONTINUOUS_NOISE",
    "CHANGED_CURRENT",
    "CHANGED_GRIDWORLD_NOISE",
    "CurrentContinuousGrid",
    "NoisyContinuousGrid",
    "continuous_grid_task",
    "gridworld_task",
]

CHANGED_GRIDWORLD_NOISE = 0.5
CHANGED_CONTINUOUS_NOISE = 0.2
#: The continuous grid's current: ``(dx, dy)`` added to every move (after the noise; the walls
#: clip), 0.18 south.
CHANGED_CURRENT = (0.0, -0.18)


def gridworld_task() -> FiniteTask:
    """NR00's 5x5 grid world: reward 1 at the absorbing upper-right square, noise 0.3, gamma
    0.9, the start at the lower left; the features are the states themselves (tabular, as
    :mod:`irlkit.irl.lp_finite` reads a reward on states)."""
    mdp = nr00_gridworld()
    assert mdp.reward is not None
    return FiniteTask(
        name="gridworld",
        mdp=mdp,
        true_reward=mdp.reward,
        features=np.eye(mdp.n_states),
        changed_mdp=nr00_gridworld(noise=CHANGED_GRIDWORLD_NOISE),
        truth_in_basis=True,
        description="NR00's 5x5 grid world (section 3), reward 1 at the upper-right square",
    )


@dataclass(frozen=True, eq=False)
class NoisyContinuousGrid(ContinuousGrid):
    """NR00's continuous grid with the noise per coordinate uniform on ``[-noise, noise]``
    (the changed-dynamics variant; ``noise=0.1`` steps as :class:`ContinuousGrid`)."""

    noise: float = field(default=CHANGED_CONTINUOUS_NOISE)


@dataclass(frozen=True, eq=False)
class CurrentContinuousGrid(ContinuousGrid):
    """NR00's continuous grid with a current: every step moves as :class:`ContinuousGrid`'s
    (noise included), then ``current`` more, clipped to the square (``current=(0, 0)`` steps
    as :class:`ContinuousGrid`)."""

    current: tuple[float, float] = field(default=CHANGED_CURRENT)

    def step(
        self, states: FloatArray, actions: IntArray, rng: np.random.Generator | None = None
    ) -> StepResult:
        res = super().step(states, actions, rng)
        moved = np.clip(res.next_states + np.asarray(self.current, dtype=np.float64), 0.0, 1.0)
        return StepResult(moved, res.terminated, res.reward)


def continuous_grid_task() -> ContinuousTask:
    """NR00's continuous grid (section 5): reward 1 in ``[0.8, 1]^2``, noise +-0.1, uniform
    starts, 30-step episodes (NR00's trajectories), planned on 50x50 nodes at gamma 0.9; the
    basis is the 15x15 Gaussian grid of width 1/14 that ``irlkit run continuous-grid`` fits
    over (the truth is not in it). Its changed dynamics: a current 0.18 south
    (:class:`CurrentContinuousGrid`)."""
    return ContinuousTask(
        name="continuous-grid",
        env=ContinuousGrid(),
        true_reward=continuous_grid_reward,
        features=GaussianGrid.from_bounds(
            (0.0, 0.0), (1.0, 1.0), 15, dims=(0, 1), sigma=1.0 / 14.0
        ),
        planner=PlannerSpec(grid_shape=(50, 50), gamma=0.9, n_samples=16),
        horizon=30,
        changed_env=CurrentContinuousGrid(),
        truth_in_basis=False,
        description="NR00's continuous grid (section 5), reward 1 in [0.8, 1]^2",
    )
