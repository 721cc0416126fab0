"""Batched simulators: Gymnasium's MountainCar-v0 and Acrobot-v1 reproduced exactly, NR00's grids.

Importing this package registers ``irlkit/ContinuousGrid-v0`` with Gymnasium.
"""

from __future__ import annotations

from collections.abc import Callable

from irlkit.envs.acrobot import Acrobot
from irlkit.envs.base import (
    BatchedEnv,
    BatchedPolicy,
    EpisodeStats,
    StepResult,
    run_episodes,
)
from irlkit.envs.continuous_grid import (
    ContinuousGrid,
    ContinuousGridEnv,
    continuous_grid_reward,
    register_gym_env,
)
from irlkit.envs.mountaincar import MountainCar

register_gym_env()

_FACTORIES: dict[str, Callable[[], BatchedEnv]] = {
    "mountaincar": MountainCar,
    "mountaincar-v0": MountainCar,
    "acrobot": Acrobot,
    "acrobot-v1": Acrobot,
    "continuous-grid": ContinuousGrid,
    "irlkit/continuousgrid-v0": ContinuousGrid,
}


def make(name: str) -> BatchedEnv:
    """The batched env called ``name`` (case-insensitive).

    Accepts "mountaincar", "acrobot", "continuous-grid" and the Gymnasium ids "MountainCar-v0",
    "Acrobot-v1", "irlkit/ContinuousGrid-v0".
    """
    key = name.strip().lower()
    if key not in _FACTORIES:
        raise ValueError(
            f"unknown environment {name!r}; known: mountaincar, acrobot, continuous-grid, "
            "MountainCar-v0, Acrobot-v1, irlkit/ContinuousGrid-v0"
        )
    return _FACTORIES[key]()


__all__ = [
    "Acrobot",
    "BatchedEnv",
    "BatchedPolicy",
    "ContinuousGrid",
    "ContinuousGridEnv",
    "EpisodeStats",
    "MountainCar",
    "StepResult",
    "continuous_grid_reward",
    "make",
    "run_episodes",
]
