"""Any Gymnasium env whose state can be set, as a :class:`~irlkit.envs.base.BatchedEnv`.

:func:`from_gymnasium` wraps a Gymnasium env (an id or an instance) whose internal state can be
read and written: classic control keeps it in ``env.unwrapped.state``; for any other env pass
``get_state``/``set_state``. A batch is stepped one row at a time on a private copy of the env
(``copy.deepcopy`` of ``env.unwrapped``, so the user's env is never touched): set the row's
state, call the env's own ``step``, read the state back. The next states, rewards and
``terminated`` flags are therefore the env's own, bit for bit; the price is one Python call of
the env per row (about 10-20 microseconds for classic control), against the vectorised
MountainCar and Acrobot of :mod:`irlkit.envs`.

What is taken from the env:

- the step (next state, reward, ``terminated``) and the start distribution (``reset``);
- the time limit (``env.spec.max_episode_steps``);
- the state box: the observation space's bounds where the observation is the state, with the
  unbounded dimensions (CartPole's velocities) given by ``state_low``/``state_high`` or a preset;
- the actions: a ``Discrete`` space's ``n`` actions, or a continuous ``Box`` discretised into
  ``n_levels`` evenly spaced values per dimension (Pendulum's torque), all combinations;
- the terminal test: ``is_terminal`` if given, else the env's ``_terminal()`` method where it has
  one (Acrobot), else a preset for CartPole (its ``x_threshold``/``theta_threshold_radians``)
  and MountainCar (its ``goal_position``/``goal_velocity``), else "no state is terminal"
  (right for tasks that never terminate, such as Pendulum).

The presets (:data:`PRESETS`) only fill in what the env does not say (finite bounds for unbounded
velocities, which dimensions are angles, how the observation maps to the state); any of it can be
overridden by keyword.
"""

from __future__ import annotations

import copy
import itertools
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from irlkit.envs.base import (
    BoolArray,
    FloatArray,
    IntArray,
    StepResult,
    check_actions,
    check_states,
)
from irlkit.envs.gymnasium_presets import PRESETS, Preset, StatesFn

StateGetter = Callable[[Any], FloatArray]
StateSetter = Callable[[Any, FloatArray], None]

__all__ = [
    "PRESETS",
    "GymnasiumEnv",
    "Preset",
    "StateNotSettableError",
    "from_gymnasium",
    "with_action_indices",
    "with_env_actions",
]


class StateNotSettableError(TypeError, ValueError):
    """The env keeps no state irlkit can read and write (pass ``get_state``/``set_state``).

    A ``ValueError`` too: the command line refuses such an env in one line, as bad input."""


def _default_get_state(env: Any) -> FloatArray:
    return np.array(env.state, dtype=np.float64)


def _default_set_state(env: Any, state: FloatArray) -> None:
    env.state = np.array(state, dtype=np.float64)
    # CartPole pays 0 and warns for steps after a termination it has seen; every step here is
    # from a fresh state.
    if hasattr(env, "steps_beyond_terminated"):
        env.steps_beyond_terminated = None


class GymnasiumEnv:
    """A Gymnasium env as batched dynamics (build it with :func:`from_gymnasium`).

    Besides the :class:`~irlkit.envs.base.BatchedEnv` members it has ``periodic`` (angles, for
    the planner), ``actions`` (the env action of each index), ``planner_defaults`` and
    :meth:`state_reward`, the env's reward as a reward on states.
    """

    def __init__(
        self,
        env: Any,
        *,
        name: str,
        gym_id: str | None,
        get_state: StateGetter,
        set_state: StateSetter,
        actions: list[Any],
        state_low: FloatArray,
        state_high: FloatArray,
        periodic: FloatArray,
        max_episode_steps: int | None,
        deterministic: bool,
        is_terminal: Callable[[FloatArray], BoolArray] | None,
        obs_to_state: StatesFn | None,
        state_to_obs: StatesFn | None,
        planner_defaults: dict[str, object],
    ) -> None:
        self._env = env
        self._get = get_state
        self._set = set_state
        self.name = name
        self.gym_id = gym_id
        self.actions = actions
        self.state_low = state_low
        self.state_high = state_high
        self.state_dim = int(state_low.shape[0])
        self.n_actions = len(actions)
        self.periodic = periodic
        self.max_episode_steps = max_episode_steps
        self.deterministic = deterministic
        self._terminal = is_terminal
        self._obs_to_state = obs_to_state
        self._state_to_obs = state_to_obs
        self.planner_defaults = dict(planner_defaults)

    def __repr__(self) -> str:
        return f"GymnasiumEnv({self.gym_id or self.name!r}, n_actions={self.n_actions})"

    def step(
        self, states: FloatArray, actions: IntArray, rng: np.random.Generator | None = None
    ) -> StepResult:
        """The env's own step from every state (one call of the env per row)."""
        states = check_states(states, self.state_dim, self.name)
        acts = check_actions(actions, states.shape[0], self.n_actions, self.name)
        if not self.deterministic:
            if rng is None:
                raise ValueError(f"{self.name} is stochastic: step needs rng")
            self._env.np_random = np.random.default_rng(int(rng.integers(2**63)))
        B = states.shape[0]
        out = np.empty((B, self.state_dim))
        reward = np.empty(B)
        terminated = np.empty(B, dtype=np.bool_)
        env, get, put, table = self._env, self._get, self._set, self.actions
        for i in range(B):  # a Gymnasium env steps one state at a time
            put(env, states[i])
            _, r, term, _, _ = env.step(table[acts[i]])
            out[i] = get(env)
            reward[i] = float(r)
            terminated[i] = bool(term)
        return StepResult(out, terminated, reward)

    def reset(self, rng: np.random.Generator, n: int) -> FloatArray:
        """``(n, state_dim)`` states of the env's ``reset``, seeded from ``rng`` one by one."""
        if n < 0:
            raise ValueError(f"n must be >= 0; got {n}")
        seeds = rng.integers(2**31, size=n)
        out = np.empty((n, self.state_dim))
        for i, s in enumerate(seeds):
            self._env.reset(seed=int(s))
            out[i] = self._get(self._env)
        return out

    def is_terminal(self, states: FloatArray) -> BoolArray:
        """``(B,)`` the env's terminal test (see the module docstring for where it comes from)."""
        states = check_states(states, self.state_dim, self.name)
        if self._terminal is None:
            return np.zeros(states.shape[0], dtype=np.bool_)
        out = np.asarray(self._terminal(states), dtype=np.bool_).reshape(-1)
        if out.shape != (states.shape[0],):
            raise ValueError(
                f"{self.name}: is_terminal returned shape {out.shape} for {states.shape[0]} states"
            )
        return out

    @property
    def continuous_actions(self) -> bool:
        """Whether the env's actions are continuous values (a discretised ``Box``)."""
        return bool(self.actions) and isinstance(self.actions[0], np.ndarray)

    def env_actions(self, indices: IntArray) -> np.ndarray:
        """The env's own actions of action indices: ``(T,)`` ints, or ``(T, *shape)`` values."""
        idx = check_actions(np.asarray(indices), len(indices), self.n_actions, self.name)
        if not self.continuous_actions:
            return np.array([self.actions[i] for i in idx], dtype=np.int64)
        return np.stack([self.actions[i] for i in idx]) if idx.size else np.zeros((0,))

    def action_indices(self, env_actions: np.ndarray) -> IntArray:
        """Action indices of the env's own actions; continuous ones go to the nearest level.

        ``ValueError`` for a discrete action the env does not have.
        """
        acts = np.asarray(env_actions)
        if not self.continuous_actions:
            table = {int(a): i for i, a in enumerate(self.actions)}
            flat = acts.reshape(-1)
            bad = [int(a) for a in flat if int(a) not in table or a != int(a)]
            if bad:
                raise ValueError(f"{self.name}: action {bad[0]} is not one of {sorted(table)}")
            return np.array([table[int(a)] for a in flat], dtype=np.int64)
        levels = np.stack([np.asarray(a, dtype=np.float64).reshape(-1) for a in self.actions])
        rows = acts.reshape(acts.shape[0], -1).astype(np.float64)
        if rows.shape[1] != levels.shape[1]:
            raise ValueError(
                f"{self.name}: actions have {rows.shape[1]} values each; the env's have "
                f"{levels.shape[1]}"
            )
        dist = ((rows[:, None, :] - levels[None, :, :]) ** 2).sum(axis=2)
        return np.argmin(dist, axis=1).astype(np.int64)

    def state_reward(self, states: FloatArray) -> FloatArray:
        """``(B,)`` the env's reward as a reward on states: the mean over actions of the reward
        of the step from each state, 0 in terminal states (which pay nothing).

        For rewards of the current state alone (CartPole's +1, Pendulum's cost up to its small
        torque term) it is that reward.
        """
        states = check_states(states, self.state_dim, self.name)
        B, A = states.shape[0], self.n_actions
        res = self.step(
            np.repeat(states, A, axis=0),
            np.tile(np.arange(A, dtype=np.int64), B),
            np.random.default_rng(0) if not self.deterministic else None,
        )
        mean = res.reward.reshape(B, A).mean(axis=1)
        return np.where(self.is_terminal(states), 0.0, mean)

    def obs_to_state(self, obs: FloatArray) -> FloatArray:
        """Observations ``(B, obs_dim)`` to internal states."""
        arr = np.asarray(obs, dtype=np.float64)
        if arr.ndim != 2:
            raise ValueError(f"{self.name}: observations must be 2-D; got shape {arr.shape}")
        if self._obs_to_state is not None:
            return np.asarray(self._obs_to_state(arr), dtype=np.float64)
        return check_states(arr, self.state_dim, f"{self.name} observation").copy()

    def state_to_obs(self, states: FloatArray) -> FloatArray:
        """Internal states ``(B, state_dim)`` to observations (float64)."""
        states = check_states(states, self.state_dim, self.name)
        if self._state_to_obs is not None:
            return np.asarray(self._state_to_obs(states), dtype=np.float64)
        return states.copy()


def _action_table(space: Any, n_levels: int) -> list[Any]:
    from gymnasium import spaces

    if isinstance(space, spaces.Discrete):
        return [int(space.start) + k for k in range(int(space.n))]
    if isinstance(space, spaces.Box):
        if n_levels < 2:
            raise ValueError(f"n_levels must be >= 2 to discretise a Box action; got {n_levels}")
        low = np.asarray(space.low, dtype=np.float64).reshape(-1)
        high = np.asarray(space.high, dtype=np.float64).reshape(-1)
        if not (np.isfinite(low).all() and np.isfinite(high).all()):
            raise ValueError(f"cannot discretise an unbounded action space {space}")
        levels = [np.linspace(lo, hi, n_levels) for lo, hi in zip(low, high, strict=True)]
        return [
            np.asarray(combo, dtype=space.dtype).reshape(space.shape)
            for combo in itertools.product(*levels)
        ]
    raise ValueError(
        f"action space {space} is neither Discrete nor Box; irlkit needs a finite set of actions"
    )


def _box(
    given: Sequence[float | None] | FloatArray | None,
    preset: Sequence[float | None] | None,
    space_bound: FloatArray | None,
    dim: int,
    which: str,
    name: str,
) -> FloatArray:
    out = np.full(dim, np.nan)
    if space_bound is not None:
        out[:] = space_bound
    for source in (preset, given):
        if source is None:
            continue
        vals = list(np.asarray(source, dtype=object).reshape(-1))
        if len(vals) != dim:
            raise ValueError(f"{name}: state_{which} needs {dim} entries; got {len(vals)}")
        for d, v in enumerate(vals):
            if v is not None:
                out[d] = float(v)
    bad = np.flatnonzero(~np.isfinite(out))
    if bad.size:
        raise ValueError(
            f"{name}: state dimension(s) {bad.tolist()} have no finite {which} bound (the "
            f"observation space does not give one); pass state_{which}= with {dim} entries"
        )
    return out


def _make(gym: Any, env_id: str, make_kwargs: dict[str, Any]) -> Any:
    """``gym.make(env_id)``, with Gymnasium's refusals (unknown or deprecated id, a missing
    dependency such as Box2D) as a ``ValueError`` naming the id."""
    import warnings

    try:
        with warnings.catch_warnings(record=True) as said:
            warnings.simplefilter("always")
            made = gym.make(env_id, **make_kwargs)
    except gym.error.Error as exc:  # its warnings ("out of date") only repeat the error
        raise ValueError(
            f"{env_id}: {' '.join(str(exc).split()) or type(exc).__name__} "
            f"({type(exc).__name__}; irlkit takes a registered Gymnasium id whose state can be "
            "set, such as CartPole-v1, Pendulum-v1, MountainCar-v0 or Acrobot-v1)"
        ) from None
    for warning in said:
        warnings.warn_explicit(warning.message, warning.category, warning.filename, warning.lineno)
    return made


def _settable_state(raw: Any, getter: StateGetter, setter: StateSetter, label: str) -> FloatArray:
    """The state read from the reset env, checked to come back when set
    (:class:`StateNotSettableError` otherwise)."""
    try:
        raw.reset(seed=0)
        state = np.asarray(getter(raw), dtype=np.float64).reshape(-1)
        setter(raw, state)
        again = np.asarray(getter(raw), dtype=np.float64).reshape(-1)
    except (AttributeError, TypeError, ValueError) as exc:
        raise StateNotSettableError(
            f"{label}: cannot read and set the env's state ({type(exc).__name__}: {exc}). "
            "irlkit steps an env from arbitrary states; pass get_state= and set_state= "
            "(functions of the unwrapped env) for an env that keeps its state elsewhere"
        ) from None
    if state.size == 0 or not np.array_equal(state, again):
        raise StateNotSettableError(
            f"{label}: setting the state read from the env did not give it back "
            f"({state} vs {again}); pass get_state= and set_state="
        )
    return state


def _default_terminal(
    raw: Any, setter: StateSetter, preset: Preset
) -> Callable[[FloatArray], BoolArray] | None:
    """The env's own ``_terminal`` test, state by state, else the preset's, else none."""
    if callable(getattr(raw, "_terminal", None)):

        def terminal(states: FloatArray) -> BoolArray:
            flags = np.empty(states.shape[0], dtype=np.bool_)
            for i, s in enumerate(states):
                setter(raw, s)
                flags[i] = bool(raw._terminal())
            return flags

        return terminal
    return preset.terminal(raw) if preset.terminal is not None else None


def from_gymnasium(
    env_id_or_env: Any,
    *,
    get_state: StateGetter | None = None,
    set_state: StateSetter | None = None,
    n_levels: int = 5,
    state_low: Sequence[float | None] | FloatArray | None = None,
    state_high: Sequence[float | None] | FloatArray | None = None,
    periodic: Sequence[bool] | None = None,
    is_terminal: Callable[[FloatArray], BoolArray] | None = None,
    obs_to_state: StatesFn | None = None,
    state_to_obs: StatesFn | None = None,
    max_episode_steps: int | None = None,
    deterministic: bool = True,
    name: str | None = None,
    planner_defaults: dict[str, object] | None = None,
    **make_kwargs: Any,
) -> GymnasiumEnv:
    """A Gymnasium env (an id such as ``"CartPole-v1"``, or an env) as a batched env.

    Args:
        env_id_or_env: a registered Gymnasium id (made with ``gymnasium.make(id, **make_kwargs)``)
            or an env instance (deep-copied; the original is never stepped).
        get_state, set_state: read/write the state of the *unwrapped* env. Default: its
            ``state`` attribute (classic control). ``StateNotSettableError`` if the env has none.
        n_levels: values per dimension of a continuous (``Box``) action space.
        state_low, state_high: the state box; entries left ``None`` come from the preset or the
            observation space (when the observation is the state).
        periodic: which state dimensions wrap (angles). Default: the preset's, else none.
        is_terminal: ``(B, n) states -> (B,) bool``; default as in the module docstring.
        obs_to_state, state_to_obs: observation <-> state maps; default the preset's, else the
            identity (the observation is the state; checked against the state's size).
        max_episode_steps: default ``env.spec.max_episode_steps``.
        deterministic: whether the env's step is a function of state and action; if not,
            ``step`` needs ``rng`` and reseeds the env's ``np_random`` from it on every call.
        name: the batched env's name (default: the Gymnasium id).
        planner_defaults: the planner's ``grid_shape``/``gamma``/... for this env (default the
            preset's), read by :func:`irlkit.planning.planner_expert`.
    """
    import gymnasium as gym

    made: Any
    if isinstance(env_id_or_env, str):
        made = _make(gym, env_id_or_env, make_kwargs)
        gym_id: str | None = env_id_or_env
    else:
        if make_kwargs:
            raise TypeError(f"keyword arguments {sorted(make_kwargs)} only apply to an env id")
        made = env_id_or_env
        gym_id = made.spec.id if getattr(made, "spec", None) is not None else None
    label = name or gym_id or type(made.unwrapped).__name__
    raw: Any = copy.deepcopy(made.unwrapped)
    preset = PRESETS.get(gym_id or "", Preset())
    getter = get_state or _default_get_state
    setter = set_state or _default_set_state
    state = _settable_state(raw, getter, setter, label)
    dim = int(state.size)
    obs_space: Any = made.observation_space
    space_low = space_high = None
    same = (
        obs_to_state is None
        and preset.obs_to_state is None
        and getattr(obs_space, "shape", None) == (dim,)
    )
    if same:
        space_low = np.asarray(obs_space.low, dtype=np.float64)
        space_high = np.asarray(obs_space.high, dtype=np.float64)
    low = _box(state_low, preset.state_low, space_low, dim, "low", label)
    high = _box(state_high, preset.state_high, space_high, dim, "high", label)
    if not np.all(high > low):
        raise ValueError(f"{label}: the state box needs high > low; got {low}, {high}")
    wrap = np.asarray(
        periodic if periodic is not None else (preset.periodic or (False,) * dim), dtype=bool
    )
    if wrap.shape != (dim,):
        raise ValueError(f"{label}: periodic needs {dim} entries; got {wrap.shape[0]}")
    terminal = is_terminal if is_terminal is not None else _default_terminal(raw, setter, preset)
    limit = max_episode_steps
    if limit is None and getattr(made, "spec", None) is not None:
        limit = made.spec.max_episode_steps
    return GymnasiumEnv(
        raw,
        name=label,
        gym_id=gym_id,
        get_state=getter,
        set_state=setter,
        actions=_action_table(made.action_space, n_levels),
        state_low=low,
        state_high=high,
        periodic=wrap,
        max_episode_steps=limit,
        deterministic=deterministic,
        is_terminal=terminal,
        obs_to_state=obs_to_state or preset.obs_to_state,
        state_to_obs=state_to_obs or preset.state_to_obs,
        planner_defaults=planner_defaults if planner_defaults is not None else preset.planner,
    )


def _rebuilt(trajectories: Any, convert: Callable[[np.ndarray], np.ndarray]) -> list[Any]:
    from irlkit.data.trajectory import Trajectory

    return [
        Trajectory(
            observations=t.observations,
            actions=convert(np.asarray(t.actions)),
            rewards=t.rewards,
            terminated=t.terminated,
            truncated=t.truncated,
            metadata=t.metadata,
        )
        for t in trajectories
    ]


def with_env_actions(env: Any, trajectories: Any) -> list[Any]:
    """``trajectories`` with action indices replaced by the env's own actions (torques), as a
    Gymnasium env records them; unchanged for envs without :meth:`GymnasiumEnv.env_actions`
    or with discrete actions."""
    if not isinstance(env, GymnasiumEnv) or not env.continuous_actions:
        return list(trajectories)
    return _rebuilt(trajectories, env.env_actions)


def with_action_indices(env: Any, trajectories: Any) -> list[Any]:
    """The inverse of :func:`with_env_actions`: the env's own actions as action indices
    (continuous ones to the nearest level), for cloning a discrete-action expert."""
    if not isinstance(env, GymnasiumEnv) or not env.continuous_actions:
        return list(trajectories)
    return _rebuilt(trajectories, env.action_indices)
