"""The estimator contract of the demonstration estimators: ``fit(problem, expert, features)``,
``alpha_`` and a ``LinearReward`` in ``reward_``, parameters never written by ``fit``, equality on
parameters, ``get_params``/``set_params``."""

from __future__ import annotations

import inspect
from typing import Any

import numpy as np
import pytest

from irlkit.data import Demonstrations
from irlkit.envs import make
from irlkit.experts import human_trajectories
from irlkit.features import StepGrid
from irlkit.irl import DemoTrajectoryLPIRL, GridLikelihoodIRL, GridMCEIRL, LikelihoodIRL
from irlkit.planning import GridModel, plan
from irlkit.rewards import LinearReward

ESTIMATORS = (GridLikelihoodIRL, LikelihoodIRL, GridMCEIRL, DemoTrajectoryLPIRL)


@pytest.fixture(scope="module")
def task() -> tuple[Any, Any, Any, Any]:
    env = make("mountaincar")
    trajs, meta = human_trajectories(env, 6, seed=0)
    demos = Demonstrations(tuple(trajs), env_id=env.gym_id, metadata=meta)
    return env, GridModel.build(env, (20, 20)), demos, StepGrid.from_bounds((-1.2,), (0.6,), 4)


def _fit(est: Any, task: tuple[Any, Any, Any, Any]) -> Any:
    env, model, demos, feats = task
    if isinstance(est, GridLikelihoodIRL | GridMCEIRL):
        return est.fit(model, demos, feats)
    if isinstance(est, DemoTrajectoryLPIRL):
        return est.fit(env, demos, feats, planner=lambda r: plan(model, r, gamma=0.99).policy)
    return est.fit(env, demos, feats)


@pytest.mark.parametrize("cls", ESTIMATORS, ids=lambda c: c.__name__)
def test_fit_takes_the_problem_then_the_expert_then_the_features(cls: type) -> None:
    names = list(inspect.signature(cls.fit).parameters)[1:4]
    assert names == ["problem", "expert", "features"]


#: Small settings of each estimator (to keep the fits quick) and a parameter to set.
SMALL: dict[type, tuple[dict[str, Any], str, Any]] = {
    GridLikelihoodIRL: ({"n_iterations": 2, "l2": 10.0, "lag": 2}, "lag", 3),
    LikelihoodIRL: ({"l2": 1.0, "intervals": False, "max_states": 60, "hidden": (8,)}, "l2", 2.0),
    GridMCEIRL: ({"max_iter": 5}, "l2", 0.1),
    DemoTrajectoryLPIRL: ({"n_iterations": 2, "horizon": 60}, "penalty", 3.0),
}


@pytest.mark.parametrize("cls", ESTIMATORS, ids=lambda c: c.__name__)
def test_the_contract_holds_for_each_estimator(cls: type, task: tuple[Any, Any, Any, Any]) -> None:
    small, name, value = SMALL[cls]
    est = cls(**small)
    before = est.get_params()
    assert est == cls(**small) and est != cls(**{**small, name: value})
    assert _fit(est, task) is est
    assert est.get_params() == before  # fit writes no parameter
    assert est == cls(**small)  # learned results take no part in equality
    assert isinstance(est.reward_, LinearReward) and est.reward_.features is task[3]
    assert np.array_equal(est.reward_.alpha, est.alpha_)
    assert est.alpha_.shape == (task[3].n_features,)
    assert est.set_params(**{name: value}) is est and getattr(est, name) == value
    with pytest.raises(ValueError, match=r"no parameter\(s\) \['nope'\]"):
        est.set_params(nope=1)


def test_a_grid_estimator_names_a_problem_that_is_not_a_grid_model(
    task: tuple[Any, Any, Any, Any],
) -> None:
    env, model, demos, feats = task
    with pytest.raises(TypeError, match="problem must be a GridModel"):
        GridLikelihoodIRL(n_iterations=1).fit(demos, model, feats)
    with pytest.raises(TypeError, match="problem must be a GridModel"):
        GridMCEIRL(max_iter=2).fit(env, demos, feats)
