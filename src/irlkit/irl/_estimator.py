"""The estimator contract every IRL method in :mod:`irlkit.irl` follows.

An estimator is a dataclass whose init fields are its parameters (stored as given, validated in
``fit``, never written by ``fit``); learned results are set by ``fit`` and end in ``_``
(``alpha_``, ``reward_``). ``fit(problem, expert, features)`` returns ``self``. Two estimators are
equal when their parameters are (the learned results do not take part), and
:meth:`Estimator.get_params` / :meth:`Estimator.set_params` read and write the parameters, as in
scikit-learn. Parameters holding arrays (a feature table, a starting point) compare by value:
such estimators are declared ``@dataclass(eq=False)`` and use :meth:`Estimator.__eq__`.

The finite estimators (an MDP with ``S`` states) return their reward as a
:class:`~irlkit.rewards.LinearReward` over a feature map of the state index (held in state column
0, as :class:`~irlkit.features.Tabular` reads it): :func:`finite_basis` turns ``None`` (one weight
per state), a feature table ``(S, d)`` or ``(S, A, d)``, or a feature map into that map and its
table. Their reward in every state is ``reward_table_`` (``reward_`` called on the index rows
``[[0], [1], ...]`` gives the same).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Self

import numpy as np

from irlkit._arrays import FloatArray
from irlkit.features import FeatureMap, Tabular
from irlkit.features.base import check_states

__all__ = ["Estimator", "FeatureTable", "finite_basis", "learned", "state_rows"]


def learned() -> Any:
    """A dataclass field for a learned result: not an init argument, not shown, not compared."""
    return dataclasses.field(init=False, repr=False, compare=False)


class Estimator:
    """Mixin of the estimator contract for dataclass estimators (see the module docstring)."""

    def get_params(self) -> dict[str, Any]:
        """The estimator's parameters: ``{name: value}`` for every init field."""
        return {
            f.name: getattr(self, f.name)
            for f in dataclasses.fields(self)  # type: ignore[arg-type]
            if f.init
        }

    def __eq__(self, other: object) -> bool:
        """Same type and equal parameters (arrays compared by shape and value)."""
        if type(other) is not type(self):
            return NotImplemented
        assert isinstance(other, Estimator)
        mine, theirs = self.get_params(), other.get_params()
        return all(_same(mine[k], theirs[k]) for k in mine)

    def set_params(self, **params: Any) -> Self:
        """Set parameters by name and return ``self``; ``ValueError`` names an unknown one.

        The learned results of an earlier ``fit`` stay as they were until the next ``fit``.
        """
        known = self.get_params()
        unknown = sorted(set(params) - set(known))
        if unknown:
            raise ValueError(
                f"{type(self).__name__} has no parameter(s) {unknown}; its parameters are "
                f"{sorted(known)}"
            )
        for name, value in params.items():
            object.__setattr__(self, name, value)
        return self


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        x, y = np.asarray(a), np.asarray(b)
        return x.shape == y.shape and bool(np.array_equal(x, y))
    return bool(a == b)


def state_rows(n_states: int) -> FloatArray:
    """``(S, 1)`` the states of a finite MDP as the rows a feature map of the index reads."""
    return np.arange(n_states, dtype=np.float64)[:, None]


@dataclasses.dataclass(frozen=True, eq=False)
class FeatureTable:
    """A feature table as a feature map of the state index (and action index).

    ``table`` is ``(S, d)`` (state features: a state row ``[s]`` maps to ``table[s]``) or
    ``(S, A, d)`` (state-action features: a row ``[s, a]`` maps to ``table[s, a]``). An index
    that is not an integer in range is a ``ValueError`` naming the row.
    """

    table: FloatArray

    def __post_init__(self) -> None:
        t = np.asarray(self.table, dtype=np.float64)
        if t.ndim not in (2, 3) or t.shape[-1] < 1 or not np.all(np.isfinite(t)):
            raise ValueError(
                f"FeatureTable: table must be a finite (S, d) or (S, A, d) array; got shape "
                f"{t.shape}"
            )
        object.__setattr__(self, "table", t)

    @property
    def dims(self) -> tuple[int, ...]:
        return tuple(range(self.table.ndim - 1))

    @property
    def n_features(self) -> int:
        return int(self.table.shape[-1])

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(f"phi{i}" for i in range(self.n_features))

    @property
    def max_abs(self) -> float:
        return float(np.max(np.abs(self.table)))

    def __call__(self, states: FloatArray) -> FloatArray:
        """``(B, d)`` the table's rows at the index rows ``states`` ``(B, 1)`` or ``(B, 2)``."""
        x = check_states(states, self.dims)
        idx = x[:, : self.table.ndim - 1].astype(np.int64)
        bad = (idx != x[:, : self.table.ndim - 1]) | (idx < 0) | (idx >= self.table.shape[:-1])
        if bad.any():
            b, j = (int(v) for v in np.argwhere(bad)[0])
            raise ValueError(
                f"states[{b}, {j}] = {float(x[b, j])!r} is not an index in "
                f"0..{self.table.shape[j] - 1}"
            )
        return np.asarray(self.table[tuple(idx.T)], dtype=np.float64)


def finite_basis(features: Any, n_states: int) -> tuple[FeatureMap, FloatArray]:
    """A finite estimator's reward basis as ``(feature map, table)``.

    ``None`` is one weight per state (:class:`~irlkit.features.Tabular`, table the identity); an
    array is a feature table ``(S, d)`` or ``(S, A, d)`` (:class:`FeatureTable`); a feature map
    of the state index is evaluated at every state (table ``(S, d)``).
    """
    if features is None:
        return Tabular(n_states), np.eye(n_states)
    if isinstance(features, FeatureMap) and not isinstance(features, np.ndarray):
        table = np.asarray(features(state_rows(n_states)), dtype=np.float64)
        if table.shape != (n_states, features.n_features):
            raise ValueError(
                f"features gave shape {table.shape} on the {n_states} states; expected "
                f"({n_states}, {features.n_features})"
            )
        return features, table
    table = np.asarray(features, dtype=np.float64)
    if table.ndim not in (2, 3) or table.shape[0] != n_states:
        raise ValueError(
            f"features have shape {table.shape}; expected ({n_states}, d) or ({n_states}, A, d)"
        )
    return FeatureTable(table), table
