"""Batched MountainCar-v0: Gymnasium 1.x's dynamics, bit for bit, over a batch of states."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from irlkit._compiled import resolve_backend
from irlkit.envs._threads import (
    finish_slice,
    keep_freed_memory,
    run_counted_slices,
    slice_bounds,
    take_slice,
)
from irlkit.envs.base import (
    FloatArray,
    IntArray,
    StepResult,
    check_actions,
    check_states,
    prepare_kernel_input,
)

#: Push of the engine per step, in velocity units per step (Gymnasium's ``force``).
__all__ = [
    "FORCE",
    "GOAL_POSITION",
    "GOAL_VELOCITY",
    "GRAVITY",
    "MAX_EPISODE_STEPS",
    "MAX_POSITION",
    "MAX_SPEED",
    "MIN_POSITION",
    "START_HIGH",
    "START_LOW",
    "THREAD_MIN_ROWS",
    "MountainCar",
    "mountaincar_row",
    "mountaincar_step",
    "mountaincar_step_kernel",
    "mountaincar_step_slices",
]

FORCE = 0.001
#: Gravity's pull along the slope per step (Gymnasium's ``gravity``); the slope term is
#: ``cos(3 * position) * -GRAVITY``.
GRAVITY = 0.0025
#: Speed limit, in position units per step (Gymnasium's ``max_speed``).
MAX_SPEED = 0.07
#: Left wall and right edge of the track, in position units.
MIN_POSITION = -1.2
MAX_POSITION = 0.6
#: The flag: an episode ends once the position reaches it with velocity >= ``GOAL_VELOCITY``.
GOAL_POSITION = 0.5
GOAL_VELOCITY = 0.0
#: Start positions are uniform on ``[START_LOW, START_HIGH]`` with velocity 0.
START_LOW = -0.6
START_HIGH = -0.4
#: Gymnasium's time limit for ``MountainCar-v0``.
MAX_EPISODE_STEPS = 200

#: Rows per chunk of the batched step: small enough that temporaries stay in cache.
_CHUNK = 8192
#: The compiled step splits a batch over threads only from twice this many rows (this many are
#: about 0.4 ms of work on one core, against a few tens of microseconds to hand a slice to a pool
#: thread); smaller batches run in the calling thread alone. Slices shrink along the batch down
#: to a quarter of this (see :func:`irlkit.envs._threads.slice_bounds`).
THREAD_MIN_ROWS = 16_384


def mountaincar_step(
    states: FloatArray, actions: IntArray, backend: str | None = None, threads: int | None = None
) -> tuple[FloatArray, np.ndarray, FloatArray]:
    """One step of MountainCar-v0 for a batch, in Gymnasium's arithmetic order.

    Args:
        states: ``(B, 2)`` float64 (position, velocity), finite.
        actions: ``(B,)`` int in {0, 1, 2} (push left, no push, push right).
        backend: ``"numba"`` (the compiled kernel) or ``"numpy"`` (the reference below); by
            default ``$IRLKIT_KERNELS``, else numba (:mod:`irlkit._compiled`). Both give the same
            bits.
        threads: the most threads the compiled step may use; by default
            :func:`irlkit._compiled.thread_count` (``$IRLKIT_THREADS``, else the CPUs). A batch
            of at least ``2 * THREAD_MIN_ROWS`` rows is split into contiguous slices that
            shrink along the batch, smaller ones run in the calling thread; the result is the
            same whatever the split.

    Returns:
        ``(next_states (B, 2), terminated (B,), reward (B,))``. The reward is -1 on every step,
        including the terminating one (Gymnasium's ``reward = -1.0`` is unconditional).
    """
    if resolve_backend(backend) == "numba":
        return _compiled_step(states, actions, threads)
    return _mountaincar_step_numpy(states, actions)


def _mountaincar_step_numpy(
    states: FloatArray, actions: IntArray, force: float = FORCE, gravity: float = GRAVITY
) -> tuple[FloatArray, np.ndarray, FloatArray]:
    """The numpy reference of :func:`mountaincar_step` (checked inputs); ``force`` and
    ``gravity`` default to Gymnasium's (a changed-dynamics car passes its own)."""
    B = states.shape[0]
    out = np.empty((B, 2), dtype=np.float64)
    terminated = np.empty(B, dtype=np.bool_)
    for lo in range(0, B, _CHUNK):
        hi = min(lo + _CHUNK, B)
        p = states[lo:hi, 0]
        # velocity += (action - 1) * force + cos(3 * position) * (-gravity)
        push = (actions[lo:hi] - 1) * force
        slope = np.multiply(3, p)
        np.cos(slope, out=slope)
        slope *= -gravity
        push += slope
        v = np.add(states[lo:hi, 1], push, out=push)
        np.clip(v, -MAX_SPEED, MAX_SPEED, out=v)
        pos = np.add(p, v, out=slope)
        np.clip(pos, MIN_POSITION, MAX_POSITION, out=pos)
        # The left wall is inelastic: at the wall, a leftward velocity becomes 0.
        v[(pos == MIN_POSITION) & (v < 0)] = 0.0
        np.greater_equal(pos, GOAL_POSITION, out=terminated[lo:hi])
        terminated[lo:hi] &= v >= GOAL_VELOCITY
        out[lo:hi, 0] = pos
        out[lo:hi, 1] = v
    return out, terminated, np.full(B, -1.0)


# The compiled step (numba): Gymnasium's scalar arithmetic in its order, one row at a time; the
# numpy function above is its reference (tests/test_envs_kernels.py).


@njit(cache=True, nogil=True)
def mountaincar_row(position: float, velocity: float, a: int) -> tuple[float, float, bool]:
    """One MountainCar-v0 step of one state: ``(position, velocity, terminated)``."""
    velocity += (a - 1) * FORCE + math.cos(3 * position) * (-GRAVITY)
    velocity = min(max(velocity, -MAX_SPEED), MAX_SPEED)
    position += velocity
    position = min(max(position, MIN_POSITION), MAX_POSITION)
    if position == MIN_POSITION and velocity < 0:
        velocity = 0.0
    return position, velocity, position >= GOAL_POSITION and velocity >= GOAL_VELOCITY


@njit(cache=True, nogil=True)
def mountaincar_step_kernel(
    states: np.ndarray,
    actions: np.ndarray,
    out: np.ndarray,
    terminated: np.ndarray,
    reward: np.ndarray,
) -> int:
    """MountainCar-v0 steps of ``states (B, 2)`` by ``actions (B,)`` into ``out``,
    ``terminated`` and ``reward``; returns -1, or the first row with a non-finite state or an
    action not in ``range(3)`` (rows before it are written)."""
    for i in range(states.shape[0]):
        position = states[i, 0]
        velocity = states[i, 1]
        a = actions[i]
        if not (math.isfinite(position) and math.isfinite(velocity)) or a < 0 or a > 2:
            return i
        out[i, 0], out[i, 1], terminated[i] = mountaincar_row(position, velocity, a)
        reward[i] = -1.0
    return -1


@njit(cache=True, nogil=True)
def mountaincar_step_slices(
    states: np.ndarray,
    actions: np.ndarray,
    out: np.ndarray,
    terminated: np.ndarray,
    reward: np.ndarray,
    table: np.ndarray,
    counter: np.ndarray,
    results: np.ndarray,
) -> None:
    """:func:`mountaincar_step_kernel` on the slices ``table[k]`` that this thread takes, until
    none is left (see :func:`irlkit.envs._threads.run_counted_slices`)."""
    while True:
        k = take_slice(counter)
        if k >= table.shape[0]:
            return
        lo, hi = table[k, 0], table[k, 1]
        results[k] = mountaincar_step_kernel(
            states[lo:hi], actions[lo:hi], out[lo:hi], terminated[lo:hi], reward[lo:hi]
        )
        finish_slice(counter)


def _compiled_step(
    states: FloatArray, actions: IntArray, threads: int | None = None
) -> tuple[FloatArray, np.ndarray, FloatArray]:
    """The compiled step over threads, with the reference checks' errors (see
    :func:`mountaincar_step`); on an error no result is returned."""
    arr, acts = prepare_kernel_input(states, actions, 2, "mountaincar")
    B = arr.shape[0]
    keep_freed_memory()  # the next step reuses these outputs' memory (see envs/_threads.py)
    out = np.empty((B, 2))
    terminated = np.empty(B, dtype=np.bool_)
    reward = np.empty(B)

    def kernel(table: np.ndarray, counter: np.ndarray, results: np.ndarray) -> None:
        mountaincar_step_slices(arr, acts, out, terminated, reward, table, counter, results)

    bounds = slice_bounds(B, THREAD_MIN_ROWS, threads)
    if len(bounds) == 1:  # a small batch: no slicing, no thread
        bad = int(mountaincar_step_kernel(arr, acts, out, terminated, reward))
    else:
        bad = run_counted_slices(kernel, bounds, threads)
    if bad >= 0:  # the reference checks name the problem
        check_states(arr, 2, "mountaincar")
        check_actions(np.asarray(actions), B, 3, "mountaincar")
        raise AssertionError(f"mountaincar: the kernel refused row {bad} that the checks accept")
    return out, terminated, reward


@dataclass(frozen=True, eq=False)
class MountainCar:
    """Gymnasium's ``MountainCar-v0`` as pure batched dynamics.

    **Observation / internal state**: ``(position, velocity)`` in
    ``[-1.2, 0.6] x [-0.07, 0.07]``; Gymnasium's observation is the same pair rounded to float32,
    the internal state keeps float64.

    **Actions**: 0 push left, 1 no push, 2 push right.

    **Dynamics** (one step, as Gymnasium computes it)::

        velocity += (action - 1) * FORCE + cos(3 * position) * (-GRAVITY)
        velocity = clip(velocity, -MAX_SPEED, MAX_SPEED)
        position = clip(position + velocity, MIN_POSITION, MAX_POSITION)
        if position == MIN_POSITION and velocity < 0: velocity = 0

    **Reward**: -1 on every step, the terminating step included.

    **Episode end**: terminated when ``position >= 0.5`` and ``velocity >= 0``; Gymnasium's
    ``TimeLimit`` truncates after 200 steps (``max_episode_steps``; never reported as terminated).

    **Start**: position uniform on ``[-0.6, -0.4]``, velocity 0.

    **Changed dynamics** (transfer): ``force`` and ``gravity`` default to Gymnasium's
    ``FORCE`` and ``GRAVITY``. A car with any other value steps by the numpy reference with its
    own constants (the compiled kernels hold Gymnasium's): its ``backend`` is set to
    ``"numpy"``, and asking for ``"numba"`` is an error.
    """

    name: str = "mountaincar"
    gym_id: str | None = "MountainCar-v0"
    state_dim: int = 2
    n_actions: int = 3
    state_low: FloatArray = field(default_factory=lambda: np.array([MIN_POSITION, -MAX_SPEED]))
    state_high: FloatArray = field(default_factory=lambda: np.array([MAX_POSITION, MAX_SPEED]))
    max_episode_steps: int | None = MAX_EPISODE_STEPS
    deterministic: bool = True
    #: ``"numba"`` or ``"numpy"`` step (see :func:`mountaincar_step`); None: ``$IRLKIT_KERNELS``.
    backend: str | None = None
    #: The most threads of the compiled step (see :func:`mountaincar_step`); None:
    #: :func:`irlkit._compiled.thread_count`.
    threads: int | None = None
    #: The engine's push per step (Gymnasium's ``force``).
    force: float = FORCE
    #: Gravity's pull along the slope per step (Gymnasium's ``gravity``).
    gravity: float = GRAVITY

    def __post_init__(self) -> None:
        for key in ("force", "gravity"):
            value = float(getattr(self, key))
            if not (np.isfinite(value) and value > 0.0):
                raise ValueError(
                    f"{self.name}: {key} must be a positive finite number; got {value}"
                )
            object.__setattr__(self, key, value)
        if not self.default_dynamics:
            if self.backend == "numba":
                raise ValueError(
                    f"{self.name}: changed dynamics (force={self.force}, gravity={self.gravity}) "
                    "step by the numpy reference; the compiled kernel holds Gymnasium's constants"
                )
            object.__setattr__(self, "backend", "numpy")

    @property
    def default_dynamics(self) -> bool:
        """True when ``force`` and ``gravity`` are Gymnasium's."""
        return self.force == FORCE and self.gravity == GRAVITY

    def step(
        self, states: FloatArray, actions: IntArray, rng: np.random.Generator | None = None
    ) -> StepResult:
        """Advance every state by its action (``rng`` is ignored: no randomness)."""
        if resolve_backend(self.backend) == "numba":  # the kernel checks its input itself
            return StepResult(*_compiled_step(states, actions, self.threads))
        states = check_states(states, self.state_dim, self.name)
        actions = check_actions(actions, states.shape[0], self.n_actions, self.name)
        next_states, terminated, reward = _mountaincar_step_numpy(
            states, actions, self.force, self.gravity
        )
        return StepResult(next_states, terminated, reward)

    def reset(self, rng: np.random.Generator, n: int) -> FloatArray:
        """``(n, 2)`` start states: position U[-0.6, -0.4], velocity 0.

        With ``rng = numpy.random.default_rng(seed)`` and ``n = 1`` this is exactly the state of
        Gymnasium's ``reset(seed=seed)``.
        """
        if n < 0:
            raise ValueError(f"n must be >= 0; got {n}")
        states = np.zeros((n, 2))
        states[:, 0] = rng.uniform(START_LOW, START_HIGH, size=n)
        return states

    def is_terminal(self, states: FloatArray) -> np.ndarray:
        """``(B,)`` True where ``position >= 0.5`` and ``velocity >= 0`` (the goal)."""
        states = check_states(states, self.state_dim, self.name)
        return (states[:, 0] >= GOAL_POSITION) & (states[:, 1] >= GOAL_VELOCITY)

    def obs_to_state(self, obs: FloatArray) -> FloatArray:
        """Gymnasium observations ``(B, 2)`` to float64 internal states (the same pair)."""
        return check_states(obs, 2, f"{self.name} observation").astype(np.float64, copy=True)

    def state_to_obs(self, states: FloatArray) -> FloatArray:
        """Internal states ``(B, 2)`` to observations (a float64 copy; Gymnasium's are float32)."""
        return check_states(states, self.state_dim, self.name).astype(np.float64, copy=True)
