"""Tests of NR00's 5x5 grid world builder."""

from __future__ import annotations

import numpy as np
import pytest

from irlkit.envs.gridworld import move_targets, nr00_gridworld
from irlkit.mdp import value_iteration


def test_transition_probabilities_by_hand() -> None:
    mdp = nr00_gridworld()
    # From the lower-left corner (state 0), moving north: 0.7 + 0.075 to state 5; south and west
    # bump into walls and stay (0.075 each); east goes to state 1 with 0.075.
    row = mdp.P[0, 0]
    np.testing.assert_allclose(row[5], 0.775)
    np.testing.assert_allclose(row[0], 0.15)
    np.testing.assert_allclose(row[1], 0.075)
    assert row.sum() == pytest.approx(1.0, abs=1e-15)
    # Goal absorbing
    goal = 24
    np.testing.assert_array_equal(mdp.P[:, goal, goal], 1.0)
    assert mdp.reward is not None and mdp.reward[goal] == 1.0 and mdp.reward.sum() == 1.0


def test_move_targets_walls() -> None:
    t = move_targets(5)
    assert t[0, 24] == 24 and t[1, 4] == 4 and t[2, 0] == 0 and t[3, 5] == 5
    assert t[0, 0] == 5 and t[1, 0] == 1


def test_optimal_policy_heads_to_goal() -> None:
    mdp = nr00_gridworld()
    pi = value_iteration(mdp).policy.reshape(5, 5)
    # Top row moves east, right column moves north (row 0 is the bottom).
    assert np.all(pi[4, :4] == 1)
    assert np.all(pi[:4, 4] == 0)
