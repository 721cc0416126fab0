"""The value basis of a node policy on the planner's grid model, its action values, and their
interpolation at states (what the grid likelihood's logit is built from)."""

from __future__ import annotations

from typing import Any

import numpy as np

from irlkit._arrays import FloatArray
from irlkit._compiled import resolve_backend
from irlkit.irl.likelihood.cross_validation import using_reference

__all__ = ["basis_solver", "grid_basis_q", "grid_basis_values", "interpolate_basis_q"]


def basis_solver(grid: Any) -> str:
    """How :func:`grid_basis_values` solves on ``grid``: BiCGSTAB on every grid of more than
    :data:`~irlkit.planning.evaluation.LU_MAX_DIMS` dimensions, whatever its size, else
    :func:`~irlkit.planning.evaluation.solver_for`'s choice (the sparse LU). The value basis
    has a right-hand side per basis function (144 on Acrobot), started from the last policy's
    basis, and on a 4-D grid the LU's factorisation alone, one per policy, takes longer than
    those iterative solves even on the small grids where :func:`solver_for` picks it
    (``benchmarks/bench_default_fit.py --grid 9``)."""
    from irlkit.planning.evaluation import LU_MAX_DIMS, solver_for

    return "bicgstab" if len(grid.shape) > LU_MAX_DIMS else solver_for(grid)


def grid_basis_values(
    model: Any,
    features: Any,
    policy: FloatArray,
    *,
    gamma: float,
    rtol: float = 1e-10,
    guess: FloatArray | None = None,
) -> FloatArray:
    """``(N, d)``: the value basis ``V_b = phi + gamma T_pi V_b`` at the nodes of a
    ``GridModel`` under a node policy, by the one policy-evaluation solve of
    :class:`irlkit.planning.evaluation.PolicyEvaluation`: a sparse LU, or on grids of more than
    two dimensions (:func:`basis_solver`) BiCGSTAB per basis function to relative residual
    ``rtol``, started from ``guess`` (``(N, d)``, e.g. the basis under the last policy) when
    given; RuntimeError if it fails. ``policy`` is ``(N,)`` actions or ``(A, N)``
    probabilities. Terminal nodes pay nothing (``phi = 0`` there). BiCGSTAB solves every basis
    function at once (the compiled solver of :mod:`irlkit.planning._bicgstab`), or one after
    another by SciPy's within
    :func:`~irlkit.irl.likelihood.cross_validation.reference_computations`."""
    from irlkit.planning.evaluation import PolicyEvaluation

    Phi = model.node_features(features)
    if guess is not None and np.shape(guess) != Phi.shape:
        raise ValueError(f"guess has shape {np.shape(guess)}; expected {Phi.shape}")
    backend = "numpy" if using_reference() else None
    solver: Any = basis_solver(model.grid)
    system = PolicyEvaluation(model, policy, gamma, rtol=rtol, solver=solver, backend=backend)
    return system.solve(Phi, guess=guess)


def grid_basis_q(
    model: Any,
    features: Any,
    policy: FloatArray,
    *,
    gamma: float,
    rtol: float = 1e-10,
    values: FloatArray | None = None,
) -> FloatArray:
    """``(A, N, d)``: the value basis's action values at the nodes of a ``GridModel`` under a
    node policy, ``Q_b(a, i) = phi(i) + gamma * (T V_b)(a N + i)``, ``V_b`` from
    :func:`grid_basis_values` (or ``values``, already computed for that policy). Terminal nodes
    pay nothing, so ``Q_b @ alpha`` is the planner's ``Q`` of the reward ``features @ alpha``
    under that policy. The compiled backup of :mod:`irlkit.planning._basis_q` computes it in
    threads, the same bits as the numpy expression (``IRLKIT_KERNELS=numpy``, or within
    :func:`~irlkit.irl.likelihood.cross_validation.reference_computations`)."""
    Vb = (
        grid_basis_values(model, features, policy, gamma=gamma, rtol=rtol)
        if values is None
        else values
    )
    Phi = model.node_features(features)
    A, N = model.n_actions, model.grid.n_nodes
    if resolve_backend() == "numba" and not using_reference():
        from irlkit.planning._basis_q import basis_backup

        return basis_backup(model.transitions.tocsr(), np.asarray(Vb), Phi, gamma)
    return np.asarray(Phi[None] + gamma * (model.transitions @ Vb).reshape(A, N, -1))


def interpolate_basis_q(grid: Any, qb: FloatArray, states: FloatArray) -> FloatArray:
    """``(M, A, d)``: ``qb`` ``(A, N, d)`` interpolated at ``states`` ``(M, n)`` with the
    planner's multilinear weights (the Q a :class:`~irlkit.planning.GridPolicy` acts on)."""
    idx, w = grid.weights(states)  # (M, C)
    return np.asarray(np.einsum("mc,amcd->mad", w, qb[:, idx, :]), dtype=np.float64)
