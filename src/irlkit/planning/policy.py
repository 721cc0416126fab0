"""The planner's greedy policy: a planned Q interpolated at any states, its argmax taken."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from irlkit._compiled import resolve_backend
from irlkit.envs.base import BatchedEnv, FloatArray, IntArray
from irlkit.planning.grid import Grid

__all__ = ["GridPolicy"]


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
