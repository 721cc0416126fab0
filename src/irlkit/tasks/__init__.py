"""Tasks with a true reward of their own: what the benchmark's judge scores rewards against.

A task (:class:`ContinuousTask` or :class:`FiniteTask`) is an env, its true reward (given to
the judge, never read from the env), a reward basis, a horizon rule, a start distribution and a
changed-dynamics variant. :func:`get_task` builds the named ones (:data:`TASK_NAMES`);
:func:`demonstrate` makes demonstrations under a task's true reward; :func:`changed_task` is a
task under its changed variant (transfer); :mod:`irlkit.tasks.separation` checks that a task
tells rewards apart (``scripts/task_separation.py``).

A task of your own is an env, a reward function of states (``(B, n) -> (B,)``), a basis for the
methods, the planner's grid and a horizon, and optionally a changed-dynamics env. Here,
MountainCar with a stretch of rough road (positions -0.4 to -0.2) where a step costs five times
as much, and the same car with a stronger engine as its changed variant; :func:`register_task`
makes it a named task for every command that takes one:

```python
>>> import numpy as np
>>> from irlkit.envs import MountainCar
>>> from irlkit.features import StepGrid
>>> from irlkit.planning.spec import PlannerSpec
>>> from irlkit.tasks import ContinuousTask, demonstrate, get_task, register_task
>>> def rough_road(states):
...     x = states[:, 0]
...     return np.where((x > -0.4) & (x < -0.2), -5.0, -1.0)
>>> task = ContinuousTask(
...     name="mountaincar-rough",
...     env=MountainCar(),
...     true_reward=rough_road,
...     features=StepGrid.from_bounds((-1.2,), (0.6,), 9),
...     planner=PlannerSpec(grid_shape=(60, 60)),
...     horizon=200,
...     changed_env=MountainCar(force=0.0012),
... )
>>> demos = demonstrate(task, "planner", 3, seed=0)
>>> [bool(t.terminated) for t in demos]
[True, True, True]
>>> first = demos[0]
>>> states = np.asarray(first.observations[:-1], dtype=np.float64)
>>> bool(np.all(first.rewards == rough_road(states)))  # the task's reward, not the env's
True
>>> from irlkit.tasks import changed_task
>>> moved = changed_task(task)  # the transfer variant: the same task on the changed env
>>> moved.name, moved.env.force
('mountaincar-rough-changed', 0.0012)
>>> register_task("mountaincar-rough", lambda: task)
>>> get_task("mountaincar-rough") is task
True
>>> from irlkit.tasks.separation import separation
>>> row = separation(task, n_starts=200)
>>> row["constant"] < row["optimum"]
True

```
"""

from irlkit.tasks.base import ContinuousTask, FiniteTask, StartSampler
from irlkit.tasks.demonstrate import (
    DEMONSTRATORS,
    Rollouts,
    demonstrate,
    plan_reward,
    rollouts,
    task_model,
    truth_plan,
)
from irlkit.tasks.registry import TASK_NAMES, changed_task, get_task, register_task

__all__ = [
    "DEMONSTRATORS",
    "TASK_NAMES",
    "ContinuousTask",
    "FiniteTask",
    "Rollouts",
    "StartSampler",
    "changed_task",
    "demonstrate",
    "get_task",
    "plan_reward",
    "register_task",
    "rollouts",
    "task_model",
    "truth_plan",
]
