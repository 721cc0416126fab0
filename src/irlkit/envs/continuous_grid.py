"""NR00's continuous grid world (section 5): batched dynamics and a registered Gymnasium env."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from irlkit.envs.base import FloatArray, IntArray, StepResult, check_actions, check_states
from irlkit.envs.spec import PlannerSpec

__all__ = [
    "ACTION_NAMES",
    "GOAL_LOW",
    "GYM_ID",
    "MOVES",
    "NOISE",
    "STEP_SIZE",
    "ContinuousGrid",
    "ContinuousGridEnv",
    "continuous_grid_reward",
    "continuous_grid_step",
    "register_gym_env",
]

#: Length of one intended move, in units of the square's side.
STEP_SIZE = 0.2
#: Each coordinate gets independent noise uniform on ``[-NOISE, NOISE]`` after the move.
NOISE = 0.1
#: The true reward is 1 in ``[GOAL_LOW, 1]^2`` and 0 elsewhere.
GOAL_LOW = 0.8
#: Action names and their ``(dx, dy)`` unit moves: the lead's 5x5 grid world's order.
ACTION_NAMES = ("north", "east", "south", "west")
MOVES = np.array([[0.0, 1.0], [1.0, 0.0], [0.0, -1.0], [-1.0, 0.0]])
#: The id under which :class:`ContinuousGridEnv` is registered when :mod:`irlkit.envs` is imported.
GYM_ID = "irlkit/ContinuousGrid-v0"


def continuous_grid_reward(states: FloatArray) -> FloatArray:
    """``(B,)`` the true reward ``R(s)``: 1 where ``s`` is in ``[0.8, 1]^2``, else 0.

    Args:
        states: ``(B, 2)`` positions ``(x, y)``.
    """
    states = np.asarray(states, dtype=np.float64)
    return np.all(states >= GOAL_LOW, axis=-1).astype(np.float64)


def continuous_grid_step(
    states: FloatArray, actions: IntArray, rng: np.random.Generator, noise: float = NOISE
) -> FloatArray:
    """``(B, 2)`` next positions: the move of ``STEP_SIZE``, plus U[-noise, noise] noise
    (NR00's 0.1 by default), clipped.

    Args:
        states: ``(B, 2)`` positions in ``[0, 1]^2``.
        actions: ``(B,)`` int in {0, 1, 2, 3} (north, east, south, west).
        rng: draws the ``(B, 2)`` noise, row by row, x before y.
        noise: half-width of each coordinate's uniform noise.
    """
    drawn = rng.uniform(-noise, noise, size=states.shape)
    nxt = states + STEP_SIZE * MOVES[actions]
    nxt += drawn
    np.clip(nxt, 0.0, 1.0, out=nxt)
    return nxt


@dataclass(frozen=True, eq=False)
class ContinuousGrid:
    """NR00's continuous grid world (section 5) as pure batched dynamics.

    **State**: position ``(x, y)`` in ``[0, 1]^2`` (also the Gymnasium observation).

    **Actions**: 0 north (+y), 1 east (+x), 2 south (-y), 3 west (-x), as in the 5x5 grid world.

    **Dynamics**: ``clip(s + 0.2 * move + U[-0.1, 0.1]^2, 0, 1)``, the noise independent on each
    coordinate; ``step`` therefore needs ``rng``.

    **Reward**: the state reward ``R(s) = 1`` if ``s`` is in ``[0.8, 1]^2`` else 0, paid for the
    state the agent is in when it acts (the state the step leaves), the convention of
    :mod:`irlkit.mdp` (``V = R + gamma P V``). A rollout from ``s_0`` thus earns
    ``sum_t gamma^t R(s_t)``, ``t = 0 .. T - 1``.

    **Episode end**: never terminates and has no time limit (NR00 truncates trajectories at 30
    steps and discounts by 0.9; both belong to the experiment, not the env).

    **Start**: uniform on ``[0, 1]^2``.
    """

    name: str = "continuous-grid"
    gym_id: str | None = GYM_ID
    state_dim: int = 2
    n_actions: int = 4
    state_low: FloatArray = field(default_factory=lambda: np.zeros(2))
    state_high: FloatArray = field(default_factory=lambda: np.ones(2))
    max_episode_steps: int | None = None
    deterministic: bool = False
    #: No dimension wraps: the walls clip the position.
    periodic: tuple[bool, ...] = (False, False)
    #: The grid planner's default: 50 x 50 nodes as in NR00 section 5, gamma 0.9, each node's
    #: successors averaged over 16 samples of the noise.
    planner: PlannerSpec = field(default=PlannerSpec(grid_shape=(50, 50), gamma=0.9, n_samples=16))
    #: Half-width of each coordinate's uniform noise (NR00's 0.1; the changed-dynamics variant
    #: of :mod:`irlkit.tasks` widens it).
    noise: float = NOISE

    def step(
        self, states: FloatArray, actions: IntArray, rng: np.random.Generator | None = None
    ) -> StepResult:
        """Advance every state; ``reward`` is ``R`` of the states left, nothing terminates."""
        if rng is None:
            raise ValueError(
                f"{self.name} is stochastic: step needs rng (a numpy.random.Generator)"
            )
        states = check_states(states, self.state_dim, self.name)
        actions = check_actions(actions, states.shape[0], self.n_actions, self.name)
        nxt = continuous_grid_step(states, actions, rng, self.noise)
        return StepResult(
            nxt, np.zeros(states.shape[0], dtype=np.bool_), continuous_grid_reward(states)
        )

    def reset(self, rng: np.random.Generator, n: int) -> FloatArray:
        """``(n, 2)`` start states uniform on the square."""
        if n < 0:
            raise ValueError(f"n must be >= 0; got {n}")
        return rng.uniform(0.0, 1.0, size=(n, 2))

    def is_terminal(self, states: FloatArray) -> np.ndarray:
        """``(B,)`` all False: the continuous grid world never terminates."""
        states = check_states(states, self.state_dim, self.name)
        return np.zeros(states.shape[0], dtype=np.bool_)

    def obs_to_state(self, obs: FloatArray) -> FloatArray:
        """Observations are the positions: a float64 copy."""
        return check_states(obs, 2, f"{self.name} observation").astype(np.float64, copy=True)

    def state_to_obs(self, states: FloatArray) -> FloatArray:
        """States are the observations: a float64 copy."""
        return check_states(states, 2, self.name).astype(np.float64, copy=True)


class ContinuousGridEnv(gymnasium.Env[FloatArray, np.int64]):
    """NR00's continuous grid world as a Gymnasium env (``irlkit/ContinuousGrid-v0``).

    Steps through :func:`continuous_grid_step` with the env's ``np_random`` (seeded by
    ``reset(seed=...)``). Observation: ``Box(0, 1, (2,), float64)``; actions: ``Discrete(4)``;
    reward: ``R`` of the state left (see :class:`ContinuousGrid`); never terminated or truncated
    (wrap it in ``gymnasium.wrappers.TimeLimit`` or pass ``max_episode_steps`` to ``make``).
    """

    metadata = {"render_modes": []}  # noqa: RUF012 - Gymnasium declares it a class attribute

    def __init__(self) -> None:
        self.observation_space = spaces.Box(0.0, 1.0, shape=(2,), dtype=np.float64)
        self.action_space = spaces.Discrete(4)
        self._state: FloatArray | None = None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[FloatArray, dict[str, Any]]:
        super().reset(seed=seed)
        self._state = self.np_random.uniform(0.0, 1.0, size=2)
        return self._state.copy(), {}

    def step(self, action: np.int64) -> tuple[FloatArray, float, bool, bool, dict[str, Any]]:
        if self._state is None:
            raise RuntimeError("call reset before step")
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r} is not in Discrete(4)")
        state = self._state[None, :]
        reward = float(continuous_grid_reward(state)[0])
        self._state = continuous_grid_step(state, np.array([int(action)]), self.np_random)[0]
        return self._state.copy(), reward, False, False, {}


def register_gym_env() -> None:
    """Register :class:`ContinuousGridEnv` as ``irlkit/ContinuousGrid-v0`` (once)."""
    if GYM_ID not in gymnasium.registry:
        gymnasium.register(id=GYM_ID, entry_point=f"{__name__}:ContinuousGridEnv")
