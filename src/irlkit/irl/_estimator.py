"""The estimator contract every IRL method in :mod:`irlkit.irl` follows.

An estimator is a dataclass whose init fields are its parameters (stored as given, validated in
``fit``, never written by ``fit``); learned results are set by ``fit`` and end in ``_``
(``alpha_``, ``reward_``). ``fit(problem, expert, features)`` returns ``self``. Two estimators are
equal when their parameters are (the learned results do not take part), and
:meth:`Estimator.get_params` / :meth:`Estimator.set_params` read and write the parameters, as in
scikit-learn.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Self

__all__ = ["Estimator", "learned"]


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
