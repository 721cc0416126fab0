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
from numpy.typing import NDArray

from irlkit.irl._lp import LPError, solve_lp
from irlkit.irl.eq13 import ZERO_ROW_ATOL, SampledLPResult, check_beta, solve_sampled_lp

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

__all__ = [
    "SampledLPCertificate",
    "certificate_bounds",
    "dual_bound",
    "primal_value",
    "solve_sampled_structured",
]

#: States per chunk when the Gram matrix is accumulated (bounds the temporaries' memory).
DEFAULT_CHUNK = 4096

#: The interior point method stops when its gap has not halved in this many iterations.
STALL_ITERATIONS = 8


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


def _pieces(penalty: float) -> FloatArray:
    """The piece coefficients ``c``: ``(1, penalty)``, or ``(1,)`` when ``penalty = 1``."""
    return np.array([1.0, penalty]) if penalty != 1.0 else np.array([1.0])


def _row_values(margins: FloatArray, coefs: FloatArray) -> FloatArray:
    """``(m, K * P)`` row values ``c_p * margins_k`` (row ``k * P + p``) from ``(m, K)``."""
    return (margins[:, :, None] * coefs[None, None, :]).reshape(margins.shape[0], -1)


def primal_value(beta: FloatArray, alpha: FloatArray, penalty: float = 2.0) -> FloatArray:
    """``(m,)`` ``b_s = min_r c_r beta_r @ alpha`` for ``beta`` ``(m, K, d)``, ``alpha`` ``(d,)``.

    Row ``r`` of state ``s`` is ``c_p beta_sk`` (pieces ``c = (1, penalty)``).
    """
    return np.min(_row_values(beta @ alpha, _pieces(penalty)), axis=1)


def dual_bound(beta: FloatArray, y: FloatArray, penalty: float = 2.0) -> float:
    """``||g(y)||_1`` with ``y`` ``(m, K * P)`` normalised to sum 1 per state (an upper bound)."""
    coefs = _pieces(penalty)
    m, K, _ = beta.shape
    y = np.maximum(np.asarray(y, dtype=np.float64), 0.0)
    tot = y.sum(axis=1, keepdims=True)
    if np.any(tot <= 0):
        raise ValueError("dual y has a state whose weights are all zero")
    ynorm = (y / tot).reshape(m, K, coefs.size)
    g = np.einsum("mk,mkd->d", ynorm @ coefs, beta)
    return float(np.abs(g).sum())


def certificate_bounds(
    beta: FloatArray, alpha: FloatArray, y: FloatArray, penalty: float = 2.0
) -> tuple[float, float]:
    """``(f(clip(alpha)), ||g(y)||_1)``: exact lower and upper bounds on the optimum."""
    a = np.clip(alpha, -1.0, 1.0)
    return float(primal_value(beta, a, penalty).sum()), dual_bound(beta, y, penalty)


def _rel_gap(lower: float, upper: float) -> float:
    return (upper - lower) / max(1.0, abs(lower))


@dataclass
class _Frame:
    """Per-iteration quantities shared by the predictor and corrector solves."""

    w: FloatArray  # (m, J) row weights y / z
    piv: IntArray  # (m,) heaviest row per state
    S: FloatArray  # (m,) sum of weights per state
    pi: FloatArray  # (m, J) w / S
    wu: FloatArray  # (d,) u / zu
    wl: FloatArray  # (d,) l / zl
    chol: tuple[FloatArray, bool]


def _schur(beta: FloatArray, coefs: FloatArray, fr: _Frame, chunk: int) -> FloatArray:
    """``(d, d)`` reduced Newton matrix ``sum_s beta_s^T C_s beta_s`` plus the box diagonal.

    Per state, eliminating ``b_s`` leaves ``S`` times the ``w``-weighted covariance of its rows
    ``a_j = c_j beta_{s,k_j}``; in the ``K``-dimensional action space that is the ``K x K`` matrix
    ``C_s = sum_{j < j'} (w_j w_j' / S) v v^T`` with ``v = c_j e_{k_j} - c_j' e_{k_j'}``.
    This pairwise form has no cancellation (the naive ``sum w a a^T - v v^T / S`` loses every digit
    once one weight dominates, as it does near the optimum). ``C_s = Q L Q^T`` is split per state,
    so the Gram product runs over ``K`` transformed rows ``sqrt(L) Q^T beta_s`` per state.
    """
    m, K, d = beta.shape
    P = coefs.size
    J = K * P
    kidx = np.repeat(np.arange(K), P)
    cj = np.tile(coefs, K)
    eye = np.eye(K)
    C = np.zeros((m, K, K))
    for j in range(J):
        for jj in range(j + 1, J):
            v = cj[j] * eye[kidx[j]] - cj[jj] * eye[kidx[jj]]
            C += (fr.w[:, j] * fr.w[:, jj] / fr.S)[:, None, None] * np.outer(v, v)[None]
    lam, Q = np.linalg.eigh(C)
    T = np.sqrt(np.maximum(lam, 0.0))[:, :, None] * Q.transpose(0, 2, 1)  # (m, K, K)
    M = np.zeros((d, d))
    for lo in range(0, m, chunk):
        hi = min(m, lo + chunk)
        X = np.einsum("mik,mkd->mid", T[lo:hi], beta[lo:hi]).reshape(-1, d)
        M += X.T @ X
    M[np.diag_indices(d)] += fr.wu + fr.wl
    return M


def _factor(M: FloatArray) -> tuple[FloatArray, bool]:
    """Cholesky factor of ``M``, regularised by growing multiples of its mean diagonal if needed."""
    scale = max(float(np.mean(np.diag(M))), 1e-300)
    reg = 0.0
    for _ in range(12):
        try:
            return scipy.linalg.cho_factor(M + reg * np.eye(M.shape[0]), lower=False)
        except np.linalg.LinAlgError:
            reg = scale * 1e-14 if reg == 0.0 else reg * 100.0
    raise LPError("the interior point Newton matrix could not be factored")


def _direction(
    beta: FloatArray,
    coefs: FloatArray,
    fr: _Frame,
    state: dict[str, FloatArray],
    res: dict[str, FloatArray],
    rc: tuple[FloatArray, FloatArray, FloatArray],
) -> dict[str, FloatArray]:
    """One Newton direction for complementarity targets ``rc = (rows, upper, lower)``."""
    m, K, _ = beta.shape
    P = coefs.size
    ar = np.arange(m)
    z, y, zu, zl, u, lo = (state[k] for k in ("z", "y", "zu", "zl", "u", "l"))
    q = (rc[0] - y * res["rp"]) / z
    qu = (rc[1] - u * res["rpu"]) / zu
    ql = (rc[2] - lo * res["rpl"]) / zl
    rho_b = -res["rdb"] + q.sum(axis=1)  # (m,)
    # Row part of the reduced right-hand side, relative to each state's pivot row (see _schur).
    gam = rho_b[:, None] * fr.pi - q
    gam[ar, fr.piv] = 0.0
    cj = np.tile(coefs, K)
    coef_k = (gam * cj).reshape(m, K, P).sum(axis=2)  # (m, K)
    kp, cp = fr.piv // P, cj[fr.piv]
    coef_k[ar, kp] -= cp * (gam.sum(axis=1) + res["rdb"])
    rhs = -res["rda"] + qu - ql + np.einsum("mk,mkd->d", coef_k, beta)
    da = scipy.linalg.cho_solve(fr.chol, rhs)
    t = _row_values(beta @ da, coefs)  # (m, J)
    dt = t - t[ar, fr.piv][:, None]
    dbar = np.sum(fr.pi * dt, axis=1)
    base = rho_b / fr.S
    db = base + t[ar, fr.piv] + dbar
    dz = -res["rp"] - base[:, None] - dbar[:, None] + dt
    dzu = -res["rpu"] - da
    dzl = -res["rpl"] + da
    return {
        "alpha": da,
        "b": db,
        "z": dz,
        "zu": dzu,
        "zl": dzl,
        "y": -(rc[0] + y * dz) / z,
        "u": -(rc[1] + u * dzu) / zu,
        "l": -(rc[2] + lo * dzl) / zl,
    }


def _step_bound(x: FloatArray, dx: FloatArray) -> float:
    """The longest step along ``dx`` that keeps ``x`` (>= 0) non-negative (inf if unbounded).

    A subnormal ``dx`` (data with entries near 1e-308 give them) makes ``-x / dx`` overflow to
    inf; that is then no bound, as for a positive ``dx``.
    """
    neg = dx < 0
    if not neg.any():
        return float("inf")
    with np.errstate(over="ignore"):
        return float(np.min(-x[neg] / dx[neg]))


def _max_step(x: FloatArray, dx: FloatArray) -> float:
    return min(1.0, _step_bound(x, dx))


def _steps(state: dict[str, FloatArray], dv: dict[str, FloatArray]) -> tuple[float, float]:
    ap = min(_max_step(state[k], dv[k]) for k in ("z", "zu", "zl"))
    ad = min(_max_step(state[k], dv[k]) for k in ("y", "u", "l"))
    return ap, ad


def _residuals(
    beta: FloatArray, coefs: FloatArray, state: dict[str, FloatArray]
) -> dict[str, FloatArray]:
    m, K, _ = beta.shape
    alpha, b, y = state["alpha"], state["b"], state["y"]
    rows = _row_values(beta @ alpha, coefs)
    yk = y.reshape(m, K, coefs.size) @ coefs
    return {
        "rp": b[:, None] - rows + state["z"],
        "rpu": alpha + state["zu"] - 1.0,
        "rpl": -alpha + state["zl"] - 1.0,
        "rda": -np.einsum("mk,mkd->d", yk, beta) + state["u"] - state["l"],
        "rdb": y.sum(axis=1) - 1.0,
    }


def _mu(state: dict[str, FloatArray]) -> float:
    n = state["z"].size + 2 * state["zu"].size
    tot = state["z"].ravel() @ state["y"].ravel()
    tot += state["zu"] @ state["u"] + state["zl"] @ state["l"]
    return float(tot) / n


def _ipm(
    beta: FloatArray, coefs: FloatArray, tol: float, max_iter: int, chunk: int, progress: bool
) -> tuple[FloatArray, FloatArray, float, float, int]:
    """Mehrotra's method on the scaled LP; returns the best ``alpha``, ``y``, bounds, iterations."""
    m, K, d = beta.shape
    J = K * coefs.size
    ar = np.arange(m)
    t0 = np.max(np.abs(beta).sum(axis=2), axis=1) * coefs.max()  # (m,) bound on |a_r @ alpha|
    t0 = np.maximum(t0, 1e-300)
    y0 = np.full((m, J), 1.0 / J)
    g0 = np.einsum("mk,mkd->d", y0.reshape(m, K, -1) @ coefs, beta)
    delta = max(1.0, float(np.mean(t0)) / J)
    t0 = 0.1 * t0  # start slacks at a tenth of the bound (fewest iterations on real LPs)
    state = {
        "alpha": np.zeros(d),
        "b": -t0.copy(),
        "z": np.repeat(t0[:, None], J, axis=1),
        "y": y0,
        "zu": np.ones(d),
        "zl": np.ones(d),
        "u": np.maximum(g0, 0.0) + delta,
        "l": np.maximum(-g0, 0.0) + delta,
    }
    best_lo, best_alpha = -np.inf, np.zeros(d)
    best_up, best_y = np.inf, y0
    history: list[float] = []
    it = 0
    bar = None
    if progress:
        from rich.progress import Progress

        bar = Progress(transient=True)
        bar.start()
        task = bar.add_task("interior point", total=max_iter)
    try:
        for it in range(1, max_iter + 1):
            lo_b, up_b = certificate_bounds(beta, state["alpha"], state["y"], float(coefs[-1]))
            if lo_b > best_lo:
                best_lo, best_alpha = lo_b, np.clip(state["alpha"], -1.0, 1.0)
            if up_b < best_up:
                best_up, best_y = up_b, state["y"].copy()
            gap = _rel_gap(best_lo, best_up)
            if gap <= tol:
                it -= 1
                break
            history.append(gap)
            if len(history) > STALL_ITERATIONS and gap > 0.5 * history[-1 - STALL_ITERATIONS]:
                break  # stalled (degenerate LPs near the limits of float64)
            res = _residuals(beta, coefs, state)
            w = state["y"] / state["z"]
            piv = np.argmax(w, axis=1)
            S = w.sum(axis=1)
            fr = _Frame(
                w=w,
                piv=piv,
                S=S,
                pi=w / S[:, None],
                wu=state["u"] / state["zu"],
                wl=state["l"] / state["zl"],
                chol=(np.empty(0), False),
            )
            fr.chol = _factor(_schur(beta, coefs, fr, chunk))
            zy = state["z"] * state["y"]
            zuu = state["zu"] * state["u"]
            zll = state["zl"] * state["l"]
            aff = _direction(beta, coefs, fr, state, res, (zy, zuu, zll))
            ap, ad = _steps(state, aff)
            mu = _mu(state)
            new = {k: state[k] + (ap if k in ("z", "zu", "zl") else ad) * aff[k] for k in state}
            sigma = (max(_mu(new), 0.0) / mu) ** 3 if mu > 0 else 0.0
            tgt = sigma * mu
            rc = (
                zy + aff["z"] * aff["y"] - tgt,
                zuu + aff["zu"] * aff["u"] - tgt,
                zll + aff["zl"] * aff["l"] - tgt,
            )
            dv = _direction(beta, coefs, fr, state, res, rc)
            ap, ad = _steps(state, dv)
            eta = 0.99  # fraction of the step to the boundary (measured: fewest iterations)
            ap, ad = min(1.0, eta * ap), min(1.0, eta * ad)
            for k in state:
                step = ap if k in ("alpha", "b", "z", "zu", "zl") else ad
                moved = state[k] + step * dv[k]
                if k not in ("alpha", "b"):  # rounding must not reach the boundary
                    moved = np.maximum(moved, max(1e-3 * (1.0 - eta), 1e-16) * state[k])
                state[k] = moved
            if bar is not None:
                bar.advance(task)
            if max(ap, ad) < 1e-12:
                break
        else:
            lo_b, up_b = certificate_bounds(beta, state["alpha"], state["y"], float(coefs[-1]))
            if lo_b > best_lo:
                best_lo, best_alpha = lo_b, np.clip(state["alpha"], -1.0, 1.0)
            if up_b < best_up:
                best_up, best_y = up_b, state["y"].copy()
    finally:
        if bar is not None:
            bar.stop()
    del ar
    return best_alpha, best_y, best_lo, best_up, it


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
    n, K, d = beta.shape
    coefs = _pieces(float(penalty))
    used = np.any(np.abs(beta) > ZERO_ROW_ATOL, axis=(1, 2))
    idx = np.flatnonzero(used)
    m = idx.size
    alpha = np.zeros(d)
    b = np.zeros(n)
    if m == 0:
        margins = beta @ alpha
        cert = SampledLPCertificate(0.0, 0.0, 0.0, 0.0, 0, False, 0)
        return (
            SampledLPResult(
                alpha=alpha,
                objective=0.0,
                margins=margins,
                b=b,
                used=used,
                n_states_used=0,
                n_states_dropped=int(n),
                n_rows=0,
                status="no state gave a constraint: alpha = 0",
                max_violation=0.0,
                penalty=float(penalty),
            ),
            cert,
        )
    sub = beta[idx] if m < n else beta
    scale = float(np.max(np.abs(sub)))
    scaled = sub / scale
    with _blas_limit(blas_threads):
        alpha, y, _, _, iters = _ipm(scaled, coefs, tol, max_iter, chunk, progress)
        lower, upper = certificate_bounds(sub, alpha, y, float(penalty))
        if _rel_gap(lower, upper) > tol and lower <= 0.0 <= upper:  # alpha = 0 may be optimal
            lower0 = float(primal_value(sub, np.zeros(d), float(penalty)).sum())  # exactly 0
            y0 = _dual_polish(scaled, coefs, y)
            upper0 = dual_bound(sub, y0, float(penalty))
            if _rel_gap(lower0, upper0) < _rel_gap(lower, upper):
                alpha, lower, y, upper = np.zeros(d), lower0, y0, upper0
        polished, kept = False, 0
        if polish:
            cand, kept, y_pol = _polish(scaled, coefs, alpha, polish_rtol, max_polish_states)
            if y_pol is not None:
                upper_pol = dual_bound(sub, y_pol, float(penalty))
                if upper_pol < upper:
                    upper = upper_pol
            if cand is not None:
                f_cand = float(primal_value(sub, cand, float(penalty)).sum())
                if f_cand >= lower - 1e-12 * max(1.0, abs(lower)):
                    alpha, lower, polished = cand, f_cand, True
    gap = _rel_gap(lower, upper)
    ipm_gap = gap  # the interior point method's own gap, for the status message
    used_fallback = False
    certified = True
    if not gap <= require:  # NaN (a broken bound) falls back too
        if fallback is None:
            raise LPError(
                f"structured solver stopped at relative gap {gap:.3g} > {require:.3g} after "
                f"{iters} iterations (lower {lower:.10g}, upper {upper:.10g})"
            )
        ref = solve_sampled_lp(beta, penalty=penalty, method=fallback)
        alpha = np.clip(ref.alpha, -1.0, 1.0)
        lower = float(primal_value(sub, alpha, float(penalty)).sum())  # HiGHS's objective, exact
        used_fallback = True
        # the IPM's dual bound still certifies HiGHS's alpha if it is a valid bound on it
        certified = bool(np.isfinite(upper)) and upper >= lower - 1e-12 * max(1.0, abs(lower))
        if certified:
            gap = max(_rel_gap(lower, upper), 0.0)
        else:
            upper, gap = np.inf, np.inf
    margins = beta @ alpha
    rows = _row_values(margins[idx], coefs)
    b[idx] = rows.min(axis=1)
    viol = max(float(np.max(b[idx][:, None] - rows)), float(np.max(np.abs(alpha))) - 1.0, 0.0)
    cert = SampledLPCertificate(
        lower=lower,
        upper=upper,
        relative_gap=gap,
        max_violation=viol,
        iterations=iters,
        polished=polished,
        polish_states=kept,
        fallback=used_fallback,
    )
    status = (
        f"optimal (structured IPM, {iters} iterations, certified relative gap {gap:.2e}"
        f"{', polished vertex' if polished else ''})"
    )
    if used_fallback:
        bound = f"certified relative gap {gap:.2e}" if certified else "uncertified: no valid bound"
        status = (
            f"optimal (plain HiGHS {fallback} after the IPM stalled at gap {ipm_gap:.2e}; {bound})"
        )
    result = SampledLPResult(
        alpha=alpha,
        objective=lower,
        margins=margins,
        b=b,
        used=used,
        n_states_used=int(m),
        n_states_dropped=int(n - m),
        n_rows=int(m * K * coefs.size),
        status=status,
        max_violation=viol,
        penalty=float(penalty),
    )
    return result, cert
