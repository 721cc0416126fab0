"""What irlkit fills in for known Gymnasium ids where the env itself does not say it.

:data:`PRESETS` gives finite bounds for unbounded velocities, which dimensions are angles, how the
observation maps to the state, the terminal test and the planner's defaults;
:func:`irlkit.envs.gymnasium_adapter.from_gymnasium` reads them, and any of it can be overridden
there by keyword.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from irlkit.envs.base import BoolArray, FloatArray

#: A map between batches of observations and of internal states.
StatesFn = Callable[[FloatArray], FloatArray]

__all__ = ["PRESETS", "Preset", "StatesFn", "has_goal"]


def _pendulum_obs_to_state(obs: FloatArray) -> FloatArray:
    return np.column_stack([np.arctan2(obs[:, 1], obs[:, 0]), obs[:, 2]])


def _pendulum_state_to_obs(states: FloatArray) -> FloatArray:
    return np.column_stack([np.cos(states[:, 0]), np.sin(states[:, 0]), states[:, 1]])


def _cartpole_terminal(env: Any) -> Callable[[FloatArray], BoolArray]:
    x_max, th_max = float(env.x_threshold), float(env.theta_threshold_radians)

    def is_terminal(states: FloatArray) -> BoolArray:
        x, th = states[:, 0], states[:, 2]
        return np.asarray((x < -x_max) | (x > x_max) | (th < -th_max) | (th > th_max))

    return is_terminal


def _mountaincar_terminal(env: Any) -> Callable[[FloatArray], BoolArray]:
    goal, speed = float(env.goal_position), float(getattr(env, "goal_velocity", 0.0))

    def is_terminal(states: FloatArray) -> BoolArray:
        return np.asarray((states[:, 0] >= goal) & (states[:, 1] >= speed))

    return is_terminal


@dataclass(frozen=True)
class Preset:
    """What irlkit fills in for a known env id where the env itself does not say it.

    Attributes:
        state_low, state_high: the state box (``None`` entries: take the observation space's).
        periodic: which state dimensions are angles (the planner wraps them).
        obs_to_state, state_to_obs: when the observation is not the state itself.
        terminal: builds the terminal test from the unwrapped env (reading its thresholds).
        planner: the planner's default ``grid_shape``/``gamma`` (see
            :func:`irlkit.planning.planner_expert`).
        goal: whether an episode's termination is reaching a goal (MountainCar, Acrobot), so
            that a success rate means something; False where termination is failure
            (CartPole) or never comes (Pendulum), and the return is what to report.
    """

    state_low: tuple[float | None, ...] | None = None
    state_high: tuple[float | None, ...] | None = None
    periodic: tuple[bool, ...] | None = None
    obs_to_state: StatesFn | None = None
    state_to_obs: StatesFn | None = None
    terminal: Callable[[Any], Callable[[FloatArray], BoolArray]] | None = None
    planner: dict[str, object] = field(default_factory=dict)
    goal: bool = False


#: Presets for Gymnasium's classic-control ids. CartPole's velocity bounds (+-3 m/s, +-3.5 rad/s)
#: cover the states a balancing policy visits (states beyond are clipped to the box by the
#: planner's interpolation); Pendulum's state is (theta, theta_dot) with theta an angle.
PRESETS: dict[str, Preset] = {
    "CartPole-v1": Preset(
        state_low=(-2.4, -3.0, None, -3.5),
        state_high=(2.4, 3.0, None, 3.5),
        terminal=_cartpole_terminal,
        planner={"grid_shape": (9, 9, 21, 21), "gamma": 0.99},
    ),
    "Pendulum-v1": Preset(
        state_low=(-np.pi, -8.0),
        state_high=(np.pi, 8.0),
        periodic=(True, False),
        obs_to_state=_pendulum_obs_to_state,
        state_to_obs=_pendulum_state_to_obs,
        planner={"grid_shape": (101, 101), "gamma": 0.99},
    ),
    "MountainCar-v0": Preset(terminal=_mountaincar_terminal, goal=True),
    "MountainCarContinuous-v0": Preset(terminal=_mountaincar_terminal, goal=True),
    "Acrobot-v1": Preset(
        state_low=(-np.pi, -np.pi, None, None),
        state_high=(np.pi, np.pi, None, None),
        periodic=(True, True, False, False),
        goal=True,
    ),
}


def has_goal(env_id: str | None) -> bool:
    """Whether ``env_id``'s termination is reaching a goal (:attr:`Preset.goal`); an id without a
    preset is taken as goal-less: its return is reported, not a "success" rate."""
    preset = PRESETS.get(env_id or "")
    return preset is not None and preset.goal
