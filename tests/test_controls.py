"""Centred random rewards (irlkit.controls)."""

from __future__ import annotations

import numpy as np
import pytest

from irlkit.evaluation import centred_random_rewards, constant_direction
from irlkit.features import GaussianGrid, StepGrid


def test_step_grid_draws_have_no_constant_left() -> None:
    feats = StepGrid.from_bounds((-1.2,), (0.6,), 9)
    rng = np.random.default_rng(0)
    states = np.column_stack([rng.uniform(-1.2, 0.6, 2000), np.zeros(2000)])
    _c, residual = constant_direction(feats, states)
    assert residual < 1e-9
    rewards = centred_random_rewards(feats, 200, rng, states)
    means = np.array([r(states).mean() for r in rewards])
    assert np.allclose(means, 0.0, atol=1e-9)
    # the uncentred draws' constant, -sum(alpha) + alpha_cell, is gone: each draw takes both
    # signs over the state space
    assert all(r(states).min() < 0 < r(states).max() for r in rewards)


def test_basis_without_constants_is_refused() -> None:
    feats = GaussianGrid.from_bounds((0.0,), (1.0,), 2, dims=(0,), sigma=0.05)
    states = np.linspace(0, 1, 50)[:, None]
    with pytest.raises(ValueError, match="constant"):
        centred_random_rewards(feats, 3, np.random.default_rng(0), states)
