"""Random rewards that are nulls: drawn from the basis, centred so that no constant is left.

Weights uniform in ``[-1, 1]^d`` are not a null over step bases. Every step function is -1 outside
its cell, so ``R(s) = -sum(alpha) + alpha_cell(s)``: the constant ``-sum(alpha)`` dominates, and
its sign alone (about half the draws each way) makes a draw the task's own shape ("every step
costs") or the negated one's. A constant per step is exactly the MountainCar and Acrobot reward,
so such draws "work".

:func:`centred_random_rewards` draws the same uniform weights and then moves them along the
basis's constant direction ``c`` (the least-squares solution of ``features(states) @ c = 1``)
until the reward's mean over reference states is 0. What is left is the draw's shape over the
state space, with no "every step costs" or "every step pays" in it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from irlkit.envs.base import FloatArray
from irlkit.rewards import LinearReward

__all__ = ["centred_random_rewards", "constant_direction"]


def constant_direction(features: Any, states: FloatArray) -> tuple[FloatArray, float]:
    """``(c, residual)``: the weights whose reward is closest to 1 at ``states`` (least
    squares) and the RMS distance of ``features(states) @ c`` from 1 (0 when the basis spans the
    constants, as step grids do)."""
    Phi = np.asarray(features(states), dtype=np.float64)
    c, *_ = np.linalg.lstsq(Phi, np.ones(Phi.shape[0]), rcond=None)
    residual = float(np.sqrt(np.mean((Phi @ c - 1.0) ** 2)))
    return np.asarray(c, dtype=np.float64), residual


def centred_random_rewards(
    features: Any, n: int, rng: np.random.Generator, states: FloatArray
) -> list[LinearReward]:
    """``n`` random rewards over ``features`` whose mean over ``states`` is 0 (module docstring).

    Each draw is ``alpha`` uniform in ``[-1, 1]^d`` minus ``t * c``, with ``c`` from
    :func:`constant_direction` and ``t`` chosen so that ``mean(features(states) @ alpha) = 0``.
    ValueError if the basis cannot represent a constant (then no draw can be centred).
    """
    if n < 0:
        raise ValueError(f"n must be >= 0; got {n}")
    x = np.asarray(states, dtype=np.float64)
    if x.ndim != 2 or x.shape[0] == 0:
        raise ValueError(f"states must be a non-empty (B, n) array; got shape {x.shape}")
    c, residual = constant_direction(features, x)
    Phi = np.asarray(features(x), dtype=np.float64)
    unit = float(np.mean(Phi @ c))
    if residual > 0.1 or abs(unit) < 1e-12:
        raise ValueError(
            f"the basis does not span the constant reward over these states (RMS residual "
            f"{residual:.3g}): its random rewards cannot be centred"
        )
    out = []
    for _ in range(n):
        alpha = rng.uniform(-1.0, 1.0, features.n_features)
        alpha = alpha - (float(np.mean(Phi @ alpha)) / unit) * c
        out.append(LinearReward(features, alpha))
    return out
