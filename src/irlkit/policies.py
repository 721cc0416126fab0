"""Batched policy objects: energy-pumping heuristics, random and epsilon-greedy policies.

A policy is any callable ``states (B, state_dim) -> actions (B,)`` (int64) over internal states
(see :class:`irlkit.envs.base.BatchedPolicy`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import numpy as np

from irlkit.envs.base import FloatArray, IntArray, as_generator, check_states

__all__ = [
    "AcrobotEnergyPolicy",
    "EpsilonGreedy",
    "MountainCarEnergyPolicy",
    "RandomPolicy",
]


def _generator(rng: np.random.Generator | int | None, owner: str) -> np.random.Generator:
    gen = as_generator(rng, owner)
    if gen is None:
        raise ValueError(f"{owner}: rng must be a numpy.random.Generator or an int seed; got None")
    return gen


class MountainCarEnergyPolicy:
    """MountainCar: push in the direction of the velocity (action 2 if ``v >= 0`` else 0).

    At ``v == 0`` (every start state) it pushes right. From Gymnasium's start distribution it
    reaches the flag every time, in about 119 steps on average (the solved threshold is 110).
    """

    def __call__(self, states: FloatArray) -> IntArray:
        """``(B, 2)`` (position, velocity) -> ``(B,)`` actions in {0, 2}."""
        states = check_states(states, 2, "MountainCarEnergyPolicy")
        return np.where(states[:, 1] >= 0.0, 2, 0).astype(np.int64)


class AcrobotEnergyPolicy:
    """Acrobot: a bang-bang torque that pumps energy into the swing.

    Args:
        rule: ``"dtheta2"`` (default) applies +1 torque when ``dtheta2 > 0`` and -1 otherwise
            (action 2 or 0; ``dtheta2 == 0`` gives -1). ``"dtheta1"`` applies +1 torque when
            ``dtheta1 < 0`` and -1 otherwise (``dtheta1 == 0`` gives -1): the torque on the
            second joint reacts on the first link, so this pushes along link 1's swing.

    Measured from Gymnasium's start distribution (``tests/test_policies.py`` checks it): the
    ``"dtheta2"`` rule reaches the goal from about 99.7% of starts in about 90-91 steps on
    average (a few starts never get there in 500 steps); ``"dtheta1"`` from every one of 10,000
    starts in about 85 steps.
    """

    def __init__(self, rule: Literal["dtheta2", "dtheta1"] = "dtheta2") -> None:
        if rule not in ("dtheta2", "dtheta1"):
            raise ValueError(f"rule must be 'dtheta2' or 'dtheta1'; got {rule!r}")
        self.rule = rule

    def __call__(self, states: FloatArray) -> IntArray:
        """``(B, 4)`` (theta1, theta2, dtheta1, dtheta2) -> ``(B,)`` actions in {0, 2}."""
        states = check_states(states, 4, "AcrobotEnergyPolicy")
        push = states[:, 3] > 0.0 if self.rule == "dtheta2" else states[:, 2] < 0.0
        return np.where(push, 2, 0).astype(np.int64)


class RandomPolicy:
    """Uniformly random actions in ``range(n_actions)`` from a seeded generator.

    Args:
        n_actions: number of actions.
        rng: a ``numpy.random.Generator`` (shared, advanced by each call) or an int seed.

    ``deterministic`` is False, so Monte Carlo values (:mod:`irlkit.values`) average several
    rollouts per state.
    """

    deterministic = False

    def __init__(self, n_actions: int, rng: np.random.Generator | int) -> None:
        if int(n_actions) < 1:
            raise ValueError(f"n_actions must be >= 1; got {n_actions}")
        self.n_actions = int(n_actions)
        self.rng = _generator(rng, "RandomPolicy")

    def __call__(self, states: FloatArray) -> IntArray:
        """``(B, n)`` states -> ``(B,)`` independent uniform actions."""
        states = np.asarray(states)
        if states.ndim != 2:
            raise ValueError(f"RandomPolicy: states must have shape (B, n); got {states.shape}")
        return np.asarray(
            self.rng.integers(0, self.n_actions, size=states.shape[0]), dtype=np.int64
        )


class EpsilonGreedy:
    """With probability ``epsilon`` a uniformly random action, otherwise ``policy``'s.

    Args:
        policy: the batched policy to perturb.
        epsilon: probability in ``[0, 1]`` of acting at random, independently per state.
        n_actions: number of actions.
        rng: a ``numpy.random.Generator`` or an int seed.

    ``deterministic`` is False when ``epsilon > 0``; with ``epsilon == 0`` it is the wrapped
    policy's ``deterministic`` (True when the policy has no such attribute).
    """

    def __init__(
        self,
        policy: Callable[[FloatArray], IntArray],
        epsilon: float,
        n_actions: int,
        rng: np.random.Generator | int,
    ) -> None:
        if not callable(policy):
            raise ValueError(f"EpsilonGreedy: policy must be callable; got {policy!r}")
        if not 0.0 <= float(epsilon) <= 1.0:
            raise ValueError(f"epsilon must be in [0, 1]; got {epsilon}")
        if int(n_actions) < 1:
            raise ValueError(f"n_actions must be >= 1; got {n_actions}")
        self.policy = policy
        self.epsilon = float(epsilon)
        self.n_actions = int(n_actions)
        self.rng = _generator(rng, "EpsilonGreedy")
        self.deterministic = self.epsilon == 0.0 and bool(getattr(policy, "deterministic", True))

    def __call__(self, states: FloatArray) -> IntArray:
        """``(B, n)`` states -> ``(B,)`` actions; draws ``B`` coins and ``B`` random actions."""
        actions = np.array(self.policy(states), dtype=np.int64)
        if actions.ndim != 1:
            raise ValueError(f"EpsilonGreedy: policy returned shape {actions.shape}; expected (B,)")
        explore = self.rng.random(actions.shape[0]) < self.epsilon
        random_actions = np.asarray(self.rng.integers(0, self.n_actions, size=actions.shape[0]))
        actions[explore] = random_actions[explore]
        return actions
