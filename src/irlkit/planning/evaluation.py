"""Exact policy evaluation on a grid model: ``(I - gamma T_pi) x = b``, solved one way for all.

Under a node policy ``pi`` (``(N,)`` actions, or ``(A, N)`` action probabilities) the nodes move
by ``T_pi = model.policy_transitions(pi)``, an ``(N, N)`` sub-stochastic matrix (its rows lose
the probability of terminating, and are zero at terminal nodes). Evaluating a node reward ``r``
(or several, the columns of an ``(N, k)`` array) solves::

    V = r + gamma T_pi V,        that is        (I - gamma T_pi) V = r,

and the discounted visitation ``D`` of a start distribution ``mu0`` solves the transposed system
``(I - gamma T_pi)^T D = mu0`` (``D = mu0 + gamma T_pi^T D``).

**The solver.** :class:`PolicyEvaluation` factors ``I - gamma T_pi`` once by SuperLU's sparse LU
and solves every right-hand side, and the transposed system, from that one factorisation, exactly
to rounding. The LU's fill-in grows quickly with the number of grid dimensions (a 4-D Acrobot grid
of 15^4 nodes needs gigabytes), so the LU is used on grids of at most :data:`LU_MAX_DIMS`
dimensions, and on grids of more dimensions of at most :data:`LU_MAX_NODES` nodes; the column
ordering is COLAMD (SuperLU's default) on grids of up to two dimensions and minimum degree on
``A^T + A`` on grids of more, where it leaves fewer nonzeros in ``L + U``. On larger grids of more
dimensions each right-hand side is solved by BiCGSTAB (Krylov, matrix-free but for the sparse
matrix itself) to the relative residual ``rtol``, started from ``guess`` when one is given (e.g.
the solution under the previous policy); if it does not converge, ``RuntimeError``. The
right-hand sides are solved together, in groups of columns run in threads, by the compiled
BiCGSTAB of :mod:`irlkit.planning._bicgstab` (SciPy's recurrences, column by column: the same
solutions to ``rtol``), or one after another by SciPy's with ``backend="numpy"``. The choice is
made here only (:func:`solver_for`), for every caller.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import SuperLU, bicgstab, splu

from irlkit._compiled import resolve_backend
from irlkit.envs.base import FloatArray
from irlkit.planning.grid import Grid
from irlkit.planning.model import GridModel, RewardFn

__all__ = [
    "LU_MAX_DIMS",
    "LU_MAX_NODES",
    "PolicyEvaluation",
    "evaluate_policy",
    "lu_ordering",
    "solver_for",
]

#: Grids of at most this many dimensions are always solved by the sparse LU.
LU_MAX_DIMS = 2
#: Grids of more dimensions are solved by the sparse LU when they have at most this many nodes
#: (a 10^4 grid), else by BiCGSTAB.
LU_MAX_NODES = 10_000

Solver = Literal["lu", "bicgstab"]


def solver_for(grid: Grid) -> Solver:
    """``"lu"`` or ``"bicgstab"``: how :class:`PolicyEvaluation` solves on ``grid`` (module
    docstring)."""
    if len(grid.shape) <= LU_MAX_DIMS or grid.n_nodes <= LU_MAX_NODES:
        return "lu"
    return "bicgstab"


def lu_ordering(grid: Grid) -> str:
    """SuperLU's column ordering (``permc_spec``) of the LU on ``grid``: ``"COLAMD"`` on grids of
    up to two dimensions, ``"MMD_AT_PLUS_A"`` (minimum degree on ``A^T + A``) above."""
    return "COLAMD" if len(grid.shape) <= 2 else "MMD_AT_PLUS_A"


class PolicyEvaluation:
    """The system ``(I - gamma T_pi) x = b`` of one node policy on a grid model, ready for any
    right-hand side (the solver of the module docstring).

    Args:
        model: the :class:`~irlkit.planning.GridModel`.
        policy: ``(N,)`` node actions or ``(A, N)`` node action probabilities.
        gamma: discount in ``(0, 1]``; with 1 every node must reach termination under ``policy``
            (else the system is singular: ``RuntimeError`` from the LU).
        rtol: BiCGSTAB's relative residual (unused by the LU).
        solver: ``"lu"`` or ``"bicgstab"`` to override :func:`solver_for` (tests, comparisons).
        backend: BiCGSTAB's implementation: ``"numba"`` (the compiled one of
            :mod:`irlkit.planning._bicgstab`, every right-hand side at once in column groups
            run in threads) or ``"numpy"`` (SciPy's ``bicgstab``, one right-hand side after
            another: the reference); None: :func:`irlkit._compiled.resolve_backend`.

    Attributes: ``matrix`` (``(N, N)`` CSR, ``I - gamma T_pi``), ``solver``, ``backend``,
    ``ordering`` (the LU's ``permc_spec``), ``n_nodes``.
    """

    def __init__(
        self,
        model: GridModel,
        policy: FloatArray,
        gamma: float,
        *,
        rtol: float = 1e-10,
        solver: Solver | None = None,
        backend: str | None = None,
    ) -> None:
        if not 0.0 < float(gamma) <= 1.0:
            raise ValueError(f"gamma must be in (0, 1]; got {gamma}")
        if not float(rtol) > 0.0:
            raise ValueError(f"rtol must be > 0; got {rtol}")
        if solver not in (None, "lu", "bicgstab"):
            raise ValueError(f"solver must be 'lu', 'bicgstab' or None; got {solver!r}")
        self.n_nodes = model.n_nodes
        P = model.policy_transitions(policy)  # checks the policy's shape
        self.matrix: sp.csr_matrix = sp.identity(self.n_nodes, format="csr") - float(gamma) * P
        self.solver: Solver = solver_for(model.grid) if solver is None else solver
        self.ordering = lu_ordering(model.grid)
        self.rtol = float(rtol)
        self.backend = resolve_backend(backend)
        self._lu: SuperLU | None = None

    def _factor(self) -> SuperLU:
        """The sparse LU of :attr:`matrix`, factored on first use."""
        if self._lu is None:
            try:
                self._lu = splu(self.matrix.tocsc(), permc_spec=self.ordering)
            except RuntimeError as err:  # SuperLU: "Factor is exactly singular"
                raise RuntimeError(
                    f"I - gamma T_pi is singular ({err}): with gamma = 1 some node never "
                    "terminates under the policy"
                ) from None
        return self._lu

    def check(self, name: str, b: FloatArray) -> FloatArray:
        """``b`` as float64 ``(N,)`` or ``(N, k)``, finite, or a ``ValueError`` naming it."""
        arr = np.asarray(b, dtype=np.float64)
        if arr.ndim not in (1, 2) or arr.shape[0] != self.n_nodes:
            raise ValueError(
                f"{name} has shape {arr.shape}; expected ({self.n_nodes},) or ({self.n_nodes}, k)"
            )
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} has NaN or infinite entries")
        return arr

    def solve(
        self, b: FloatArray, *, transpose: bool = False, guess: FloatArray | None = None
    ) -> FloatArray:
        """``x`` with ``(I - gamma T_pi) x = b`` (``transpose``: ``(I - gamma T_pi)^T x = b``),
        for ``b`` of shape ``(N,)`` or ``(N, k)`` (``x`` has its shape). ``guess`` (``b``'s shape)
        starts BiCGSTAB; the LU ignores it."""
        rhs = self.check("b", b)
        if guess is not None and np.shape(guess) != rhs.shape:
            raise ValueError(f"guess has shape {np.shape(guess)}; expected {rhs.shape}")
        if self.solver == "lu":
            x = self._factor().solve(rhs, trans="T" if transpose else "N")
            return np.asarray(x, dtype=np.float64)
        M = self.matrix.T.tocsr() if transpose else self.matrix
        cols = rhs.reshape(self.n_nodes, -1)
        start = None if guess is None else np.asarray(guess, np.float64).reshape(cols.shape)
        if self.backend == "numba":
            from irlkit.planning._bicgstab import block_bicgstab

            out, info, _ = block_bicgstab(M, cols, start, self.rtol, 10 * self.n_nodes)
            bad = np.flatnonzero(info != 0)
            if bad.size:
                j = int(bad[0])
                raise RuntimeError(
                    f"BiCGSTAB did not converge for right-hand side {j} (info {int(info[j])}, "
                    f"rtol {self.rtol:g})"
                )
            return np.asarray(out.reshape(rhs.shape), dtype=np.float64)
        out = np.zeros_like(cols)
        for j in range(cols.shape[1]):  # one Krylov solve per right-hand side
            if not np.any(cols[:, j]):
                continue  # the solution of a zero right-hand side is zero
            x0 = None if start is None else start[:, j]
            out[:, j], info = bicgstab(
                M, cols[:, j], x0=x0, rtol=self.rtol, atol=0.0, maxiter=10 * self.n_nodes
            )
            if info != 0:
                raise RuntimeError(
                    f"BiCGSTAB did not converge for right-hand side {j} (info {info}, rtol "
                    f"{self.rtol:g})"
                )
        return out.reshape(rhs.shape)


def evaluate_policy(
    model: GridModel,
    policy: FloatArray,
    reward: RewardFn | FloatArray,
    gamma: float,
    *,
    rtol: float = 1e-10,
    guess: FloatArray | None = None,
) -> FloatArray:
    """The values ``V = r + gamma T_pi V`` of a node policy at the nodes of ``model``.

    ``reward`` is a state reward ``(B, n) -> (B,)`` (evaluated at the nodes), or node rewards
    ``(N,)`` or ``(N, k)`` (``k`` rewards at once, e.g. a feature basis); either is zeroed at the
    terminal nodes, which pay nothing (as :func:`~irlkit.planning.plan` does). Returns ``(N,)``
    or ``(N, k)``. ``policy``, ``gamma``, ``rtol``: :class:`PolicyEvaluation`; ``guess``: its
    :meth:`~PolicyEvaluation.solve`.
    """
    system = PolicyEvaluation(model, policy, gamma, rtol=rtol)
    r = system.check("reward", model.state_reward(reward) if callable(reward) else reward)
    if model.terminal_nodes is not None and np.any(model.terminal_nodes):
        term = np.asarray(model.terminal_nodes, dtype=bool)
        r = np.where(term if r.ndim == 1 else term[:, None], 0.0, r)
    return system.solve(r, guess=guess)
