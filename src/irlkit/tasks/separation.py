"""Does a task separate rewards? The constant null's true return against the optimum's.

For every task: the demonstrator's optimum (the planner under the true reward) and the constant
null (the planner under a constant reward), both scored by the true reward from the same starts
(1,000 of ``task.sample_starts`` from ``default_rng(seed)``; on a finite task, exactly: the
discounted value of the start distribution). The share lost is
``(optimum - constant) / |optimum|``; a task separates when it is at least 10%.

The constant's policy (:func:`constant_policy`):

- where an episode can end (MountainCar's flag), the planner under -1 per step: the shortest
  way to the end, the null of issue 27;
- where none can (a fixed horizon, seals' absorbing goal, an env that never terminates, a
  finite task), a constant reward paid in every state, absorbing ones included, makes every
  policy optimal: every action value ties, and the planner's tie rule (``numpy.argmax``) takes
  the lowest action everywhere. That policy, action 0 in every state, is the null there.

:func:`best_cell_costs` is the search that gives a task's reference reward where the truth is
not in the basis (the left hill's :data:`~irlkit.tasks.mountaincar.LEFT_HILL_REFERENCE`).

Measured by ``python scripts/task_separation.py`` (1,000 starts, seed 0, the tasks' own
planner grids; about 45 s on two busy cores, 39 s of it Acrobot's 21^4 plans):

=====================  ========  ========  ==========
task                   optimum   constant  share lost
=====================  ========  ========  ==========
mountaincar-pothole    -119.34   -144.67   21%
mountaincar-lefthill   -100.54   -139.69   39%
seals-mountaincar       -97.93   -200.00   104%
seals-cartpole          500.00      9.39   98%
acrobot-swingup         344.76     14.68   96%
objectworld               5.92     -2.80   147%
gridworld                 3.28      0.13   96%
continuous-grid          25.78      6.09   76%
=====================  ========  ========  ==========

(finite tasks: the discounted value of the start distribution.)
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from irlkit.envs.base import FloatArray, IntArray
from irlkit.mdp import evaluate_policy, value_iteration
from irlkit.planning import GridModel
from irlkit.tasks.base import ContinuousTask, FiniteTask
from irlkit.tasks.demonstrate import plan_reward, rollouts, task_model

__all__ = [
    "CLONE_EPISODES",
    "CLONE_SEEDS",
    "N_STARTS",
    "best_cell_costs",
    "constant_policy",
    "lowest_action",
    "separation",
    "transfer",
    "true_return",
]

#: Starts every behaviour is scored from.
N_STARTS = 1000
#: The clones of :func:`transfer`: each of the planner's demonstrations (the bench's default
#: size) of one seed.
CLONE_EPISODES = 20
CLONE_SEEDS = (0, 1, 2)


def lowest_action(states: FloatArray) -> IntArray:
    """Action 0 in every state: the planner's policy when every action value ties."""
    return np.zeros(np.asarray(states).shape[0], dtype=np.int64)


def _constant(states: FloatArray) -> FloatArray:
    return np.full(np.asarray(states).shape[0], -1.0)


def constant_policy(
    task: ContinuousTask, model: GridModel | None = None
) -> tuple[Callable[[FloatArray], IntArray], str]:
    """The constant null's policy on ``task`` and how it was found (see the module)."""
    if model is None:
        model = task_model(task)
    if task.fixed_horizon or not np.any(model.terminal_prob):
        return lowest_action, "no episode end: every policy ties, the lowest action"
    return plan_reward(task, _constant, model).policy, "planner under -1 per step"


def true_return(
    task: ContinuousTask,
    policy: Callable[[FloatArray], IntArray],
    n_starts: int = N_STARTS,
    seed: int = 0,
) -> float:
    """Mean true return of ``policy`` from ``n_starts`` starts of ``default_rng(seed)``."""
    gen = np.random.default_rng(seed)
    starts = task.sample_starts(gen, n_starts)
    return float(rollouts(task, policy, starts, gen).returns.mean())


def separation(
    task: ContinuousTask | FiniteTask, n_starts: int = N_STARTS, seed: int = 0
) -> dict[str, Any]:
    """``{"task", "optimum", "constant", "share_lost", "constant_policy", "scored_by"}``."""
    if isinstance(task, FiniteTask):
        opt = value_iteration(task.mdp, task.true_reward)
        assert task.mdp.initial is not None
        const = evaluate_policy(task.mdp, np.zeros(task.mdp.n_states, np.int64), task.true_reward)
        optimum, constant = float(task.mdp.initial @ opt.V), float(task.mdp.initial @ const)
        how, scored = "every policy ties, the lowest action", "discounted value of the starts"
    else:
        model = task_model(task, seed=seed)
        best = plan_reward(task, task.true_reward, model).policy
        null, how = constant_policy(task, model)
        optimum = true_return(task, best, n_starts, seed)
        constant = true_return(task, null, n_starts, seed)
        scored = f"mean true return from {n_starts} starts (seed {seed})"
    return {
        "task": task.name,
        "optimum": optimum,
        "constant": constant,
        "share_lost": (optimum - constant) / abs(optimum) if optimum else float("inf"),
        "constant_policy": how,
        "scored_by": scored,
    }


def transfer(
    task: ContinuousTask,
    n_starts: int = N_STARTS,
    seed: int = 0,
    n_episodes: int = CLONE_EPISODES,
    clone_seeds: Sequence[int] = CLONE_SEEDS,
) -> dict[str, Any]:
    """Do the task's changed dynamics test a reward over a policy? They do where the truth
    re-planned there separates from the constant there and the clone falls clearly below the
    re-planned truth there (then a reward re-planned there can beat it). Scored by the true
    reward from the same starts (:func:`true_return`):

    - the truth re-planned under ``task.changed_env`` against the constant null there
      (``changed_share_lost``, as :func:`separation` on the changed task);
    - behaviour cloning of the planner's ``n_episodes`` demonstrations (one clone per seed of
      ``clone_seeds``: demonstrations of ``demonstrate(task, "planner", n_episodes, s)``, the
      network seeded by ``s``), run on the original dynamics and on the changed ones: the share
      of its own true return the clone loses there (``clone_share_lost``, the mean over the
      clones of ``(here - there) / |here|``) and how far below the re-planned truth it falls
      there (``clone_below_optimum``, ``(optimum there - clone there) / |optimum there|``).

    ``ValueError`` if the task has no changed dynamics.
    """
    from irlkit.irl.demo_methods import clone_expert
    from irlkit.tasks.demonstrate import demonstrate
    from irlkit.tasks.registry import changed_task

    there = changed_task(task)
    assert isinstance(there, ContinuousTask)
    model = task_model(there, seed=seed)
    best = plan_reward(there, there.true_reward, model).policy
    optimum = true_return(there, best, n_starts, seed)
    constant = true_return(there, constant_policy(there, model)[0], n_starts, seed)
    here_r, there_r = [], []
    for s in clone_seeds:
        demos = demonstrate(task, "planner", n_episodes, int(s))
        policy, _ = clone_expert(demos, task.env, seed=int(s))
        here_r.append(true_return(task, policy, n_starts, seed))
        there_r.append(true_return(there, policy, n_starts, seed))
    here, moved = np.asarray(here_r), np.asarray(there_r)
    return {
        "task": task.name,
        "changed_optimum": optimum,
        "changed_constant": constant,
        "changed_share_lost": (optimum - constant) / abs(optimum) if optimum else float("inf"),
        "clone_here": float(here.mean()),
        "clone_there": float(moved.mean()),
        "clone_share_lost": float(np.mean((here - moved) / np.abs(here))),
        "clone_below_optimum": float(np.mean((optimum - moved) / abs(optimum))),
        "clones": f"{len(here)} clones of {n_episodes} planner episodes (seeds "
        f"{', '.join(map(str, clone_seeds))})",
    }


def best_cell_costs(
    task: ContinuousTask,
    reward_of: Callable[[tuple[float, ...]], Callable[[FloatArray], FloatArray]],
    candidates: Sequence[Sequence[float]],
    n_starts: int = N_STARTS,
    seed: int = 0,
) -> tuple[tuple[float, ...], float, dict[tuple[float, ...], float]]:
    """The cost tuple among ``itertools.product(*candidates)`` whose reward
    (``reward_of(costs)``) plans the policy of the highest true return on ``task``; ties to the
    smallest sum of costs, then the smallest first cost, and so on.

    Returns ``(best, its true return, every tuple's true return)``.
    """
    model = task_model(task, seed=seed)
    found: dict[tuple[float, ...], float] = {}
    for costs in itertools.product(*candidates):  # one plan per candidate reward
        key = tuple(float(c) for c in costs)
        policy = plan_reward(task, reward_of(key), model).policy
        found[key] = true_return(task, policy, n_starts, seed)
    best = min(found, key=lambda k: (-found[k], sum(k), k))
    return best, found[best], found
