"""The planner's settings for one task, as a frozen value: grid, box, discount, samples.

It lives with the envs so that each env can carry its own default (``env.planner``, read through
:func:`irlkit.envs.base.planner_spec`); :mod:`irlkit.planning.spec` re-exports it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["PlannerSpec"]


@dataclass(frozen=True)
class PlannerSpec:
    """How the grid planner discretises one task.

    Attributes:
        grid_shape: nodes per state dimension (one entry per dimension, each >= 2).
        gamma: discount of value iteration, in (0, 1).
        low, high: the planner's box; ``None`` takes the env's ``state_low``/``state_high``.
        n_samples: successors sampled per node and action (stochastic envs; 1 otherwise).
    """

    grid_shape: tuple[int, ...]
    gamma: float = 0.99
    low: tuple[float, ...] | None = None
    high: tuple[float, ...] | None = None
    n_samples: int = 1

    def __post_init__(self) -> None:
        shape = tuple(int(s) for s in self.grid_shape)
        if not shape or min(shape) < 2:
            raise ValueError(f"grid_shape needs >= 2 nodes in every dimension; got {shape}")
        object.__setattr__(self, "grid_shape", shape)
        if not 0.0 < float(self.gamma) < 1.0:
            raise ValueError(f"gamma must be in (0, 1); got {self.gamma}")
        for name in ("low", "high"):
            box = getattr(self, name)
            if box is None:
                continue
            box = tuple(float(v) for v in box)
            if len(box) != len(shape) or not np.all(np.isfinite(box)):
                raise ValueError(
                    f"{name} must have {len(shape)} finite entries (one per dimension); got {box}"
                )
            object.__setattr__(self, name, box)
        if self.low is not None and self.high is not None:
            if not all(lo < hi for lo, hi in zip(self.low, self.high, strict=True)):
                raise ValueError(
                    f"low must be below high in every dimension: {self.low}, {self.high}"
                )
        if int(self.n_samples) < 1:
            raise ValueError(f"n_samples must be >= 1; got {self.n_samples}")
        object.__setattr__(self, "n_samples", int(self.n_samples))
