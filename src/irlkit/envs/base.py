"""The batched-environment interface, its input checks, and the batched episode runner."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from irlkit._arrays import BoolArray, FloatArray, IntArray
from irlkit.envs.spec import PlannerSpec

__all__ = [
    "BatchedEnv",
    "BatchedPolicy",
    "BoolArray",
    "EpisodeObserver",
    "EpisodeStats",
    "FloatArray",
    "IntArray",
    "StepResult",
    "as_generator",
    "check_actions",
    "check_states",
    "periodic_dims",
    "planner_spec",
    "run_episodes",
]


def as_generator(
    rng: np.random.Generator | int | None, owner: str | None = None
) -> np.random.Generator | None:
    """``rng`` as a Generator: an int seeds a new one, a Generator or None is returned unchanged
    (None never draws OS entropy); anything else is a ``ValueError`` (naming ``owner``, if given).

    The one place irlkit turns an ``rng`` argument into a ``numpy.random.Generator``.
    """
    if rng is None or isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, int | np.integer) and not isinstance(rng, bool):
        return np.random.default_rng(int(rng))
    prefix = f"{owner}: " if owner else ""
    raise ValueError(
        f"{prefix}rng must be a numpy.random.Generator, an int seed or None; got {rng!r}"
    )


@runtime_checkable
class BatchedPolicy(Protocol):
    """A policy over a batch of internal states: ``(B, state_dim) -> (B,)`` int64 actions."""

    def __call__(self, states: FloatArray) -> IntArray: ...


@dataclass(frozen=True)
class StepResult:
    """The outcome of one batched step.

    Attributes:
        next_states: ``(B, state_dim)`` internal states after the step.
        terminated: ``(B,)`` True where the step entered a terminal state (Gymnasium's
            ``terminated``; time limits are never reported here).
        reward: ``(B,)`` the true task reward Gymnasium pays for the step.
    """

    next_states: FloatArray
    terminated: BoolArray
    reward: FloatArray


class BatchedEnv(Protocol):
    """Pure, batched dynamics of one task.

    Internal states are float64 arrays of shape ``(B, state_dim)``; actions are int64 ``(B,)`` in
    ``range(n_actions)``. ``state_low``/``state_high`` bound the state box that samplers and
    planners use. ``max_episode_steps`` is Gymnasium's time limit (``None`` for none).

    Two members are optional, so that an env without them still is one; read them through
    :func:`periodic_dims` and :func:`planner_spec`, which fill in the defaults:

    - ``periodic: tuple[bool, ...]``, which state dimensions are angles that wrap from
      ``state_high`` to ``state_low`` (default: none);
    - ``planner: PlannerSpec``, the grid planner's default settings on this task (default: none,
      the caller then names a grid).
    """

    # Read-only members, so that frozen dataclasses (and plain attributes) implement them.
    @property
    def name(self) -> str: ...
    @property
    def gym_id(self) -> str | None: ...
    @property
    def state_dim(self) -> int: ...
    @property
    def n_actions(self) -> int: ...
    @property
    def state_low(self) -> FloatArray: ...
    @property
    def state_high(self) -> FloatArray: ...
    @property
    def max_episode_steps(self) -> int | None: ...
    @property
    def deterministic(self) -> bool: ...

    def step(
        self, states: FloatArray, actions: IntArray, rng: np.random.Generator | None = None
    ) -> StepResult:
        """Advance every state by its action. ``rng`` is required when the env is stochastic."""
        ...

    def reset(self, rng: np.random.Generator, n: int) -> FloatArray:
        """``(n, state_dim)`` start states drawn from the task's start distribution."""
        ...

    def is_terminal(self, states: FloatArray) -> BoolArray:
        """``(B,)`` True where a state is terminal (``step`` reports ``terminated`` entering it)."""
        ...

    def obs_to_state(self, obs: FloatArray) -> FloatArray:
        """Gymnasium observations ``(B, obs_dim)`` to internal states ``(B, state_dim)``."""
        ...

    def state_to_obs(self, states: FloatArray) -> FloatArray:
        """Internal states ``(B, state_dim)`` to Gymnasium observations ``(B, obs_dim)``."""
        ...


def periodic_dims(env: BatchedEnv) -> tuple[bool, ...]:
    """Which state dimensions of ``env`` wrap: ``env.periodic`` where the env has it (any
    sequence of ``state_dim`` booleans), else none. ``ValueError`` naming the env if its
    ``periodic`` has the wrong length."""
    attr = getattr(env, "periodic", None)
    if attr is None:
        return (False,) * int(env.state_dim)
    flags = np.asarray(attr).reshape(-1)
    if flags.shape != (env.state_dim,) or flags.dtype.kind not in "bui":
        raise ValueError(
            f"env {env.name!r}: periodic must hold {env.state_dim} booleans (one per state "
            f"dimension); got {attr!r}"
        )
    return tuple(bool(f) for f in flags)


def planner_spec(env: BatchedEnv) -> PlannerSpec | None:
    """``env.planner``, the grid planner's default settings on ``env``, or None where the env has
    none. ``ValueError`` naming the env if it is not a :class:`PlannerSpec` with one grid
    dimension per state dimension."""
    spec = getattr(env, "planner", None)
    if spec is None:
        return None
    if not isinstance(spec, PlannerSpec):
        raise ValueError(f"env {env.name!r}: planner must be a PlannerSpec; got {spec!r}")
    if len(spec.grid_shape) != env.state_dim:
        raise ValueError(
            f"env {env.name!r}: planner.grid_shape has {len(spec.grid_shape)} entries; the env "
            f"has state_dim {env.state_dim}"
        )
    return spec


def check_states(states: FloatArray, state_dim: int, name: str) -> FloatArray:
    """``states`` as a float64 ``(B, state_dim)`` array, or a ``ValueError`` naming the problem."""
    arr = np.asarray(states, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != state_dim:
        raise ValueError(f"{name}: states must have shape (B, {state_dim}); got {arr.shape}")
    if not np.isfinite(arr).all():
        row = int(np.argwhere(~np.isfinite(arr))[0, 0])
        raise ValueError(f"{name}: states[{row}] is not finite: {arr[row]}")
    return arr


def check_actions(actions: IntArray, batch: int, n_actions: int, name: str) -> IntArray:
    """``actions`` as an int64 ``(batch,)`` array in ``range(n_actions)``, or a ``ValueError``."""
    arr = np.asarray(actions)
    if arr.shape != (batch,):
        raise ValueError(f"{name}: actions must have shape ({batch},); got {arr.shape}")
    if arr.dtype.kind not in "iu":
        raise ValueError(f"{name}: actions must be integers; got dtype {arr.dtype}")
    arr = arr.astype(np.int64, copy=False)
    if batch and (arr.min() < 0 or arr.max() >= n_actions):
        bad = int(np.argwhere((arr < 0) | (arr >= n_actions))[0, 0])
        raise ValueError(f"{name}: actions[{bad}] = {arr[bad]} is not in range({n_actions})")
    return arr


def prepare_kernel_input(
    states: FloatArray, actions: IntArray, state_dim: int, name: str
) -> tuple[FloatArray, IntArray]:
    """Contiguous float64 states and int64 actions for a compiled step, after the shape and dtype
    checks of :func:`check_states` and :func:`check_actions` (with their errors); the kernel
    checks the values (finite, in range) in its own pass."""
    arr = np.asarray(states, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != state_dim:
        check_states(arr, state_dim, name)  # raises
    acts = np.asarray(actions)
    if acts.shape != (arr.shape[0],) or acts.dtype.kind not in "iu":
        check_actions(acts, arr.shape[0], 3, name)  # raises
    return np.ascontiguousarray(arr), np.ascontiguousarray(acts, dtype=np.int64)


#: ``on_step(live, states, actions, result)`` of :func:`run_episodes`.
EpisodeObserver = Callable[[IntArray, FloatArray, IntArray, StepResult], None]


@dataclass(frozen=True, eq=False)
class EpisodeStats:
    """The outcome of :func:`run_episodes` for a batch of ``B`` episodes.

    Attributes:
        lengths: ``(B,)`` steps taken by each episode (its termination step, or ``max_steps``).
        returns: ``(B,)`` sum of ``gamma**t * reward_t`` over the steps taken.
        success: ``(B,)`` True where the episode terminated within ``max_steps`` steps.
        final_states: ``(B, state_dim)`` the state each episode ended in.
        states: ``(T + 1, B, state_dim)`` visited states when recorded (``T`` = the longest
            episode), NaN after an episode's end; ``None`` otherwise.
        actions: ``(T, B)`` actions taken when recorded, -1 after an episode's end; else ``None``.
    """

    lengths: IntArray
    returns: FloatArray
    success: BoolArray
    final_states: FloatArray
    states: FloatArray | None = None
    actions: IntArray | None = None

    @property
    def success_rate(self) -> float:
        """Fraction of episodes that terminated (NaN for an empty batch)."""
        return float(self.success.mean()) if self.success.size else float("nan")

    @property
    def mean_length(self) -> float:
        """Mean episode length over all episodes, time-limited ones counted at ``max_steps``."""
        return float(self.lengths.mean()) if self.lengths.size else float("nan")

    @property
    def mean_return(self) -> float:
        """Mean (discounted, if ``gamma < 1``) return over all episodes."""
        return float(self.returns.mean()) if self.returns.size else float("nan")


def run_episodes(
    env: BatchedEnv,
    policy: Callable[[FloatArray], IntArray],
    starts: FloatArray,
    *,
    max_steps: int | None = None,
    rng: np.random.Generator | int | None = None,
    gamma: float = 1.0,
    record: bool = False,
    on_step: EpisodeObserver | None = None,
) -> EpisodeStats:
    """Run one episode from each start state, all at once, until termination or ``max_steps``.

    Every step calls ``policy`` once on the ``(L, state_dim)`` states of the ``L`` episodes still
    running and ``env.step`` once on them; finished episodes are masked out. The reward of the
    terminating step is counted (Gymnasium's convention), and episodes that hit the limit are
    time-limited, not successful (Gymnasium's ``truncated``).

    Args:
        env: the batched environment.
        policy: any callable ``states (L, state_dim) -> actions (L,)``.
        starts: ``(B, state_dim)`` start states (e.g. ``env.reset(rng, B)``).
        max_steps: step limit; defaults to ``env.max_episode_steps``.
        rng: generator (or int seed) for stochastic dynamics; required when
            ``env.deterministic`` is False.
        gamma: discount of the returns (1 gives Gymnasium's undiscounted return).
        record: also keep every visited state and action (memory ``(T + 1) * B * state_dim``).
        on_step: called after every step as ``on_step(live, states, actions, result)``: the
            indices (into ``starts``, ascending) of the episodes that stepped, their states
            before the step, their actions and the step's :class:`StepResult`. The episodes
            the next step runs are ``live[~result.terminated]``.

    Returns:
        :class:`EpisodeStats` with per-episode lengths, returns and success flags.
    """
    states = check_states(starts, env.state_dim, env.name).copy()
    limit = env.max_episode_steps if max_steps is None else max_steps
    if limit is None:
        raise ValueError(f"{env.name} has no time limit; pass max_steps")
    if limit < 0:
        raise ValueError(f"max_steps must be >= 0; got {limit}")
    if not 0.0 <= gamma <= 1.0:
        raise ValueError(f"gamma must be in [0, 1]; got {gamma}")
    gen = as_generator(rng, "run_episodes")
    if gen is None and not env.deterministic:
        raise ValueError(f"{env.name} is stochastic: run_episodes needs rng")
    B = states.shape[0]
    lengths = np.zeros(B, dtype=np.int64)
    returns = np.zeros(B)
    success = np.zeros(B, dtype=np.bool_)
    live = np.arange(B)
    visited: list[FloatArray] = [states.copy()] if record else []
    taken: list[IntArray] = []
    discount = 1.0
    for _ in range(limit):
        if live.size == 0:
            break
        current = states[live]
        actions = np.asarray(policy(current))
        if actions.shape != (live.size,):
            raise ValueError(
                f"policy returned shape {actions.shape} for {live.size} states; expected "
                f"({live.size},)"
            )
        result = env.step(current, actions, gen)
        states[live] = result.next_states
        returns[live] += discount * result.reward
        lengths[live] += 1
        success[live] = result.terminated
        if record:
            frame = np.full((B, env.state_dim), np.nan)
            frame[live] = result.next_states
            visited.append(frame)
            act = np.full(B, -1, dtype=np.int64)
            act[live] = actions
            taken.append(act)
        if on_step is not None:
            on_step(live, current, actions, result)
        live = live[~result.terminated]
        discount *= gamma
    return EpisodeStats(
        lengths=lengths,
        returns=returns,
        success=success,
        final_states=states,
        states=np.stack(visited) if record else None,
        actions=(np.stack(taken) if taken else np.zeros((0, B), dtype=np.int64))
        if record
        else None,
    )
