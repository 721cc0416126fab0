"""The named tasks: :data:`TASK_NAMES` and :func:`get_task` (each call builds the task anew)."""

from __future__ import annotations

from collections.abc import Callable

from irlkit.tasks.base import ContinuousTask, FiniteTask
from irlkit.tasks.grids import continuous_grid_task, gridworld_task
from irlkit.tasks.mountaincar import mountaincar_lefthill, mountaincar_pothole, seals_mountaincar

__all__ = ["TASK_NAMES", "get_task", "register_task"]

_BUILDERS: dict[str, Callable[[], ContinuousTask | FiniteTask]] = {
    "mountaincar-pothole": mountaincar_pothole,
    "mountaincar-lefthill": mountaincar_lefthill,
    "seals-mountaincar": seals_mountaincar,
    "gridworld": gridworld_task,
    "continuous-grid": continuous_grid_task,
}

#: The names :func:`get_task` knows, in the order of the benchmark's table.
TASK_NAMES: tuple[str, ...] = tuple(_BUILDERS)


def get_task(name: str) -> ContinuousTask | FiniteTask:
    """The task called ``name`` (one of :data:`TASK_NAMES`, case-insensitive), built anew."""
    key = str(name).strip().lower()
    if key not in _BUILDERS:
        raise ValueError(f"unknown task {name!r}; known: {', '.join(_BUILDERS)}")
    return _BUILDERS[key]()


def register_task(name: str, builder: Callable[[], ContinuousTask | FiniteTask]) -> None:
    """Make ``builder`` reachable as ``get_task(name)`` (a user's own task, for every command
    that names a task). :data:`TASK_NAMES` stays the built-in names; registering a name again
    replaces it."""
    key = str(name).strip().lower()
    if not key:
        raise ValueError("a task needs a non-empty name")
    if not callable(builder):
        raise ValueError(f"task {name!r}: builder must be callable; got {builder!r}")
    _BUILDERS[key] = builder
