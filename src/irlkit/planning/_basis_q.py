"""Compiled backup of many node functions at once: ``Q[a, i] = Phi[i] + gamma (T V)[a N + i]``
for the rows of a grid model's ``(A*N, N)`` CSR transition matrix and ``V (N, d)``, in slices
of rows run in threads (:func:`irlkit.envs._threads.run_counted_slices`), into one output.

Each entry is summed as SciPy's ``csr_matvecs`` sums it (the row's products in stored order
from 0.0), then scaled by ``gamma`` and added to ``Phi``: the values of
``Phi[None] + gamma * (T @ V).reshape(A, N, d)`` bit for bit, in one pass and without the
temporaries (at 15^4 Acrobot nodes and 144 basis functions each is 175 MB).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from irlkit.envs._threads import finish_slice, run_counted_slices, slice_bounds, take_slice

__all__ = ["basis_backup"]

#: Rows per slice, at least (a slice of rows is one thread's work at a time).
MIN_ROWS = 4096


@njit(cache=True, nogil=True, error_model="numpy")
def _rows(
    table: Any, counter: Any, results: Any, indptr: Any, indices: Any, data: Any, V: Any,
    Phi: Any, gamma: float, out: Any,
) -> None:  # fmt: skip
    """The slice loop: rows ``table[k, 0]:table[k, 1]`` of ``out (A*N, d)``."""
    N, d = Phi.shape
    acc = np.empty(d)
    while True:
        k = take_slice(counter)
        if k >= table.shape[0]:
            return
        for r in range(table[k, 0], table[k, 1]):
            acc[:] = 0.0
            for jj in range(indptr[r], indptr[r + 1]):
                a = data[jj]
                row = V[indices[jj]]
                for c in range(d):
                    acc[c] += a * row[c]
            i = r % N
            for c in range(d):
                out[r, c] = Phi[i, c] + gamma * acc[c]
        finish_slice(counter)


def basis_backup(T: Any, V: np.ndarray, Phi: np.ndarray, gamma: float) -> np.ndarray:
    """``(A, N, d)``: ``Phi[None] + gamma * (T @ V).reshape(A, N, d)`` for the CSR ``T``
    ``(A*N, N)``, ``V`` and ``Phi`` ``(N, d)`` (the module docstring)."""
    N, d = Phi.shape
    rows = int(T.shape[0])
    out = np.empty((rows, d))
    indptr = np.asarray(T.indptr, dtype=np.int64)
    indices = np.asarray(T.indices, dtype=np.int64)
    data = np.ascontiguousarray(T.data, dtype=np.float64)
    Vc = np.ascontiguousarray(V, dtype=np.float64)
    Pc = np.ascontiguousarray(Phi, dtype=np.float64)
    g = float(gamma)

    def kernel(table: np.ndarray, counter: np.ndarray, results: np.ndarray) -> None:
        _rows(table, counter, results, indptr, indices, data, Vc, Pc, g, out)

    run_counted_slices(kernel, slice_bounds(rows, MIN_ROWS))
    return out.reshape(rows // N, N, d)
