"""The estimator contract's mixin: parameters read and written by name, equality on parameters."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from irlkit.irl._estimator import Estimator, learned


@dataclass
class _Toy(Estimator):
    a: float = 1.0
    b: str = "x"
    alpha_: float = learned()

    def fit(self) -> _Toy:
        self.alpha_ = 2.0 * self.a
        return self


def test_params_are_the_init_fields_and_learned_results_are_not() -> None:
    toy = _Toy(a=3.0).fit()
    assert toy.get_params() == {"a": 3.0, "b": "x"}
    assert toy.alpha_ == 6.0
    assert "alpha_" not in repr(toy)


def test_equality_compares_parameters_only_and_works_before_fit() -> None:
    assert _Toy() == _Toy()
    assert _Toy(a=2.0) != _Toy()
    assert _Toy(a=2.0).fit() == _Toy(a=2.0)


def test_set_params_sets_by_name_and_names_an_unknown_one() -> None:
    toy = _Toy()
    assert toy.set_params(a=5.0) is toy
    assert toy.a == 5.0
    with pytest.raises(ValueError, match=r"_Toy has no parameter\(s\) \['c'\]"):
        toy.set_params(c=1)
    assert toy.get_params() == {"a": 5.0, "b": "x"}
