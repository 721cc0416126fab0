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
from irlkit.envs.cartpole import CartPole, FixedHorizonCartPole
from irlkit.envs.continuous_grid import (
    ContinuousGrid,
    ContinuousGridEnv,
    continuous_grid_reward,
    register_gym_env,
)
from irlkit.envs.gymnasium_adapter import GymnasiumEnv, from_gymnasium
from irlkit.envs.mountaincar import MountainCar

register_gym_env()

_FACTORIES: dict[str, Callable[[], BatchedEnv]] = {
    "mountaincar": MountainCar,
    "acrobot": Acrobot,
    "continuous-grid": ContinuousGrid,
    "cartpole": CartPole,
    "seals-cartpole": FixedHorizonCartPole,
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
    "cartpole": "cartpole",
    "seals-cartpole": "seals-cartpole",
}


def register(name: str, factory: Callable[[], BatchedEnv], *aliases: str) -> None:
    """Make ``factory`` reachable as ``make(name)`` (and under each alias), for every command.

    ``name`` is the canonical name (as :func:`canonical_name` returns it); names are
    case-insensitive. Registering a name again replaces it.
    """
    key = name.strip().lower()
    if not key:
        raise ValueError("an environment needs a non-empty name")
    _FACTORIES[key] = factory
    for alias in (key, *aliases):
        _ALIASES[alias.strip().lower()] = key


def _gymnasium_id(name: str) -> str | None:
    """``name`` itself if it is a registered Gymnasium id (exact spelling), else ``None``."""
    import gymnasium as gym

    return name if name in gym.registry else None


def canonical_name(name: str) -> str:
    """The canonical name of an env alias: a registered name ("mountaincar", "acrobot",
    "continuous-grid", or one added with :func:`register`), or a Gymnasium id.

    Case-insensitive for registered names; accepts "continuous_grid" and the Gymnasium ids
    "MountainCar-v0", "Acrobot-v1", "irlkit/ContinuousGrid-v0". Any other registered Gymnasium
    id (exact spelling, e.g. "CartPole-v1") is its own canonical name and :func:`make` wraps
    it with :func:`from_gymnasium`. ``ValueError`` otherwise.
    """
    key = name.strip().lower()
    if key in _ALIASES:
        return _ALIASES[key]
    gym_id = _gymnasium_id(name.strip())
    if gym_id is not None:
        return gym_id
    raise ValueError(
        f"unknown environment {name!r}; known: {', '.join(sorted(_FACTORIES))}, "
        "MountainCar-v0, Acrobot-v1, irlkit/ContinuousGrid-v0, or any Gymnasium id whose state "
        "can be set (e.g. CartPole-v1, Pendulum-v1)"
    )


def make(name: str) -> BatchedEnv:
    """The batched env called ``name`` (any alias :func:`canonical_name` accepts)."""
    key = canonical_name(name)
    if key in _FACTORIES:
        return _FACTORIES[key]()
    return from_gymnasium(key)


__all__ = [
    "Acrobot",
    "BatchedEnv",
    "BatchedPolicy",
    "CartPole",
    "ContinuousGrid",
    "ContinuousGridEnv",
    "EpisodeStats",
    "FixedHorizonCartPole",
    "GymnasiumEnv",
    "MountainCar",
    "StepResult",
    "canonical_name",
    "continuous_grid_reward",
    "from_gymnasium",
    "make",
    "register",
    "run_episodes",
]
