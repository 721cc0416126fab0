"""MountainCar tasks with a true reward of their own: the pothole, the left hill, seals' fixed
horizon.

Every task fits over the basis ``irlkit run --demos`` uses on MountainCar: the nine step bases
of eq. 14 over position (:func:`position_cells`, cells of width 0.2 on ``[-1.2, 0.6]``; a feature
is 0 inside its cell and -1 outside, so the nine sum to -8 everywhere on the track and the
constant is in their span). The changed-dynamics variant of each is the same car under a
stronger pull of gravity (:data:`CHANGED_GRAVITY`).
"""

from __future__ import annotations

import numpy as np

from irlkit.envs import MountainCar
from irlkit.envs.base import FloatArray
from irlkit.envs.mountaincar import GRAVITY
from irlkit.features import StepGrid
from irlkit.planning.spec import PlannerSpec
from irlkit.rewards import LinearReward
from irlkit.tasks.base import ContinuousTask

__all__ = [
    "CHANGED_GRAVITY",
    "LEFT_HILL",
    "LEFT_HILL_COST",
    "POTHOLE_CELL",
    "POTHOLE_COST",
    "cell_reward",
    "left_hill_reward",
    "mountaincar_lefthill",
    "mountaincar_pothole",
    "position_cells",
    "seals_mountaincar",
]

#: The pothole's cell among the nine: cell 4 is ``[-0.4, -0.2)``, the stretch every car crosses
#: twice, first on the way back from the start's swing and again on the run for the flag.
#: Measured (planner 150x150, 1,000 starts of seed 0, 200 steps): the planner under the truth
#: returns -119.3 there, under the constant -1 it returns -144.7 (21% less), because the truth's
#: plan crosses the cell fast instead of rocking through it; cells 0-3 and 5-8 change the
#: constant's return by less than 9% (``scripts/task_separation.py`` measures the chosen one).
POTHOLE_CELL = 4
#: The pothole's extra cost per step spent in its cell (on top of -1 per step).
POTHOLE_COST = 4.0
#: The left hill: an extra cost per step where position < ``LEFT_HILL``.
LEFT_HILL = -0.9
LEFT_HILL_COST = 4.0
#: The changed dynamics of every MountainCar task: gravity 20% stronger than Gymnasium's.
CHANGED_GRAVITY = 1.2 * GRAVITY
#: The planner on every MountainCar task (the planner expert's grid, the whole box).
PLANNER = PlannerSpec(grid_shape=(150, 150), gamma=0.99)


def position_cells() -> StepGrid:
    """The nine step bases over position (eq. 14), as ``irlkit run --demos`` builds them."""
    return StepGrid.from_bounds((-1.2,), (0.6,), 9, dims=(0,))


def cell_reward(cell: int, cost: float, features: StepGrid | None = None) -> LinearReward:
    """``-1`` per step plus ``-cost`` more in step cell ``cell``, as a reward in the basis.

    With ``phi_k = 0`` inside cell ``k`` and -1 outside, ``1[s in cell] = phi_cell + 1`` and
    ``sum_k phi_k = -(K - 1)`` on the track, so ``-1 - cost * 1[cell] = -cost * phi_cell +
    (1 + cost) / (K - 1) * sum_k phi_k``.
    """
    phi = position_cells() if features is None else features
    K = phi.n_features
    if not 0 <= cell < K:
        raise ValueError(f"cell must be in 0..{K - 1}; got {cell}")
    alpha = np.full(K, (1.0 + cost) / (K - 1))
    alpha[cell] -= cost
    return LinearReward(phi, alpha)


def left_hill_reward(states: FloatArray) -> FloatArray:
    """``(B,)``: -1 per step, ``-LEFT_HILL_COST`` more where position < ``LEFT_HILL``."""
    x = np.asarray(states, dtype=np.float64)
    return np.where(x[:, 0] < LEFT_HILL, -1.0 - LEFT_HILL_COST, -1.0)


def _changed() -> MountainCar:
    return MountainCar(gravity=CHANGED_GRAVITY)


def mountaincar_pothole() -> ContinuousTask:
    """MountainCar, -1 per step and -4 more in position cell 4 (``[-0.4, -0.2)``): the truth is
    in the basis."""
    return ContinuousTask(
        name="mountaincar-pothole",
        env=MountainCar(),
        true_reward=cell_reward(POTHOLE_CELL, POTHOLE_COST),
        features=position_cells(),
        planner=PLANNER,
        horizon=200,
        changed_env=_changed(),
        truth_in_basis=True,
        description="MountainCar, -1 per step and -4 more where -0.4 <= position < -0.2",
    )


def mountaincar_lefthill() -> ContinuousTask:
    """MountainCar, -1 per step and -4 more where position < -0.9: not in the basis (the cell
    edges are at -1.0 and -0.8); :mod:`irlkit.tasks.reference` finds its best representable
    reward."""
    return ContinuousTask(
        name="mountaincar-lefthill",
        env=MountainCar(),
        true_reward=left_hill_reward,
        features=position_cells(),
        planner=PLANNER,
        horizon=200,
        changed_env=_changed(),
        truth_in_basis=False,
        description="MountainCar, -1 per step and -4 more where position < -0.9",
    )


def _seals_reward(states: FloatArray) -> FloatArray:
    return np.full(np.asarray(states).shape[0], -1.0)


def seals_mountaincar() -> ContinuousTask:
    """seals' ``MountainCar-v0``: -1 per step, the goal an absorbing state with reward 0, every
    episode 200 steps (``fixed_horizon``): no episode end leaks the reward."""
    return ContinuousTask(
        name="seals-mountaincar",
        env=MountainCar(),
        true_reward=_seals_reward,
        features=position_cells(),
        planner=PLANNER,
        horizon=200,
        fixed_horizon=True,
        changed_env=_changed(),
        truth_in_basis=True,
        description="seals/MountainCar-v0: -1 per step, absorbing goal worth 0, 200 steps",
    )
