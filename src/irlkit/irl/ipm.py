"""The interior point core of the structured eq. 13 solver (:mod:`irlkit.irl.sampled_solver`).

The LP ``max_alpha sum_s min_r a_r @ alpha`` over ``|alpha_i| <= 1`` (rows ``a_r = c * beta_sk``,
pieces ``c in (1, penalty)``) is solved by a primal-dual interior point method (Mehrotra
predictor-corrector) that eliminates each state's free ``b_s`` in closed form, so that every
iteration factors one dense ``d x d`` matrix. This module holds the method and the exact bounds it
is certified by (:func:`primal_value`, :func:`dual_bound`, :func:`certificate_bounds`); the
polish, the fallback and the public solver are in :mod:`irlkit.irl.sampled_solver`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from irlkit._arrays import FloatArray, IntArray
from irlkit._progress import ProgressBar
from irlkit.irl._lp import LPError

__all__ = [
    "DEFAULT_CHUNK",
    "STALL_ITERATIONS",
    "certificate_bounds",
    "dual_bound",
    "primal_value",
]

#: States per chunk when the Gram matrix is accumulated (bounds the temporaries' memory).
DEFAULT_CHUNK = 4096

#: The interior point method stops when its gap has not halved in this many iterations.
STALL_ITERATIONS = 8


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
    bar = ProgressBar(progress, "interior point", total=max_iter)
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
            eta = 0.99  # fraction of the step to the boundary (the fraction-to-the-boundary rule)
            ap, ad = min(1.0, eta * ap), min(1.0, eta * ad)
            for k in state:
                step = ap if k in ("alpha", "b", "z", "zu", "zl") else ad
                moved = state[k] + step * dv[k]
                if k not in ("alpha", "b"):  # rounding must not reach the boundary
                    moved = np.maximum(moved, max(1e-3 * (1.0 - eta), 1e-16) * state[k])
                state[k] = moved
            bar.step()
            if max(ap, ad) < 1e-12:
                break
        else:
            lo_b, up_b = certificate_bounds(beta, state["alpha"], state["y"], float(coefs[-1]))
            if lo_b > best_lo:
                best_lo, best_alpha = lo_b, np.clip(state["alpha"], -1.0, 1.0)
            if up_b < best_up:
                best_up, best_y = up_b, state["y"].copy()
    finally:
        bar.close()
    del ar
    return best_alpha, best_y, best_lo, best_up, it
