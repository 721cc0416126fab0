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
    "acrobot": Acrobot,
    "continuous-grid": ContinuousGrid,
}

#: Accepted spellings (lower case) of each canonical env name.
_ALIASES: dict[str, str] = {
    "mountaincar": "mountaincar",
    "mountaincar-v0": "mountaincar",
    "acrobot": "acrobot",
    "acrobot-v1": "acrobot",
    "continuous-grid": "continuous-grid",
    "continuous_grid": "continuous-grid",
    "irlkit/continuousgrid-v0": "continuous-grid",
}


def canonical_name(name: str) -> str:
    """The canonical name ("mountaincar", "acrobot", "continuous-grid") of an env alias.

    Case-insensitive; accepts the canonical names, "continuous_grid" and the Gymnasium ids
    "MountainCar-v0", "Acrobot-v1", "irlkit/ContinuousGrid-v0". ``ValueError`` otherwise.
    """
    key = name.strip().lower()
    if key not in _ALIASES:
        raise ValueError(
            f"unknown environment {name!r}; known: mountaincar, acrobot, continuous-grid, "
            "MountainCar-v0, Acrobot-v1, irlkit/ContinuousGrid-v0"
        )
    return _ALIASES[key]


def make(name: str) -> BatchedEnv:
    """The batched env called ``name`` (any alias :func:`canonical_name` accepts)."""
    return _FACTORIES[canonical_name(name)]()


__all__ = [
    "Acrobot",
    "BatchedEnv",
    "BatchedPolicy",
    "ContinuousGrid",
    "ContinuousGridEnv",
    "EpisodeStats",
    "MountainCar",
    "StepResult",
    "canonical_name",
    "continuous_grid_reward",
    "make",
    "run_episodes",
]
