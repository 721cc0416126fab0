"""MountainCar tasks with a true reward of their own: the pothole, the left hill, seals' fixed
horizon.

Every task fits over the basis ``irlkit run --demos`` uses on MountainCar: the nine step bases
of eq. 14 over position (:func:`position_cells`, cells of width 0.2 on ``[-1.2, 0.6]``; a feature
is 0 inside its cell and -1 outside, so the nine sum to -8 everywhere on the track and the
constant is in their span). The changed-dynamics variant of each is the same car with a
weaker engine (:data:`CHANGED_FORCE`).
"""

from __future__ import annotations

import numpy as np

from irlkit.envs import MountainCar
from irlkit.envs.base import FloatArray
from irlkit.envs.mountaincar import FORCE
from irlkit.features import StepGrid
from irlkit.planning.spec import PlannerSpec
from irlkit.rewards import LinearReward
from irlkit.tasks.base import ContinuousTask

__all__ = [
    "CHANGED_FORCE",
    "LEFT_HILL",
    "LEFT_HILL_COST",
    "LEFT_HILL_REFERENCE",
    "POTHOLE_CELL",
    "POTHOLE_COST",
    "cell_reward",
    "costs_reward",
    "left_hill_reward",
    "mountaincar_lefthill",
    "mountaincar_pothole",
    "position_cells",
    "seals_mountaincar",
]

#: The pothole's cell among the nine: cell 4 is ``[-0.4, -0.2)``, just right of the starts,
#: which every car crosses on its run for the flag. Measured (planner 150x150, 1,000 starts of
#: seed 0, 200 steps): the planner under the truth returns -119.3, spending 4.7 steps in the
#: cell in one pass (its episodes 2.5 steps longer); the planner under the constant -1 returns
#: -144.7 (21% less), spending 11.7 steps there in 1.6 passes, as it rocks through it from the
#: start. A pothole in any other cell costs the constant's plan less than 9% of the optimum
#: (``scripts/task_separation.py`` measures the chosen one).
POTHOLE_CELL = 4
#: The pothole's extra cost per step spent in its cell (on top of -1 per step).
POTHOLE_COST = 4.0
#: The left hill: an extra cost per step where position < ``LEFT_HILL``.
LEFT_HILL = -0.9
LEFT_HILL_COST = 4.0
#: The left hill's reference, its best representable reward: ``-1`` per step and ``-c0``,
#: ``-c1`` more in cells 0 and 1 (``[-1.2, -1.0)``, ``[-1.0, -0.8)``), ``(c0, c1)`` the pair
#: of ``{0, 1, 2, 3, 4, 6, 8}^2`` whose planned policy has the highest true return from the
#: judge's 1,000 starts (seed 0), ties to the smallest ``c0 + c1``, then ``c0``
#: (:func:`irlkit.tasks.reference.best_cell_costs`, checked in tests/test_tasks_reference.py).
#: Measured: (3, 3) returns -119.3 against the optimum's -100.5 and the constant's -139.7, 52%
#: of the gap; the L2 projection of the truth on the cells, (4, 2), returns -120.9.
LEFT_HILL_REFERENCE = (3.0, 3.0)
#: The changed dynamics of every MountainCar task: an engine 10% weaker than Gymnasium's.
#: Measured (1,000 starts, seed 0): the truth's planner of the original car, run on it,
#: returns -150.5 against -139.8 for the planner re-planned there on the pothole (8% less),
#: -158.4 against -128.5 on the left hill (23%), -119.5 against -111.3 on seals' (7%); the
#: constant null loses 34%, 29% and 80% of the optimum there. The clone of the planner's 20
#: episodes (three clones, 500 starts) falls 60%, 82% and 23% below the re-planned truth there
#: (-222 against -139 on the pothole), so the weaker engine tests a reward over a policy on
#: every MountainCar task (``scripts/task_separation.py``). On the planner's own 150^2 grid
#: only: on ``irlkit bench --quick``'s 60^2 the re-planned truth misses the flag there (-214
#: against the constant's -196 on the pothole) and the changed dynamics do not separate. An
#: engine 20% stronger (0.0012) does not separate either (-99.2 against the constant's -98.8),
#: nor does one 15% weaker. (Gravity 20% stronger, tried first, leaves the flag out of reach in
#: 200 steps: every policy returns about -205.)
CHANGED_FORCE = 0.9 * FORCE
#: The planner on every MountainCar task (the planner expert's grid, the whole box).
PLANNER = PlannerSpec(grid_shape=(150, 150), gamma=0.99)


def position_cells() -> StepGrid:
    """The nine step bases over position (eq. 14), as ``irlkit run --demos`` builds them."""
    return StepGrid.from_bounds((-1.2,), (0.6,), 9, dims=(0,))


def costs_reward(costs: FloatArray, features: StepGrid | None = None) -> LinearReward:
    """``-1`` per step plus ``-costs[k]`` more in step cell ``k``, as a reward in the basis.

    With ``phi_k = 0`` inside cell ``k`` and -1 outside, ``1[s in cell k] = phi_k + 1`` and
    ``sum_k phi_k = -(K - 1)`` on the track, so ``-1 - sum_k c_k 1[cell k] = sum_k (-c_k +
    (1 + sum_j c_j) / (K - 1)) phi_k``.
    """
    phi = position_cells() if features is None else features
    c = np.asarray(costs, dtype=np.float64)
    if c.shape != (phi.n_features,) or not np.all(np.isfinite(c)):
        raise ValueError(f"costs must be {phi.n_features} finite values; got shape {c.shape}")
    return LinearReward(phi, -c + (1.0 + c.sum()) / (phi.n_features - 1))


def cell_reward(cell: int, cost: float, features: StepGrid | None = None) -> LinearReward:
    """``-1`` per step plus ``-cost`` more in step cell ``cell`` (:func:`costs_reward`)."""
    phi = position_cells() if features is None else features
    K = phi.n_features
    if not 0 <= cell < K:
        raise ValueError(f"cell must be in 0..{K - 1}; got {cell}")
    costs = np.zeros(K)
    costs[cell] = cost
    return costs_reward(costs, phi)


def left_hill_reward(states: FloatArray) -> FloatArray:
    """``(B,)``: -1 per step, ``-LEFT_HILL_COST`` more where position < ``LEFT_HILL``."""
    x = np.asarray(states, dtype=np.float64)
    return np.where(x[:, 0] < LEFT_HILL, -1.0 - LEFT_HILL_COST, -1.0)


def _changed() -> MountainCar:
    return MountainCar(force=CHANGED_FORCE)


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
        reference_reward=costs_reward(np.r_[LEFT_HILL_REFERENCE, np.zeros(7)]),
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
