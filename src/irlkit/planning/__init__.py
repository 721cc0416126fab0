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
Re-planning under a new reward reuses the model. Periodic dimensions (angles, the env's
``periodic``) wrap; an env's own planner settings are its ``planner`` (a :class:`PlannerSpec`).

Modules: :mod:`~irlkit.planning.grid` (the grid and its interpolation),
:mod:`~irlkit.planning.model` (:class:`GridModel`), :mod:`~irlkit.planning.policy`
(:class:`GridPolicy`), :mod:`~irlkit.planning.value_iteration` (:func:`plan`),
:mod:`~irlkit.planning.cache` (:class:`PlanCache`, :func:`plan_many`),
:mod:`~irlkit.planning.evaluation` (:class:`PolicyEvaluation`, :func:`evaluate_policy`: the one
solve of ``(I - gamma T_pi) V = r``),
:mod:`~irlkit.planning.spec` (:class:`PlannerSpec`).
"""

from __future__ import annotations

from irlkit.planning.cache import PlanCache, plan_many
from irlkit.planning.evaluation import PolicyEvaluation, evaluate_policy
from irlkit.planning.grid import Grid, interpolation_weights
from irlkit.planning.model import GridModel, RewardFn
from irlkit.planning.policy import GridPolicy
from irlkit.planning.spec import PlannerSpec
from irlkit.planning.value_iteration import PlanResult, bellman_backup, plan

__all__ = [
    "Grid",
    "GridModel",
    "GridPolicy",
    "PlanCache",
    "PlanResult",
    "PlannerSpec",
    "PolicyEvaluation",
    "RewardFn",
    "bellman_backup",
    "evaluate_policy",
    "interpolation_weights",
    "plan",
    "plan_many",
]
