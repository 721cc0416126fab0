"""Tasks with a true reward of their own: what the benchmark's judge scores rewards against.

A task (:class:`ContinuousTask` or :class:`FiniteTask`) is an env, its true reward (given to
the judge, never read from the env), a reward basis, a horizon rule, a start distribution and a
changed-dynamics variant. :func:`get_task` builds the named ones (:data:`TASK_NAMES`);
:func:`demonstrate` makes demonstrations under a task's true reward.
"""

from irlkit.tasks.base import ContinuousTask, FiniteTask, StartSampler
from irlkit.tasks.demonstrate import DEMONSTRATORS, Rollouts, demonstrate, plan_reward, rollouts
from irlkit.tasks.registry import TASK_NAMES, get_task, register_task

__all__ = [
    "DEMONSTRATORS",
    "TASK_NAMES",
    "ContinuousTask",
    "FiniteTask",
    "Rollouts",
    "StartSampler",
    "demonstrate",
    "get_task",
    "plan_reward",
    "register_task",
    "rollouts",
]
