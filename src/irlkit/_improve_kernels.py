"""The rollout expert's compiled race and its exact memo (see :mod:`irlkit._planning_kernels`).

:class:`irlkit.improve.RolloutExpert` calls these where its base is a
:class:`~irlkit.planning.GridPolicy` on MountainCar or Acrobot with the numba backend; elsewhere
it runs its numpy loop, the reference.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
from numba import njit, typed, types

from irlkit._compiled import thread_count
from irlkit._planning_kernels import (
    GridArgs,
    RaceScratch,
    _cell,
    _step_row,
    grid_policy_env_code,
    race_kernel,
    race_row,
    race_scratch,
    step_grid_rewards,
)


def _race_code(env: object, base: object) -> int | None:
    """The env code of :func:`race_kernel` for this pair, or None when the kernel does not know
    it (it knows a :class:`~irlkit.planning.GridPolicy` base on :class:`~irlkit.envs.MountainCar`
    or :class:`~irlkit.envs.Acrobot`, all with the numba backend)."""
    from irlkit.planning import GridPolicy

    if not isinstance(base, GridPolicy):
        return None
    return grid_policy_env_code(env, base)


def _race(
    code: int, base: Any, x: np.ndarray, known: np.ndarray, horizon: int, n_actions: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """``(finish, successors, base actions)`` by :func:`race_kernel`, None on a kernel refusal."""
    L, n = x.shape
    finish = np.full((L, n_actions), horizon, dtype=np.int64)
    succ = np.empty((L, n_actions, n))
    base_actions = np.empty(L, dtype=np.int64)
    args = base.kernel_args()
    bad = race_kernel(code, x, known, int(horizon), 2.0, args, finish, succ, base_actions)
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


_KEY = types.UniTuple(types.int64, 4)
#: A memo's tables as the kernels take them (:meth:`RaceMemo.tables`): ``(actions now, actions
#: before, finish now, finish before, limit)``.
Tables = tuple[Any, Any, Any, Any, int]
#: Fewest rows per thread of :meth:`RaceMemo.feature_sums`.
_ROWS_PER_THREAD = 32


def _table() -> Any:
    """An empty compiled table from a state's bits (padded to 4 words) to an int."""
    return typed.Dict.empty(key_type=_KEY, value_type=types.int64)


@njit(cache=True, nogil=True)
def _bits(x: float) -> int:
    return int(np.float64(x).view(np.int64))


@njit(cache=True, nogil=True)
def _key(s: np.ndarray) -> tuple[int, int, int, int]:
    """The state's bits as a key (the same state, bit for bit, is the same key)."""
    n = s.shape[0]
    return (
        _bits(s[0]),
        _bits(s[1]) if n > 1 else 0,
        _bits(s[2]) if n > 2 else 0,
        _bits(s[3]) if n > 3 else 0,
    )


@njit(cache=True, nogil=True)
def _decide(
    code: int,
    s: np.ndarray,
    horizon: int,
    two: float,
    grid: GridArgs,
    memo: Tables,
    lanes: RaceScratch,
    finish: np.ndarray,
    succ: np.ndarray,
) -> int:
    """The rollout expert's action at ``s`` from the memo (``RaceMemo.tables``), else by its race
    (memoized); -1 when the race refused (an angle too far out to wrap). The rest is scratch
    (see ``race_row``)."""
    acts0, acts1, fin0, fin1, limit = memo
    key = _key(s)
    if key in acts0:
        return acts0[key]
    if key in acts1:
        return acts1[key]
    known = fin0.get(key, -1)
    if known < 0:
        known = fin1.get(key, -1)
    finish[:] = horizon
    p, ok = race_row(code, s, known, horizon, two, grid, lanes, finish, succ)
    if not ok:
        return -1
    # the base's action if it ties for the earliest finish, else the lowest such action
    best = finish.min()
    chosen = p
    if finish[p] != best:
        chosen = 0
        while finish[chosen] != best:
            chosen += 1
    _put(acts0, acts1, key, chosen, limit)
    if 1 <= best < horizon:  # the base, run from the chosen successor, ends at that step
        _put(fin0, fin1, _key(succ[chosen]), best, limit)
    return chosen


@njit(cache=True, nogil=True)
def _put(now: Any, before: Any, key: tuple[int, int, int, int], value: int, limit: int) -> None:
    """``now[key] = value``; a table that reaches ``limit`` entries becomes ``before``."""
    now[key] = value
    if len(now) >= limit:
        before.clear()
        for k, v in now.items():
            before[k] = v
        now.clear()


@njit(cache=True, nogil=True)
def memo_actions_kernel(
    code: int,
    states: np.ndarray,
    horizon: int,
    two: float,
    grid: GridArgs,
    memo: Tables,
    out: np.ndarray,
) -> int:
    """The rollout expert's actions at ``states (L, n)`` into ``out (L,)``; returns -1, or the
    first row whose race refused."""
    n = states.shape[1]
    A = grid[5].shape[1]
    lanes = race_scratch(n, A)
    finish = np.empty(A, dtype=np.int64)
    succ = np.empty((A, n))
    for i in range(states.shape[0]):
        a = _decide(code, states[i], horizon, two, grid, memo, lanes, finish, succ)
        if a < 0:
            return i
        out[i] = a
    return -1


@njit(cache=True, nogil=True)
def expert_sums_kernel(
    code: int,
    states: np.ndarray,
    live: np.ndarray,
    horizon: int,
    gamma: float,
    race_horizon: int,
    two: float,
    grid: GridArgs,
    memo: Tables,
    cdims: np.ndarray,
    edges: np.ndarray,
    offsets: np.ndarray,
    negsum: np.ndarray,
    W: np.ndarray,
    out: np.ndarray,
) -> int:
    """:func:`irlkit.values.discounted_feature_sums` of the rollout expert under the step-grid
    rewards ``phi_k(s) = negsum[k] + W[cell(s), k]`` (``negsum[k]`` alone outside the grid):
    one trajectory per live row of ``states (M, n)``, into ``out (M, K)`` (zeros from the
    caller), with the reference's arithmetic in its order (``gamma**t`` by repeated products,
    ``acc += phi * gamma**t``). Returns -1, or the first row whose steps refused."""
    n = states.shape[1]
    A = grid[5].shape[1]
    K = W.shape[1]
    lanes = race_scratch(n, A)
    finish = np.empty(A, dtype=np.int64)
    succ = np.empty((A, n))
    cur = np.empty(n)
    for j in range(states.shape[0]):
        if not live[j]:
            continue
        for d in range(n):
            cur[d] = states[j, d]
        weight = 1.0
        for t in range(horizon):
            c = _cell(cur, cdims, edges, offsets)
            if c >= 0:
                for k in range(K):
                    out[j, k] += (negsum[k] + W[c, k]) * weight
            else:
                for k in range(K):
                    out[j, k] += negsum[k] * weight
            if t == horizon - 1:
                break
            a = _decide(code, cur, race_horizon, two, grid, memo, lanes, finish, succ)
            if a < 0:
                return j
            done, ok = _step_row(code, cur, a, two)
            if not ok:
                return j
            weight *= gamma
            if done:
                break
    return -1


class RaceMemo:
    """An exact memo of a deterministic rollout expert's decisions, keyed by the state's bits.

    The expert's rollouts query it at the states they pass through, and the improved policies
    query it again and again at the same states: the rollout from an episode's next state was
    run, step for step, as one of the previous step's successor rollouts, and episodes of
    different rewards often share states (the same starts, the same first actions). Each state is
    decided once. It also keeps, for the successor each decision moves to, how many steps the
    base takes from there to terminate (the race's winner just ran that rollout), which spares
    the next race that rollout.

    The tables are compiled dictionaries (``numba.typed.Dict``) that the compiled rollouts
    (:func:`expert_sums_kernel`) read and fill too. Two generations of at most ``limit`` states
    each are kept (the current one, and the one before it): when the current one reaches
    ``limit``, it becomes the one before, so memory stays bounded while the latest states stay
    known. ``hits`` and ``misses`` count the states :meth:`actions` found and decided.
    :meth:`feature_sums` spreads large batches over ``threads`` threads (default: the CPUs this
    process may run on, at most 8), each with tables of its own.
    """

    def __init__(self, limit: int = 200_000, threads: int | None = None) -> None:
        self.limit = int(limit)
        self.threads = thread_count() if threads is None else max(1, int(threads))
        self._actions: list[Any] = [_table(), _table()]
        self._finish: list[Any] = [_table(), _table()]
        self._workers: list[tuple[Any, Any, Any, Any]] = []
        self.hits = 0
        self.misses = 0

    def tables(self, worker: int = 0) -> Tables:
        """``(actions now, actions before, finish now, finish before, limit)`` for the kernels;
        ``worker > 0`` gives that thread's own tables (see :meth:`feature_sums`)."""
        if worker == 0:
            return self._actions[0], self._actions[1], self._finish[0], self._finish[1], self.limit
        while len(self._workers) < worker:
            self._workers.append((_table(), _table(), _table(), _table()))
        return (*self._workers[worker - 1], self.limit)

    def actions(self, expert: Any, states: np.ndarray) -> np.ndarray | None:
        """The expert's actions at ``states``, or None when the race kernel does not apply."""
        code = _race_code(expert.env, expert.base)
        if code is None:
            return None
        x = np.ascontiguousarray(states, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != expert.env.state_dim or not np.all(np.isfinite(x)):
            return None
        out = np.empty(x.shape[0], dtype=np.int64)
        known = len(self._actions[0]) + len(self._actions[1])
        bad = memo_actions_kernel(
            code, x, int(expert.horizon), 2.0, expert.base.kernel_args(), self.tables(), out
        )
        if bad >= 0:
            return None
        # decided now: the growth of the tables, unless a generation turned over meanwhile
        new = len(self._actions[0]) + len(self._actions[1]) - known
        new = new if 0 <= new <= x.shape[0] else x.shape[0]
        self.misses += new
        self.hits += x.shape[0] - new
        return out

    def feature_sums(
        self,
        expert: Any,
        features: Any,
        states: np.ndarray,
        *,
        gamma: float,
        horizon: int,
        live: np.ndarray | None,
    ) -> np.ndarray | None:
        """:func:`irlkit.values.discounted_feature_sums` of ``expert`` by
        :func:`expert_sums_kernel`, or None where it does not apply (the pair is not one the race
        kernel knows, the features are not a step grid's, or a step refused: the reference path
        then raises the env's error)."""
        code = _race_code(expert.env, expert.base)
        grid = step_grid_rewards(features)
        if code is None or grid is None:
            return None
        x = np.ascontiguousarray(states, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != expert.env.state_dim or not np.all(np.isfinite(x)):
            return None
        M = x.shape[0]
        alive = np.ones(M, dtype=np.bool_) if live is None else np.asarray(live, dtype=np.bool_)
        out = np.zeros((M, grid[4].shape[1]))
        args = expert.base.kernel_args()
        n = max(1, min(self.threads, M // _ROWS_PER_THREAD))

        def run(worker: int) -> int:
            lo, hi = worker * M // n, (worker + 1) * M // n
            bad = expert_sums_kernel(  # type: ignore[call-arg]
                code, x[lo:hi], alive[lo:hi], int(horizon), float(gamma), int(expert.horizon),
                2.0, args, self.tables(worker), *grid, out[lo:hi],
            )  # fmt: skip
            return int(bad)

        if n == 1:
            return None if run(0) >= 0 else out
        # The kernel releases the GIL: contiguous slices of rows in threads, each with its own
        # tables (a slice holds mostly the same episodes from one call to the next, so each
        # thread finds its own earlier rollouts). A row's sums do not depend on the split.
        with ThreadPoolExecutor(max_workers=n) as pool:
            refused = list(pool.map(run, range(n)))
        return None if max(refused) >= 0 else out
