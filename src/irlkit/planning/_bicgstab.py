"""Compiled BiCGSTAB for many right-hand sides of one sparse system, in column groups run in
threads: :class:`~irlkit.planning.PolicyEvaluation`'s iterative solver.

SciPy's ``bicgstab`` solves one right-hand side at a time, with a dozen array calls per step;
the value basis of a 15^4 Acrobot grid has 144 of them, and each step's two sparse products
then read the whole matrix once per column. Here the columns are cut into groups of
:data:`GROUP` (contiguous slices of the columns, :func:`irlkit.envs._threads.slice_bounds`);
every group runs the recurrences of SciPy's ``bicgstab`` for each of its columns side by side
(each column its own scalars ``rho``, ``alpha``, ``omega``, its own stopping test and its own
breakdown tests, with SciPy's constants), with the group's vectors node-major, so that one
pass over the matrix multiplies all of the group's columns. A column that has stopped is left
as it stopped while the others go on. The groups are independent and are handed to threads
(:func:`irlkit.envs._threads.run_counted_slices`; the kernels release the GIL).

Each column's iterates are SciPy's in exact arithmetic; in floating point the sums are taken in
another order (SciPy's dot products and norms go through BLAS), so a column may stop an
iteration earlier or later, with a solution that meets the same test: relative residual at
most ``rtol``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from irlkit.envs._threads import finish_slice, take_slice

__all__ = ["GROUP", "block_bicgstab"]

#: Columns per group: 8 doubles are one 64-byte cache line of a node's row of the group (the
#: sparse product is written for exactly 8).
GROUP = 8
#: SciPy's breakdown thresholds (``bicgstab``: ``rhotol = omegatol = eps**2``).
_BREAKDOWN = float(np.finfo(np.float64).eps) ** 2


@njit(cache=True, nogil=True, error_model="numpy")
def _spmm(indptr: Any, indices: Any, data: Any, X: Any, out: Any) -> None:
    """``out = A @ X`` for the CSR matrix ``A`` and node-major ``X (N, 8)``: each row's
    products summed in stored order into eight scalars (registers, where an array would be
    stored and loaded again at every product)."""
    for i in range(X.shape[0]):
        s0 = s1 = s2 = s3 = s4 = s5 = s6 = s7 = 0.0
        for jj in range(indptr[i], indptr[i + 1]):
            a = data[jj]
            x = X[indices[jj]]
            s0 += a * x[0]
            s1 += a * x[1]
            s2 += a * x[2]
            s3 += a * x[3]
            s4 += a * x[4]
            s5 += a * x[5]
            s6 += a * x[6]
            s7 += a * x[7]
        o = out[i]
        o[0], o[1], o[2], o[3], o[4], o[5], o[6], o[7] = s0, s1, s2, s3, s4, s5, s6, s7


@njit(cache=True, nogil=True, error_model="numpy")
def _dots(X: Any, Y: Any, out: Any) -> None:
    """``out[c] = X[:, c] @ Y[:, c]``."""
    N, g = X.shape
    for c in range(g):
        out[c] = 0.0
    for i in range(N):
        for c in range(g):
            out[c] += X[i, c] * Y[i, c]


@njit(cache=True, nogil=True, error_model="numpy")
def _start(
    indptr: Any, indices: Any, data: Any, B: Any, X: Any, R: Any, info: Any, maxiter: int
) -> Any:
    """The residuals ``R = B - A X`` (``B`` for a column started from zero, as SciPy's), the
    columns left to solve and their absolute tolerances (``rtol`` times ``|b|`` later)."""
    N, g = B.shape
    _spmm(indptr, indices, data, X, R)
    bb = np.empty(g)
    _dots(B, B, bb)
    active = np.ones(g, dtype=np.bool_)
    for c in range(g):
        started = False
        for i in range(N):
            if X[i, c] != 0.0:
                started = True
                break
        for i in range(N):
            R[i, c] = B[i, c] - R[i, c] if started else B[i, c]
        info[c] = maxiter
        if bb[c] == 0.0:  # SciPy returns b itself: the zero solution
            for i in range(N):
                X[i, c] = 0.0
            info[c] = 0
            active[c] = False
    return active, np.sqrt(bb)


@njit(cache=True, nogil=True, error_model="numpy")
def _group(
    indptr: Any, indices: Any, data: Any, B: Any, X: Any, rtol: float, maxiter: int,
    info: Any, iters: Any,
) -> None:  # fmt: skip
    """SciPy's ``bicgstab`` for every column of ``B (N, g)`` at once, from and into ``X``;
    ``info[c]``: 0 converged, -10 / -11 breakdown (SciPy's codes), ``maxiter`` not converged;
    ``iters[c]``: the steps taken. The vectors are node-major and every pass over them is
    node by node, the group's columns side by side."""
    N, g = B.shape
    R = np.empty((N, g))
    active, bnorm = _start(indptr, indices, data, B, X, R, info, maxiter)
    atol = rtol * bnorm
    Rt = R.copy()
    P, V, S, T = np.zeros((N, g)), np.zeros((N, g)), np.empty((N, g)), np.empty((N, g))
    rho, rho_prev, rr = np.empty(g), np.zeros(g), np.empty(g)
    alpha, omega, beta = np.zeros(g), np.zeros(g), np.zeros(g)
    tmp, tt = np.empty(g), np.empty(g)
    iters[:] = 0
    for it in range(maxiter):
        for c in range(g):
            rr[c], rho[c] = 0.0, 0.0
        for i in range(N):
            for c in range(g):
                rr[c] += R[i, c] * R[i, c]
                rho[c] += Rt[i, c] * R[i, c]
        for c in range(g):
            if not active[c]:
                continue
            iters[c] = it
            if math.sqrt(rr[c]) < atol[c]:
                info[c], active[c] = 0, False
            elif abs(rho[c]) < _BREAKDOWN:
                info[c], active[c] = -10, False
            elif it > 0 and abs(omega[c]) < _BREAKDOWN:
                info[c], active[c] = -11, False
            elif it > 0:
                beta[c] = (rho[c] / rho_prev[c]) * (alpha[c] / omega[c])
        if not np.any(active):
            return
        for i in range(N):
            for c in range(g):
                if active[c]:
                    P[i, c] = (
                        R[i, c] if it == 0 else (P[i, c] - omega[c] * V[i, c]) * beta[c] + R[i, c]
                    )
        _spmm(indptr, indices, data, P, V)
        _dots(Rt, V, tmp)
        for c in range(g):
            if active[c] and tmp[c] == 0.0:
                info[c], active[c] = -11, False
            alpha[c] = rho[c] / tmp[c] if active[c] else 0.0
        for c in range(g):
            tmp[c] = 0.0
        for i in range(N):
            for c in range(g):
                if active[c]:
                    R[i, c] -= alpha[c] * V[i, c]
                    S[i, c] = R[i, c]
                    tmp[c] += S[i, c] * S[i, c]
        done = np.zeros(g, dtype=np.bool_)
        for c in range(g):
            if active[c] and math.sqrt(tmp[c]) < atol[c]:
                done[c] = True
                info[c], active[c], iters[c] = 0, False, it + 1
        _spmm(indptr, indices, data, S, T)
        for c in range(g):
            tmp[c], tt[c] = 0.0, 0.0
        for i in range(N):
            for c in range(g):
                tmp[c] += T[i, c] * S[i, c]
                tt[c] += T[i, c] * T[i, c]
        for c in range(g):
            if active[c]:
                omega[c] = tmp[c] / tt[c]
                rho_prev[c] = rho[c]
                iters[c] = it + 1
        for i in range(N):
            for c in range(g):
                if done[c]:
                    X[i, c] += alpha[c] * P[i, c]
                elif active[c]:
                    X[i, c] += alpha[c] * P[i, c]
                    X[i, c] += omega[c] * S[i, c]
                    R[i, c] -= omega[c] * T[i, c]


@njit(cache=True, nogil=True, error_model="numpy")
def _slices(
    table: Any, counter: Any, results: Any, indptr: Any, indices: Any, data: Any, B: Any,
    X: Any, rtol: float, maxiter: int, info: Any, iters: Any,
) -> None:  # fmt: skip
    """The slice loop of :func:`irlkit.envs._threads.run_counted_slices`: each slice a group of
    columns ``table[k, 0]:table[k, 1]`` of ``B`` solved into ``X`` (``X`` holds the starts)."""
    while True:
        k = take_slice(counter)
        if k >= table.shape[0]:
            return
        lo, hi = table[k, 0], table[k, 1]
        Bg = np.zeros((B.shape[0], GROUP))  # a short last group: zero columns, solved at once
        Xg = np.zeros((B.shape[0], GROUP))
        Bg[:, : hi - lo] = B[:, lo:hi]
        Xg[:, : hi - lo] = X[:, lo:hi]
        ig, tg = np.zeros(GROUP, dtype=np.int64), np.zeros(GROUP, dtype=np.int64)
        _group(indptr, indices, data, Bg, Xg, rtol, maxiter, ig, tg)
        X[:, lo:hi] = Xg[:, : hi - lo]
        info[lo:hi] = ig[: hi - lo]
        iters[lo:hi] = tg[: hi - lo]
        finish_slice(counter)


def block_bicgstab(
    matrix: Any, B: np.ndarray, X0: np.ndarray | None, rtol: float, maxiter: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(X, info, iterations)``: every column of ``B (N, k)`` solved by BiCGSTAB on the CSR
    ``matrix`` from ``X0`` (zeros when None) to relative residual ``rtol`` (the module
    docstring); ``info`` per column as SciPy's (0: converged)."""
    from irlkit.envs._threads import run_counted_slices

    N, k = B.shape
    indptr = np.asarray(matrix.indptr, dtype=np.int64)
    indices = np.asarray(matrix.indices, dtype=np.int64)
    data = np.ascontiguousarray(matrix.data, dtype=np.float64)
    rhs = np.ascontiguousarray(B, dtype=np.float64)
    X = np.zeros((N, k)) if X0 is None else np.array(X0, dtype=np.float64, order="C")
    info = np.zeros(k, dtype=np.int64)
    iters = np.zeros(k, dtype=np.int64)
    bounds = [(lo, min(lo + GROUP, k)) for lo in range(0, k, GROUP)]

    def kernel(table: np.ndarray, counter: np.ndarray, results: np.ndarray) -> None:
        _slices(
            table, counter, results, indptr, indices, data, rhs, X, float(rtol), int(maxiter),
            info, iters,
        )  # fmt: skip

    run_counted_slices(kernel, bounds)
    return X, info, iters
