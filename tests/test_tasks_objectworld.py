"""Objectworld (Levine, Popovic and Koltun 2011): rows that sum to 1, the wind, the seeded
layout, the distance features and the nonlinear true reward."""

from __future__ import annotations

import numpy as np
import pytest

from irlkit.mdp import value_iteration
from irlkit.tasks import changed_task, demonstrate, get_task
from irlkit.tasks.objectworld import (
    ObjectLayout,
    objectworld,
    objectworld_features,
    objectworld_reward,
    objectworld_transitions,
    random_layout,
)


@pytest.mark.parametrize("size", [2, 5, 10, 16])
def test_rows_sum_to_one_exactly_and_the_wind_moves_at_random(size: int) -> None:
    P = objectworld_transitions(size, wind=0.3)
    assert P.shape == (5, size * size, size * size)
    assert np.all(P.sum(axis=2) == 1.0) and np.all(P >= 0)
    # an interior cell: the chosen move with 0.7 + 0.06, each other neighbour (and staying) 0.06
    if size >= 3:
        s = 1 * size + 1  # x = 1, y = 1
        targets = {0: s, 1: s + size, 2: s - size, 3: s + 1, 4: s - 1}
        for a, t in targets.items():
            np.testing.assert_allclose(P[a, s, t], 0.76, atol=1e-15)
            for b, u in targets.items():
                if b != a:
                    np.testing.assert_allclose(P[a, s, u], 0.06, atol=1e-15)
    # a corner: the two moves off the grid stay
    np.testing.assert_allclose(P[2, 0, 0], 0.7 + 3 * 0.06, atol=1e-15)


def test_layout_is_seeded_and_features_measure_distance() -> None:
    a = objectworld(seed=3)
    b = objectworld(seed=3)
    c = objectworld(seed=4)
    np.testing.assert_array_equal(a.features, b.features)
    assert not np.array_equal(a.features, c.features)
    assert a.features.shape == (100, 20) and a.name == "objectworld"
    layout = ObjectLayout(5, 2, np.array([0, 24]), np.array([0, 1]))  # corners (0,0) and (4,4)
    phi = objectworld_features(layout)
    # cell (0,0): colour-0 object at distance 0 (< every d), colour 1 at sqrt(32) = 5.66 (< none)
    np.testing.assert_array_equal(phi[0], [1, 1, 1, 1, 1, 0, 0, 0, 0, 0])
    # cell (1,1) = state 6: distance sqrt(2) to colour 0 (< 2..5), sqrt(18) = 4.24 to colour 1
    np.testing.assert_array_equal(phi[6], [0, 1, 1, 1, 1, 0, 0, 0, 0, 1])


def test_true_reward_is_the_papers_conjunction() -> None:
    layout = ObjectLayout(6, 2, np.array([0, 3]), np.array([0, 1]))  # (0,0) colour 0, (0,3) 1
    r = objectworld_reward(layout).reshape(6, 6)
    assert r[0, 2] == 1.0  # distance 2 to colour 0, 1 to colour 1
    assert r[0, 0] == -1.0  # distance 0 to colour 0, 3 > 2 to colour 1
    assert r[5, 5] == 0.0  # far from both
    assert r[1, 2] == 1.0  # sqrt(5) <= 3 to colour 0, sqrt(2) <= 2 to colour 1
    assert r[2, 2] == -1.0  # sqrt(8) <= 3 to colour 0, sqrt(5) > 2 to colour 1
    assert r[3, 0] == -1.0 and r[4, 0] == 0.0  # distance 3 to colour 0 counts, 4 does not
    task = objectworld()
    assert set(np.unique(task.true_reward)) <= {-1.0, 0.0, 1.0} and not task.truth_in_basis


def test_new_layout_keeps_the_colours_and_the_dynamics() -> None:
    task = get_task("objectworld")
    moved = changed_task(task)
    assert moved.name == "objectworld-changed"
    np.testing.assert_array_equal(moved.mdp.P, task.mdp.P)
    assert not np.array_equal(moved.features, task.features)
    assert not np.array_equal(moved.true_reward, task.true_reward)
    first = random_layout(10, 2, 15, np.random.default_rng(0))
    again = random_layout(10, 2, 15, np.random.default_rng(1), colours=first.colours)
    np.testing.assert_array_equal(np.bincount(first.colours), np.bincount(again.colours))
    with pytest.raises(ValueError, match="n_objects <= size"):
        random_layout(3, 2, 10, np.random.default_rng(0))


def test_demonstrations_on_objectworld_follow_the_optimum() -> None:
    task = get_task("objectworld")
    opt = value_iteration(task.mdp, task.true_reward)
    demos = demonstrate(task, "planner", 8, seed=0, horizon=30)
    for traj in demos:
        s = np.asarray(traj.observations)
        np.testing.assert_array_equal(traj.actions, opt.policy[s[:-1]])
        np.testing.assert_array_equal(traj.rewards, task.true_reward[s[:-1]])
