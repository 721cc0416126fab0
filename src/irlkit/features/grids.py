"""Grids over the state box: indicator steps (:class:`StepGrid`) and Gaussian RBFs
(:class:`GaussianGrid`)."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from irlkit.features.base import (
    _MIN_EXPONENT,
    FloatArray,
    IntArray,
    _box,
    _cell_names,
    _check_dims,
    _fmt,
    _per_dim,
    check_states,
)

__all__ = ["GaussianGrid", "StepGrid"]


@dataclass(frozen=True)
class StepGrid:
    """Step functions on a regular grid of cells: 0 inside the cell, -1 outside (eq. 14).

    The cells tile the box spanned by ``edges`` over the state dimensions ``dims``. Along each
    dimension the cells are half-open ``[e_i, e_{i+1})`` except the last, which also includes its
    upper edge, so every point of the box lies in exactly one cell: exactly one feature is 0 and
    the others are -1. A state outside the box lies in no cell: all its features are -1. Features
    are ordered in C order over ``dims`` (the last dimension varies fastest).

    Build with :meth:`from_edges`, :meth:`from_bounds` (``n_cells`` per dimension) or
    :meth:`from_width` (cells of a given width). MountainCar: ``StepGrid.from_width(-1.2, 0.6,
    0.2)`` gives 9 cells over the whole track; ``StepGrid.from_width(-1.2, 0.4, 0.2)`` gives 8
    (no basis over the goal region, ``irlkit run mountaincar --seed-exact``). Acrobot:
    ``StepGrid.from_bounds([-pi, -pi], [pi, pi], 12, dims=(0, 1))``.
    """

    edges: tuple[tuple[float, ...], ...]
    dims: tuple[int, ...] = (0,)
    _edges: tuple[FloatArray, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        edges = tuple(tuple(float(v) for v in e) for e in self.edges)
        if not edges:
            raise ValueError("StepGrid needs edges for at least one dimension")
        dims = _check_dims(self.dims, len(edges), "StepGrid")
        arrays = []
        for j, e in enumerate(edges):
            a = np.asarray(e, dtype=np.float64)
            if a.size < 2:
                raise ValueError(f"StepGrid: edges[{j}] needs at least 2 values; got {a.size}")
            if not np.all(np.isfinite(a)) or np.any(np.diff(a) <= 0):
                raise ValueError(f"StepGrid: edges[{j}] must be finite and strictly increasing")
            arrays.append(a)
        object.__setattr__(self, "edges", edges)
        object.__setattr__(self, "dims", dims)
        object.__setattr__(self, "_edges", tuple(arrays))

    @classmethod
    def from_edges(cls, edges: Sequence[Sequence[float]], dims: Sequence[int] = (0,)) -> StepGrid:
        """Cells between consecutive ``edges[j]`` along state dimension ``dims[j]``."""
        return cls(tuple(tuple(e) for e in edges), tuple(dims))

    @classmethod
    def from_bounds(
        cls,
        low: ArrayLike,
        high: ArrayLike,
        n_cells: int | Sequence[int],
        dims: Sequence[int] = (0,),
    ) -> StepGrid:
        """``n_cells`` equal cells per dimension over ``[low, high]`` (scalars or one per dim)."""
        k = len(dims)
        lo, hi = _box(low, high, k, "StepGrid")
        n = np.broadcast_to(np.asarray(n_cells, dtype=np.int64), (k,))
        if np.any(n < 1):
            raise ValueError(f"StepGrid: n_cells must be >= 1; got {n_cells}")
        edges = tuple(tuple(np.linspace(lo[j], hi[j], int(n[j]) + 1).tolist()) for j in range(k))
        return cls(edges, tuple(dims))

    @classmethod
    def from_width(
        cls, low: ArrayLike, high: ArrayLike, width: ArrayLike, dims: Sequence[int] = (0,)
    ) -> StepGrid:
        """Cells of ``width`` from ``low``; the count is ``ceil((high - low) / width)``.

        A range that is a whole number of widths (within 1e-9 of a width) gives equal cells;
        otherwise the last cell is cut short at ``high``.
        """
        k = len(dims)
        lo, hi = _box(low, high, k, "StepGrid")
        w = _per_dim(width, k, "StepGrid width")
        if np.any(w <= 0):
            raise ValueError(f"StepGrid: width must be > 0; got {w.tolist()}")
        edges = []
        for j in range(k):
            n = max(1, math.ceil((hi[j] - lo[j]) / w[j] - 1e-9))
            # Rounding to 12 decimals keeps edges such as -1.2 + 6 * 0.2 at 0.0, not 2.2e-16.
            e = np.round(lo[j] + w[j] * np.arange(n + 1), 12)
            e[0], e[-1] = lo[j], hi[j]
            edges.append(tuple(e.tolist()))
        return cls(tuple(edges), tuple(dims))

    @property
    def shape(self) -> tuple[int, ...]:
        """Cells per dimension."""
        return tuple(len(e) - 1 for e in self.edges)

    @property
    def n_features(self) -> int:
        return math.prod(self.shape)

    @property
    def names(self) -> tuple[str, ...]:
        return _cell_names(self.edges, self.dims)

    @property
    def max_abs(self) -> float:
        return 1.0

    def cell_index(self, states: FloatArray) -> IntArray:
        """``(B,)`` flat index of the cell holding each state, -1 for states outside the box."""
        x = check_states(states, self.dims)
        B = x.shape[0]
        flat = np.zeros(B, dtype=np.int64)
        inside = np.ones(B, dtype=np.bool_)
        for j, e in zip(self.dims, self._edges, strict=True):  # loop over state dims, not bases
            v = x[:, j]
            n = e.size - 1
            idx = np.searchsorted(e, v, side="right") - 1
            idx[v == e[-1]] = n - 1  # the last cell is closed above
            inside &= (idx >= 0) & (idx < n)
            flat = flat * n + np.clip(idx, 0, n - 1)
        return np.where(inside, flat, -1)

    def __call__(self, states: FloatArray) -> FloatArray:
        """``(B, n_features)``: 0 in each state's cell, -1 elsewhere."""
        cell = self.cell_index(states)
        out = np.full((cell.size, self.n_features), -1.0)
        rows = np.flatnonzero(cell >= 0)
        out[rows, cell[rows]] = 0.0
        return out

    def project(self, states: FloatArray, weights: FloatArray) -> FloatArray:
        """``features(states) @ weights`` for ``weights`` ``(d, K)``, without the ``(B, d)`` array.

        A state in cell ``c`` has every feature -1 but the ``c``-th, so its projection is
        ``weights[c] - weights.sum(0)`` (``-weights.sum(0)`` outside the box): ``O(B K)``.
        """
        W = np.asarray(weights, dtype=np.float64)
        if W.ndim != 2 or W.shape[0] != self.n_features:
            raise ValueError(f"weights must have shape ({self.n_features}, K); got {W.shape}")
        cell = self.cell_index(states)
        out = np.broadcast_to(-W.sum(axis=0), (cell.size, W.shape[1])).copy()
        rows = np.flatnonzero(cell >= 0)
        out[rows] += W[cell[rows]]
        return out


# --------------------------------------------------------------------------------------------
# Gaussian radial basis functions (NR00 section 4 and 5)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class GaussianGrid:
    """Gaussian RBFs ``exp(-sum_j (x_j - c_j)^2 / (2 sigma_j^2))`` on a grid of centres.

    ``centers[j]`` lists the centre coordinates along state dimension ``dims[j]``; the RBFs are
    every combination (C order, last dimension fastest) with per-dimension width ``sigma[j]``.
    Build with :meth:`from_bounds`: ``n_centers`` evenly spaced centres per dimension, endpoints
    included. NR00's mountain car used 26 Gaussians over position but did not give their width;
    the default ``sigma = 0.25 * (high - low) / n_centers`` is one reimplementation's guess.
    NR00's continuous grid world: ``GaussianGrid.from_bounds(0, 1, 15, dims=(0, 1))``.
    Activations are floored at ``exp(-700)`` (about 1e-304) per dimension instead of underflowing
    to 0: numpy's ``exp`` is slower on underflow, and this map is the rollouts' hot path.
    """

    centers: tuple[tuple[float, ...], ...]
    sigma: tuple[float, ...]
    dims: tuple[int, ...] = (0,)
    _centers: tuple[FloatArray, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        centers = tuple(tuple(float(v) for v in c) for c in self.centers)
        if not centers:
            raise ValueError("GaussianGrid needs centres for at least one dimension")
        k = len(centers)
        dims = _check_dims(self.dims, k, "GaussianGrid")
        sigma = _per_dim(self.sigma, k, "GaussianGrid sigma")
        if np.any(sigma <= 0):
            raise ValueError(f"GaussianGrid: sigma must be > 0; got {tuple(sigma)}")
        arrays = []
        for j, c in enumerate(centers):
            a = np.asarray(c, dtype=np.float64)
            if a.size < 1 or not np.all(np.isfinite(a)):
                raise ValueError(f"GaussianGrid: centers[{j}] must be finite and non-empty")
            if np.unique(a).size != a.size:
                raise ValueError(f"GaussianGrid: centers[{j}] has repeated values")
            arrays.append(a)
        object.__setattr__(self, "centers", centers)
        object.__setattr__(self, "sigma", tuple(sigma.tolist()))
        object.__setattr__(self, "dims", dims)
        object.__setattr__(self, "_centers", tuple(arrays))

    @classmethod
    def from_bounds(
        cls,
        low: ArrayLike,
        high: ArrayLike,
        n_centers: int | Sequence[int],
        dims: Sequence[int] = (0,),
        sigma: ArrayLike | None = None,
    ) -> GaussianGrid:
        """``n_centers`` evenly spaced centres per dimension over ``[low, high]``, ends included.

        ``sigma`` defaults to ``0.25 * (high - low) / n_centers`` per dimension.
        """
        k = len(dims)
        lo, hi = _box(low, high, k, "GaussianGrid")
        n = np.broadcast_to(np.asarray(n_centers, dtype=np.int64), (k,))
        if np.any(n < 1):
            raise ValueError(f"GaussianGrid: n_centers must be >= 1; got {n_centers}")
        s = 0.25 * (hi - lo) / n if sigma is None else _per_dim(sigma, k, "GaussianGrid sigma")
        centers = tuple(
            tuple(np.linspace(lo[j], hi[j], int(n[j])).tolist())
            if n[j] > 1
            else ((lo[j] + hi[j]) / 2,)
            for j in range(k)
        )
        return cls(centers, tuple(np.asarray(s).tolist()), tuple(dims))

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(c) for c in self.centers)

    @property
    def n_features(self) -> int:
        return math.prod(self.shape)

    @property
    def names(self) -> tuple[str, ...]:
        per_dim = [
            [f"s{j}~{_fmt(v)}" for v in c] for c, j in zip(self.centers, self.dims, strict=True)
        ]
        return tuple(" ".join(c) for c in itertools.product(*per_dim))

    @property
    def max_abs(self) -> float:
        return 1.0

    def __call__(self, states: FloatArray) -> FloatArray:
        """``(B, n_features)`` RBF activations in ``[exp(-700), 1]`` (floored at about 1e-304).

        The joint Gaussian with diagonal width factorises over dimensions, so each dimension's
        ``(B, n_j)`` factor is computed once and the factors are combined by outer products.
        """
        x = check_states(states, self.dims)
        B = x.shape[0]
        out: FloatArray | None = None
        for j, c, s in zip(self.dims, self._centers, self.sigma, strict=True):
            z = x[:, j : j + 1] - c[None, :]
            z *= z
            z *= -0.5 / (s * s)
            # Exponents below -700 are raised to -700: numpy's exp is slower when it underflows
            # (docs/performance.md), and exp(-700) ~ 1e-304 is 0 for every purpose here.
            np.maximum(z, _MIN_EXPONENT, out=z)
            np.exp(z, out=z)
            out = z if out is None else (out[:, :, None] * z[:, None, :]).reshape(B, -1)
        assert out is not None
        return out


# --------------------------------------------------------------------------------------------
# Tile coding (Sutton & Barto 2018, section 9.5.4)
# --------------------------------------------------------------------------------------------
