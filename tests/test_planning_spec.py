"""The planner reads what it knows of an env from the env: its periodic dimensions and its planner
settings (``env.planner``), never its name."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pytest

from irlkit.envs import Acrobot, ContinuousGrid, MountainCar
from irlkit.experts import planner_expert
from irlkit.planning import GridModel, plan
from irlkit.planning.spec import PlannerSpec


@dataclass(frozen=True, eq=False)
class NamedAcrobot(MountainCar):
    """MountainCar's dynamics under Acrobot's name and without ``periodic``: the name must not
    make a dimension wrap."""

    name: str = "acrobot"
    periodic: tuple[bool, ...] | None = None  # type: ignore[assignment]


def test_periodic_dimensions_come_from_the_env_not_its_name() -> None:
    fake = GridModel.build(NamedAcrobot(), (5, 4))
    assert fake.grid.periodic.tolist() == [False, False]
    ac = GridModel.build(Acrobot(), (4, 4, 3, 3))
    assert ac.grid.periodic.tolist() == [True, True, False, False]
    # a periodic dimension has its nodes on [low, high): pi is -pi again
    assert np.isclose(ac.grid.axes()[0][-1], np.pi - 2 * np.pi / 4)
    unwrapped = GridModel.build(Acrobot(periodic=(False,) * 4), (4, 4, 3, 3))
    assert unwrapped.grid.periodic.tolist() == [False] * 4
    assert np.isclose(unwrapped.grid.axes()[0][-1], np.pi)
    explicit = GridModel.build(MountainCar(), (5, 4), periodic=(True, False))
    assert explicit.grid.periodic.tolist() == [True, False]


def test_from_spec_builds_the_envs_own_or_the_given_grid() -> None:
    env = Acrobot(planner=replace(Acrobot().planner, grid_shape=(3, 3, 3, 3)))
    model = GridModel.from_spec(env)
    assert model.grid.shape == (3, 3, 3, 3)
    assert np.allclose(model.grid.low, (-np.pi, -np.pi, -8.0, -16.0))
    assert np.allclose(model.grid.high, (np.pi, np.pi, 8.0, 16.0))
    ref = GridModel.build(env, (3, 3, 3, 3), low=env.planner.low, high=env.planner.high)
    assert (model.transitions != ref.transitions).nnz == 0
    other = GridModel.from_spec(env, PlannerSpec((3, 2, 2, 2)))
    assert other.grid.shape == (3, 2, 2, 2)
    assert np.array_equal(other.grid.high, env.state_high)  # no box: the env's
    noisy = GridModel.from_spec(ContinuousGrid(planner=PlannerSpec((4, 4), n_samples=3)), rng=1)
    again = GridModel.from_spec(ContinuousGrid(planner=PlannerSpec((4, 4), n_samples=3)), rng=1)
    assert (noisy.transitions != again.transitions).nnz == 0
    with pytest.raises(ValueError, match="no planner settings"):
        GridModel.from_spec(ContinuousGrid(planner=None))  # type: ignore[arg-type]


def test_planner_expert_plans_with_the_envs_settings_and_the_overrides() -> None:
    env = MountainCar(planner=PlannerSpec((30, 30), gamma=0.95))
    got = planner_expert("anything", env=env)
    ref = plan(GridModel.build(env, (30, 30)), "task", gamma=0.95)
    assert got.grid.shape == (30, 30)
    assert np.array_equal(got.q, ref.q)
    over = planner_expert("anything", env=env, grid_shape=(20, 25), gamma=0.9)
    assert np.array_equal(over.q, plan(GridModel.build(env, (20, 25)), "task", gamma=0.9).q)
    with pytest.raises(ValueError, match=r"unknown planner settings \['resolution'\]"):
        planner_expert("anything", env=env, resolution=3)
    with pytest.raises(ValueError, match="gamma must be in"):
        planner_expert("anything", env=env, gamma=2.0)
