"""NR00's 5x5 grid world (section 3) as a :class:`~irlkit.mdp.FiniteMDP` builder.

Layout: state ``s = row * size + col`` with row 0 at the bottom, so the start (lower-left) is
state 0 and the goal (upper-right) is state ``size * size - 1``. Actions are the compass
moves ``0 = north (up), 1 = east (right), 2 = south (down), 3 = west (left)``. The chosen move
happens with probability ``1 - noise`` (0.7); with probability ``noise`` (0.3) the agent moves
in a uniformly random one of the four directions (which may be the chosen one). A move off the
grid leaves the agent where it is. The goal is absorbing and pays reward 1 (0 elsewhere).

NR00 does not state the discount or R_max. irlkit uses ``gamma = 0.9`` and ``R_max = 1`` by
default (the values most reimplementations use); both are parameters.
"""

from __future__ import annotations

import numpy as np

from irlkit.mdp import FiniteMDP

__all__ = [
    "ACTION_NAMES",
    "DEFAULT_GAMMA",
    "DEFAULT_NOISE",
    "MOVES",
    "move_targets",
    "nr00_gridworld",
]

ACTION_NAMES = ("north", "east", "south", "west")
#: (d_row, d_col) of each action.
MOVES = np.array([[1, 0], [0, 1], [-1, 0], [0, -1]], dtype=np.int64)

DEFAULT_GAMMA = 0.9
DEFAULT_NOISE = 0.3


def move_targets(size: int) -> np.ndarray:
    """``(4, S)`` the state each compass move leads to from each state (walls keep it in place)."""
    if size < 2:
        raise ValueError(f"size must be at least 2; got {size}")
    s = np.arange(size * size)
    row, col = np.divmod(s, size)
    new_row = np.clip(row[None, :] + MOVES[:, 0:1], 0, size - 1)
    new_col = np.clip(col[None, :] + MOVES[:, 1:2], 0, size - 1)
    return np.asarray(new_row * size + new_col, dtype=np.int64)


def nr00_gridworld(
    size: int = 5, *, gamma: float = DEFAULT_GAMMA, noise: float = DEFAULT_NOISE
) -> FiniteMDP:
    """NR00's grid world with its true reward (1 at the absorbing upper-right square).

    Args:
        size: side length (NR00: 5).
        gamma: discount in [0, 1) (not in NR00; default 0.9).
        noise: probability of a uniformly random direction instead of the chosen one (NR00: 0.3).

    Returns:
        A :class:`FiniteMDP` whose initial distribution is the lower-left start state.
    """
    if not 0.0 <= noise <= 1.0:
        raise ValueError(f"noise must be in [0, 1]; got {noise}")
    S = size * size
    goal = S - 1
    targets = move_targets(size)  # (4, S)
    P = np.zeros((4, S, S))
    states = np.arange(S)
    for a in range(4):  # four compass actions, each a batched scatter over all states
        np.add.at(P[a], (states, targets[a]), 1.0 - noise)
        for b in range(4):
            np.add.at(P[a], (states, targets[b]), noise / 4.0)
    P[:, goal, :] = 0.0
    P[:, goal, goal] = 1.0
    reward = np.zeros(S)
    reward[goal] = 1.0
    initial = np.zeros(S)
    initial[0] = 1.0
    names = tuple(f"({r},{c})" for r, c in zip(*np.divmod(states, size), strict=True))
    return FiniteMDP(P, gamma, initial=initial, reward=reward, state_names=names)
