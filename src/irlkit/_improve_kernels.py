"""The rollout expert's compiled race and its exact memo (see :mod:`irlkit._planning_kernels`).

:class:`irlkit.improve.RolloutExpert` calls these where its base is a
:class:`~irlkit.planning.GridPolicy` on MountainCar or Acrobot with the numba backend; elsewhere
it runs its numpy loop, the reference.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from irlkit._planning_kernels import ACROBOT, MOUNTAINCAR, race_kernel


def _race_code(env: object, base: object) -> int | None:
    """The env code of :func:`race_kernel` for this pair, or None when the kernel does not know
    it (it knows a :class:`~irlkit.planning.GridPolicy` base on :class:`~irlkit.envs.MountainCar`
    or :class:`~irlkit.envs.Acrobot`, all with the numba backend)."""
    from irlkit._compiled import resolve_backend
    from irlkit.envs import Acrobot, MountainCar
    from irlkit.planning import GridPolicy

    if not isinstance(base, GridPolicy) or resolve_backend(base.backend) != "numba":
        return None
    if isinstance(env, MountainCar):
        code = MOUNTAINCAR
    elif isinstance(env, Acrobot):
        code = ACROBOT
    else:
        return None
    if resolve_backend(env.backend) != "numba" or len(base.grid.shape) != env.state_dim:
        return None
    if base.q.shape[0] != env.n_actions:
        return None
    return code


def _race(
    code: int, base: Any, x: np.ndarray, known: np.ndarray, horizon: int, n_actions: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """``(finish, successors, base actions)`` by :func:`race_kernel`, None on a kernel refusal."""
    L, n = x.shape
    finish = np.full((L, n_actions), horizon, dtype=np.int64)
    succ = np.empty((L, n_actions, n))
    base_actions = np.empty(L, dtype=np.int64)
    args = base.kernel_args()
    bad = race_kernel(code, x, known, int(horizon), 2.0, *args, finish, succ, base_actions)  # type: ignore[call-arg]
    if bad >= 0:
        return None  # an angle too far out to wrap: the reference path raises the env's error
    return finish, succ, base_actions


def race_finish_times(
    env: object, base: object, states: np.ndarray, horizon: int
) -> np.ndarray | None:
    """:meth:`irlkit.improve.RolloutExpert.finish_times` by :func:`race_kernel`, or None when
    the pair is not one the kernel knows (see :func:`_race_code`)."""
    code = _race_code(env, base)
    if code is None:
        return None
    x = np.ascontiguousarray(states, dtype=np.float64)
    if not np.all(np.isfinite(x)):
        return None  # the reference path raises the env's error
    known = np.full(x.shape[0], -1, dtype=np.int64)
    out = _race(code, base, x, known, horizon, int(env.n_actions))  # type: ignore[attr-defined]
    return None if out is None else out[0]


class RaceMemo:
    """An exact memo of a deterministic rollout expert's decisions, keyed by the state's bytes.

    The expert's rollouts query it at the states they pass through, and the improved policies
    query it again and again at the same states: the rollout from an episode's next state was
    run, step for step, as one of the previous step's successor rollouts, and episodes of
    different rewards often share states (the same starts, the same first actions). Each state is
    decided once. It also keeps, for the successor each decision moves to, how many steps the
    base takes from there to terminate (the race's winner just ran that rollout), which spares
    the next race that rollout.

    Two generations of at most ``limit`` states each are kept (the current one, and the one
    before it), so memory stays bounded while the states of the latest calls stay known.
    """

    def __init__(self, limit: int = 200_000) -> None:
        self.limit = int(limit)
        self._actions: list[dict[bytes, int]] = [{}, {}]
        self._finish: list[dict[bytes, int]] = [{}, {}]
        self.hits = 0
        self.misses = 0

    def _get(self, tables: list[dict[bytes, int]], key: bytes) -> int | None:
        v = tables[0].get(key)
        return tables[1].get(key) if v is None else v

    def _put(self, tables: list[dict[bytes, int]], key: bytes, value: int) -> None:
        tables[0][key] = value
        if len(tables[0]) >= self.limit:
            tables[1] = tables[0]
            tables[0] = {}

    def actions(self, expert: Any, states: np.ndarray) -> np.ndarray | None:
        """The expert's actions at ``states``, or None when the race kernel does not apply."""
        code = _race_code(expert.env, expert.base)
        if code is None:
            return None
        x = np.ascontiguousarray(states, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != expert.env.state_dim or not np.all(np.isfinite(x)):
            return None
        L, n = x.shape
        out = np.empty(L, dtype=np.int64)
        raw = x.tobytes()
        width = 8 * n
        keys = [raw[i * width : (i + 1) * width] for i in range(L)]
        todo: dict[bytes, list[int]] = {}
        for i, key in enumerate(keys):
            v = self._get(self._actions, key)
            if v is None:
                todo.setdefault(key, []).append(i)
            else:
                out[i] = v
        self.hits += L - len(todo)
        self.misses += len(todo)
        if not todo:
            return out
        first = np.array([rows[0] for rows in todo.values()], dtype=np.int64)
        finish_known = [self._get(self._finish, key) for key in todo]
        known = np.array([-1 if v is None else v for v in finish_known], dtype=np.int64)
        y = x[first]
        H = int(expert.horizon)
        raced = _race(code, expert.base, y, known, H, int(expert.env.n_actions))
        if raced is None:
            return None
        finish, succ, p = raced
        tied = finish == finish.min(axis=1, keepdims=True)
        keep = tied[np.arange(first.size), p]
        chosen = np.where(keep, p, np.argmax(tied, axis=1)).astype(np.int64)
        nxt = succ[np.arange(first.size), chosen]  # (U, n): where each decision moves to
        nxt_raw = np.ascontiguousarray(nxt).tobytes()
        best = finish[np.arange(first.size), chosen]
        for j, (key, rows) in enumerate(todo.items()):
            out[rows] = chosen[j]
            self._put(self._actions, key, int(chosen[j]))
            if 1 <= best[j] < H:  # the base, run from the successor, ends at that step
                self._put(self._finish, nxt_raw[j * width : (j + 1) * width], int(best[j]))
        return out
