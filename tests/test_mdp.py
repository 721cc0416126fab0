"""Tests of irlkit.mdp: validation, value iteration, exact policy evaluation."""

from __future__ import annotations

import numpy as np
import pytest

from irlkit.mdp import FiniteMDP, evaluate_policy, q_of_policy, value_iteration


def chain(gamma: float = 0.5) -> FiniteMDP:
    """Two states, two actions: action 0 stays, action 1 swaps. Reward 1 in state 1."""
    P = np.array([[[1.0, 0.0], [0.0, 1.0]], [[0.0, 1.0], [1.0, 0.0]]])
    return FiniteMDP(P, gamma, reward=np.array([0.0, 1.0]))


def test_policy_evaluation_matches_hand_solution() -> None:
    mdp = chain(0.5)
    # pi = (swap, stay): V1 = 1 / (1 - 0.5) = 2, V0 = 0 + 0.5 * V1 = 1.
    V = evaluate_policy(mdp, np.array([1, 0]))
    np.testing.assert_allclose(V, [1.0, 2.0], atol=1e-14)


def test_value_iteration_optimal_and_consistent() -> None:
    mdp = chain(0.9)
    res = value_iteration(mdp)
    np.testing.assert_array_equal(res.policy, [1, 0])
    np.testing.assert_allclose(res.V, [9.0, 10.0], atol=1e-9)
    np.testing.assert_allclose(res.Q.max(axis=1), res.V, atol=1e-12)
    Q = q_of_policy(mdp, res.policy)
    np.testing.assert_allclose(Q, res.Q, atol=1e-12)
    # Q of the other action in state 0: stay -> 0 + 0.9 * 9 = 8.1
    assert Q[0, 0] == pytest.approx(8.1)


def test_value_iteration_on_random_mdp_satisfies_bellman() -> None:
    rng = np.random.default_rng(3)
    P = rng.random((3, 7, 7))
    P /= P.sum(axis=2, keepdims=True)
    R = rng.normal(size=7)
    mdp = FiniteMDP(P, 0.95, reward=R)
    res = value_iteration(mdp)
    bellman = R + 0.95 * np.max(P @ res.V, axis=0)
    np.testing.assert_allclose(res.V, bellman, atol=1e-9)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"P": np.ones((2, 2, 2))}, "sums to"),
        ({"P": np.ones((2, 3))}, "shape"),
        ({"gamma": 1.0}, "gamma"),
        ({"gamma": -0.1}, "gamma"),
        ({"reward": np.zeros(3)}, "reward has shape"),
        ({"initial": np.array([0.7, 0.7])}, "initial"),
        ({"P": -np.eye(2)[None].repeat(2, 0)}, "negative"),
    ],
)
def test_invalid_mdp_named(kwargs: dict, message: str) -> None:
    base = {"P": np.eye(2)[None].repeat(2, axis=0), "gamma": 0.9}
    base.update(kwargs)
    with pytest.raises(ValueError, match=message):
        FiniteMDP(**base)


def test_bad_policy_named() -> None:
    mdp = chain()
    with pytest.raises(ValueError, match="policy has 3 entries; the MDP has 2 states"):
        evaluate_policy(mdp, np.array([0, 1, 0]))
    with pytest.raises(ValueError, match=r"policy\[1\] = 5 is not an action"):
        evaluate_policy(mdp, np.array([0, 5]))


def test_float32_rows_off_by_rounding_are_accepted_and_renormalised() -> None:
    rng = np.random.default_rng(3)
    P = rng.random((2, 7, 7)).astype(np.float32)
    P /= P.sum(axis=2, keepdims=True)  # float32 rows: off from 1 by a few 1e-8
    off = np.abs(P.astype(np.float64).sum(axis=2) - 1.0).max()
    assert 1e-9 < off < 1e-6
    mdp = FiniteMDP(P, 0.9, initial=np.full(7, 1 / 7, dtype=np.float32))
    np.testing.assert_allclose(mdp.P.sum(axis=2), 1.0, atol=1e-15)
    bad = P.astype(np.float64)
    bad[0, 0, 0] += 3e-8  # float64 rows keep the strict tolerance
    with pytest.raises(ValueError, match=r"P\[0, 0\] sums to"):
        FiniteMDP(bad, 0.9)
    far = P.copy()
    far[1, 2, 0] += np.float32(1e-4)
    with pytest.raises(ValueError, match=r"P\[1, 2\] sums to .*tolerance 9.54e-07"):
        FiniteMDP(far, 0.9)
