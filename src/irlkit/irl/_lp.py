"""The one place irlkit builds and solves linear programs: HiGHS through scipy, always checked."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.optimize import linprog

from irlkit._arrays import FloatArray

__all__ = [
    "HIGHS_METHODS",
    "FloatArray",
    "LPError",
    "LPSolution",
    "max_violation",
    "solve_lp",
]


#: HiGHS methods accepted by :func:`solve_lp`.
HIGHS_METHODS = ("highs", "highs-ds", "highs-ipm")


class LPError(RuntimeError):
    """The solver did not return an optimal point (infeasible, unbounded, or failed)."""


@dataclass(frozen=True)
class LPSolution:
    """An optimal point of ``max c @ x`` s.t. ``A_ub x <= b_ub``, ``A_eq x = b_eq``, bounds.

    Attributes:
        x: the optimal point.
        objective: ``c @ x`` (for the maximisation).
        status: HiGHS's status message.
        max_violation: the largest violation of any constraint or bound at ``x`` (the certificate).
    """

    x: FloatArray
    objective: float
    status: str
    max_violation: float


def max_violation(
    x: FloatArray,
    *,
    A_ub: sp.spmatrix | FloatArray | None = None,
    b_ub: FloatArray | None = None,
    A_eq: sp.spmatrix | FloatArray | None = None,
    b_eq: FloatArray | None = None,
    lower: FloatArray | None = None,
    upper: FloatArray | None = None,
) -> float:
    """The largest amount by which ``x`` violates any inequality, equality or bound (0 if none)."""
    worst = 0.0
    if A_ub is not None and b_ub is not None and len(b_ub):
        worst = max(worst, float(np.max(A_ub @ x - b_ub)))
    if A_eq is not None and b_eq is not None and len(b_eq):
        worst = max(worst, float(np.max(np.abs(A_eq @ x - b_eq))))
    if lower is not None:
        finite = np.isfinite(lower)
        if finite.any():
            worst = max(worst, float(np.max(lower[finite] - x[finite])))
    if upper is not None:
        finite = np.isfinite(upper)
        if finite.any():
            worst = max(worst, float(np.max(x[finite] - upper[finite])))
    return max(worst, 0.0)


def solve_lp(
    c: FloatArray,
    *,
    lower: FloatArray,
    upper: FloatArray,
    A_ub: sp.spmatrix | None = None,
    b_ub: FloatArray | None = None,
    A_eq: sp.spmatrix | None = None,
    b_eq: FloatArray | None = None,
    method: str = "highs",
    time_limit: float | None = None,
) -> LPSolution:
    """Maximise ``c @ x`` with HiGHS, every variable bounded explicitly by ``lower``/``upper``.

    ``lower``/``upper`` are required (use ``-inf``/``inf`` for a free side) so that scipy's
    default ``bounds=(0, None)`` can never apply by accident. Raises :class:`LPError` unless
    HiGHS reports an optimal solution.
    """
    c = np.asarray(c, dtype=np.float64)
    n = c.shape[0]
    lower = np.asarray(lower, dtype=np.float64)
    upper = np.asarray(upper, dtype=np.float64)
    if lower.shape != (n,) or upper.shape != (n,):
        raise ValueError(f"bounds must have shape ({n},); got {lower.shape} and {upper.shape}")
    if np.any(lower > upper):
        i = int(np.argmax(lower > upper))
        raise ValueError(f"variable {i} has lower bound {lower[i]} above upper bound {upper[i]}")
    if method not in HIGHS_METHODS:
        raise ValueError(f"method must be one of {HIGHS_METHODS}; got {method!r}")
    bounds = np.column_stack([lower, upper])  # +-inf marks a free side
    options: dict[str, float | bool] = {"presolve": True}
    if time_limit is not None:
        options["time_limit"] = float(time_limit)
    res = linprog(
        -c,
        A_ub=A_ub,
        b_ub=b_ub,
        A_eq=A_eq,
        b_eq=b_eq,
        bounds=bounds,
        method=method,
        options=options,
    )
    if res.status != 0 or res.x is None:
        raise LPError(f"HiGHS did not find an optimum (status {res.status}): {res.message}")
    x = np.asarray(res.x, dtype=np.float64)
    viol = max_violation(x, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq, lower=lower, upper=upper)
    return LPSolution(x=x, objective=float(c @ x), status=str(res.message), max_violation=viol)
