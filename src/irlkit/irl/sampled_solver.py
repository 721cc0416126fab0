"""A structured exact solver for the sampled-state LP (eq. 13): an interior point method, certified.

The LP of :mod:`irlkit.irl.eq13` is ``max_alpha f(alpha)`` with

    f(alpha) = sum_s min_r a_r @ alpha,   |alpha_i| <= 1,

where the rows ``a_r = c * beta_sk`` of state ``s`` run over its non-expert actions ``k`` and the
penalty pieces ``c in (1, penalty)``. Its dual is ``min ||g(y)||_1`` with ``g(y) = sum_r y_r a_r``
over ``y >= 0`` summing to 1 over each state's rows. Any ``alpha`` in the box and any such ``y``
therefore bracket the optimum exactly: ``f(alpha) <= OPT <= ||g(y)||_1`` (the certificate; the
point ``(alpha, b_s = min_r a_r @ alpha)`` is primal feasible by construction).

The solver is a primal-dual interior point method (Mehrotra predictor-corrector) written for this
LP. Each state's free ``b_s`` is eliminated in closed form, so every iteration factors one dense
``d x d`` matrix, a weighted Gram product over ``K = A - 1`` transformed rows per state built in
chunks (memory a small multiple of ``beta``). The per-state weights are combined pairwise and the
right-hand side relative to each state's heaviest row, which keeps both accurate when the weights
span many decades near the optimum. Iterations stop when the exact certificate's relative gap
``(upper - lower) / max(1, |lower|)`` reaches ``tol``; a polish step then solves, with HiGHS, the
small LP in which each state with one clearly active piece contributes a linear term and only
near-tied states keep their rows, and keeps the polished ``alpha`` (a vertex) when it is at least
as good; that LP's dual (solved too) tightens the upper bound. When ``alpha = 0`` is optimal (every
row tied: the method stalls there) the dual ``y`` is corrected towards ``g(y) = 0`` directly. If the
certified gap still exceeds ``require``, plain HiGHS solves the LP (``fallback``), and says so.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.sparse as sp

from irlkit._arrays import FloatArray, IntArray
from irlkit.irl._lp import LPError, solve_lp
from irlkit.irl.eq13 import ZERO_ROW_ATOL, SampledLPResult, check_beta, solve_sampled_lp
from irlkit.irl.ipm import (
    DEFAULT_CHUNK,
    _factor,
    _Frame,
    _ipm,
    _pieces,
    _rel_gap,
    _row_values,
    _schur,
    _step_bound,
    certificate_bounds,
    dual_bound,
    primal_value,
)

__all__ = [
    "SampledLPCertificate",
    "certificate_bounds",
    "dual_bound",
    "primal_value",
    "solve_sampled_structured",
]


@dataclass(frozen=True)
class SampledLPCertificate:
    """Exact optimality bounds for a solution of the sampled-state LP.

    Attributes:
        lower: ``f(alpha)`` of the returned ``alpha`` (a primal objective: OPT is at least this).
        upper: ``||g(y)||_1`` of the returned dual ``y`` (a dual objective: OPT is at most this).
        relative_gap: ``(upper - lower) / max(1, |lower|)``.
        max_violation: the largest violation of any row or bound at ``(alpha, b)``.
        iterations: interior point iterations taken.
        polished: True when the polish LP's vertex replaced the interior point ``alpha``.
        polish_states: states that kept their rows in the polish LP (0 when not run).
        fallback: True when the interior point gap stayed above ``require`` and plain HiGHS
            solved the LP instead: ``alpha`` and ``lower`` are then HiGHS's, ``upper`` is still
            the IPM's dual bound and ``relative_gap`` compares the two; when that bound is not
            valid (not finite, or below ``lower``) ``upper`` and ``relative_gap`` are ``inf``
            and the status says "uncertified".
    """

    lower: float
    upper: float
    relative_gap: float
    max_violation: float
    iterations: int
    polished: bool
    polish_states: int
    fallback: bool = False


def _polish(
    beta: FloatArray,
    coefs: FloatArray,
    alpha: FloatArray,
    rtol: float,
    max_states: int,
    rounds: int = 4,
) -> tuple[FloatArray | None, int, FloatArray | None]:
    """The vertex of the LP restricted to near-tied states (others as their active piece).

    Each state whose rows at ``alpha`` have a single one within ``rtol * ||a_r||_1`` of their
    minimum is fixed to that piece, a linear term; the rest keep every row. The restriction is a
    relaxation (a fixed piece is at least the minimum), so when every fixed piece is still the
    minimum at its optimum, that optimum solves the full LP. States whose fixed piece was wrong
    are released and the LP is solved again, up to ``rounds`` times. Returns ``(alpha, kept, y)``
    with ``y`` ``(m, J)`` the restriction's dual solution (fixed states one-hot on their piece, a
    dual point of the full LP), both None when the restriction grew beyond ``max_states`` or
    HiGHS failed.
    """
    m, K, d = beta.shape
    J = K * coefs.size
    kidx = np.repeat(np.arange(K), coefs.size)
    cj = np.tile(coefs, K)
    scale = np.abs(beta).sum(axis=2).max(axis=1) * coefs.max()  # (m,)
    rows = _row_values(beta @ alpha, coefs)
    low = rows.min(axis=1)
    near = rows - low[:, None] <= rtol * scale[:, None]
    keep = near.sum(axis=1) > 1
    piece = np.argmin(rows, axis=1)
    for _ in range(rounds):
        kept = np.flatnonzero(keep)
        if kept.size > max_states:
            return None, int(kept.size), None
        fixed = np.flatnonzero(~keep)
        c0 = np.einsum("m,md->d", cj[piece[fixed]], beta[fixed, kidx[piece[fixed]]])
        mk = kept.size
        a_rows = (beta[kept][:, kidx, :] * cj[None, :, None]).reshape(mk * J, d)
        owner = sp.csr_matrix(
            (np.ones(mk * J), (np.arange(mk * J), np.repeat(np.arange(mk), J))), shape=(mk * J, mk)
        )
        A_ub = sp.hstack([sp.csr_matrix(-a_rows), owner], format="csr")
        try:
            sol = solve_lp(
                np.concatenate([c0, np.ones(mk)]),
                lower=np.concatenate([np.full(d, -1.0), np.full(mk, -np.inf)]),
                upper=np.concatenate([np.full(d, 1.0), np.full(mk, np.inf)]),
                A_ub=A_ub,
                b_ub=np.zeros(mk * J),
            )
        except LPError:
            return None, int(mk), None
        cand = np.clip(sol.x[:d], -1.0, 1.0)
        rows = _row_values(beta @ cand, coefs)
        low = rows.min(axis=1)
        wrong = (~keep) & (rows[np.arange(m), piece] > low + 1e-12 * scale)
        if not wrong.any():
            return cand, int(mk), _restricted_dual(c0, a_rows, mk, J, m, kept, fixed, piece)
        keep |= wrong
    return None, int(np.count_nonzero(keep)), None


def _restricted_dual(
    g0: FloatArray,
    a_rows: FloatArray,
    mk: int,
    J: int,
    m: int,
    kept: IntArray,
    fixed: IntArray,
    piece: IntArray,
) -> FloatArray | None:
    """``min ||g0 + a_rows^T y||_1`` over per-state simplices ``y`` of the kept states (HiGHS).

    The dual of the restricted LP; with the fixed states one-hot on their pieces it is a point of
    the full dual, so its ``||g||_1`` is an exact upper bound. ``(m, J)`` or None if HiGHS fails.
    """
    d = g0.size
    n_y = mk * J
    At = sp.csr_matrix(a_rows.T)  # (d, n_y)
    eye = sp.identity(d, format="csr")
    A_ub = sp.vstack([sp.hstack([At, -eye]), sp.hstack([-At, -eye])], format="csr")
    owner = sp.csr_matrix(
        (np.ones(n_y), (np.repeat(np.arange(mk), J), np.arange(n_y))), shape=(mk, n_y)
    )
    A_eq = sp.hstack([owner, sp.csr_matrix((mk, d))], format="csr")
    try:
        sol = solve_lp(
            np.concatenate([np.zeros(n_y), -np.ones(d)]),
            lower=np.zeros(n_y + d),
            upper=np.full(n_y + d, np.inf),
            A_ub=A_ub,
            b_ub=np.concatenate([-g0, g0]),
            A_eq=A_eq,
            b_eq=np.ones(mk),
        )
    except LPError:
        return None
    y = np.zeros((m, J))
    y[fixed, piece[fixed]] = 1.0
    y[kept] = np.maximum(sol.x[:n_y].reshape(mk, J), 0.0)
    y[kept[y[kept].sum(axis=1) <= 0]] = 1.0  # never an empty simplex (HiGHS returned all zero)
    return y


@contextmanager
def _blas_limit(threads: int | None) -> Iterator[None]:
    """Limit BLAS to ``threads`` (through threadpoolctl when installed; else no change)."""
    if threads is None:
        yield
        return
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # optional: without it BLAS keeps its own thread count
        yield
        return
    with threadpool_limits(limits=int(threads), user_api="blas"):
        yield


def _dual_polish(beta: FloatArray, coefs: FloatArray, y: FloatArray, rounds: int = 3) -> FloatArray:
    """Move ``y`` (per-state simplex) towards ``g(y) = 0``, the dual certificate of ``OPT = 0``.

    When ``alpha = 0`` is optimal every row is active and the interior point method stalls near
    float64's limits. The correction ``dy_r = y_r (a_r - abar_s) @ lam`` keeps each state's sum,
    scales with ``y`` (so it keeps ``y >= 0`` for small steps) and changes ``g`` by ``M lam``,
    where ``M`` is the ``y``-weighted Gram matrix of :func:`_schur`; ``M lam = -g`` is solved.
    """
    m, K, d = beta.shape
    ar = np.arange(m)
    y = np.maximum(y, 0.0)
    y = y / y.sum(axis=1, keepdims=True)
    for _ in range(rounds):
        g = np.einsum("mk,mkd->d", y.reshape(m, K, -1) @ coefs, beta)
        fr = _Frame(y, np.argmax(y, axis=1), np.ones(m), y, np.zeros(d), np.zeros(d), (y, False))
        M = _schur(beta, coefs, fr, DEFAULT_CHUNK)
        M[np.diag_indices(d)] += 1e-14 * max(float(np.mean(np.diag(M))), 1e-300)
        lam = scipy.linalg.cho_solve(_factor(M), -g)
        t = _row_values(beta @ lam, coefs)
        dy = y * (t - np.sum(y * t, axis=1, keepdims=True))
        step = min(1.0, 0.99 * _step_bound(y, dy))
        y = np.maximum(y + step * dy, 0.0)
        y = y / y.sum(axis=1, keepdims=True)
    del ar
    return y


def solve_sampled_structured(
    beta: FloatArray,
    *,
    penalty: float = 2.0,
    tol: float = 1e-9,
    require: float = 1e-7,
    max_iter: int = 200,
    polish: bool = True,
    polish_rtol: float = 1e-7,
    max_polish_states: int = 4000,
    fallback: str | None = "highs-ipm",
    chunk: int = DEFAULT_CHUNK,
    blas_threads: int | None = 1,
    progress: bool = False,
) -> tuple[SampledLPResult, SampledLPCertificate]:
    """Solve eq. 13 for ``beta`` ``(n, A - 1, d)`` by the structured IPM (module docstring).

    Args:
        beta: the LP's coefficient vectors, as for :func:`~irlkit.irl.eq13.solve_sampled_lp`.
        penalty: the factor ``c`` of ``p(x) = min(x, c x)`` (``>= 1``).
        tol: the interior point method stops at this relative certificate gap.
        require: raise :class:`~irlkit.irl._lp.LPError` when the final gap is above this.
        max_iter: interior point iterations at most.
        polish: solve the near-tied restriction with HiGHS for an exact vertex.
        polish_rtol: rows within this (relative to the state's row norm) of the minimum count as
            tied when the restriction is built.
        max_polish_states: skip the polish when more states than this would keep their rows.
        fallback: the HiGHS method (``"highs-ipm"``, ``"highs-ds"``, ``"highs"``) that solves the
            plain LP when the certified gap stays above ``require`` (or is NaN); None raises
            instead. The fallback's answer is certified against the IPM's dual bound (see
            :class:`SampledLPCertificate`) and its gap is not checked against ``require``.
        chunk: states per block of the Gram product (temporaries about ``chunk * (A-1) d * 8`` B).
        blas_threads: BLAS threads during the solve (None: unchanged). One is the default: the
            ``d x d`` products are small, and a multithreaded BLAS spends more time
            synchronising than computing on them.
        progress: show a rich progress bar over iterations.

    Returns:
        The :class:`SampledLPResult` (``objective`` is ``f(alpha)``, the certificate's lower
        bound) and its :class:`SampledLPCertificate`.
    """
    beta = check_beta(beta, penalty)
    if not tol > 0 or not require > 0 or max_iter < 1 or chunk < 1:
        raise ValueError("tol and require must be > 0; max_iter and chunk must be >= 1")
    n = beta.shape[0]
    coefs = _pieces(float(penalty))
    used = np.any(np.abs(beta) > ZERO_ROW_ATOL, axis=(1, 2))
    idx = np.flatnonzero(used)
    m = idx.size
    if m == 0:
        return _no_constraint(beta, used, float(penalty))
    sub = beta[idx] if m < n else beta
    scaled = sub / float(np.max(np.abs(sub)))
    with _blas_limit(blas_threads):
        alpha, lower, upper, iters = _ipm_bounds(
            sub, scaled, coefs, float(penalty), tol=tol, max_iter=max_iter, chunk=chunk,
            progress=progress,
        )  # fmt: skip
        polished, kept = False, 0
        if polish:
            alpha, lower, upper, polished, kept = _polished(
                sub, scaled, coefs, float(penalty), alpha, lower, upper, rtol=polish_rtol,
                max_states=max_polish_states,
            )  # fmt: skip
    gap = ipm_gap = _rel_gap(lower, upper)  # the IPM's own gap, for the status message
    used_fallback, certified = False, True
    if not gap <= require:  # NaN (a broken bound) falls back too
        if fallback is None:
            raise LPError(
                f"structured solver stopped at relative gap {gap:.3g} > {require:.3g} after "
                f"{iters} iterations (lower {lower:.10g}, upper {upper:.10g})"
            )
        alpha, lower, upper, gap, certified = _fall_back(beta, sub, penalty, fallback, upper)
        used_fallback = True
    status = _status(iters, gap, polished, ipm_gap, fallback if used_fallback else None, certified)
    result = _result(beta, used, coefs, alpha, lower, float(penalty), status)
    cert = SampledLPCertificate(
        lower=lower,
        upper=upper,
        relative_gap=gap,
        max_violation=result.max_violation,
        iterations=iters,
        polished=polished,
        polish_states=kept,
        fallback=used_fallback,
    )
    return result, cert


def _status(
    iters: int, gap: float, polished: bool, ipm_gap: float, fallback: str | None, certified: bool
) -> str:
    """The result's status: the IPM's iterations and certified relative ``gap``; or, where plain
    HiGHS (the method ``fallback``) answered, the gap ``ipm_gap`` the IPM stalled at and whether
    its dual bound still certifies HiGHS's answer."""
    if fallback is not None:
        bound = f"certified relative gap {gap:.2e}" if certified else "uncertified: no valid bound"
        return (
            f"optimal (plain HiGHS {fallback} after the IPM stalled at gap {ipm_gap:.2e}; {bound})"
        )
    vertex = ", polished vertex" if polished else ""
    return f"optimal (structured IPM, {iters} iterations, certified relative gap {gap:.2e}{vertex})"


def _result(
    beta: FloatArray,
    used: np.ndarray,
    coefs: FloatArray,
    alpha: FloatArray,
    objective: float,
    penalty: float,
    status: str,
) -> SampledLPResult:
    """The :class:`SampledLPResult` of ``alpha (d,)`` on ``beta (n, K, d)``: the margins, each
    used state's ``b_s`` (the minimum of its pieces; 0 for the others) and the largest violation
    of any row or bound at ``(alpha, b)``."""
    n, K, _ = beta.shape
    idx = np.flatnonzero(used)
    m = idx.size
    margins = beta @ alpha
    rows = _row_values(margins[idx], coefs)
    b = np.zeros(n)
    b[idx] = rows.min(axis=1)
    viol = max(float(np.max(b[idx][:, None] - rows)), float(np.max(np.abs(alpha))) - 1.0, 0.0)
    return SampledLPResult(
        alpha=alpha,
        objective=objective,
        margins=margins,
        b=b,
        used=used,
        n_states_used=int(m),
        n_states_dropped=int(n - m),
        n_rows=int(m * K * coefs.size),
        status=status,
        max_violation=viol,
        penalty=penalty,
    )


def _no_constraint(
    beta: FloatArray, used: np.ndarray, penalty: float
) -> tuple[SampledLPResult, SampledLPCertificate]:
    """The answer ``alpha = 0`` (exact, gap 0) when no state of ``beta (n, K, d)`` gave a
    constraint (``used (n,)`` all False)."""
    n, _, d = beta.shape
    alpha = np.zeros(d)
    result = SampledLPResult(
        alpha=alpha,
        objective=0.0,
        margins=beta @ alpha,
        b=np.zeros(n),
        used=used,
        n_states_used=0,
        n_states_dropped=int(n),
        n_rows=0,
        status="no state gave a constraint: alpha = 0",
        max_violation=0.0,
        penalty=penalty,
    )
    return result, SampledLPCertificate(0.0, 0.0, 0.0, 0.0, 0, False, 0)


def _ipm_bounds(
    sub: FloatArray,
    scaled: FloatArray,
    coefs: FloatArray,
    penalty: float,
    *,
    tol: float,
    max_iter: int,
    chunk: int,
    progress: bool,
) -> tuple[FloatArray, float, float, int]:
    """``(alpha (d,), lower, upper, iterations)``: the interior point method on
    ``scaled`` (``sub (m, K, d)``, the used states' rows, over its largest magnitude) and its
    exact certificate on ``sub``; where the gap stays above ``tol`` with 0 inside the bounds,
    ``alpha = 0`` and the dual corrected by :func:`_dual_polish` replace them when their gap
    is smaller."""
    d = sub.shape[2]
    alpha, y, _, _, iters = _ipm(scaled, coefs, tol, max_iter, chunk, progress)
    lower, upper = certificate_bounds(sub, alpha, y, penalty)
    if _rel_gap(lower, upper) > tol and lower <= 0.0 <= upper:  # alpha = 0 may be optimal
        lower0 = float(primal_value(sub, np.zeros(d), penalty).sum())  # exactly 0
        y0 = _dual_polish(scaled, coefs, y)
        upper0 = dual_bound(sub, y0, penalty)
        if _rel_gap(lower0, upper0) < _rel_gap(lower, upper):
            alpha, lower, y, upper = np.zeros(d), lower0, y0, upper0
    return alpha, lower, upper, iters


def _polished(
    sub: FloatArray,
    scaled: FloatArray,
    coefs: FloatArray,
    penalty: float,
    alpha: FloatArray,
    lower: float,
    upper: float,
    *,
    rtol: float,
    max_states: int,
) -> tuple[FloatArray, float, float, bool, int]:
    """``(alpha (d,), lower, upper, polished, kept)`` after :func:`_polish` from ``alpha``: its
    dual tightens ``upper`` when its bound is lower, and its vertex replaces ``alpha`` (and
    ``lower`` by its objective on ``sub (m, K, d)``) when it is at least as good; ``kept`` is
    the polish LP's state count."""
    cand, kept, y_pol = _polish(scaled, coefs, alpha, rtol, max_states)
    polished = False
    if y_pol is not None:
        upper_pol = dual_bound(sub, y_pol, penalty)
        if upper_pol < upper:
            upper = upper_pol
    if cand is not None:
        f_cand = float(primal_value(sub, cand, penalty).sum())
        if f_cand >= lower - 1e-12 * max(1.0, abs(lower)):
            alpha, lower, polished = cand, f_cand, True
    return alpha, lower, upper, polished, kept


def _fall_back(
    beta: FloatArray, sub: FloatArray, penalty: float, method: str, upper: float
) -> tuple[FloatArray, float, float, float, bool]:
    """``(alpha (d,), lower, upper, gap, certified)`` from plain HiGHS (``method``) on
    ``beta (n, K, d)``: ``lower`` is its objective on the used states' rows ``sub``, certified
    by the IPM's dual bound ``upper`` where that is a valid bound on it (else ``upper`` and the
    gap are ``inf``)."""
    ref = solve_sampled_lp(beta, penalty=penalty, method=method)
    alpha = np.clip(ref.alpha, -1.0, 1.0)
    lower = float(primal_value(sub, alpha, float(penalty)).sum())  # HiGHS's objective, exact
    # the IPM's dual bound still certifies HiGHS's alpha if it is a valid bound on it
    certified = bool(np.isfinite(upper)) and upper >= lower - 1e-12 * max(1.0, abs(lower))
    if not certified:
        return alpha, lower, np.inf, np.inf, False
    return alpha, lower, upper, max(_rel_gap(lower, upper), 0.0), True
