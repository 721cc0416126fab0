"""Compiled rollouts to termination of a planner's policy, with the reward bases summed inside.

:func:`irlkit.values.discounted_feature_sums` calls :func:`planner_feature_sums` first, through
:meth:`irlkit.planning.GridPolicy.compiled_feature_sums`; it applies when the policy is a
:class:`~irlkit.planning.GridPolicy` on MountainCar or Acrobot (all with the numba backend, see
:mod:`irlkit._compiled`) and the bases are a
:class:`~irlkit.features.GaussianGrid`, a :class:`~irlkit.features.StepGrid`, or
:class:`~irlkit.rewards.ProjectedRewards` over a step grid. Elsewhere (and where it refuses, see
below) the numpy loop of :func:`~irlkit.values.discounted_feature_sums` runs, the reference.

The kernel (:func:`planner_sums_kernel`) runs one trajectory after another, each to its
termination or the horizon, with the reference's arithmetic in its order: the interpolated
policy of :func:`irlkit._planning_kernels.grid_q_kernel`, the env steps of the batched
simulators, ``gamma**t`` by repeated products and ``acc += phi * gamma**t`` step by step. The
Gaussians are :meth:`GaussianGrid.__call__`'s formula (``(x - c)**2 * (-0.5 / sigma**2)``,
floored at -700, ``exp``, the per-dimension factors multiplied in C order). Three exact
savings: a basis whose exponent is at the floor is not exponentiated (its value, ``exp(-700)``,
is the same); over one dimension, a term provably below half an ulp of its sum is not computed
(adding it would leave the sum's bits as they are, :func:`_add_gaussians_1d`); and MountainCar's
rest at the left wall, where trajectories merge, is run once and replayed (the same rows added
in the same order). So the sums equal the reference's bit for bit wherever the compiled ``exp``
gives numpy's bits (it does on the machine the tests were written on; elsewhere they differ by
an ulp of ``exp`` per term, and the tests allow 1e-12 relative). Rows are independent: large
batches are split into contiguous slices run in threads (:func:`irlkit._compiled.thread_count`),
and a row's sums do not depend on the split.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
from numba import njit

from irlkit._planning_kernels import (
    GridArgs,
    Scratch,
    grid_policy_env_code,
    scratch,
    step_grid_rewards,
)
from irlkit._planning_kernels import _cell as _cell_called
from irlkit._planning_kernels import _q_row as _q_row_called
from irlkit._planning_kernels import _step_row as _step_row_called
from irlkit.features.base import _MIN_EXPONENT

#: The planner's policy, the env step and the step grid's cell, inlined into the kernel
#: (numba's ``inline="always"``; called, each passes its arrays by value and counts their
#: references): copies of the race kernels' own functions, the same code, so the same bits.
_inline = njit(cache=True, nogil=True, inline="always")
_q_row = _inline(_q_row_called.py_func)
_step_row = _inline(_step_row_called.py_func)
_cell = _inline(_cell_called.py_func)

#: Feature codes of :func:`planner_sums_kernel`.
GAUSSIAN = 0
STEPS = 1
#: Fewest rows per thread of :func:`planner_feature_sums`.
ROWS_PER_THREAD = 64
#: Slices per thread (finer slices balance trajectories of unequal lengths).
SLICES_PER_THREAD = 4


@njit(cache=True, nogil=True)
def _factors(
    x: float, centers: np.ndarray, c: float, floor: float, z: np.ndarray, f: np.ndarray
) -> None:
    """``f[i] = exp(max((x - centers[i])**2 * c, -700))`` (``floor = exp(-700)``), ``z`` scratch.

    The exponents first, then the exps only where they are above the floor: a branch around
    each exp in one loop mispredicts at the edges of the bump and costs more than it saves."""
    n = centers.shape[0]
    for i in range(n):
        u = x - centers[i]
        u *= u
        u *= c
        z[i] = u
        f[i] = floor
    for i in range(n):
        if z[i] > _MIN_EXPONENT:
            f[i] = math.exp(z[i])


@njit(cache=True, nogil=True)
def _gaussians(
    s: np.ndarray,
    dims: np.ndarray,
    centers: np.ndarray,
    offsets: np.ndarray,
    coef: np.ndarray,
    floor: float,
    z: np.ndarray,
    fac: np.ndarray,
    phi: np.ndarray,
) -> None:
    """:meth:`irlkit.features.GaussianGrid.__call__` at the one state ``s`` into ``phi (d,)``.

    ``centers`` holds every dimension's centres one after another (``offsets`` delimit them),
    ``coef[j] = -0.5 / sigma[j]**2``, ``floor = exp(-700)``; ``z`` and ``fac`` are scratch."""
    size = offsets[1]
    # the first dimension's factors straight into phi (all of it for one dimension)
    _factors(s[dims[0]], centers[:size], coef[0], floor, z, phi)
    for j in range(1, dims.shape[0]):
        lo = offsets[j]
        nj = offsets[j + 1] - lo
        _factors(s[dims[j]], centers[lo : lo + nj], coef[j], floor, z, fac)
        # phi[p * nj + i] = phi[p] * fac[i] (numpy's outer product, C order), in place from
        # the end: every write lands at or after the entry it reads
        for p in range(size - 1, -1, -1):
            v = phi[p]
            for i in range(nj - 1, -1, -1):
                phi[p * nj + i] = v * fac[i]
        size *= nj


#: ``ln 2``, for :func:`_add_gaussians_1d`'s bound.
_LN2 = math.log(2.0)
#: Steps between refreshes of :func:`_add_gaussians_1d`'s thresholds.
REFRESH = 8


@njit(cache=True, nogil=True)
def _thresholds(acc: np.ndarray, weight: float, out: np.ndarray) -> None:
    """``out[i] = (e_i - 54) ln 2 - log(weight)`` where ``2**e_i <= acc[i] < 2**(e_i + 1)``;
    ``-inf`` where ``acc[i]`` is zero, subnormal or negative (see :func:`_add_gaussians_1d`)."""
    lw = math.log(weight) if weight > 0.0 else -np.inf
    for i in range(acc.shape[0]):
        bits = np.float64(acc[i]).view(np.int64)
        field = (bits >> 52) & 0x7FF
        if bits > 0 and field != 0:
            out[i] = (field - 1023 - 54) * _LN2 - lw
        else:
            out[i] = -np.inf


@njit(cache=True, nogil=True)
def _add_gaussians_1d(
    x: float,
    centers: np.ndarray,
    c: float,
    floor: float,
    weight: float,
    thresholds: np.ndarray,
    acc: np.ndarray,
) -> None:
    """``acc += phi(x) * weight`` for Gaussians over one dimension, the reference's products
    and sums, without the terms that provably leave their sum unchanged (most of the exps).

    ``acc[i] + t`` rounds back to ``acc[i]`` when ``0 <= t < 2**(e - 53)`` and
    ``2**e <= acc[i] < 2**(e + 1)`` (``t`` is below half the spacing of the floats above
    ``acc[i]``). The term ``t = fl(exp(max(z, -700)) * weight)`` is skipped when
    ``max(z, -700) < thresholds[i]`` (:func:`_thresholds` of an earlier step): then
    ``t < 2**(e - 54)`` up to a few ulps (``exp``, ``log``, the product), a factor 2 inside
    the bound. Sums only grow and weights only shrink, so a threshold stays valid; the kernel
    refreshes them every :data:`REFRESH` steps."""
    for i in range(centers.shape[0]):
        u = x - centers[i]
        u *= u
        u *= c
        if max(u, _MIN_EXPONENT) < thresholds[i]:
            continue
        if u > _MIN_EXPONENT:
            acc[i] += math.exp(u) * weight
        else:
            acc[i] += floor * weight


@njit(cache=True, nogil=True)
def _phi_row(
    kind: int,
    s: np.ndarray,
    gdims: np.ndarray,
    centers: np.ndarray,
    coffsets: np.ndarray,
    coef: np.ndarray,
    cdims: np.ndarray,
    edges: np.ndarray,
    eoffsets: np.ndarray,
    negsum: np.ndarray,
    W: np.ndarray,
    floor: float,
    z: np.ndarray,
    fac: np.ndarray,
    phi: np.ndarray,
) -> None:
    """The bases at the one state ``s`` into ``phi (d,)`` (see :func:`planner_sums_kernel`)."""
    if kind == GAUSSIAN:
        _gaussians(s, gdims, centers, coffsets, coef, floor, z, fac, phi)
        return
    c = _cell(s, cdims, edges, eoffsets)
    if c >= 0:
        for k in range(phi.shape[0]):
            phi[k] = negsum[k] + W[c, k]
    else:
        for k in range(phi.shape[0]):
            phi[k] = negsum[k]


@njit(cache=True, nogil=True)
def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    for i in range(a.shape[0]):
        if a[i] != b[i] or math.copysign(1.0, a[i]) != math.copysign(1.0, b[i]):
            return False
    return True


@njit(cache=True, nogil=True)
def _record_tail(
    code: int,
    anchor: np.ndarray,
    horizon: int,
    two: float,
    grid: GridArgs,
    work: Scratch,
    qrow: np.ndarray,
    cur: np.ndarray,
    kind: int,
    gdims: np.ndarray,
    centers: np.ndarray,
    coffsets: np.ndarray,
    coef: np.ndarray,
    cdims: np.ndarray,
    edges: np.ndarray,
    eoffsets: np.ndarray,
    negsum: np.ndarray,
    W: np.ndarray,
    floor: float,
    z: np.ndarray,
    fac: np.ndarray,
    tail: np.ndarray,
) -> int:
    """The bases along the trajectory from ``anchor (n,)`` into ``tail (horizon, d)``, row ``u``
    at step ``u``, as :func:`planner_sums_kernel`'s loop runs it from ``t = 0``; returns the
    rows written (up to termination or the horizon), or -1 when a step refused.

    The anchor is a state where trajectories merge (MountainCar's rest at the left wall, where
    every car that hits the wall stops): a trajectory that reaches it (bit for bit) adds these
    rows (:func:`_replay_tail`) instead of running the same steps again. ``cur (n,)`` ends at
    the last state; ``work``, ``qrow``, ``z`` and ``fac`` are the kernel's scratch."""
    for i in range(cur.shape[0]):
        cur[i] = anchor[i]
    for u in range(horizon):
        _phi_row(
            kind, cur, gdims, centers, coffsets, coef, cdims, edges, eoffsets, negsum, W,
            floor, z, fac, tail[u],
        )  # fmt: skip
        if u == horizon - 1:
            break
        a = _q_row(cur, grid, work, qrow)
        done, ok = _step_row(code, cur, a, two)
        if not ok:
            return -1
        if done:
            return u + 1
    return horizon


@njit(cache=True, nogil=True)
def _replay_tail(
    tail: np.ndarray,
    tail_len: int,
    t: int,
    horizon: int,
    weight: float,
    gamma: float,
    acc: np.ndarray,
) -> None:
    """``acc (d,) += tail[u] * weight * gamma**u`` (the discount by repeated products) for a
    trajectory at the anchor at step ``t``: its steps ``t, t + 1, ...`` are the anchor's
    ``0, 1, ...`` of :func:`_record_tail`, cut by termination (the end of the ``tail_len``
    recorded rows of ``tail (horizon, d)``) or the horizon, whichever comes first."""
    for u in range(tail_len):
        row = tail[u]
        for k in range(acc.shape[0]):
            acc[k] += row[k] * weight
        if t + u == horizon - 1:
            break
        weight *= gamma


@njit(cache=True, nogil=True)
def planner_sums_kernel(
    code: int,
    states: np.ndarray,
    live: np.ndarray,
    horizon: int,
    gamma: float,
    two: float,
    grid: GridArgs,
    anchor: np.ndarray,
    refresh: int,
    kind: int,
    gdims: np.ndarray,
    centers: np.ndarray,
    coffsets: np.ndarray,
    coef: np.ndarray,
    cdims: np.ndarray,
    edges: np.ndarray,
    eoffsets: np.ndarray,
    negsum: np.ndarray,
    W: np.ndarray,
    out: np.ndarray,
) -> int:
    """:func:`irlkit.values.discounted_feature_sums` of the planner's policy ``grid`` (see
    :func:`irlkit._planning_kernels.grid_kernel_args`) on the env ``code``: one trajectory per
    live row of ``states (M, n)`` into ``out (M, d)`` (zeros from the caller).

    ``kind`` is :data:`GAUSSIAN` (``gdims, centers, coffsets, coef`` as in :func:`_gaussians`)
    or :data:`STEPS` (the rewards ``negsum[k] + W[cell(s), k]``, ``negsum[k]`` outside the grid,
    as :func:`irlkit._planning_kernels.step_grid_rewards` gives them). Returns -1, or the first
    row whose steps produced an angle too far out to wrap (``two`` must be 2.0).

    ``anchor (n,)`` (or empty) is a state where trajectories merge, run once and replayed
    (:func:`_record_tail`, :func:`_replay_tail`): the sums are the same.

    Gaussians over one dimension skip the terms too small to change their sums
    (:func:`_add_gaussians_1d`), with thresholds refreshed every ``refresh`` steps (0: none is
    skipped); the sums are the same."""
    n = states.shape[1]
    d = out.shape[1]
    work = scratch(n)
    qrow = np.empty(grid[5].shape[1])
    cur = np.empty(n)
    phi = np.empty(d)
    fac = np.empty(max(1, centers.shape[0]))
    z = np.empty(max(1, centers.shape[0]))
    floor = math.exp(_MIN_EXPONENT)
    use_anchor = anchor.shape[0] == n
    one_dim = kind == GAUSSIAN and gdims.shape[0] == 1
    bounds = np.empty(d)  # the skip thresholds of _add_gaussians_1d
    tail = np.empty((0, d))  # the bases along the anchor's trajectory, once it is needed
    tail_len = -1
    for j in range(states.shape[0]):
        if not live[j]:
            continue
        for i in range(n):
            cur[i] = states[j, i]
        acc = out[j]
        weight = 1.0
        if one_dim:
            bounds[:] = -np.inf  # nothing is skipped until the first refresh
        for t in range(horizon):
            if use_anchor and _same_bits(cur, anchor):
                if tail_len < 0:
                    tail = np.empty((horizon, d))
                    tail_len = _record_tail(
                        code, anchor, horizon, two, grid, work, qrow, cur, kind, gdims, centers,
                        coffsets, coef, cdims, edges, eoffsets, negsum, W, floor, z, fac, tail,
                    )  # fmt: skip
                    if tail_len < 0:
                        return j
                _replay_tail(tail, tail_len, t, horizon, weight, gamma, acc)
                break
            if one_dim:
                if refresh > 0 and t >= 1 and (t - 1) % refresh == 0:
                    _thresholds(acc, weight, bounds)
                _add_gaussians_1d(cur[gdims[0]], centers, coef[0], floor, weight, bounds, acc)
            else:
                _phi_row(
                    kind, cur, gdims, centers, coffsets, coef, cdims, edges, eoffsets, negsum,
                    W, floor, z, fac, phi,
                )  # fmt: skip
                for k in range(d):
                    acc[k] += phi[k] * weight
            if t == horizon - 1:
                break
            a = _q_row(cur, grid, work, qrow)
            done, ok = _step_row(code, cur, a, two)
            if not ok:
                return j
            weight *= gamma
            if done:
                break
    return -1


def _feature_args(features: Any, n: int) -> tuple[int, tuple[np.ndarray, ...], int] | None:
    """``(kind, the kernel's nine feature arrays, d)`` of ``features`` on ``n``-dimensional
    states, or None for a feature map the kernel does not know."""
    from irlkit.features import GaussianGrid

    empty_f, empty_i = np.zeros(0), np.zeros(0, dtype=np.int64)
    if type(features) is GaussianGrid:
        dims = np.asarray(features.dims, dtype=np.int64)
        if dims.min() < 0 or dims.max() >= n:
            return None  # the reference path reports the bad dimension
        centers = np.concatenate([np.asarray(c, dtype=np.float64) for c in features.centers])
        lens = [len(c) for c in features.centers]
        coffsets = np.concatenate([[0], np.cumsum(lens)]).astype(np.int64)
        # the reference's coefficient, computed as it computes it (a Python float)
        coef = np.array([-0.5 / (s * s) for s in features.sigma], dtype=np.float64)
        arrays = (dims, centers, coffsets, coef, empty_i, empty_f, empty_i, empty_f)
        return GAUSSIAN, (*arrays, np.zeros((0, 0))), features.n_features
    steps = step_grid_rewards(features)
    if steps is None:
        return None
    cdims, edges, eoffsets, negsum, W = steps
    if cdims.min() < 0 or cdims.max() >= n:
        return None
    arrays = (empty_i, empty_f, empty_i, empty_f, cdims, edges, eoffsets, negsum)
    return STEPS, (*arrays, W), W.shape[1]


def _anchor(env: Any) -> np.ndarray:
    """The env's merge state for :func:`planner_sums_kernel`: MountainCar's rest at the left
    wall (``(min_position, 0.0)``: a car that reaches the wall moving left stops there, so the
    trajectories of all such cars continue as one); none (an empty array) for Acrobot."""
    from irlkit.envs import MountainCar
    from irlkit.envs.mountaincar import MIN_POSITION

    if isinstance(env, MountainCar):
        return np.array([MIN_POSITION, 0.0])
    return np.zeros(0)


def planner_feature_sums(
    env: Any,
    policy: Any,
    features: Any,
    states: np.ndarray,
    *,
    gamma: float,
    horizon: int,
    live: np.ndarray | None,
    threads: int | None = None,
) -> np.ndarray | None:
    """:func:`irlkit.values.discounted_feature_sums` by :func:`planner_sums_kernel`, or None
    where it does not apply (another policy, env, feature map or backend, non-finite states) or
    a step refused (the reference path then raises the env's error).

    ``threads`` defaults to :func:`irlkit._compiled.thread_count`; batches of fewer than
    :data:`ROWS_PER_THREAD` rows per thread use fewer threads."""
    from irlkit._compiled import thread_count

    code = grid_policy_env_code(env, policy)
    if code is None:
        return None
    x = np.ascontiguousarray(states, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != env.state_dim or not np.all(np.isfinite(x)):
        return None
    spec = _feature_args(features, x.shape[1])
    if spec is None:
        return None
    kind, arrays, d = spec
    M = x.shape[0]
    alive = np.ones(M, dtype=np.bool_) if live is None else np.asarray(live, dtype=np.bool_)
    if alive.shape != (M,):
        return None
    out = np.zeros((M, d))
    args = policy.kernel_args()
    anchor = _anchor(env)
    n_threads = thread_count() if threads is None else max(1, int(threads))
    n = max(1, min(n_threads, M // ROWS_PER_THREAD))

    def run(lo: int, hi: int) -> int:
        bad = planner_sums_kernel(  # type: ignore[call-arg]
            code, x[lo:hi], alive[lo:hi], int(horizon), float(gamma), 2.0, args, anchor,
            REFRESH, kind, *arrays, out[lo:hi],
        )  # fmt: skip
        return int(bad)

    if n == 1:
        return None if run(0, M) >= 0 else out
    # The kernel releases the GIL: contiguous slices in threads, several per thread so that
    # slices of long trajectories do not leave the other threads idle.
    k = n * SLICES_PER_THREAD
    cuts = [i * M // k for i in range(k + 1)]
    with ThreadPoolExecutor(max_workers=n) as pool:
        refused = list(pool.map(run, cuts[:-1], cuts[1:]))
    return None if max(refused) >= 0 else out
