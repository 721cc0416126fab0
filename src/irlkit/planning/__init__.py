"""Value iteration on a regular grid over a continuous state box, for any reward: the planner.

The model of a batched env is built once (:meth:`GridModel.build`): every grid node is stepped
under every action with ``env.step`` and each successor is written as a multilinear interpolation
over the grid, giving one sparse matrix ``T`` of shape ``(A*N, N)`` (row ``a*N + i`` is node ``i``
under action ``a``). Successors that *terminate* get a zero row (terminal states are absorbing
with value 0), and so do nodes that are themselves terminal (``env.is_terminal``), whose value is
pinned to 0. Each value-iteration sweep under any reward is one sparse mat-vec::

    Q[a, i] = R(node_i) + gamma * (T @ V)[a*N + i],        V = max_a Q

``R`` is a reward on states, paid for the state occupied (the convention of :mod:`irlkit.mdp`).
``reward="task"`` plans for the env's own step reward instead (``Q = r(s, a) + gamma T V``).
Re-planning under a new reward reuses the model. Periodic dimensions (angles) wrap.
"""

from __future__ import annotations

import hashlib
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from irlkit._compiled import resolve_backend, thread_count
from irlkit._progress import ProgressBar
from irlkit.envs.base import BatchedEnv, FloatArray, IntArray

RewardFn = Callable[[FloatArray], FloatArray]

__all__ = [
    "PLANNER_DEFAULTS",
    "Grid",
    "GridModel",
    "GridPolicy",
    "PlanCache",
    "PlanResult",
    "bellman_backup",
    "interpolation_weights",
    "plan",
    "plan_many",
]


def interpolation_weights(
    points: FloatArray,
    low: FloatArray,
    high: FloatArray,
    shape: tuple[int, ...],
    periodic: NDArray[np.bool_],
) -> tuple[IntArray, FloatArray]:
    """Multilinear interpolation of ``points`` over a regular grid.

    Args:
        points: ``(M, n)`` query points.
        low, high: ``(n,)`` box. A non-periodic dimension has ``shape[d]`` nodes from ``low`` to
            ``high`` inclusive, and points outside are clipped to the box. A periodic dimension has
            ``shape[d]`` nodes on ``[low, high)`` (``high`` is ``low`` again) and points wrap.
        shape: nodes per dimension, each >= 2.
        periodic: ``(n,)`` which dimensions wrap.

    Returns:
        ``(idx, w)``, both ``(M, 2**n)``: flat (C-order) node indices and non-negative weights that
        sum to 1 per row; ``sum_k w[m, k] * f[idx[m, k]]`` interpolates ``f`` at ``points[m]``.
    """
    pts = np.asarray(points, dtype=np.float64)
    n = len(shape)
    if pts.ndim != 2 or pts.shape[1] != n:
        raise ValueError(f"points must have shape (M, {n}); got {pts.shape}")
    size = np.asarray(shape, dtype=np.int64)
    wrap = np.asarray(periodic, dtype=bool)
    lo = np.asarray(low, dtype=np.float64)
    # node spacing: a periodic dimension has `size` gaps around the circle, others size - 1
    h = (np.asarray(high, dtype=np.float64) - lo) / np.where(wrap, size, size - 1)
    u = (pts - lo) / h
    u = np.where(wrap, np.mod(u, size), np.clip(u, 0.0, size - 1))
    lower = np.minimum(np.floor(u).astype(np.int64), np.where(wrap, size - 1, size - 2))
    upper = np.where(wrap, (lower + 1) % size, lower + 1)
    frac = np.clip(u - lower, 0.0, 1.0)
    strides = np.array([int(np.prod(shape[d + 1 :])) for d in range(n)], dtype=np.int64)
    # corner c takes the upper node along dimension d where bit d of c is set
    bits = (np.arange(2**n)[:, None] >> np.arange(n)[None, :]) & 1  # (2**n, n)
    dims = np.broadcast_to(np.arange(n), bits.shape)
    ends = np.stack([lower * strides, upper * strides], axis=2)  # (M, n, 2)
    idx = ends[:, dims, bits].sum(axis=2)  # (M, 2**n)
    factors = np.stack([1.0 - frac, frac], axis=2)[:, dims, bits]  # (M, 2**n, n)
    w = factors[:, :, 0].copy()
    for d in range(1, n):  # left to right over the dimensions, as a running product
        w *= factors[:, :, d]
    return idx, w


@dataclass(frozen=True, eq=False)
class Grid:
    """A regular grid over a state box (see :func:`interpolation_weights` for the node layout)."""

    low: FloatArray
    high: FloatArray
    shape: tuple[int, ...]
    periodic: NDArray[np.bool_]

    def __post_init__(self) -> None:
        low = np.asarray(self.low, dtype=np.float64).reshape(-1)
        high = np.asarray(self.high, dtype=np.float64).reshape(-1)
        shape = tuple(int(s) for s in self.shape)
        n = len(shape)
        periodic = np.asarray(self.periodic, dtype=bool).reshape(-1)
        if low.shape != (n,) or high.shape != (n,) or periodic.shape != (n,):
            raise ValueError(
                f"low, high and periodic must have {n} entries (one per grid dimension); got "
                f"{low.shape[0]}, {high.shape[0]}, {periodic.shape[0]}"
            )
        if any(s < 2 for s in shape):
            raise ValueError(f"grid_shape needs at least 2 nodes per dimension; got {shape}")
        if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high)) and np.all(high > low)):
            raise ValueError(f"grid box must be finite with high > low; got low={low}, high={high}")
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)
        object.__setattr__(self, "shape", shape)
        object.__setattr__(self, "periodic", periodic)

    @property
    def n_nodes(self) -> int:
        return int(np.prod(self.shape))

    def axes(self) -> list[FloatArray]:
        """Node coordinates along each dimension."""
        out = []
        for d, size in enumerate(self.shape):
            if self.periodic[d]:
                out.append(self.low[d] + (self.high[d] - self.low[d]) * np.arange(size) / size)
            else:
                out.append(np.linspace(self.low[d], self.high[d], size))
        return out

    def nodes(self) -> FloatArray:
        """``(N, n)`` node coordinates in flat C order."""
        mesh = np.meshgrid(*self.axes(), indexing="ij")
        return np.stack([m.reshape(-1) for m in mesh], axis=1)

    def weights(self, points: FloatArray) -> tuple[IntArray, FloatArray]:
        """``(idx, w)`` of shape ``(M, 2**n)`` interpolating at ``points`` ``(M, n)``."""
        return interpolation_weights(points, self.low, self.high, self.shape, self.periodic)

    def interpolate(self, values: FloatArray, points: FloatArray) -> FloatArray:
        """Interpolate node values ``(N,)`` or ``(K, N)`` at ``points`` ``(M, n)``.

        Returns ``(M,)`` or ``(M, K)``.
        """
        idx, w = self.weights(points)
        vals = np.asarray(values, dtype=np.float64)
        if vals.ndim == 1:
            return np.einsum("mc,mc->m", w, vals[idx])
        return np.einsum("mc,kmc->mk", w, vals[:, idx])


def _periodic_of(env: BatchedEnv, periodic: Sequence[bool] | None) -> NDArray[np.bool_]:
    if periodic is not None:
        return np.asarray(periodic, dtype=bool)
    attr = getattr(env, "periodic", None)
    if attr is not None:
        return np.asarray(attr, dtype=bool)
    out = np.zeros(env.state_dim, dtype=bool)
    if env.name == "acrobot":  # theta1, theta2 are angles in [-pi, pi)
        out[:2] = True
    return out


@dataclass(frozen=True, eq=False)
class GridModel:
    """The grid discretisation of a batched env: successor interpolation built once.

    Attributes:
        env: the batched env the model was built from.
        grid: node layout.
        transitions: ``(A*N, N)`` CSR; row ``a*N + i`` interpolates the non-terminated successors
            of node ``i`` under action ``a`` (averaged over ``n_samples``); its sum is the
            probability of not terminating.
        terminal_prob: ``(A, N)`` probability that the step from node ``i`` under ``a`` terminates
            (1 at terminal nodes).
        step_reward: ``(A, N)`` mean env reward of that step (for ``reward="task"``).
        terminal_nodes: ``(N,)`` True at nodes that are terminal states (``env.is_terminal``):
            their transition rows are zero and :func:`plan` pins their value to 0. ``None``
            (a model assembled by hand) means no node is terminal.
    """

    env: BatchedEnv
    grid: Grid
    transitions: sp.csr_matrix
    terminal_prob: FloatArray
    step_reward: FloatArray
    terminal_nodes: NDArray[np.bool_] | None = None

    @property
    def n_actions(self) -> int:
        return int(self.terminal_prob.shape[0])

    @property
    def n_nodes(self) -> int:
        return self.grid.n_nodes

    def node_features(self, features: Callable[[FloatArray], FloatArray]) -> FloatArray:
        """``(N, d)``: ``features`` at the nodes, 0 at terminal nodes (they pay nothing)."""
        Phi = np.asarray(features(self.grid.nodes()), dtype=np.float64)
        if self.terminal_nodes is not None:
            Phi[np.asarray(self.terminal_nodes, dtype=bool)] = 0.0
        return Phi

    def policy_transitions(self, policy: FloatArray) -> sp.csr_matrix:
        """``(N, N)`` CSR: node-to-node transitions under a node policy, ``(N,)`` actions or
        ``(A, N)`` action probabilities (the rows of :attr:`transitions` mixed by them)."""
        N, A = self.n_nodes, self.n_actions
        T = self.transitions.tocsr()
        pol = np.asarray(policy)
        if pol.shape == (N,):
            return T[pol.astype(np.int64) * N + np.arange(N)]
        if pol.shape == (A, N):
            return sp.hstack([sp.diags(pol[a]) for a in range(A)], format="csr") @ T
        raise ValueError(f"policy has shape {pol.shape}; expected ({N},) or ({A}, {N})")

    @classmethod
    def build(
        cls,
        env: BatchedEnv,
        grid_shape: Sequence[int],
        low: FloatArray | Sequence[float] | None = None,
        high: FloatArray | Sequence[float] | None = None,
        n_samples: int = 1,
        rng: np.random.Generator | int | None = None,
        periodic: Sequence[bool] | None = None,
    ) -> GridModel:
        """Step every node under every action with ``env.step`` and interpolate the successors.

        ``low``/``high`` default to ``env.state_low``/``env.state_high``. A stochastic env (e.g.
        the continuous grid) needs ``rng`` (a Generator or int seed) and averages ``n_samples``
        sampled successors per node and action; a deterministic env uses one. ``periodic``
        defaults to ``env.periodic`` if the env has it, else the two angles for ``"acrobot"``.
        """
        shape = tuple(int(s) for s in grid_shape)
        if len(shape) != env.state_dim:
            raise ValueError(
                f"grid_shape has {len(shape)} entries; env {env.name!r} has state_dim "
                f"{env.state_dim}"
            )
        lo = np.asarray(env.state_low if low is None else low, dtype=np.float64)
        hi = np.asarray(env.state_high if high is None else high, dtype=np.float64)
        grid = Grid(lo, hi, shape, _periodic_of(env, periodic))
        if n_samples < 1:
            raise ValueError(f"n_samples must be >= 1; got {n_samples}")
        gen: np.random.Generator | None = None
        if not env.deterministic:
            if rng is None:
                raise ValueError(f"env {env.name!r} is stochastic: pass rng (Generator or seed)")
            gen = np.random.default_rng(rng)
        else:
            n_samples = 1
        nodes = grid.nodes()
        N, A = grid.n_nodes, env.n_actions
        at_goal = np.asarray(env.is_terminal(nodes), dtype=bool).reshape(-1)
        if at_goal.shape != (N,):
            raise ValueError(
                f"env {env.name!r} is_terminal returned shape {at_goal.shape} for {N} nodes"
            )
        live = (~at_goal).astype(np.float64)
        rows: list[IntArray] = []
        cols: list[IntArray] = []
        vals: list[FloatArray] = []
        term = np.zeros((A, N))
        rew = np.zeros((A, N))
        for a in range(A):  # loop over actions and samples; every node is stepped at once
            actions = np.full(N, a, dtype=np.int64)
            for _ in range(n_samples):
                res = env.step(nodes, actions, gen)
                idx, w = grid.weights(res.next_states)
                keep = (~np.asarray(res.terminated, dtype=bool)) * live / n_samples
                rows.append(np.repeat(a * N + np.arange(N), idx.shape[1]))
                cols.append(idx.reshape(-1))
                vals.append((w * keep[:, None]).reshape(-1))
                term[a] += np.maximum(np.asarray(res.terminated, np.float64), at_goal) / n_samples
                rew[a] += np.asarray(res.reward, dtype=np.float64) / n_samples
        T = sp.coo_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(A * N, N)
        ).tocsr()
        T.eliminate_zeros()
        return cls(
            env=env,
            grid=grid,
            transitions=T,
            terminal_prob=term,
            step_reward=rew,
            terminal_nodes=at_goal,
        )

    def state_reward(self, reward: RewardFn) -> FloatArray:
        """``(N,)`` a state-reward function evaluated at the nodes, validated."""
        r = np.asarray(reward(self.grid.nodes()), dtype=np.float64)
        if r.shape != (self.n_nodes,):
            raise ValueError(
                f"reward returned shape {r.shape} for {self.n_nodes} states; expected "
                f"({self.n_nodes},)"
            )
        if not np.all(np.isfinite(r)):
            raise ValueError("reward returned NaN or infinite values")
        return r


class GridPolicy:
    """Greedy policy of a planned Q: interpolate ``Q`` at any states, take the argmax.

    Ties (equal interpolated Q, e.g. where every action is equally good) go to the lowest action
    index, as ``numpy.argmax`` does. Calling it is batched: ``(B, n) -> (B,)`` int64.

    The interpolated values sum the ``2**n`` corners of :func:`interpolation_weights` left to
    right. ``backend`` (``"numba"`` or ``"numpy"``; None: ``$IRLKIT_KERNELS``, else numba, see
    :mod:`irlkit._compiled`) picks the compiled kernel or the numpy reference, which give the same
    bits.
    """

    deterministic = True

    def __init__(self, grid: Grid, q: FloatArray, backend: str | None = None) -> None:
        self.grid = grid
        self.q = np.asarray(q, dtype=np.float64)  # (A, N)
        self.backend = backend
        self._kernel_args: tuple[NDArray[np.generic], ...] | None = None

    def kernel_args(self) -> tuple[NDArray[np.generic], ...]:
        """The grid and ``q`` as the compiled kernels take them (built once)."""
        if self._kernel_args is None:
            from irlkit._planning_kernels import grid_kernel_args

            g = self.grid
            self._kernel_args = grid_kernel_args(g.low, g.high, g.shape, g.periodic, self.q)
        return self._kernel_args

    def compiled_feature_sums(
        self,
        env: BatchedEnv,
        features: object,
        states: FloatArray,
        *,
        gamma: float,
        horizon: int,
        live: NDArray[np.bool_] | None,
    ) -> FloatArray | None:
        """:func:`irlkit.values.discounted_feature_sums` of this policy by the compiled rollouts
        (:func:`irlkit._rollout_kernels.planner_feature_sums`: MountainCar or Acrobot, Gaussian
        or step-grid bases, over threads), or None where they do not apply (the numpy loop, the
        reference, then runs)."""
        from irlkit._rollout_kernels import planner_feature_sums

        return planner_feature_sums(
            env, self, features, states, gamma=gamma, horizon=horizon, live=live
        )

    def _compiled(self, states: FloatArray) -> tuple[FloatArray, IntArray] | None:
        """``(q, actions)`` by the kernel, or None for the numpy path."""
        x = np.asarray(states, dtype=np.float64)
        if resolve_backend(self.backend) != "numba":
            return None
        if x.ndim != 2 or x.shape[1] != len(self.grid.shape) or not np.all(np.isfinite(x)):
            return None  # the reference path reports (or does) what it always did
        from irlkit._planning_kernels import grid_q

        return grid_q(self.kernel_args(), x)

    def q_values(self, states: FloatArray) -> FloatArray:
        """``(B, A)`` interpolated action values."""
        compiled = self._compiled(states)
        if compiled is not None:
            return compiled[0]
        idx, w = self.grid.weights(states)
        vals = self.q[:, idx]  # (A, B, 2**n)
        out = w[:, 0] * vals[:, :, 0]
        for c in range(1, w.shape[1]):  # the corners left to right, as the kernel sums them
            out += w[:, c] * vals[:, :, c]
        return np.ascontiguousarray(out.T)

    def __call__(self, states: FloatArray) -> IntArray:
        compiled = self._compiled(states)
        if compiled is not None:
            return compiled[1]
        return np.argmax(self.q_values(states), axis=1).astype(np.int64)


@dataclass(frozen=True, eq=False)
class PlanResult:
    """Result of :func:`plan`.

    Attributes:
        values: ``(N,)`` optimal node values. q: ``(A, N)`` node action values.
        policy: the greedy :class:`GridPolicy`. iterations: sweeps used.
        bellman_residual: ``max |max_a Q(V) - V|`` over the nodes at the returned ``values``.
    """

    values: FloatArray
    q: FloatArray
    policy: GridPolicy
    iterations: int
    bellman_residual: float

    def value_at(self, states: FloatArray) -> FloatArray:
        """``(B,)`` interpolated optimal values at ``states``."""
        return self.policy.grid.interpolate(self.values, states)


def bellman_backup(
    T: sp.csr_matrix, reward: FloatArray, V: FloatArray, gamma: float, n_actions: int
) -> FloatArray:
    """``(A, N)`` one backup ``reward + gamma * (T @ V)``; ``reward`` is ``(N,)`` or ``(A, N)``."""
    return reward + gamma * (T @ V).reshape(n_actions, -1)


def plan_many(
    model: GridModel,
    rewards: Sequence[RewardFn | Literal["task"]],
    gamma: float = 0.99,
    tol: float = 1e-6,
    max_iterations: int = 100_000,
) -> list[PlanResult]:
    """:func:`plan` of each of ``rewards`` (the same results, bit for bit), in threads.

    With the compiled kernels (:mod:`irlkit._compiled`) each plan's sweeps run in
    :func:`irlkit._planning_kernels.value_sweep_kernel`, which releases the GIL, so the rewards
    are spread over the CPUs this process may use; with the numpy kernels they run one by one.
    """
    n = min(len(rewards), thread_count())
    if n <= 1 or resolve_backend() != "numba":
        return [plan(model, r, gamma, tol, max_iterations) for r in rewards]
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(max_workers=n) as pool:
        return list(pool.map(lambda r: plan(model, r, gamma, tol, max_iterations), rewards))


def plan(
    model: GridModel,
    reward: RewardFn | Literal["task"] = "task",
    gamma: float = 0.99,
    tol: float = 1e-6,
    max_iterations: int = 100_000,
    progress: bool = False,
) -> PlanResult:
    """Optimal values and the greedy policy of ``model`` under ``reward`` by value iteration.

    Args:
        model: a :class:`GridModel`.
        reward: a state reward ``(B, n) -> (B,)`` paid for the state occupied, or ``"task"`` for
            the env's own step reward (-1 per step until termination for MountainCar/Acrobot).
            Either is zeroed at ``model.terminal_nodes``, so their values and Q are exactly 0.
        gamma: discount in ``(0, 1]``; with 1 the task must end from every node (shortest path).
        tol: stop when a sweep changes no value by more than ``tol`` (sup norm).
        max_iterations: sweeps allowed; ``RuntimeError`` if not converged by then.
        progress: show a rich progress bar.
    """
    _check_plan_args(gamma, tol, max_iterations)
    return _plan_rewards(model, _node_reward(model, reward), gamma, tol, max_iterations, progress)


def _check_plan_args(gamma: float, tol: float, max_iterations: int) -> None:
    if not 0.0 < gamma <= 1.0:
        raise ValueError(f"gamma must be in (0, 1]; got {gamma}")
    if tol <= 0:
        raise ValueError(f"tol must be > 0; got {tol}")
    if max_iterations < 1:
        raise ValueError(f"max_iterations must be >= 1; got {max_iterations}")


def _node_reward(model: GridModel, reward: RewardFn | Literal["task"]) -> FloatArray:
    """``(N,)`` or ``(A, N)``: what :func:`plan` pays at the nodes (0 at terminal nodes)."""
    if isinstance(reward, str):
        if reward != "task":
            raise ValueError(f"reward must be a function of states or 'task'; got {reward!r}")
        R = model.step_reward
    else:
        R = model.state_reward(reward)
    if model.terminal_nodes is not None and np.any(model.terminal_nodes):
        R = np.where(model.terminal_nodes, 0.0, R)  # (N,) or (A, N): terminal states pay nothing
    return R


def _plan_rewards(
    model: GridModel,
    R: FloatArray,
    gamma: float,
    tol: float,
    max_iterations: int,
    progress: bool,
) -> PlanResult:
    """:func:`plan`'s value iteration for the node rewards ``R`` of :func:`_node_reward`."""
    T, A = model.transitions, model.n_actions
    sweep = None  # the compiled sweep (the same bits), or None: the numpy one below
    if resolve_backend() == "numba" and model.n_nodes < 2**32:
        from irlkit._planning_kernels import ValueSweep

        sweep = ValueSweep(T, R, gamma, A)
    V = np.zeros(model.n_nodes)
    it, delta = 0, np.inf
    converged = False
    bar = ProgressBar(progress, "value iteration")
    try:
        for it in range(1, max_iterations + 1):  # noqa: B007 - the sweep count is reported
            if sweep is not None:
                V_new, delta = sweep(V)
            else:
                V_new = bellman_backup(T, R, V, gamma, A).max(axis=0)
                delta = float(np.max(np.abs(V_new - V)))
            V = V_new
            bar.step(f"value iteration (change {delta:.2e})")
            if delta <= tol:
                converged = True
                break
    finally:
        bar.close()
    if not converged:
        raise RuntimeError(
            f"value iteration did not converge in {max_iterations} sweeps (last change {delta:.3g})"
        )
    q = bellman_backup(T, R, V, gamma, A)
    residual = float(np.max(np.abs(q.max(axis=0) - V)))
    return PlanResult(
        values=V,
        q=q,
        policy=GridPolicy(model.grid, q),
        iterations=it,
        bellman_residual=residual,
    )


#: Default discretisation and discount of the planner expert per task (see :func:`planner_expert`).
#: MountainCar: 150x150 over the whole box (NR00 used 120x120). Acrobot: 21^4 with the velocity box
#: narrowed to +-8 and +-16 rad/s (states beyond are clipped to it when interpolating), which
#: plans better than the full +-4pi, +-9pi box at the same size. The continuous grid: 50x50 as in
#: NR00 section 5, successors averaged over sampled noise.
PLANNER_DEFAULTS: dict[str, dict[str, object]] = {
    "mountaincar": {"grid_shape": (150, 150), "gamma": 0.99},
    "acrobot": {
        "grid_shape": (21, 21, 21, 21),
        "low": (-np.pi, -np.pi, -8.0, -16.0),
        "high": (np.pi, np.pi, 8.0, 16.0),
        "gamma": 0.99,
    },
    "continuous-grid": {"grid_shape": (50, 50), "gamma": 0.9, "n_samples": 16},
}


class PlanCache:
    """:func:`plan` and :func:`plan_many` for one model and discount, each reward planned once.

    A run that plans the same reward twice (the trajectory LP's selected iteration and its
    re-optimisation, the negation of a zero reward, the same reward found by two methods) gets
    the first plan back. The key is what value iteration sees: the reward at the nodes, zeroed
    at the terminal nodes (with ``-0.0`` read as ``0.0``), compared exactly on a digest hit; value
    iteration from zero is deterministic, so a reused plan is the plan, bit for bit. Safe to use
    from several threads (two threads asking for the same new reward at once may both plan it).

    Attributes: ``planned`` (value iterations run), ``reused`` (plans handed out again),
    ``seconds`` (wall time spent planning, summed over the plans).
    """

    def __init__(
        self,
        model: GridModel,
        gamma: float = 0.99,
        tol: float = 1e-6,
        max_iterations: int = 100_000,
    ) -> None:
        _check_plan_args(gamma, tol, max_iterations)
        self.model = model
        self.gamma, self.tol, self.max_iterations = float(gamma), float(tol), int(max_iterations)
        self.planned = 0
        self.reused = 0
        self.seconds = 0.0
        self._plans: dict[bytes, tuple[FloatArray, PlanResult]] = {}
        self._lock = threading.Lock()

    def _key(self, reward: RewardFn | Literal["task"]) -> tuple[bytes, FloatArray, FloatArray]:
        """``(digest, R as compared, R as planned)``."""
        R = _node_reward(self.model, reward)
        same = np.ascontiguousarray(R, dtype=np.float64) + 0.0  # -0.0 and 0.0 plan alike
        tag = b"task" if isinstance(reward, str) else b"state"
        return tag + hashlib.blake2b(same.tobytes(), digest_size=16).digest(), same, R

    def _lookup(self, key: bytes, same: FloatArray) -> PlanResult | None:
        with self._lock:
            hit = self._plans.get(key)
            if hit is not None and hit[0].shape == same.shape and np.array_equal(hit[0], same):
                self.reused += 1
                return hit[1]
        return None

    def _run(
        self, key: bytes, same: FloatArray, R: FloatArray, progress: bool = False
    ) -> PlanResult:
        t0 = time.perf_counter()
        res = _plan_rewards(self.model, R, self.gamma, self.tol, self.max_iterations, progress)
        with self._lock:
            self._plans.setdefault(key, (same, res))
            self.planned += 1
            self.seconds += time.perf_counter() - t0
        return res

    def plan(self, reward: RewardFn | Literal["task"], progress: bool = False) -> PlanResult:
        """:func:`plan` of ``reward`` (the cached plan if this reward was planned before)."""
        key, same, R = self._key(reward)
        hit = self._lookup(key, same)
        return hit if hit is not None else self._run(key, same, R, progress)

    def plan_many(
        self,
        rewards: Sequence[RewardFn | Literal["task"]],
        progress: bool = False,
        description: str = "value iteration",
    ) -> list[PlanResult]:
        """:func:`plan_many` of ``rewards``: the new ones planned in threads (each once), the
        others from the cache; ``progress`` shows a bar over the new plans."""
        keys = [self._key(r) for r in rewards]
        found: dict[bytes, PlanResult] = {}
        todo: dict[bytes, tuple[FloatArray, FloatArray]] = {}
        for key, same, R in keys:
            if key in found or key in todo:
                with self._lock:
                    self.reused += 1
                continue
            hit = self._lookup(key, same)
            if hit is not None:
                found[key] = hit
            else:
                todo[key] = (same, R)
        bar = ProgressBar(progress and bool(todo), description, total=len(todo))
        try:
            n = min(len(todo), thread_count())
            if n <= 1 or resolve_backend() != "numba":
                for key, (same, R) in todo.items():
                    found[key] = self._run(key, same, R)
                    bar.step()
            else:
                from concurrent.futures import ThreadPoolExecutor, as_completed

                with ThreadPoolExecutor(max_workers=n) as pool:
                    futures = {pool.submit(self._run, k, *v): k for k, v in todo.items()}
                    for fut in as_completed(futures):
                        found[futures[fut]] = fut.result()
                        bar.step()
        finally:
            bar.close()
        return [found[key] for key, _, _ in keys]
