"""The memory a command's sizes need, estimated from its config before any work.

Each estimate counts the largest arrays of the run (8-byte floats): for the sampled-state LP
experiments the successor values of every sampled and held-out state, for every action and
basis (states x successors x bases x 8 bytes, with the LP's copies), the state pools and the
planner's grid; for the grid world the transition matrix (A x S x S); for ``demos generate`` the
recorded episodes. :func:`irlkit._memory.check_memory` refuses an estimate above what the
machine has, naming the flags that set it.
"""

from __future__ import annotations

import math
from typing import Any

from irlkit._memory import check_memory

__all__ = [
    "check_demos",
    "check_gridworld",
    "check_sampled",
    "demos_bytes",
    "gridworld_bytes",
    "sampled_bytes",
]

_F8 = 8
#: Copies of the successor values alive at once (the values, their differences, the LP's rows).
_LP_COPIES = 3
#: Copies of the planner's value table alive at once (values, Q, the interpolation's weights).
_PLANNER_COPIES = 4


def _bases(config: Any, kind: str) -> int:
    if kind == "mountaincar":
        return math.ceil(1.8 / float(config.step_width)) + 1
    if kind == "mountaincar-nr00":
        return int(config.n_gaussians)
    return int(config.n_cells) ** 2


def _planner_nodes(config: Any, dims: int) -> int:
    grid = getattr(config, "planner_grid", None)
    if grid is None:
        return 0
    if isinstance(grid, tuple | list):
        return math.prod(int(g) for g in grid)
    return int(grid) ** dims


def _shape(config: Any, kind: str) -> tuple[int, int]:
    """(actions, state dimensions) of the experiment's task."""
    if kind in ("mountaincar", "mountaincar-nr00"):
        return 3, 2
    if kind == "acrobot":
        return 3, 4
    return max(int(getattr(config, "n_levels", 2)), 2), 4  # gym: bounded by the preset's


def sampled_bytes(config: Any, kind: str) -> int:
    """Peak bytes of ``irlkit run KIND`` (mountaincar, mountaincar-nr00, acrobot, gym)."""
    actions, dims = _shape(config, kind)
    states = int(config.n_states) + int(config.n_heldout)
    values = states * (actions + 1) * _bases(config, kind) * _F8 * _LP_COPIES
    pools = states * 2 * dims * _F8 * 2
    planner = _planner_nodes(config, dims) * actions * _F8 * _PLANNER_COPIES
    starts = sum(int(getattr(config, f, 0)) for f in ("n_eval", "n_improved", "n_control"))
    return values + pools + planner + starts * dims * _F8 * 4


def check_sampled(config: Any, kind: str) -> None:
    """Refuse ``irlkit run KIND``'s config when its estimate exceeds the available memory."""
    actions, _ = _shape(config, kind)
    what = (
        f"--states {config.n_states} (with --heldout {config.n_heldout}, "
        f"{_bases(config, kind)} bases, {actions} actions)"
    )
    grid = getattr(config, "planner_grid", None)
    if grid is not None:
        shown = ",".join(map(str, grid)) if isinstance(grid, tuple | list) else grid
        what = what[:-1] + f"; --planner-grid {shown})"
    check_memory(sampled_bytes(config, kind), what)


def gridworld_bytes(size: int, n_actions: int = 4) -> int:
    """Peak bytes of ``irlkit gridworld --size SIZE``: the dense (A, S, S) transitions, thrice."""
    states = int(size) ** 2
    return n_actions * states * states * _F8 * 3


def check_gridworld(size: int) -> None:
    """Refuse a grid world whose transition matrix exceeds the available memory."""
    check_memory(gridworld_bytes(size), f"--size {size} ({int(size) ** 2} states)")


def demos_bytes(episodes: int, steps: int, obs_dim: int) -> int:
    """Peak bytes of ``demos generate``: observations, actions, rewards and flags per step."""
    return int(episodes) * (int(steps) + 1) * (int(obs_dim) + 3) * _F8 * 2


def check_demos(episodes: int, steps: int, obs_dim: int) -> None:
    """Refuse a ``demos generate`` whose episodes exceed the available memory."""
    check_memory(
        demos_bytes(episodes, steps, obs_dim),
        f"--episodes {episodes} (of up to {steps} steps)",
    )
