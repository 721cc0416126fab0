"""plan_many is a PlanCache used once: the plans of plan, each distinct reward planned once."""

from __future__ import annotations

import numpy as np

from irlkit.envs import MountainCar
from irlkit.planning import GridModel, plan, plan_many


def test_plan_many_gives_the_plans_of_plan_and_plans_a_repeated_reward_once() -> None:
    model = GridModel.build(MountainCar(), (20, 20))

    def near(s):
        return -np.abs(s[:, 0] - 0.3)

    def far(s):
        return np.abs(s[:, 0] - 0.3)

    got = plan_many(model, [near, far, near, "task"], gamma=0.9)
    assert got[2] is got[0]  # the same reward: one plan
    for res, reward in zip(got, [near, far, near, "task"], strict=True):
        ref = plan(model, reward, gamma=0.9)
        assert np.array_equal(res.values, ref.values)
        assert np.array_equal(res.q, ref.q)
        assert res.iterations == ref.iterations
    assert plan_many(model, [], gamma=0.9) == []
