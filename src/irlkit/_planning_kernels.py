"""Compiled (numba) kernels of the planner's interpolated policy and the rollout expert's race.

- :func:`grid_q_kernel`: a :class:`irlkit.planning.GridPolicy`'s interpolated action values (and
  greedy actions) at a batch of states, with the arithmetic of
  :func:`irlkit.planning.interpolation_weights` and the corner sum of ``GridPolicy.q_values``
  (left to right over the ``2**n`` corners), so the values are the numpy reference's bit for bit.
- :func:`value_sweep_kernel`: one sweep of the planner's value iteration, fused (the CSR
  products, the backup, the max over actions and the change), the values of
  :func:`irlkit.planning.plan`'s numpy sweep bit for bit; :func:`value_sweep_slices` the same
  sweep over slices of the nodes in threads (:class:`ValueSweep`), the same bits.
- :func:`race_kernel`: :meth:`irlkit.improve.RolloutExpert.finish_times` for a ``GridPolicy``
  base on MountainCar or Acrobot: each state's ``n_actions`` rollouts of the planner run side by
  side, one state after another, with the compiled env steps of :mod:`irlkit.envs.acrobot`,
  until the first of them terminates. A state's finish times do not depend on the other states
  of the batch, so the order of the work does not change them.

In numpy these loops take one array call per step on a few rows, where the per-call overhead is
nearly all of the time.
"""

from __future__ import annotations

import math
from typing import Any, cast

import numpy as np
from numba import njit

from irlkit.envs._threads import finish_slice, run_counted_slices, slice_bounds, take_slice
from irlkit.envs.acrobot import acrobot_row, acrobot_torque
from irlkit.envs.mountaincar import mountaincar_row

#: The grid's arrays as the kernels take them (:func:`grid_kernel_args`):
#: ``(low, h, size, periodic, strides, q (N, A))``.
GridArgs = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]
#: Per-dimension scratch of the interpolation (:func:`scratch`): ``(lower, upper, frac)``.
Scratch = tuple[np.ndarray, np.ndarray, np.ndarray]


@njit(cache=True, nogil=True)
def scratch(n: int) -> Scratch:
    """Scratch arrays of :func:`_q_row` for an ``n``-dimensional grid."""
    return np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64), np.empty(n)


#: Scratch of :func:`race_row` (:func:`race_scratch`): ``(Scratch, lanes (A, n), ended (A,),
#: q row (A,))``.
RaceScratch = tuple[Scratch, np.ndarray, np.ndarray, np.ndarray]


@njit(cache=True, nogil=True)
def race_scratch(n: int, n_actions: int) -> RaceScratch:
    """Scratch arrays of :func:`race_row` for ``n`` dimensions and ``n_actions`` actions."""
    return (
        scratch(n),
        np.empty((n_actions, n)),
        np.zeros(n_actions, dtype=np.bool_),
        np.empty(n_actions),
    )


#: Env codes of :func:`race_kernel`.
MOUNTAINCAR = 0
ACROBOT = 1


@njit(cache=True, nogil=True)
def _np_mod(u: float, s: float) -> float:
    """``numpy.mod(u, s)`` for floats (numpy's ``npy_divmod``: ``fmod``, then the sign of ``s``)."""
    mod = np.fmod(u, s)
    if mod != 0.0:
        if (s < 0) != (mod < 0):
            mod += s
    else:
        mod = math.copysign(0.0, s)
    return mod


@njit(cache=True, nogil=True)
def _q_row(x: np.ndarray, grid: GridArgs, work: Scratch, out: np.ndarray) -> int:
    """Interpolated ``q (N, A)`` (node-major, so that a corner's actions share a cache line) at
    the point ``x (n,)`` into ``out (A,)``; returns the greedy action (the lowest index among the
    maxima, as ``numpy.argmax``). ``grid`` is :func:`grid_kernel_args`' tuple, ``work``
    :func:`scratch`'s."""
    low, h, size, periodic, strides, q = grid
    lower, upper, frac = work
    n = x.shape[0]
    for d in range(n):
        u = (x[d] - low[d]) / h[d]
        s = size[d]
        if periodic[d]:
            u = _np_mod(u, float(s))
            lo = min(np.int64(math.floor(u)), s - 1)
            up = (lo + 1) % s
        else:
            u = min(max(u, 0.0), float(s - 1))
            lo = min(np.int64(math.floor(u)), s - 2)
            up = lo + 1
        frac[d] = min(max(u - lo, 0.0), 1.0)
        lower[d] = lo * strides[d]
        upper[d] = up * strides[d]
    A = q.shape[1]
    for c in range(1 << n):
        if c & 1:
            w = frac[0]
            k = upper[0]
        else:
            w = 1.0 - frac[0]
            k = lower[0]
        for d in range(1, n):
            if (c >> d) & 1:
                w *= frac[d]
                k += upper[d]
            else:
                w *= 1.0 - frac[d]
                k += lower[d]
        if c == 0:
            for a in range(A):
                out[a] = w * q[k, a]
        else:
            for a in range(A):
                out[a] += w * q[k, a]
    best = 0
    for a in range(1, A):
        if out[a] > out[best]:
            best = a
    return best


@njit(cache=True, nogil=True)
def grid_q_kernel(
    points: np.ndarray, grid: GridArgs, q_out: np.ndarray, actions: np.ndarray
) -> None:
    """Interpolated values ``q_out (M, A)`` and greedy ``actions (M,)`` at ``points (M, n)``."""
    work = scratch(points.shape[1])
    for m in range(points.shape[0]):
        actions[m] = _q_row(points[m], grid, work, q_out[m])


@njit(cache=True, nogil=True)
def _step_row(env: int, s: np.ndarray, a: int, two: float) -> tuple[bool, bool]:
    """Step the state ``s`` in place by action ``a``; ``(terminated, ok)``."""
    if env == MOUNTAINCAR:
        s[0], s[1], done = mountaincar_row(s[0], s[1], a)
        return done, True
    n1, n2, n3, n4, done, ok = acrobot_row(s[0], s[1], s[2], s[3], acrobot_torque(a), two)
    s[0] = n1
    s[1] = n2
    s[2] = n3
    s[3] = n4
    return done, ok


@njit(cache=True, nogil=True)
def race_row(
    env: int,
    s: np.ndarray,
    known: int,
    horizon: int,
    two: float,
    grid: GridArgs,
    lanes: RaceScratch,
    finish: np.ndarray,
    succ: np.ndarray,
) -> tuple[int, bool]:
    """The rollout expert's race from the one state ``s (n,)`` into ``finish (A,)`` (filled with
    ``horizon`` by the caller) and the successors ``succ (A, n)`` of every action; returns the
    base's action at ``s`` and False when a step produced an angle too far out to wrap.

    ``known >= 0`` says that the base, run from ``s`` itself, terminates at its ``known``-th step
    (a finished rollout of an earlier race); its successor under the base's action then
    terminates ``known - 1`` steps after it, and that rollout is not run again. ``lanes`` is
    :func:`race_scratch`'s.
    """
    work, cur, ended, qrow = lanes
    n = s.shape[0]
    A = finish.shape[0]
    p = _q_row(s, grid, work, qrow)
    won = False
    for a in range(A):
        for d in range(n):
            cur[a, d] = s[d]
        done, ok = _step_row(env, cur[a], a, two)
        if not ok:
            return p, False
        for d in range(n):
            succ[a, d] = cur[a, d]
        ended[a] = done
        won |= done
    if won:
        for a in range(A):
            if ended[a]:
                finish[a] = 0
        return p, True
    # the base's own successor ends at step `skip` (known), or -1: run it like the others
    skip = known - 1 if 1 <= known - 1 < horizon else -1
    for t in range(1, horizon):
        for a in range(A):
            if a == p and skip > 0:
                ended[a] = t == skip
                won |= ended[a]
                continue
            act = _q_row(cur[a], grid, work, qrow)
            done, ok = _step_row(env, cur[a], act, two)
            if not ok:
                return p, False
            ended[a] = done
            won |= done
        if won:
            for a in range(A):
                if ended[a]:
                    finish[a] = t
            break
    return p, True


@njit(cache=True, nogil=True)
def race_kernel(
    env: int,
    states: np.ndarray,
    known: np.ndarray,
    horizon: int,
    two: float,
    grid: GridArgs,
    finish: np.ndarray,
    succ: np.ndarray,
    base_actions: np.ndarray,
) -> int:
    """The rollout expert's race (:func:`race_row`) from every state of ``states (L, n)`` into
    ``finish (L, A)`` (filled with ``horizon`` by the caller), the successors ``succ (L, A, n)``
    and the base's actions ``base_actions (L,)``, with ``known (L,)`` as in :func:`race_row`.

    Returns -1, or the first state whose steps produced an angle too far out to wrap (``two``
    must be 2.0, see :mod:`irlkit.envs.acrobot`).
    """
    L, n = states.shape
    lanes = race_scratch(n, finish.shape[1])
    for i in range(L):
        p, ok = race_row(env, states[i], known[i], horizon, two, grid, lanes, finish[i], succ[i])
        if not ok:
            return i
        base_actions[i] = p
    return -1


def grid_kernel_args(
    low: np.ndarray, high: np.ndarray, shape: tuple[int, ...], periodic: np.ndarray, q: np.ndarray
) -> tuple[np.ndarray, ...]:
    """The grid's arrays as the kernels take them: ``(low, h, size, periodic, strides, q.T)``,
    with the node spacing ``h`` computed as :func:`irlkit.planning.interpolation_weights` does
    and ``q (A, N)`` transposed to node-major."""
    size = np.asarray(shape, dtype=np.int64)
    wrap = np.asarray(periodic, dtype=np.bool_)
    lo = np.ascontiguousarray(low, dtype=np.float64)
    h = (np.asarray(high, dtype=np.float64) - lo) / np.where(wrap, size, size - 1)
    n = len(shape)
    strides = np.array([int(np.prod(shape[d + 1 :])) for d in range(n)], dtype=np.int64)
    return lo, np.ascontiguousarray(h), size, wrap, strides, np.ascontiguousarray(q.T)


def grid_q(args: tuple[np.ndarray, ...], points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(q (M, A), greedy actions (M,))`` at finite ``points (M, n)`` (:func:`grid_q_kernel`)."""
    pts = np.ascontiguousarray(points, dtype=np.float64)
    q = args[5]
    q_out = np.empty((pts.shape[0], q.shape[1]))
    actions = np.empty(pts.shape[0], dtype=np.int64)
    grid_q_kernel(pts, cast(GridArgs, args), q_out, actions)
    return q_out, actions


@njit(cache=True, nogil=True)
def _sweep_nodes(
    indptr: np.ndarray, indices: np.ndarray, data: np.ndarray, reward: np.ndarray, gamma: float,
    V: np.ndarray, TV: np.ndarray, V_new: np.ndarray, lo: int, hi: int,
) -> float:  # fmt: skip
    """:func:`value_sweep_kernel` on the nodes ``lo:hi`` alone: their rows ``a*N + i`` of every
    action into ``TV``, action by action (each a run of consecutive rows, read in stored
    order), then their max over the actions into ``V_new[lo:hi]``; returns the slice's
    ``max |V_new - V|`` (NaN wins). A node's arithmetic does not depend on the slice."""
    A, N = reward.shape
    for a in range(A):
        for r in range(a * N + lo, a * N + hi):
            acc = 0.0
            for jj in range(indptr[r], indptr[r + 1]):
                acc += data[jj] * V[indices[jj]]
            TV[r] = acc
    delta = 0.0
    for i in range(lo, hi):
        best = reward[0, i] + gamma * TV[i]
        for a in range(1, A):
            qa = reward[a, i] + gamma * TV[a * N + i]
            if not (best >= qa or best != best):
                best = qa
        V_new[i] = best
        d = abs(best - V[i])
        if d > delta or (d != d and delta == delta):
            delta = d
    return delta


@njit(cache=True, nogil=True)
def value_sweep_kernel(
    indptr: np.ndarray,
    indices: np.ndarray,
    data: np.ndarray,
    reward: np.ndarray,
    gamma: float,
    V: np.ndarray,
    TV: np.ndarray,
    V_new: np.ndarray,
) -> float:
    """One sweep of :func:`irlkit.planning.plan`'s value iteration into ``V_new (N,)``; returns
    ``max |V_new - V|``.

    ``(indptr, indices, data)`` is the ``(A*N, N)`` CSR transition matrix (unsigned indices,
    which spare the compiled loop its negative-index test); each row's products are summed in
    stored order from 0.0 into ``TV (A*N,)``, as SciPy's ``csr_matvec`` does, then
    ``reward (A, N) + gamma * TV``, the max over the actions as ``numpy.max`` takes it (the
    first of equal values, NaN wins) and the change (NaN wins): the values of
    ``bellman_backup(...).max(axis=0)`` bit for bit.
    """
    return _sweep_nodes(indptr, indices, data, reward, gamma, V, TV, V_new, 0, reward.shape[1])


@njit(cache=True, nogil=True)
def value_sweep_slices(
    table: np.ndarray, counter: np.ndarray, results: np.ndarray, indptr: np.ndarray,
    indices: np.ndarray, data: np.ndarray, reward: np.ndarray, gamma: float, V: np.ndarray,
    TV: np.ndarray, V_new: np.ndarray, deltas: np.ndarray,
) -> None:  # fmt: skip
    """The slice loop of :func:`irlkit.envs._threads.run_counted_slices` of one sweep: slice
    ``k`` the nodes ``table[k, 0]:table[k, 1]`` (:func:`_sweep_nodes`), its change into
    ``deltas[k]``. The slices write disjoint parts of ``TV`` and ``V_new`` and read ``V``."""
    while True:
        k = take_slice(counter)
        if k >= table.shape[0]:
            return
        deltas[k] = _sweep_nodes(
            indptr, indices, data, reward, gamma, V, TV, V_new, table[k, 0], table[k, 1]
        )
        finish_slice(counter)


#: Nodes per slice of a threaded sweep, at least (:func:`irlkit.envs._threads.slice_bounds`'
#: ``min_rows``): a grid below twice this is swept in one thread, where waking a pool thread
#: would cost about as much as its share of the sweep.
SWEEP_MIN_NODES = 4096


class ValueSweep:
    """``V -> (V_new, max |V_new - V|)`` by :func:`value_sweep_kernel` for one CSR matrix
    ``T (A*N, N)`` and reward ``(N,)`` or ``(A, N)``.

    The nodes are cut into slices (:func:`irlkit.envs._threads.slice_bounds` with
    ``min_nodes``, default :data:`SWEEP_MIN_NODES`) run in ``threads`` threads (default
    :func:`irlkit._compiled.thread_count`) by :func:`value_sweep_slices`: every node's
    arithmetic is the kernel's, and the change is the max of the slices' (exact, NaN wins), so
    the split changes no bit. A single slice is the kernel itself, in the calling thread. The
    kernels release the GIL."""

    def __init__(
        self, T: object, reward: np.ndarray, gamma: float, n_actions: int,
        threads: int | None = None, min_nodes: int | None = None,
    ) -> None:  # fmt: skip
        N = int(T.shape[1])  # type: ignore[attr-defined]
        self.reward = np.ascontiguousarray(
            np.broadcast_to(np.asarray(reward, dtype=np.float64), (n_actions, N))
        )
        self.indptr = np.asarray(T.indptr, dtype=np.uint64)  # type: ignore[attr-defined]
        self.indices = np.asarray(T.indices, dtype=np.uint32)  # type: ignore[attr-defined]
        self.data = np.ascontiguousarray(T.data, dtype=np.float64)  # type: ignore[attr-defined]
        self.gamma = float(gamma)
        self.threads = threads
        self.bounds = slice_bounds(N, SWEEP_MIN_NODES if min_nodes is None else min_nodes, threads)
        self.TV = np.empty(n_actions * N)

    def __call__(self, V: np.ndarray, out: np.ndarray | None = None) -> tuple[np.ndarray, float]:
        """One sweep from ``V`` into ``out`` (a new array when None; not ``V`` itself)."""
        V = np.ascontiguousarray(V, dtype=np.float64)
        if out is not None and (
            out is V
            or out.shape != V.shape
            or out.dtype != np.float64
            or not out.flags.c_contiguous
        ):
            raise ValueError("out must be a C-contiguous float64 array of V's shape, not V itself")
        V_new = np.empty(V.shape[0]) if out is None else out
        if len(self.bounds) == 1:
            delta = value_sweep_kernel(
                self.indptr, self.indices, self.data, self.reward, self.gamma, V, self.TV, V_new
            )
            return V_new, float(delta)
        deltas = np.empty(len(self.bounds))

        def kernel(table: np.ndarray, counter: np.ndarray, results: np.ndarray) -> None:
            value_sweep_slices(
                table, counter, results, self.indptr, self.indices, self.data, self.reward,
                self.gamma, V, self.TV, V_new, deltas,
            )  # fmt: skip

        run_counted_slices(kernel, self.bounds, self.threads)
        return V_new, float(np.max(deltas))  # numpy's max: NaN wins


@njit(cache=True, nogil=True)
def _cell(s: np.ndarray, cdims: np.ndarray, edges: np.ndarray, offsets: np.ndarray) -> int:
    """:meth:`irlkit.features.StepGrid.cell_index` of one state: the flat cell, -1 outside."""
    flat = 0
    inside = True
    for j in range(cdims.shape[0]):
        v = s[cdims[j]]
        lo = offsets[j]
        hi = offsets[j + 1]
        n = hi - lo - 1
        # searchsorted(e, v, side="right") - 1: the number of edges <= v, less one
        idx = -1
        for i in range(lo, hi):
            if edges[i] <= v:
                idx += 1
            else:
                break
        if v == edges[hi - 1]:
            idx = n - 1  # the last cell is closed above
        if idx < 0 or idx >= n:
            inside = False
        flat = flat * n + min(max(idx, 0), n - 1)
    return flat if inside else -1


def step_grid_rewards(features: Any) -> tuple[np.ndarray, ...] | None:
    """``(dims, edges, offsets, negsum, W)`` of a :class:`~irlkit.features.StepGrid` or of
    :class:`~irlkit.rewards.ProjectedRewards` over one, as :func:`expert_sums_kernel` takes
    them, or None for any other feature map.

    A step grid's features are ``-1 + I[c]`` (the identity's row of the state's cell ``c``); its
    projection onto ``W (d, K)`` is ``-W.sum(0) + W[c]``, as :meth:`StepGrid.project` computes
    it (``W.sum(0)`` of the identity is 1 exactly, so both are one formula)."""
    from irlkit.features import StepGrid
    from irlkit.rewards import ProjectedRewards

    if isinstance(features, ProjectedRewards) and type(features.features) is StepGrid:
        grid = features.features
        W = np.asarray(features.alphas, dtype=np.float64).T
        # the sum of the same (transposed) view as ProjectedRewards: numpy's summation order
        # depends on the memory layout
        negsum = np.ascontiguousarray(-W.sum(axis=0))
        W = np.ascontiguousarray(W)
    elif type(features) is StepGrid:
        grid = features
        W = np.eye(grid.n_features)
        negsum = np.full(grid.n_features, -1.0)
    else:
        return None
    if W.shape[0] != grid.n_features:
        return None
    dims = np.asarray(grid.dims, dtype=np.int64)
    edges = np.concatenate([np.asarray(e, dtype=np.float64) for e in grid.edges])
    offsets = np.concatenate([[0], np.cumsum([len(e) for e in grid.edges])]).astype(np.int64)
    return dims, edges, offsets, negsum, W


def grid_policy_env_code(env: object, policy: Any) -> int | None:
    """The env code (:data:`MOUNTAINCAR`, :data:`ACROBOT`) of the compiled kernels for a
    :class:`~irlkit.planning.GridPolicy` ``policy`` on ``env``, or None when they do not apply
    (another env, the numpy backend of either, a grid or Q that does not fit the env)."""
    from irlkit._compiled import resolve_backend
    from irlkit.envs import Acrobot, MountainCar

    if not all(hasattr(policy, k) for k in ("backend", "grid", "q", "kernel_args")):
        return None
    if resolve_backend(policy.backend) != "numba":
        return None
    if isinstance(env, MountainCar):
        code = MOUNTAINCAR
    elif isinstance(env, Acrobot):
        code = ACROBOT
    else:
        return None
    if resolve_backend(env.backend) != "numba" or len(policy.grid.shape) != env.state_dim:
        return None
    if policy.q.shape[0] != env.n_actions:
        return None
    return code
