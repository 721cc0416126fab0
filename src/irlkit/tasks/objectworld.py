"""Objectworld (Levine, Popovic and Koltun 2011, section 6.1) as a finite task.

An ``N x N`` grid (state ``s = x * N + y``) holds ``n_objects`` objects at distinct cells, each
of one of ``C`` colours drawn uniformly (at least one of colours 0 and 1 each). Five actions:
stay, +x, -x, +y, -y (a move off the grid stays). The wind: with probability ``wind`` (0.3)
the action is replaced by a uniformly random one of the five, so the chosen move happens with
probability ``1 - wind + wind / 5``. Every row of ``P`` is a sum of those six terms at their
targets and is exactly 1 in float64 (checked; the public Python copy of objectworld drops the
wind's share at the walls and has rows that sum to 0.94).

Features (the paper's "discrete" set): for each colour ``c`` and each ``d = 1..N``, whether the
Euclidean distance from the cell to the nearest object of colour ``c`` is below ``d``: ``C * N``
binary features. The true reward is the paper's, nonlinear in the distances: +1 where an
object of colour 0 is within distance 3 and one of colour 1 within distance 2, -1 where only
the colour-0 one is, 0 elsewhere (not in the span of the features: it is their conjunction).

The changed variant (transfer) is a new layout of the same colours (the same count of objects
of each colour, new cells, seeded ``seed + 1``): new features and a new true reward on the same
dynamics (``changed_features``, ``changed_true_reward``; ``changed_mdp`` has the same ``P``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from irlkit.envs.base import FloatArray, IntArray
from irlkit.mdp import FiniteMDP
from irlkit.tasks.base import FiniteTask

__all__ = [
    "MOVES",
    "ObjectLayout",
    "objectworld",
    "objectworld_features",
    "objectworld_reward",
    "objectworld_transitions",
    "random_layout",
]

#: ``(dx, dy)`` of the five actions: stay, +x, -x, +y, -y.
MOVES = np.array([[0, 0], [1, 0], [-1, 0], [0, 1], [0, -1]], dtype=np.int64)


@dataclass(frozen=True)
class ObjectLayout:
    """Where the objects are: ``cells (K,)`` state indices and ``colours (K,)`` in ``0..C-1``."""

    size: int
    n_colours: int
    cells: IntArray
    colours: IntArray


def random_layout(
    size: int,
    n_colours: int,
    n_objects: int,
    rng: np.random.Generator,
    colours: IntArray | None = None,
) -> ObjectLayout:
    """``n_objects`` objects on distinct random cells; their colours uniform (with at least one
    of colours 0 and 1), or ``colours`` (a new layout of the same colours) if given."""
    if size < 2 or n_colours < 2 or not 2 <= n_objects <= size * size:
        raise ValueError(
            f"objectworld needs size >= 2, n_colours >= 2 and 2 <= n_objects <= size^2; got "
            f"size={size}, n_colours={n_colours}, n_objects={n_objects}"
        )
    cells = rng.choice(size * size, size=n_objects, replace=False).astype(np.int64)
    if colours is None:
        col = rng.integers(0, n_colours, n_objects).astype(np.int64)
        col[:2] = (0, 1)  # the true reward needs both colours
    else:
        col = np.asarray(colours, dtype=np.int64)
    return ObjectLayout(size, n_colours, cells, col)


def objectworld_transitions(size: int, wind: float = 0.3) -> FloatArray:
    """``(5, S, S)``: the chosen move with probability ``1 - wind``, a uniform one of the five
    with ``wind``; moves off the grid stay. Rows sum to 1 (the stay entry takes up the
    rounding, so the float64 sum is exactly 1)."""
    if not 0.0 <= wind <= 1.0:
        raise ValueError(f"wind must be in [0, 1]; got {wind}")
    S = size * size
    x, y = np.divmod(np.arange(S), size)
    nx = np.clip(x[None, :] + MOVES[:, :1], 0, size - 1)
    ny = np.clip(y[None, :] + MOVES[:, 1:], 0, size - 1)
    target = nx * size + ny  # (5, S)
    P = np.zeros((5, S, S))
    states = np.arange(S)
    for a in range(5):  # the five actions; every state at once
        np.add.at(P[a], (states, target[a]), 1.0 - wind)
        for b in range(5):
            np.add.at(P[a], (states, target[b]), wind / 5.0)
    for _ in range(3):  # put the rounding on each row's own cell until the sums are 1
        P[:, states, states] += 1.0 - P.sum(axis=2)
    return P


def _nearest(layout: ObjectLayout) -> FloatArray:
    """``(S, C)`` Euclidean distance from each cell to the nearest object of each colour."""
    n = layout.size
    x, y = np.divmod(np.arange(n * n), n)
    ox, oy = np.divmod(layout.cells, n)
    d = np.hypot(x[:, None] - ox[None, :], y[:, None] - oy[None, :])  # (S, K)
    out = np.full((n * n, layout.n_colours), np.inf)
    for c in range(layout.n_colours):  # one column per colour
        mine = layout.colours == c
        if mine.any():
            out[:, c] = d[:, mine].min(axis=1)
    return out


def objectworld_features(layout: ObjectLayout) -> FloatArray:
    """``(S, C * N)``: feature ``c * N + (d - 1)`` is 1 where the nearest colour-``c`` object is
    closer than ``d`` (``d = 1..N``)."""
    near = _nearest(layout)
    d = np.arange(1, layout.size + 1)
    return (near[:, :, None] < d[None, None, :]).reshape(near.shape[0], -1).astype(np.float64)


def objectworld_reward(layout: ObjectLayout) -> FloatArray:
    """``(S,)``: +1 within 3 of colour 0 and 2 of colour 1, -1 within 3 of colour 0 only."""
    near = _nearest(layout)
    c0, c1 = near[:, 0] <= 3.0, near[:, 1] <= 2.0
    return np.where(c0 & c1, 1.0, np.where(c0, -1.0, 0.0))


def objectworld(
    size: int = 10,
    n_colours: int = 2,
    n_objects: int = 15,
    *,
    wind: float = 0.3,
    gamma: float = 0.9,
    seed: int = 0,
) -> FiniteTask:
    """Objectworld with a layout from ``seed`` (see the module docstring); uniform starts."""
    layout = random_layout(size, n_colours, n_objects, np.random.default_rng(seed))
    moved = random_layout(
        size, n_colours, n_objects, np.random.default_rng(seed + 1), colours=layout.colours
    )
    mdp = FiniteMDP(objectworld_transitions(size, wind), gamma)
    return FiniteTask(
        name="objectworld",
        mdp=mdp,
        true_reward=objectworld_reward(layout),
        features=objectworld_features(layout),
        changed_mdp=mdp,
        truth_in_basis=False,
        description=(
            f"objectworld {size}x{size}, {n_colours} colours, {n_objects} objects, wind {wind}"
        ),
        changed_features=objectworld_features(moved),
        changed_true_reward=objectworld_reward(moved),
    )
