"""The grid model of a batched env: every node stepped under every action once, its successors
interpolated over the grid into one sparse transition matrix."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from irlkit.envs.base import BatchedEnv, FloatArray, IntArray, periodic_dims, planner_spec
from irlkit.envs.spec import PlannerSpec
from irlkit.planning.grid import Grid

RewardFn = Callable[[FloatArray], FloatArray]

__all__ = ["GridModel", "RewardFn"]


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
            their transition rows are zero and :func:`~irlkit.planning.plan` pins their value to
            0. ``None`` (a model assembled by hand) means no node is terminal.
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
        (which dimensions wrap) defaults to the env's own (:func:`irlkit.envs.base.periodic_dims`:
        ``env.periodic``, else none).
        """
        shape = tuple(int(s) for s in grid_shape)
        if len(shape) != env.state_dim:
            raise ValueError(
                f"grid_shape has {len(shape)} entries; env {env.name!r} has state_dim "
                f"{env.state_dim}"
            )
        lo = np.asarray(env.state_low if low is None else low, dtype=np.float64)
        hi = np.asarray(env.state_high if high is None else high, dtype=np.float64)
        wrap = periodic_dims(env) if periodic is None else periodic
        grid = Grid(lo, hi, shape, np.asarray(wrap, dtype=bool))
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

    @classmethod
    def from_spec(
        cls,
        env: BatchedEnv,
        spec: PlannerSpec | None = None,
        rng: np.random.Generator | int | None = None,
    ) -> GridModel:
        """:meth:`build` with the grid, box and samples of ``spec`` (default ``env.planner``,
        the env's own planner settings; its ``gamma`` is for :func:`~irlkit.planning.plan`).
        ``ValueError`` naming the env when it has no planner settings and none is given."""
        if spec is None:
            spec = planner_spec(env)
            if spec is None:
                raise ValueError(
                    f"env {env.name!r} has no planner settings (env.planner): pass a PlannerSpec"
                )
        return cls.build(
            env, spec.grid_shape, low=spec.low, high=spec.high, n_samples=spec.n_samples, rng=rng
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
