"""Feature maps over batched states: step grids, Gaussian RBF grids, tile coding, Fourier, one-hot.

A feature map is a small frozen dataclass. Calling it on ``states (B, n)`` returns ``(B, d)``
float64 features in array operations (never a Python loop over basis functions, so every basis
function's parameters are bound explicitly in arrays: the seed's lambdas-in-a-loop defect, where
every basis came out as the same function, cannot happen here). Each map also has

- ``n_features``: ``d``;
- ``dims``: the state dimensions it reads (column indices of ``states``);
- ``names``: ``d`` short labels for plots;
- ``max_abs``: an upper bound on ``|phi_i(s)|`` over all states (the ``R_max`` of NR00's horizon).

The same maps serve as reward bases (``phi`` in ``R = sum_i alpha_i phi_i``) and as value features
for the learned estimators in :mod:`irlkit.values`. Binary maps (:class:`TileCoding`,
:class:`Tabular`) also expose ``active(states) -> (B, m)`` indices of their nonzero features.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Gaussian exponents are floored here (see :meth:`GaussianGrid.__call__`).
_MIN_EXPONENT = -700.0

__all__ = [
    "Concat",
    "FeatureMap",
    "FourierBasis",
    "GaussianGrid",
    "StepGrid",
    "Tabular",
    "TileCoding",
    "check_states",
]


@runtime_checkable
class FeatureMap(Protocol):
    """``(B, n)`` states to ``(B, n_features)`` float64 features."""

    @property
    def n_features(self) -> int: ...

    @property
    def dims(self) -> tuple[int, ...]: ...

    @property
    def names(self) -> tuple[str, ...]: ...

    @property
    def max_abs(self) -> float: ...

    def __call__(self, states: FloatArray) -> FloatArray: ...


def check_states(states: ArrayLike, dims: Sequence[int], what: str = "states") -> FloatArray:
    """Validate a batch of states: 2-D, finite, with every column in ``dims``; returns float64."""
    x = np.asarray(states, dtype=np.float64)
    if x.ndim != 2:
        raise ValueError(f"{what} must have shape (B, state_dim); got shape {x.shape}")
    if dims and max(dims) >= x.shape[1]:
        raise ValueError(
            f"{what} has {x.shape[1]} columns; the feature map reads dimension {max(dims)}"
        )
    if not np.all(np.isfinite(x[:, list(dims)])):
        raise ValueError(f"{what} contains NaN or infinite entries")
    return x


def _check_dims(dims: Sequence[int], k: int, what: str) -> tuple[int, ...]:
    d = tuple(int(i) for i in dims)
    if len(d) != k:
        raise ValueError(f"{what}: dims has {len(d)} entries; expected {k}")
    if any(i < 0 for i in d) or len(set(d)) != len(d):
        raise ValueError(f"{what}: dims must be distinct non-negative integers; got {d}")
    return d


def _per_dim(value: ArrayLike, k: int, what: str) -> FloatArray:
    """A scalar or length-``k`` sequence as a ``(k,)`` float64 array."""
    a = np.asarray(value, dtype=np.float64)
    if a.ndim == 0:
        a = np.full(k, float(a))
    if a.shape != (k,):
        raise ValueError(f"{what} must be a scalar or have {k} entries; got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{what} contains NaN or infinite entries")
    return a


def _box(low: ArrayLike, high: ArrayLike, k: int, what: str) -> tuple[FloatArray, FloatArray]:
    lo, hi = _per_dim(low, k, f"{what} low"), _per_dim(high, k, f"{what} high")
    if np.any(hi <= lo):
        j = int(np.argmax(hi <= lo))
        raise ValueError(f"{what}: high[{j}] = {hi[j]} must exceed low[{j}] = {lo[j]}")
    return lo, hi


def _fmt(x: float) -> str:
    return f"{x:.3g}"


def _cell_names(edges: tuple[tuple[float, ...], ...], dims: tuple[int, ...]) -> tuple[str, ...]:
    """Labels ``s0[-1.2,-1)`` (one per cell, C order over dims); the last cell is closed ``]``."""
    per_dim = []
    for e, j in zip(edges, dims, strict=True):
        n = len(e) - 1
        per_dim.append(
            [f"s{j}[{_fmt(e[i])},{_fmt(e[i + 1])}{']' if i == n - 1 else ')'}" for i in range(n)]
        )
    return tuple(" ".join(c) for c in itertools.product(*per_dim))


# --------------------------------------------------------------------------------------------
# Step functions (seed report eq. 14)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class StepGrid:
    """Step functions on a regular grid of cells: 0 inside the cell, -1 outside (seed eq. 14).

    The cells tile the box spanned by ``edges`` over the state dimensions ``dims``. Along each
    dimension the cells are half-open ``[e_i, e_{i+1})`` except the last, which also includes its
    upper edge, so every point of the box lies in exactly one cell: exactly one feature is 0 and
    the others are -1. A state outside the box lies in no cell: all its features are -1. Features
    are ordered in C order over ``dims`` (the last dimension varies fastest).

    Build with :meth:`from_edges`, :meth:`from_bounds` (``n_cells`` per dimension) or
    :meth:`from_width` (cells of a given width). MountainCar: ``StepGrid.from_width(-1.2, 0.6,
    0.2)`` gives 9 cells over the whole track; the seed report's literal eq. 15 is
    ``StepGrid.from_width(-1.2, 0.4, 0.2)`` (8 cells, no basis over the goal region). Acrobot:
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
    to 0: numpy's ``exp`` is about 5x slower on underflow, and this map is the rollouts' hot path.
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
            # Exponents below -700 are raised to -700: numpy's exp is ~5x slower when it
            # underflows, and exp(-700) ~ 1e-304 is 0 for every purpose here.
            np.maximum(z, _MIN_EXPONENT, out=z)
            np.exp(z, out=z)
            out = z if out is None else (out[:, :, None] * z[:, None, :]).reshape(B, -1)
        assert out is not None
        return out


# --------------------------------------------------------------------------------------------
# Tile coding (Sutton & Barto 2018, section 9.5.4)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TileCoding:
    """Binary grid tilings with asymmetric offsets (Sutton & Barto 2018, section 9.5.4).

    ``n_tilings`` grids of ``tiles`` tiles per dimension (tile width
    ``w_j = (high_j - low_j) / tiles_j``) cover the box; tiling ``t`` is shifted by
    ``-((t * (2j + 1)) mod n_tilings) / n_tilings * w_j`` along dimension ``j`` (the displacement
    vector ``(1, 3, 5, ...)`` S&B recommend), so each tiling needs ``tiles_j + 1`` tiles per
    dimension. Every state activates exactly one tile per tiling: ``n_tilings`` features are 1,
    the rest 0. States outside the box are clipped onto it. Features are ordered tiling-major,
    then C order over the tiles.
    """

    low: tuple[float, ...]
    high: tuple[float, ...]
    tiles: tuple[int, ...]
    n_tilings: int = 8
    dims: tuple[int, ...] = (0,)
    _low: FloatArray = field(init=False, repr=False, compare=False)
    _scale: FloatArray = field(init=False, repr=False, compare=False)
    _offsets: FloatArray = field(init=False, repr=False, compare=False)
    _strides: IntArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        dims = tuple(int(i) for i in self.dims)
        k = len(dims)
        if k < 1:
            raise ValueError("TileCoding needs at least one dimension")
        dims = _check_dims(dims, k, "TileCoding")
        lo, hi = _box(self.low, self.high, k, "TileCoding")
        tiles = np.broadcast_to(np.asarray(self.tiles, dtype=np.int64), (k,)).copy()
        if np.any(tiles < 1):
            raise ValueError(f"TileCoding: tiles must be >= 1; got {self.tiles}")
        if int(self.n_tilings) < 1:
            raise ValueError(f"TileCoding: n_tilings must be >= 1; got {self.n_tilings}")
        nt = int(self.n_tilings)
        t = np.arange(nt)[:, None]
        odd = 2 * np.arange(k)[None, :] + 1
        offsets = ((t * odd) % nt) / nt  # (n_tilings, k) in tile widths
        per_tiling = tiles + 1
        strides = np.ones(k, dtype=np.int64)
        for j in range(k - 2, -1, -1):
            strides[j] = strides[j + 1] * per_tiling[j + 1]
        object.__setattr__(self, "low", tuple(lo.tolist()))
        object.__setattr__(self, "high", tuple(hi.tolist()))
        object.__setattr__(self, "tiles", tuple(int(v) for v in tiles))
        object.__setattr__(self, "n_tilings", nt)
        object.__setattr__(self, "dims", dims)
        object.__setattr__(self, "_low", lo)
        object.__setattr__(self, "_scale", tiles / (hi - lo))
        object.__setattr__(self, "_offsets", offsets)
        object.__setattr__(self, "_strides", strides)

    @classmethod
    def from_bounds(
        cls,
        low: ArrayLike,
        high: ArrayLike,
        tiles: int | Sequence[int],
        n_tilings: int = 8,
        dims: Sequence[int] = (0,),
    ) -> TileCoding:
        """Tilings over ``[low, high]`` along ``dims`` (scalars broadcast to every dimension)."""
        k = len(dims)
        lo, hi = _box(low, high, k, "TileCoding")
        t = np.broadcast_to(np.asarray(tiles, dtype=np.int64), (k,))
        return cls(
            tuple(lo.tolist()), tuple(hi.tolist()), tuple(t.tolist()), n_tilings, tuple(dims)
        )

    @property
    def tiles_per_tiling(self) -> int:
        return math.prod(t + 1 for t in self.tiles)

    @property
    def n_features(self) -> int:
        return self.n_tilings * self.tiles_per_tiling

    @property
    def names(self) -> tuple[str, ...]:
        shape = [range(t + 1) for t in self.tiles]
        return tuple(
            f"t{t}:" + ",".join(str(i) for i in idx)
            for t in range(self.n_tilings)
            for idx in itertools.product(*shape)
        )

    @property
    def max_abs(self) -> float:
        return 1.0

    def active(self, states: FloatArray) -> IntArray:
        """``(B, n_tilings)`` indices of the active tile of each tiling (one per tiling)."""
        x = check_states(states, self.dims)
        u = (x[:, list(self.dims)] - self._low) * self._scale  # (B, k) in tile widths
        np.clip(u, 0.0, np.asarray(self.tiles, dtype=np.float64), out=u)
        coords = np.floor(u[:, None, :] + self._offsets[None, :, :]).astype(np.int64)
        flat = coords @ self._strides  # (B, n_tilings)
        return flat + np.arange(self.n_tilings) * self.tiles_per_tiling

    def __call__(self, states: FloatArray) -> FloatArray:
        """``(B, n_features)`` binary features, ``n_tilings`` ones per row."""
        idx = self.active(states)
        out = np.zeros((idx.shape[0], self.n_features))
        np.put_along_axis(out, idx, 1.0, axis=1)
        return out


# --------------------------------------------------------------------------------------------
# Fourier basis (Konidaris, Osentoski & Thomas 2011)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FourierBasis:
    """Cosine basis ``cos(pi * c . u)`` for every integer ``c in {0..order}^k``.

    ``u`` is the state scaled from the box ``[low, high]`` to ``[0, 1]^k`` (and clipped to it), so
    there are ``(order + 1)^k`` features, the first (``c = 0``) the constant 1.
    """

    low: tuple[float, ...]
    high: tuple[float, ...]
    order: int = 3
    dims: tuple[int, ...] = (0,)
    _coeffs: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        dims = tuple(int(i) for i in self.dims)
        k = len(dims)
        if k < 1:
            raise ValueError("FourierBasis needs at least one dimension")
        dims = _check_dims(dims, k, "FourierBasis")
        lo, hi = _box(self.low, self.high, k, "FourierBasis")
        if int(self.order) < 0:
            raise ValueError(f"FourierBasis: order must be >= 0; got {self.order}")
        order = int(self.order)
        coeffs = np.array(list(itertools.product(range(order + 1), repeat=k)), dtype=np.float64)
        object.__setattr__(self, "low", tuple(lo.tolist()))
        object.__setattr__(self, "high", tuple(hi.tolist()))
        object.__setattr__(self, "order", order)
        object.__setattr__(self, "dims", dims)
        object.__setattr__(self, "_coeffs", coeffs)

    @classmethod
    def from_bounds(
        cls, low: ArrayLike, high: ArrayLike, order: int = 3, dims: Sequence[int] = (0,)
    ) -> FourierBasis:
        """Fourier basis of ``order`` over the box ``[low, high]`` along ``dims``."""
        k = len(dims)
        lo, hi = _box(low, high, k, "FourierBasis")
        return cls(tuple(lo.tolist()), tuple(hi.tolist()), order, tuple(dims))

    @property
    def coefficients(self) -> FloatArray:
        """``(n_features, k)`` integer frequency vectors ``c``."""
        return self._coeffs.copy()

    @property
    def n_features(self) -> int:
        return int(self._coeffs.shape[0])

    @property
    def names(self) -> tuple[str, ...]:
        return tuple("cos" + "".join(str(int(v)) for v in c) for c in self._coeffs)

    @property
    def max_abs(self) -> float:
        return 1.0

    def __call__(self, states: FloatArray) -> FloatArray:
        """``(B, n_features)`` cosine features in ``[-1, 1]``."""
        x = check_states(states, self.dims)
        lo, hi = np.asarray(self.low), np.asarray(self.high)
        u = np.clip((x[:, list(self.dims)] - lo) / (hi - lo), 0.0, 1.0)
        z = u @ self._coeffs.T
        z *= np.pi
        return np.cos(z, out=z)


# --------------------------------------------------------------------------------------------
# One-hot features of integer states (finite MDPs)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Tabular:
    """One-hot features of an integer state index held (as a float) in state column ``dim``.

    For finite MDPs recast as batched problems: state ``s`` of ``n_states`` is the row ``[s]``.
    A non-integer or out-of-range index is a ``ValueError``.
    """

    n_states: int
    dim: int = 0

    def __post_init__(self) -> None:
        if int(self.n_states) < 1:
            raise ValueError(f"Tabular: n_states must be >= 1; got {self.n_states}")
        if int(self.dim) < 0:
            raise ValueError(f"Tabular: dim must be >= 0; got {self.dim}")
        object.__setattr__(self, "n_states", int(self.n_states))
        object.__setattr__(self, "dim", int(self.dim))

    @property
    def dims(self) -> tuple[int, ...]:
        return (self.dim,)

    @property
    def n_features(self) -> int:
        return self.n_states

    @property
    def n_tilings(self) -> int:
        """One active feature per state (the tile-coding view used by the learned estimators)."""
        return 1

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(f"s={i}" for i in range(self.n_states))

    @property
    def max_abs(self) -> float:
        return 1.0

    def index(self, states: FloatArray) -> IntArray:
        """``(B,)`` int64 state indices, validated."""
        x = check_states(states, self.dims)
        v = x[:, self.dim]
        idx = v.astype(np.int64)
        bad = (idx != v) | (idx < 0) | (idx >= self.n_states)
        if bad.any():
            b = int(np.argmax(bad))
            raise ValueError(
                f"states[{b}, {self.dim}] = {v[b]!r} is not a state index in 0..{self.n_states - 1}"
            )
        return idx

    def active(self, states: FloatArray) -> IntArray:
        """``(B, 1)`` index of the one active feature."""
        return self.index(states)[:, None]

    def __call__(self, states: FloatArray) -> FloatArray:
        """``(B, n_states)`` one-hot rows."""
        idx = self.index(states)
        out = np.zeros((idx.size, self.n_states))
        out[np.arange(idx.size), idx] = 1.0
        return out


# --------------------------------------------------------------------------------------------
# Combinators
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Concat:
    """Several feature maps side by side: ``(B, sum of their n_features)``."""

    parts: tuple[FeatureMap, ...]

    def __post_init__(self) -> None:
        parts = tuple(self.parts)
        if not parts:
            raise ValueError("Concat needs at least one feature map")
        for i, p in enumerate(parts):
            if not isinstance(p, FeatureMap):
                raise ValueError(f"Concat: parts[{i}] ({type(p).__name__}) is not a feature map")
        object.__setattr__(self, "parts", parts)

    @property
    def n_features(self) -> int:
        return sum(p.n_features for p in self.parts)

    @property
    def dims(self) -> tuple[int, ...]:
        return tuple(sorted({j for p in self.parts for j in p.dims}))

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(n for p in self.parts for n in p.names)

    @property
    def max_abs(self) -> float:
        return max(p.max_abs for p in self.parts)

    def __call__(self, states: FloatArray) -> FloatArray:
        x = check_states(states, self.dims)
        return np.concatenate([p(x) for p in self.parts], axis=1)
