"""The soft Bellman recursion over a finite horizon on a grid model (:class:`GridMCEIRL`'s
``horizon``).

A task's episodes end at its goal or after ``H`` steps (every one lasts ``H`` on a fixed-horizon
task), so a demonstration's discounted visitation is a sum over at most ``H`` steps. The
stationary soft values describe episodes that never stop: their visitation's total mass is
``1 / (1 - gamma)`` where an ``H``-step episode's is ``(1 - gamma^H) / (1 - gamma)``, so no
reward matches such demonstrations and the MCE objective falls without bound along the reward's
level (on a 200-step Acrobot swing-up, 86.6 against 100). The time-indexed recursion

    V_H = 0,   Q_t(a, i) = R(i) + gamma (T V_{t+1})(a N + i),   V_t(i) = log sum_a exp Q_t(a, i)

(``V_t = 0`` at terminal nodes) and its forward visitation ``D_0 = mu0``,
``D_{t+1} = T^T (pi_t * D_t)`` describe those episodes exactly: the objective
``mu0 @ V_0 - alpha @ f_demo`` is the discounted negative log-likelihood's MCE dual for them, and
its gradient is ``Phi^T sum_t gamma^t D_t - f_demo``. Each evaluation costs ``2 H`` products with
the sparse ``T``, no factorization.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from irlkit._arrays import FloatArray

__all__ = ["SoftHorizon", "check_horizon"]


def check_horizon(demos: Any, horizon: int) -> None:
    """Raise ``ValueError`` unless every episode of ``demos`` lasts at most ``horizon`` steps
    and either entered a terminal state or lasts exactly ``horizon`` (an episode cut short of
    the horizon without terminating has steps the finite-horizon model would count)."""
    if int(horizon) < 1:
        raise ValueError(f"horizon must be >= 1; got {horizon}")
    for i, traj in enumerate(demos.trajectories):
        T = len(traj.actions)
        if T > horizon:
            raise ValueError(
                f"demonstrations: episode {i} has {T} steps, more than the horizon {horizon}"
            )
        if T < horizon and not traj.terminated:
            raise ValueError(
                f"demonstrations: episode {i} ends after {T} steps, before the horizon "
                f"{horizon}, without terminating: the finite-horizon model has no such episode "
                "(give horizon=None for the stationary model)"
            )


class SoftHorizon:
    """:meth:`solve` gives ``(V_0, sum_t gamma^t D_t)`` of the soft-optimal time-indexed
    policy of the node reward ``Phi @ alpha`` over ``horizon`` steps (module docstring): the
    interface of :class:`GridMCEIRL`'s stationary soft policy iteration."""

    def __init__(
        self, model: Any, Phi: FloatArray, mu0: FloatArray, gamma: float, horizon: int
    ) -> None:
        self.N, self.A = int(model.grid.n_nodes), int(model.n_actions)
        self.Phi, self.mu0 = Phi, np.asarray(mu0, dtype=np.float64)
        self.gamma, self.horizon = float(gamma), int(horizon)
        self.T = model.transitions.tocsr()
        self.TT = self.T.T.tocsr()
        tn = model.terminal_nodes
        self.live = np.ones(self.N) if tn is None else (~np.asarray(tn, dtype=bool)).astype(float)
        self.solves = 0
        self.evaluations = 0

    def solve(self, alpha: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``(V_0, D)`` under ``alpha``, ``D = sum_{t < H} gamma^t D_t`` (0 at terminal nodes)."""
        from scipy.special import logsumexp

        A, N, H, g = self.A, self.N, self.horizon, self.gamma
        r = self.Phi @ np.asarray(alpha, dtype=np.float64)
        pis = np.empty((H, A, N))
        V = np.zeros(N)
        for t in range(H - 1, -1, -1):  # backward in time: the policy of each step
            Q = r[None, :] + g * (self.T @ V).reshape(A, N)
            lse = logsumexp(Q, axis=0)
            pis[t] = np.exp(Q - lse[None, :])
            V = lse * self.live
        D = self.mu0 * self.live
        total = D.copy()
        for t in range(H - 1):  # forward: the discounted visitation
            D = (self.TT @ (pis[t] * D[None, :]).ravel()) * self.live
            total += g ** (t + 1) * D
        self.solves += 1
        self.evaluations += 1
        return V, total
