"""The validated, immutable `Trajectory` of one episode and the `Demonstrations` container."""

from __future__ import annotations

import json
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import InitVar, dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

__all__ = [
    "ActionSpec",
    "DatasetError",
    "Demonstrations",
    "Trajectory",
    "check_trajectories",
    "demonstration_warnings",
]

ActionSpec = gym.spaces.Space[Any] | int | None


class DatasetError(ValueError):
    """A dataset that cannot be read: corrupted, truncated, inconsistent or mismatched."""


def _json_copy(obj: Any, *, name: str) -> dict[str, Any]:
    """A plain-JSON deep copy of the mapping ``obj`` (tuples become lists); ValueError otherwise."""
    if obj is None:
        return {}
    if not isinstance(obj, Mapping):
        raise ValueError(f"{name} must be a dict, got {type(obj).__name__}")
    try:
        text = json.dumps(dict(obj), allow_nan=False, sort_keys=True)
    except (TypeError, ValueError) as exc:
        raise ValueError(
            f"{name} must be JSON-serialisable (str keys, finite numbers): {exc}"
        ) from exc
    copied: dict[str, Any] = json.loads(text)
    return copied


def _readonly(array: NDArray[Any]) -> NDArray[Any]:
    out = np.array(array, copy=True)
    out.setflags(write=False)
    return out


def _first_bad_index(bad: NDArray[np.bool_]) -> tuple[int, ...]:
    return tuple(int(i) for i in np.argwhere(bad)[0])


def _check_finite(array: NDArray[Any], name: str) -> None:
    if array.dtype.kind == "f" or array.dtype.kind == "c":
        bad = ~np.isfinite(array)
        if bad.any():
            index = _first_bad_index(bad)
            raise ValueError(f"{name} has a non-finite value {array[index]} at index {index}")


def _check_numeric(array: NDArray[Any], name: str) -> None:
    if array.dtype.kind not in "biuf":
        raise ValueError(f"{name} must be a numeric array, got dtype {array.dtype}")


def _check_actions(actions: NDArray[Any], space: ActionSpec) -> None:
    """Check ``actions`` ``(T, ...)`` against ``space`` (an int is ``Discrete(n)``)."""
    if space is None:
        return
    if isinstance(space, bool) or not isinstance(space, int | gym.spaces.Discrete | gym.spaces.Box):
        raise ValueError(
            f"action space must be an int (number of actions), Discrete or Box, got {space!r}"
        )
    if isinstance(space, int | gym.spaces.Discrete):
        n, start = (space, 0) if isinstance(space, int) else (int(space.n), int(space.start))
        if n < 1:
            raise ValueError(f"n_actions must be >= 1, got {n}")
        if actions.ndim != 1:
            raise ValueError(
                f"actions must have shape (T,) for a discrete action space, got {actions.shape}"
            )
        if actions.dtype.kind not in "iu":
            raise ValueError(
                f"actions must be integers for a discrete action space, got dtype {actions.dtype}"
            )
        bad = (actions < start) | (actions >= start + n)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ValueError(
                f"actions[{i}] = {int(actions[i])} is outside the action space "
                f"{{{start}, ..., {start + n - 1}}}"
            )
        return
    if actions.shape[1:] != space.shape:
        raise ValueError(
            f"actions must have shape (T, *{space.shape}) for {space}, got {actions.shape}"
        )
    bad = (actions < space.low) | (actions > space.high)
    if bad.any():
        index = _first_bad_index(bad)
        raise ValueError(f"actions{list(index)} = {actions[index]} is outside {space}")


@dataclass(frozen=True, eq=False)
class Trajectory:
    """One episode: ``T`` actions between ``T + 1`` Gymnasium observations.

    Attributes:
        observations: ``(T + 1, *obs_shape)`` the observation after reset, then after each step.
        actions: ``(T, *act_shape)`` the action taken at each step (integers for Discrete).
        rewards: ``(T,)`` float64 rewards, or ``None`` when not recorded.
        terminated: True if the last step entered a terminal state (Gymnasium's ``terminated``).
        truncated: True if the episode was cut by a time limit (Gymnasium's ``truncated``). At most
            one of the two is true; both false means the episode was cut for another reason.
        metadata: a JSON-able dict (copied on construction).
        action_space: construction-only; an int ``n_actions`` (``Discrete(n)``), a ``Discrete`` or
            ``Box`` space to check the actions against, or ``None`` to skip that check.

    Arrays are copied and made read-only. Bad input raises ``ValueError`` naming the field (and the
    first offending index).
    """

    observations: NDArray[Any]
    actions: NDArray[Any]
    rewards: NDArray[np.float64] | None = None
    terminated: bool = False
    truncated: bool = False
    metadata: dict[str, Any] = field(default_factory=dict)
    action_space: InitVar[ActionSpec] = None

    def __post_init__(self, action_space: ActionSpec) -> None:
        obs = np.asarray(self.observations)
        acts = np.asarray(self.actions)
        _check_numeric(obs, "observations")
        _check_numeric(acts, "actions")
        if obs.ndim < 1:
            raise ValueError("observations must have a leading time axis of length T + 1")
        if acts.ndim < 1 or acts.shape[0] < 1:
            raise ValueError(f"actions must have shape (T, ...) with T >= 1, got {acts.shape}")
        n_steps = acts.shape[0]
        if obs.shape[0] != n_steps + 1:
            raise ValueError(
                f"observations has {obs.shape[0]} rows; with {n_steps} actions it needs "
                f"{n_steps + 1} (T + 1)"
            )
        _check_finite(obs, "observations")
        _check_finite(acts, "actions")
        _check_actions(acts, action_space)
        rews = None
        if self.rewards is not None:
            rews = np.asarray(self.rewards)
            _check_numeric(rews, "rewards")
            if rews.shape != (n_steps,):
                raise ValueError(f"rewards must have shape ({n_steps},), got {rews.shape}")
            rews = rews.astype(np.float64)
            _check_finite(rews, "rewards")
            rews = _readonly(rews)
        for name in ("terminated", "truncated"):
            value = getattr(self, name)
            if not isinstance(value, bool | np.bool_):
                raise ValueError(f"{name} must be a bool, got {type(value).__name__}")
        if self.terminated and self.truncated:
            raise ValueError("terminated and truncated are both true; an episode ends one way")
        object.__setattr__(self, "observations", _readonly(obs))
        object.__setattr__(self, "actions", _readonly(acts))
        object.__setattr__(self, "rewards", rews)
        object.__setattr__(self, "terminated", bool(self.terminated))
        object.__setattr__(self, "truncated", bool(self.truncated))
        object.__setattr__(self, "metadata", _json_copy(self.metadata, name="metadata"))

    def __len__(self) -> int:
        """The number of steps ``T``."""
        return int(self.actions.shape[0])

    @property
    def obs_t(self) -> NDArray[Any]:
        """``(T, *obs_shape)`` the observation each action was taken in."""
        return self.observations[:-1]

    @property
    def next_obs(self) -> NDArray[Any]:
        """``(T, *obs_shape)`` the observation after each action."""
        return self.observations[1:]


@dataclass(frozen=True, eq=False)
class Demonstrations:
    """A set of trajectories from one environment.

    Attributes:
        trajectories: the episodes, in order (a tuple).
        env_id: the Gymnasium id of the environment (``"MountainCar-v0"``), or ``None``.
        metadata: a JSON-able dict about the whole set, e.g. ``{"synthetic": True, "expert": ...}``.
    """

    trajectories: tuple[Trajectory, ...]
    env_id: str | None = None
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        trajs = tuple(self.trajectories)
        for i, traj in enumerate(trajs):
            if not isinstance(traj, Trajectory):
                raise ValueError(f"trajectories[{i}] is a {type(traj).__name__}, not a Trajectory")
        if self.env_id is not None and (not isinstance(self.env_id, str) or not self.env_id):
            raise ValueError(f"env_id must be a non-empty str or None, got {self.env_id!r}")
        object.__setattr__(self, "trajectories", trajs)
        object.__setattr__(self, "metadata", _json_copy(self.metadata, name="metadata"))

    def __len__(self) -> int:
        """The number of episodes."""
        return len(self.trajectories)

    def __iter__(self) -> Iterator[Trajectory]:
        return iter(self.trajectories)

    def __getitem__(self, index: int) -> Trajectory:
        return self.trajectories[index]

    @property
    def n_steps(self) -> int:
        """The total number of steps over all episodes."""
        return sum(len(t) for t in self.trajectories)


def check_trajectories(trajectories: Sequence[Trajectory]) -> tuple[Trajectory, ...]:
    """Check that ``trajectories`` is a non-empty sequence of consistent `Trajectory` objects.

    Consistent: the same observation shape and dtype kind, the same action shape, and either all
    or none have rewards. Returns them as a tuple.
    """
    trajs = tuple(trajectories)
    if not trajs:
        raise ValueError("trajectories is empty; a dataset needs at least one episode")
    for i, traj in enumerate(trajs):
        if not isinstance(traj, Trajectory):
            raise ValueError(f"trajectories[{i}] is a {type(traj).__name__}, not a Trajectory")
    first = trajs[0]
    for i, traj in enumerate(trajs[1:], start=1):
        if traj.observations.shape[1:] != first.observations.shape[1:]:
            raise ValueError(
                f"trajectories[{i}].observations rows have shape {traj.observations.shape[1:]}; "
                f"trajectories[0] has {first.observations.shape[1:]}"
            )
        if traj.actions.shape[1:] != first.actions.shape[1:]:
            raise ValueError(
                f"trajectories[{i}].actions rows have shape {traj.actions.shape[1:]}; "
                f"trajectories[0] has {first.actions.shape[1:]}"
            )
        if (traj.rewards is None) != (first.rewards is None):
            raise ValueError(
                f"trajectories[{i}] {'has' if traj.rewards is not None else 'lacks'} rewards "
                "but trajectories[0] does not; all or none must have rewards"
            )
    return trajs


def demonstration_warnings(demos: Any, n_actions: int) -> list[str]:
    """What makes a set of demonstrations useless for IRL: no episode reaches the goal, or a
    single action held throughout. Empty when neither holds."""
    out = []
    if not any(t.terminated for t in demos.trajectories):
        out.append(f"none of the {len(demos)} demonstrated episodes reaches the goal")
    acts = np.concatenate([np.asarray(t.actions).reshape(-1) for t in demos.trajectories])
    used = np.unique(acts)
    if used.size <= 1:
        which = int(used[0]) if used.size else "no"
        out.append(f"the demonstrations hold a single action ({which}) in all {acts.size} steps")
    return out
