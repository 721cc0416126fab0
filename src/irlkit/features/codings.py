"""Codings of the state: tile coding, the Fourier basis, one-hot (tabular), and
:class:`Concat` of several maps."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from irlkit.features.base import (
    FeatureMap,
    FloatArray,
    IntArray,
    _box,
    _check_dims,
    check_states,
)

__all__ = ["Concat", "FourierBasis", "Tabular", "TileCoding"]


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
