"""The planner's grid: a regular grid over a state box and its multilinear interpolation."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from irlkit.envs.base import FloatArray, IntArray

__all__ = ["Grid", "interpolation_weights"]


def interpolation_weights(
    points: FloatArray,
    low: FloatArray,
    high: FloatArray,
    shape: tuple[int, ...],
    periodic: NDArray[np.bool_],
) -> tuple[IntArray, FloatArray]:
    """Multilinear interpolation of ``points`` over a regular grid.

    Args:
        points: ``(M, n)`` query points.
        low, high: ``(n,)`` box. A non-periodic dimension has ``shape[d]`` nodes from ``low`` to
            ``high`` inclusive, and points outside are clipped to the box. A periodic dimension has
            ``shape[d]`` nodes on ``[low, high)`` (``high`` is ``low`` again) and points wrap.
        shape: nodes per dimension, each >= 2.
        periodic: ``(n,)`` which dimensions wrap.

    Returns:
        ``(idx, w)``, both ``(M, 2**n)``: flat (C-order) node indices and non-negative weights that
        sum to 1 per row; ``sum_k w[m, k] * f[idx[m, k]]`` interpolates ``f`` at ``points[m]``.
    """
    pts = np.asarray(points, dtype=np.float64)
    n = len(shape)
    if pts.ndim != 2 or pts.shape[1] != n:
        raise ValueError(f"points must have shape (M, {n}); got {pts.shape}")
    size = np.asarray(shape, dtype=np.int64)
    wrap = np.asarray(periodic, dtype=bool)
    lo = np.asarray(low, dtype=np.float64)
    # node spacing: a periodic dimension has `size` gaps around the circle, others size - 1
    h = (np.asarray(high, dtype=np.float64) - lo) / np.where(wrap, size, size - 1)
    u = (pts - lo) / h
    u = np.where(wrap, np.mod(u, size), np.clip(u, 0.0, size - 1))
    lower = np.minimum(np.floor(u).astype(np.int64), np.where(wrap, size - 1, size - 2))
    upper = np.where(wrap, (lower + 1) % size, lower + 1)
    frac = np.clip(u - lower, 0.0, 1.0)
    strides = np.array([int(np.prod(shape[d + 1 :])) for d in range(n)], dtype=np.int64)
    # corner c takes the upper node along dimension d where bit d of c is set
    bits = (np.arange(2**n)[:, None] >> np.arange(n)[None, :]) & 1  # (2**n, n)
    dims = np.broadcast_to(np.arange(n), bits.shape)
    ends = np.stack([lower * strides, upper * strides], axis=2)  # (M, n, 2)
    idx = ends[:, dims, bits].sum(axis=2)  # (M, 2**n)
    factors = np.stack([1.0 - frac, frac], axis=2)[:, dims, bits]  # (M, 2**n, n)
    w = factors[:, :, 0].copy()
    for d in range(1, n):  # left to right over the dimensions, as a running product
        w *= factors[:, :, d]
    return idx, w


@dataclass(frozen=True, eq=False)
class Grid:
    """A regular grid over a state box (see :func:`interpolation_weights` for the node layout)."""

    low: FloatArray
    high: FloatArray
    shape: tuple[int, ...]
    periodic: NDArray[np.bool_]

    def __post_init__(self) -> None:
        low = np.asarray(self.low, dtype=np.float64).reshape(-1)
        high = np.asarray(self.high, dtype=np.float64).reshape(-1)
        shape = tuple(int(s) for s in self.shape)
        n = len(shape)
        periodic = np.asarray(self.periodic, dtype=bool).reshape(-1)
        if low.shape != (n,) or high.shape != (n,) or periodic.shape != (n,):
            raise ValueError(
                f"low, high and periodic must have {n} entries (one per grid dimension); got "
                f"{low.shape[0]}, {high.shape[0]}, {periodic.shape[0]}"
            )
        if any(s < 2 for s in shape):
            raise ValueError(f"grid_shape needs at least 2 nodes per dimension; got {shape}")
        if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high)) and np.all(high > low)):
            raise ValueError(f"grid box must be finite with high > low; got low={low}, high={high}")
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)
        object.__setattr__(self, "shape", shape)
        object.__setattr__(self, "periodic", periodic)

    @property
    def n_nodes(self) -> int:
        return int(np.prod(self.shape))

    def axes(self) -> list[FloatArray]:
        """Node coordinates along each dimension."""
        out = []
        for d, size in enumerate(self.shape):
            if self.periodic[d]:
                out.append(self.low[d] + (self.high[d] - self.low[d]) * np.arange(size) / size)
            else:
                out.append(np.linspace(self.low[d], self.high[d], size))
        return out

    def nodes(self) -> FloatArray:
        """``(N, n)`` node coordinates in flat C order."""
        mesh = np.meshgrid(*self.axes(), indexing="ij")
        return np.stack([m.reshape(-1) for m in mesh], axis=1)

    def weights(self, points: FloatArray) -> tuple[IntArray, FloatArray]:
        """``(idx, w)`` of shape ``(M, 2**n)`` interpolating at ``points`` ``(M, n)``."""
        return interpolation_weights(points, self.low, self.high, self.shape, self.periodic)

    def interpolate(self, values: FloatArray, points: FloatArray) -> FloatArray:
        """Interpolate node values ``(N,)`` or ``(K, N)`` at ``points`` ``(M, n)``.

        Returns ``(M,)`` or ``(M, K)``.
        """
        idx, w = self.weights(points)
        vals = np.asarray(values, dtype=np.float64)
        if vals.ndim == 1:
            return np.einsum("mc,mc->m", w, vals[idx])
        return np.einsum("mc,kmc->mk", w, vals[:, idx])
