"""Value iteration on a grid model for any state reward (or the env's own step reward)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.sparse as sp

from irlkit._compiled import resolve_backend
from irlkit._progress import ProgressBar
from irlkit.envs.base import FloatArray
from irlkit.planning.model import GridModel, RewardFn
from irlkit.planning.policy import GridPolicy

__all__ = ["PlanResult", "bellman_backup", "plan"]


@dataclass(frozen=True, eq=False)
class PlanResult:
    """Result of :func:`plan`.

    Attributes:
        values: ``(N,)`` optimal node values. q: ``(A, N)`` node action values.
        policy: the greedy :class:`GridPolicy`. iterations: sweeps used.
        bellman_residual: ``max |max_a Q(V) - V|`` over the nodes at the returned ``values``.
    """

    values: FloatArray
    q: FloatArray
    policy: GridPolicy
    iterations: int
    bellman_residual: float

    def value_at(self, states: FloatArray) -> FloatArray:
        """``(B,)`` interpolated optimal values at ``states``."""
        return self.policy.grid.interpolate(self.values, states)


def bellman_backup(
    T: sp.csr_matrix, reward: FloatArray, V: FloatArray, gamma: float, n_actions: int
) -> FloatArray:
    """``(A, N)`` one backup ``reward + gamma * (T @ V)``; ``reward`` is ``(N,)`` or ``(A, N)``."""
    return reward + gamma * (T @ V).reshape(n_actions, -1)


def plan(
    model: GridModel,
    reward: RewardFn | Literal["task"] = "task",
    gamma: float = 0.99,
    tol: float = 1e-6,
    max_iterations: int = 100_000,
    progress: bool = False,
    initial_values: FloatArray | None = None,
) -> PlanResult:
    """Optimal values and the greedy policy of ``model`` under ``reward`` by value iteration.

    Args:
        model: a :class:`GridModel`.
        reward: a state reward ``(B, n) -> (B,)`` paid for the state occupied, or ``"task"`` for
            the env's own step reward (-1 per step until termination for MountainCar/Acrobot).
            Either is zeroed at ``model.terminal_nodes``, so their values and Q are exactly 0.
        gamma: discount in ``(0, 1]``; with 1 the task must end from every node (shortest path).
        tol: stop when a sweep changes no value by more than ``tol`` (sup norm).
        max_iterations: sweeps allowed; ``RuntimeError`` if not converged by then.
        progress: show a rich progress bar.
        initial_values: ``(N,)`` finite values to start value iteration from (zeroed at the
            terminal nodes, as the reward is), e.g. the values of the plan of a nearby reward;
            None starts from 0. Value iteration converges to the same fixed point ``V*`` from
            any start (for ``gamma < 1`` the sweep is a contraction in the sup norm; with
            ``gamma = 1`` under the same condition as from 0) and stops at the same test, a
            sweep that changes no value by more than ``tol``, so either way the values are
            within ``gamma * tol / (1 - gamma)`` of ``V*`` (for ``gamma < 1``), and within twice
            that of each other; a start close to ``V*`` takes fewer sweeps. The sweeps are
            deterministic, so the same start gives the same plan, bit for bit.
    """
    _check_plan_args(gamma, tol, max_iterations)
    return _plan_rewards(
        model, _node_reward(model, reward), gamma, tol, max_iterations, progress,
        initial_values=initial_values,
    )  # fmt: skip


def _check_plan_args(gamma: float, tol: float, max_iterations: int) -> None:
    if not 0.0 < gamma <= 1.0:
        raise ValueError(f"gamma must be in (0, 1]; got {gamma}")
    if tol <= 0:
        raise ValueError(f"tol must be > 0; got {tol}")
    if max_iterations < 1:
        raise ValueError(f"max_iterations must be >= 1; got {max_iterations}")


def _node_reward(model: GridModel, reward: RewardFn | Literal["task"]) -> FloatArray:
    """``(N,)`` or ``(A, N)``: what :func:`plan` pays at the nodes (0 at terminal nodes)."""
    if isinstance(reward, str):
        if reward != "task":
            raise ValueError(f"reward must be a function of states or 'task'; got {reward!r}")
        R = model.step_reward
    else:
        R = model.state_reward(reward)
    if model.terminal_nodes is not None and np.any(model.terminal_nodes):
        R = np.where(model.terminal_nodes, 0.0, R)  # (N,) or (A, N): terminal states pay nothing
    return R


def _start_values(model: GridModel, initial_values: FloatArray | None) -> FloatArray:
    """``(N,)`` the first values of value iteration: 0, or a checked copy of ``initial_values``
    with 0 at the terminal nodes."""
    N = model.n_nodes
    if initial_values is None:
        return np.zeros(N)
    V = np.array(initial_values, dtype=np.float64)  # a copy: the caller's array is left alone
    if V.shape != (N,):
        raise ValueError(
            f"initial_values has shape {V.shape}; the model has {N} nodes, so ({N},) is expected"
        )
    bad = np.flatnonzero(~np.isfinite(V))
    if bad.size:
        raise ValueError(
            f"initial_values must be finite; {bad.size} entries are not (the first at node "
            f"{int(bad[0])}: {V[bad[0]]})"
        )
    if model.terminal_nodes is not None:
        V[np.asarray(model.terminal_nodes, dtype=bool)] = 0.0
    return V


def _plan_rewards(
    model: GridModel,
    R: FloatArray,
    gamma: float,
    tol: float,
    max_iterations: int,
    progress: bool,
    initial_values: FloatArray | None = None,
    threads: int | None = None,
) -> PlanResult:
    """:func:`plan`'s value iteration for the node rewards ``R`` of :func:`_node_reward`, from
    ``initial_values`` (:func:`_start_values`), the compiled sweeps in ``threads`` threads
    (default :func:`irlkit._compiled.thread_count`; 1 for a caller that is one of several
    threads planning at once, such as :func:`~irlkit.planning.plan_many`'s), the same bits."""
    T, A = model.transitions, model.n_actions
    V = _start_values(model, initial_values)
    sweep = None  # the compiled sweep, threaded (the same bits), or None: the numpy one below
    if resolve_backend() == "numba" and model.n_nodes < 2**32:
        from irlkit._planning_kernels import ValueSweep

        sweep = ValueSweep(T, R, gamma, A, threads=threads)
    it, delta = 0, np.inf
    converged = False
    bar = ProgressBar(progress, "value iteration")
    spare = np.empty_like(V) if sweep is not None else None  # the compiled sweeps' two buffers
    try:
        for it in range(1, max_iterations + 1):  # noqa: B007 - the sweep count is reported
            if sweep is not None:
                V_new, delta = sweep(V, out=spare)
                spare = V  # the last values, written over by the sweep after this one
            else:
                V_new = bellman_backup(T, R, V, gamma, A).max(axis=0)
                delta = float(np.max(np.abs(V_new - V)))
            V = V_new
            bar.step(f"value iteration (change {delta:.2e})")
            if delta <= tol:
                converged = True
                break
    finally:
        bar.close()
    if not converged:
        raise RuntimeError(
            f"value iteration did not converge in {max_iterations} sweeps (last change {delta:.3g})"
        )
    q = bellman_backup(T, R, V, gamma, A)
    residual = float(np.max(np.abs(q.max(axis=0) - V)))
    return PlanResult(
        values=V,
        q=q,
        policy=GridPolicy(model.grid, q),
        iterations=it,
        bellman_residual=residual,
    )
