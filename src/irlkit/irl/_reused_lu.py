"""A sparse system solved with the LU of a nearby one: restarted GMRES preconditioned by it.

:class:`~irlkit.irl.GridMCEIRL`'s soft policy iteration solves ``(I - gamma T_pi) x = b`` for a
sequence of soft policies that differ less and less; on a 4-D grid one sparse LU costs about a
hundred of its triangular solves, so each system is first solved with the last LU made, and
factored itself only when that does not reach the residual asked for.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from irlkit._arrays import FloatArray

__all__ = ["REUSE_KRYLOV_STEPS", "REUSE_RTOL", "preconditioned_solve"]


#: GMRES steps of a solve preconditioned by an earlier policy's LU before the system is factored
#: itself (:class:`irlkit.irl.GridMCEIRL`; 0: every system factored).
REUSE_KRYLOV_STEPS = 30
#: The true relative residual ``||b - A x|| / ||b||`` a preconditioned solve must reach (the
#: LU's own is about 1e-15; the soft values' error is at most the condition number of
#: ``I - gamma T_pi``, ``(1 + gamma) / (1 - gamma)``, times it).
REUSE_RTOL = 1e-12


def preconditioned_solve(matrix: Any, lu: Any, b: FloatArray, transpose: bool) -> FloatArray | None:
    """``x`` with ``matrix x = b`` (``matrix^T x = b`` with ``transpose``) by restarted GMRES,
    preconditioned by ``lu`` (a SuperLU of a nearby matrix) and started from its solution; None
    when :data:`REUSE_KRYLOV_STEPS` steps leave a relative residual above :data:`REUSE_RTOL`."""
    from scipy.sparse.linalg import LinearOperator, gmres

    if REUSE_KRYLOV_STEPS < 1:
        return None
    trans = "T" if transpose else "N"
    A = matrix.T.tocsr() if transpose else matrix
    rhs = np.asarray(b, dtype=np.float64)
    norm = float(np.linalg.norm(rhs))
    if norm == 0.0:
        return np.zeros_like(rhs)
    M = LinearOperator(A.shape, matvec=lambda v: lu.solve(np.asarray(v), trans=trans))
    x0 = np.asarray(lu.solve(rhs, trans=trans), dtype=np.float64)
    if float(np.linalg.norm(rhs - A @ x0)) <= REUSE_RTOL * norm:
        return x0
    x, _ = gmres(
        A, rhs, x0=x0, M=M, rtol=REUSE_RTOL, atol=0.0, restart=REUSE_KRYLOV_STEPS, maxiter=1
    )
    x = np.asarray(x, dtype=np.float64)
    if not np.all(np.isfinite(x)) or float(np.linalg.norm(rhs - A @ x)) > REUSE_RTOL * norm:
        return None
    return x
