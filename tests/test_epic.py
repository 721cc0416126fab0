"""Tests of the EPIC pseudometric on cases with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from irlkit.metrics import epic_distance, state_reward_as_transition


def _setup(seed: int = 0):
    rng = np.random.default_rng(seed)
    s = rng.uniform(-1, 1, size=(400, 2))
    a = rng.integers(0, 3, size=400)
    s2 = np.clip(s + rng.normal(0, 0.1, size=s.shape), -1, 1)
    kw = {
        "gamma": 0.9,
        "state_samples": rng.uniform(-1, 1, size=(128, 2)),
        "next_state_samples": rng.uniform(-1, 1, size=(128, 2)),
        "action_samples": rng.integers(0, 3, size=128),
    }
    return s, a, s2, kw


def R(s):
    return np.sin(3 * s[:, 0]) + s[:, 1] ** 2


def phi(s):
    return np.cos(2 * s[:, 0]) * s[:, 1] + 0.5 * s[:, 0]


def test_shaped_rescaled_copy_is_zero() -> None:
    s, a, s2, kw = _setup()
    shaped = lambda x, u, y: 3.0 * R(x) + 0.9 * phi(y) - phi(x) + 7.0  # noqa: E731
    d = epic_distance(state_reward_as_transition(R), shaped, s, a, s2, **kw)
    assert d == pytest.approx(0.0, abs=1e-6)


def test_negation_is_one() -> None:
    s, a, s2, kw = _setup()
    d = epic_distance(
        state_reward_as_transition(R), state_reward_as_transition(lambda x: -R(x)), s, a, s2, **kw
    )
    assert d == pytest.approx(1.0, abs=1e-9)


def test_unrelated_reward_in_between_and_constant_undefined() -> None:
    s, a, s2, kw = _setup()
    other = state_reward_as_transition(lambda x: np.cos(5 * x[:, 1]))
    d = epic_distance(state_reward_as_transition(R), other, s, a, s2, **kw)
    assert d is not None and 0.2 < d < 0.9
    const = state_reward_as_transition(lambda x: np.full(x.shape[0], 2.0))
    assert epic_distance(state_reward_as_transition(R), const, s, a, s2, **kw) is None
