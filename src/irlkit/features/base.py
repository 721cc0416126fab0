"""The feature-map protocol and the checks and helpers every feature map shares."""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from irlkit._arrays import FloatArray, IntArray

__all__ = ["FeatureMap", "FloatArray", "IntArray", "check_states", "constant_direction"]


#: Gaussian exponents are floored here (see :meth:`GaussianGrid.__call__`).
_MIN_EXPONENT = -700.0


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


def constant_direction(features: FeatureMap, states: FloatArray) -> tuple[FloatArray, float]:
    """``(c, residual)``: the weights whose reward is closest to 1 at ``states`` (least
    squares) and the RMS distance of ``features(states) @ c`` from 1 (0 when the basis spans the
    constants, as step grids do)."""
    Phi = np.asarray(features(states), dtype=np.float64)
    c, *_ = np.linalg.lstsq(Phi, np.ones(Phi.shape[0]), rcond=None)
    residual = float(np.sqrt(np.mean((Phi @ c - 1.0) ** 2)))
    return np.asarray(c, dtype=np.float64), residual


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
# Step functions (eq. 14)
# --------------------------------------------------------------------------------------------
