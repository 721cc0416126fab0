"""Value iteration on a regular grid over a continuous state box, for any reward: the planner.

The model of a batched env is built once (:meth:`GridModel.build`): every grid node is stepped
under every action with ``env.step`` and each successor is written as a multilinear interpolation
over the grid, giving one sparse matrix ``T`` of shape ``(A*N, N)`` (row ``a*N + i`` is node ``i``
under action ``a``). Successors that *terminate* get a zero row (terminal states are absorbing
with value 0), and so do nodes that are themselves terminal (``env.is_terminal``), whose value is
pinned to 0. Each value-iteration sweep under any reward is one sparse mat-vec::

    Q[a, i] = R(node_i) + gamma * (T @ V)[a*N + i],        V = max_a Q

``R`` is a reward on states, paid for the state occupied (the convention of :mod:`irlkit.mdp`).
``reward="task"`` plans for the env's own step reward instead (``Q = r(s, a) + gamma T V``).
Re-planning under a new reward reuses the model. Periodic dimensions (angles) wrap.
"""

from __future__ import annotations

import numpy as np

from irlkit.planning.cache import PlanCache, plan_many
from irlkit.planning.grid import Grid, interpolation_weights
from irlkit.planning.model import GridModel, RewardFn
from irlkit.planning.policy import GridPolicy
from irlkit.planning.value_iteration import PlanResult, bellman_backup, plan

__all__ = [
    "PLANNER_DEFAULTS",
    "Grid",
    "GridModel",
    "GridPolicy",
    "PlanCache",
    "PlanResult",
    "RewardFn",
    "bellman_backup",
    "interpolation_weights",
    "plan",
    "plan_many",
]

#: Default discretisation and discount of the planner expert per task (see :func:`planner_expert`).
#: MountainCar: 150x150 over the whole box (NR00 used 120x120). Acrobot: 21^4 with the velocity box
#: narrowed to +-8 and +-16 rad/s (states beyond are clipped to it when interpolating), which
#: plans better than the full +-4pi, +-9pi box at the same size. The continuous grid: 50x50 as in
#: NR00 section 5, successors averaged over sampled noise.
PLANNER_DEFAULTS: dict[str, dict[str, object]] = {
    "mountaincar": {"grid_shape": (150, 150), "gamma": 0.99},
    "acrobot": {
        "grid_shape": (21, 21, 21, 21),
        "low": (-np.pi, -np.pi, -8.0, -16.0),
        "high": (np.pi, np.pi, 8.0, 16.0),
        "gamma": 0.99,
    },
    "continuous-grid": {"grid_shape": (50, 50), "gamma": 0.9, "n_samples": 16},
}
