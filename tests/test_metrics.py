"""Tests of irlkit.metrics on finite problems."""

from __future__ import annotations

import numpy as np
import pytest

from irlkit.envs.gridworld import nr00_gridworld
from irlkit.mdp import value_iteration
from irlkit.metrics import expected_value_difference, pearson, policy_agreement, spearman


def test_true_reward_gives_full_agreement_and_zero_evd() -> None:
    mdp = nr00_gridworld()
    pi = value_iteration(mdp).policy
    assert policy_agreement(mdp, mdp.reward, pi) == 1.0
    for ties in ("expert", "first", "worst"):
        assert abs(expected_value_difference(mdp, mdp.reward, pi, ties=ties)) <= 1e-9


def test_negated_reward_disagrees_and_loses_value() -> None:
    mdp = nr00_gridworld()
    pi = value_iteration(mdp).policy
    assert policy_agreement(mdp, -mdp.reward, pi) < 0.5
    assert expected_value_difference(mdp, -mdp.reward, pi) > 0.1


def test_zero_reward_ties_everything() -> None:
    """R = 0 leaves every action optimal: agreement 1, but the worst tie loses value."""
    mdp = nr00_gridworld()
    pi = value_iteration(mdp).policy
    zero = np.zeros(mdp.n_states)
    assert policy_agreement(mdp, zero, pi) == 1.0
    assert expected_value_difference(mdp, zero, pi) == 0.0
    assert expected_value_difference(mdp, zero, pi, ties="worst") > 0.1


def test_correlations_known_values() -> None:
    a = np.array([1.0, 2.0, 3.0, 4.0])
    assert pearson(a, 2 * a + 1) == pytest.approx(1.0)
    assert pearson(a, -a) == pytest.approx(-1.0)
    assert spearman(a, a**3) == pytest.approx(1.0)
    assert spearman(np.array([1.0, 1.0, 2.0]), np.array([3.0, 3.0, 5.0])) == pytest.approx(1.0)
    assert pearson(a, np.ones(4)) is None
    assert spearman(np.ones(4), a) is None
    with pytest.raises(ValueError, match="equal shapes"):
        pearson(a, a[:3])
