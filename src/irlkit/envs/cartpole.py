"""Batched CartPole-v1 (Gymnasium 1.x's dynamics, bit for bit, in numpy) and seals' fixed-horizon
CartPole (``seals/CartPole-v0``) over a batch of states."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from irlkit.envs.base import FloatArray, IntArray, StepResult, check_actions, check_states

__all__ = [
    "FORCE_MAG",
    "GRAVITY",
    "LENGTH",
    "MASSCART",
    "MASSPOLE",
    "MAX_EPISODE_STEPS",
    "SEALS_MAX_EPISODE_STEPS",
    "TAU",
    "THETA_THRESHOLD",
    "X_THRESHOLD",
    "CartPole",
    "FixedHorizonCartPole",
    "cartpole_step",
]

#: Gravity, m/s^2.
GRAVITY = 9.8
#: Mass of the cart and of the pole, kg.
MASSCART = 1.0
MASSPOLE = 0.1
#: Half the pole's length, m (Gymnasium's ``length``).
LENGTH = 0.5
#: The push of either action, N.
FORCE_MAG = 10.0
#: Seconds per step (explicit Euler).
TAU = 0.02
#: An episode fails once ``|x| > X_THRESHOLD`` (m) or ``|theta| > THETA_THRESHOLD`` (rad).
THETA_THRESHOLD = 12 * 2 * math.pi / 360
X_THRESHOLD = 2.4
#: Gymnasium's time limit for ``CartPole-v1``; seals' for ``seals/CartPole-v0``.
MAX_EPISODE_STEPS = 500
SEALS_MAX_EPISODE_STEPS = 500


def cartpole_step(
    states: FloatArray,
    actions: IntArray,
    *,
    masspole: float = MASSPOLE,
    length: float = LENGTH,
) -> FloatArray:
    """``(B, 4)`` next states of CartPole-v1, in Gymnasium's arithmetic order (checked input).

    Args:
        states: ``(B, 4)`` float64 ``(x, x_dot, theta, theta_dot)``.
        actions: ``(B,)`` int in {0, 1} (push left, push right).
        masspole, length: the pole's mass and half length (Gymnasium's by default; the
            changed-dynamics variants pass their own). The cart's mass, gravity, force and
            time step are Gymnasium's.
    """
    total_mass = masspole + MASSCART
    polemass_length = masspole * length
    x, x_dot, theta, theta_dot = (states[:, k] for k in range(4))
    force = np.where(actions == 1, FORCE_MAG, -FORCE_MAG)
    costheta = np.cos(theta)
    sintheta = np.sin(theta)
    temp = (force + polemass_length * np.square(theta_dot) * sintheta) / total_mass
    thetaacc = (GRAVITY * sintheta - costheta * temp) / (
        length * (4.0 / 3.0 - masspole * np.square(costheta) / total_mass)
    )
    xacc = temp - polemass_length * thetaacc * costheta / total_mass
    out = np.empty_like(states)
    out[:, 0] = x + TAU * x_dot
    out[:, 1] = x_dot + TAU * xacc
    out[:, 2] = theta + TAU * theta_dot
    out[:, 3] = theta_dot + TAU * thetaacc
    return out


def _ok(states: FloatArray) -> np.ndarray:
    """``(B,)`` True inside Gymnasium's bounds (not failed)."""
    x, theta = states[:, 0], states[:, 2]
    return ~(
        (x < -X_THRESHOLD)
        | (x > X_THRESHOLD)
        | (theta < -THETA_THRESHOLD)
        | (theta > THETA_THRESHOLD)
    )


@dataclass(frozen=True, eq=False)
class CartPole:
    """Gymnasium's ``CartPole-v1`` as pure batched dynamics.

    **Observation / internal state**: ``(x, x_dot, theta, theta_dot)``; Gymnasium's observation
    is the state rounded to float32, the internal state keeps float64.

    **Actions**: 0 push left, 1 push right (``FORCE_MAG`` newtons).

    **Dynamics**: Gymnasium's explicit Euler step of the cart-pole of Barto, Sutton and Anderson
    (:func:`cartpole_step`), ``TAU`` seconds.

    **Reward**: +1 on every step, the terminating one included.

    **Episode end**: terminated once ``|x| > 2.4`` or ``|theta| > 12 degrees``; Gymnasium's
    ``TimeLimit`` truncates after 500 steps.

    **Start**: every component uniform on ``[-0.05, 0.05]``.

    **Changed dynamics** (transfer): ``masspole`` and ``length`` (half the pole's length).

    The planner's box (``state_low``/``state_high``) is the failure bounds in ``x`` and
    ``theta`` and +-3 m/s, +-3.5 rad/s in the velocities (the Gymnasium adapter's CartPole
    preset); states beyond are clipped to it when interpolating.
    """

    name: str = "cartpole"
    gym_id: str | None = "CartPole-v1"
    state_dim: int = 4
    n_actions: int = 2
    state_low: FloatArray = field(
        default_factory=lambda: np.array([-X_THRESHOLD, -3.0, -THETA_THRESHOLD, -3.5])
    )
    state_high: FloatArray = field(
        default_factory=lambda: np.array([X_THRESHOLD, 3.0, THETA_THRESHOLD, 3.5])
    )
    max_episode_steps: int | None = MAX_EPISODE_STEPS
    deterministic: bool = True
    masspole: float = MASSPOLE
    length: float = LENGTH

    def __post_init__(self) -> None:
        for key in ("masspole", "length"):
            value = float(getattr(self, key))
            if not (np.isfinite(value) and value > 0.0):
                raise ValueError(
                    f"{self.name}: {key} must be a positive finite number; got {value}"
                )
            object.__setattr__(self, key, value)

    def _next(self, states: FloatArray, actions: IntArray) -> tuple[FloatArray, FloatArray]:
        x = check_states(states, self.state_dim, self.name)
        a = check_actions(actions, x.shape[0], self.n_actions, self.name)
        return x, cartpole_step(x, a, masspole=self.masspole, length=self.length)

    def step(
        self, states: FloatArray, actions: IntArray, rng: np.random.Generator | None = None
    ) -> StepResult:
        """Advance every state by its action (``rng`` is ignored: no randomness)."""
        _, nxt = self._next(states, actions)
        return StepResult(nxt, ~_ok(nxt), np.ones(nxt.shape[0]))

    def reset(self, rng: np.random.Generator, n: int) -> FloatArray:
        """``(n, 4)`` start states uniform on ``[-0.05, 0.05]^4``; with ``n = 1`` and
        ``rng = numpy.random.default_rng(seed)``, Gymnasium's ``reset(seed=seed)``."""
        if n < 0:
            raise ValueError(f"n must be >= 0; got {n}")
        return rng.uniform(low=-0.05, high=0.05, size=(n, 4))

    def is_terminal(self, states: FloatArray) -> np.ndarray:
        """``(B,)`` True outside the bounds (the pole fell or the cart left the track)."""
        return ~_ok(check_states(states, self.state_dim, self.name))

    def obs_to_state(self, obs: FloatArray) -> FloatArray:
        """Gymnasium observations ``(B, 4)`` to float64 internal states (the same values)."""
        return check_states(obs, 4, f"{self.name} observation").astype(np.float64, copy=True)

    def state_to_obs(self, states: FloatArray) -> FloatArray:
        """Internal states ``(B, 4)`` to observations (a float64 copy; Gymnasium's are float32)."""
        return check_states(states, self.state_dim, self.name).astype(np.float64, copy=True)


@dataclass(frozen=True, eq=False)
class FixedHorizonCartPole(CartPole):
    """seals' ``seals/CartPole-v0``: CartPole that never terminates, 500 steps an episode.

    The step is :class:`CartPole`'s, then ``theta`` is wrapped to ``[-pi, pi)`` (seals'
    ``(theta + pi) % (2 pi) - pi``); the reward is 1 when the state *after* the step is inside
    the bounds (``|x| < 2.4`` and ``|theta| < 12 degrees``), else 0. Nothing is terminal. As a
    state reward (paid for the state occupied) it is :meth:`upright` of the next state.
    """

    name: str = "seals-cartpole"
    gym_id: str | None = "seals/CartPole-v0"
    state_low: FloatArray = field(
        default_factory=lambda: np.array([-X_THRESHOLD, -3.0, -2 * THETA_THRESHOLD, -3.5])
    )
    state_high: FloatArray = field(
        default_factory=lambda: np.array([X_THRESHOLD, 3.0, 2 * THETA_THRESHOLD, 3.5])
    )
    max_episode_steps: int | None = SEALS_MAX_EPISODE_STEPS

    @staticmethod
    def upright(states: FloatArray) -> FloatArray:
        """``(B,)`` seals' reward of a state: 1 strictly inside the bounds, else 0."""
        x = np.asarray(states, dtype=np.float64)
        inside = (np.abs(x[:, 0]) < X_THRESHOLD) & (np.abs(x[:, 2]) < THETA_THRESHOLD)
        return inside.astype(np.float64)

    def step(
        self, states: FloatArray, actions: IntArray, rng: np.random.Generator | None = None
    ) -> StepResult:
        """Advance every state; ``theta`` wraps, nothing terminates, reward :meth:`upright`."""
        _, nxt = self._next(states, actions)
        nxt[:, 2] = (nxt[:, 2] + np.pi) % (2 * np.pi) - np.pi
        return StepResult(nxt, np.zeros(nxt.shape[0], dtype=bool), self.upright(nxt))

    def is_terminal(self, states: FloatArray) -> np.ndarray:
        """``(B,)`` all False: seals' CartPole never terminates."""
        return np.zeros(check_states(states, self.state_dim, self.name).shape[0], dtype=bool)
