"""The public API grouped by concept: every name resolves from its module, each is in one group,
and the estimators' group holds every estimator class of :mod:`irlkit.irl`."""

from __future__ import annotations

import importlib
import inspect

import irlkit
import irlkit.irl


def test_every_public_name_resolves_to_its_modules_object() -> None:
    for name in irlkit.__all__:
        value = getattr(irlkit, name)
        assert value is not None, name
        if name != "__version__":
            module = irlkit._PUBLIC[name]
            assert getattr(importlib.import_module(module), name) is value, (name, module)


def test_each_name_is_in_exactly_one_group_and_the_groups_are_all() -> None:
    seen: dict[str, str] = {}
    for group, names in irlkit.GROUPS.items():
        for name in names:
            assert name not in seen, f"{name} is in {seen.get(name)} and {group}"
            seen[name] = group
    assert sorted(seen) == sorted(n for n in irlkit.__all__ if n != "__version__")


def test_the_estimators_group_covers_every_estimator_class_of_irlkit_irl() -> None:
    estimators = {
        name
        for name in irlkit.irl.__all__
        if inspect.isclass(obj := getattr(irlkit.irl, name)) and callable(getattr(obj, "fit", None))
    }
    assert estimators, "irlkit.irl exports no estimator"
    assert estimators <= set(irlkit.GROUPS["estimators"]), estimators - set(
        irlkit.GROUPS["estimators"]
    )
    for name in irlkit.GROUPS["estimators"]:
        assert callable(getattr(getattr(irlkit, name), "fit", None)), name


def test_the_random_control_exported_is_the_centred_one() -> None:
    import irlkit.evaluation

    assert "centred_random_rewards" in irlkit.__all__
    assert "random_basis_rewards" not in irlkit.__all__
    assert "random_basis_rewards" not in irlkit.evaluation.__all__
    assert callable(irlkit.evaluation.random_basis_rewards)  # kept for `irlkit run gym`


def test_the_tasks_and_the_planner_spec_are_public() -> None:
    from irlkit.planning.spec import PlannerSpec
    from irlkit.tasks import ContinuousTask, FiniteTask

    assert irlkit.ContinuousTask is ContinuousTask
    assert irlkit.FiniteTask is FiniteTask
    assert irlkit.PlannerSpec is PlannerSpec
    for name in ("successor_values", "GradientMC", "TD0", "TDLambda"):
        assert name in irlkit.GROUPS["values"]
