"""Every call of the bench into the IRL methods, behind one function: :func:`fit`.

The methods are today's, untuned: for a :class:`~irlkit.tasks.ContinuousTask` the five of
``irlkit run ENV --demos D --method all`` (:data:`irlkit.experiments.demos.METHODS`), fitted on
the task's own features (``task.features``), horizon and planner model (``task.planner``, not
the env's defaults); for a :class:`~irlkit.tasks.FiniteTask` the finite LP (NR00 section 3, a
tabular reward), MCE and MaxEnt over ``task.features``. The estimators' defaults are kept; where
``irlkit run`` sets one (the trajectory LP's iterations, the states of the value basis), its
value is the run's default.

This module is the one place that knows the estimators' signatures.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from irlkit.envs.base import BatchedPolicy, FloatArray
from irlkit.planning import GridModel, PlanCache
from irlkit.rewards import LinearReward
from irlkit.tasks import ContinuousTask, FiniteTask

__all__ = [
    "CONTINUOUS_METHODS",
    "FINITE_DEFAULT",
    "FINITE_METHODS",
    "MCE_GRID",
    "clone",
    "default_method",
    "fit",
    "method_grid",
    "method_model",
    "methods_for",
    "planner_of",
]

#: The methods of a continuous task (those of ``irlkit run ENV --demos D --method all``).
CONTINUOUS_METHODS = ("lp", "trajectory-lp", "likelihood", "mce", "mlirl")
#: The methods of a finite task: ``lp`` (:class:`~irlkit.irl.FiniteLPIRL`), ``mce``
#: (:class:`~irlkit.irl.MaxCausalEntIRL`), ``maxent`` (:class:`~irlkit.irl.MaxEntIRL`).
FINITE_METHODS = ("lp", "mce", "maxent")
#: The method a finite task's table marks as the default (:func:`default_method`).
FINITE_DEFAULT = "mce"
#: Demonstrated states of the value basis of ``lp`` and ``likelihood`` (``irlkit run``'s).
N_STATES = 3000
#: Iterations of the trajectory LP (``irlkit run``'s default).
TRAJECTORY_ITERATIONS = 10
#: Nodes per dimension of MCE's grid model on a 2-D task and beyond (``irlkit run``'s
#: ``mce_grid`` defaults: 60 on MountainCar, 9 on Acrobot).
MCE_GRID = (60, 9)


def methods_for(task: ContinuousTask | FiniteTask) -> tuple[str, ...]:
    """The method names :func:`fit` takes for ``task``."""
    return FINITE_METHODS if isinstance(task, FiniteTask) else CONTINUOUS_METHODS


def default_method(task: ContinuousTask | FiniteTask) -> str:
    """The method irlkit uses when none is named: on a continuous task ``irlkit run ENV
    --demos``'s default for its env (:data:`~irlkit.experiments.demos.DEFAULT_METHOD`; ``mce``
    for an env without one), on a finite task :data:`FINITE_DEFAULT`."""
    if isinstance(task, FiniteTask):
        return FINITE_DEFAULT
    from irlkit.experiments.demos import DEFAULT_METHOD

    return DEFAULT_METHOD.get(task.env.name, "mce")


def planner_of(task: ContinuousTask, seed: int = 0) -> PlanCache:
    """The task's planner: its grid model (``task.planner``) and a plan cache over it."""
    return PlanCache(
        GridModel.from_spec(task.env, task.planner, rng=seed), gamma=task.planner.gamma
    )


def clone(task: ContinuousTask | FiniteTask, demos: Any, seed: int) -> Any:
    """Behaviour cloning from ``demos``: a batched policy on a continuous task (an MLP,
    :class:`irlkit.cloning.ClonedPolicy`, seeded); on a finite task the tabular clone, the most
    demonstrated action of each state (action 0 where the demonstrations never act)."""
    if isinstance(task, FiniteTask):
        from irlkit.irl.inputs import finite_counts

        n = finite_counts(demos, task.mdp.n_states, task.mdp.n_actions).sum(axis=2)
        return np.argmax(n, axis=1).astype(np.int64)
    from irlkit.irl.demo_methods import clone_expert

    policy, _ = clone_expert(demos, task.env, seed=seed)
    return policy


def fit(
    method: str,
    task: ContinuousTask | FiniteTask,
    demos: Any,
    seed: int,
    *,
    plans: PlanCache | None = None,
    fit_grid: int | None = None,
) -> LinearReward | FloatArray:
    """The reward ``method`` recovers from ``demos`` on ``task`` (a :class:`LinearReward` on a
    continuous task, ``(S,)`` on a finite one). ``seed`` seeds the clone and any subsample;
    ``plans`` is the task's planner (:func:`planner_of`) when the caller has it built;
    ``fit_grid``: the grid methods' nodes per dimension (:func:`method_grid`)."""
    allowed = methods_for(task)
    if method not in allowed:
        kind = "finite" if isinstance(task, FiniteTask) else "continuous"
        raise ValueError(
            f"unknown method {method!r} for the {kind} task {task.name!r}; "
            f"known: {', '.join(allowed)}"
        )
    if isinstance(task, FiniteTask):
        return _fit_finite(method, task, demos)
    if plans is None:
        plans = planner_of(task, seed)
    if method in ("lp", "likelihood"):
        return _fit_on_clone(method, task, demos, seed)
    gamma, features = task.planner.gamma, task.features
    if method == "trajectory-lp":
        from irlkit.irl.demo_methods import DemoTrajectoryLPIRL

        est = DemoTrajectoryLPIRL(
            gamma=gamma, n_iterations=TRAJECTORY_ITERATIONS, horizon=task.horizon
        )
        return est.fit(task.env, demos, features, planner=lambda r: plans.plan(r).policy).reward_
    model = method_model(task, method, plans, seed, fit_grid)
    if method == "mlirl":
        from irlkit.irl.likelihood import GridLikelihoodIRL

        return GridLikelihoodIRL(gamma=gamma).fit(model, demos, features).reward_
    from irlkit.irl.demo_methods import GridMCEIRL

    mce = GridMCEIRL(gamma=gamma, horizon=task.horizon)  # the task's episodes: at most horizon
    return mce.fit(model, demos, features).reward_


def method_grid(task: ContinuousTask, method: str, fit_grid: int | None = None) -> tuple[int, ...]:
    """Nodes per dimension of the grid model ``method`` fits on: ``irlkit run ENV --demos``'s
    rule (:class:`~irlkit.experiments.demos.DemoRunConfig`), so the bench fits the methods as
    the run does. ``mce``: :data:`MCE_GRID` per dimension (60 on a 2-D task, 9 beyond), never
    more than the planner's; ``mlirl``: the planner's, at most
    :data:`~irlkit.experiments.demos.MLIRL_MAX_GRID` of its env; the others: the planner's.
    ``fit_grid`` (the bench's ``--fit-grid``) replaces the rule of mce and mlirl: that many
    nodes per dimension, never more than the planner's."""
    from irlkit.experiments.demos import MLIRL_MAX_GRID

    shape = task.planner.grid_shape
    if method in ("mce", "mlirl") and fit_grid is not None:
        n = int(fit_grid)
    elif method == "mce":
        n = MCE_GRID[0] if len(shape) <= 2 else MCE_GRID[1]
    elif method == "mlirl":
        n = MLIRL_MAX_GRID.get(task.env.name, max(shape))
    else:
        return shape
    return tuple(min(int(s), n) for s in shape)


def method_model(
    task: ContinuousTask,
    method: str,
    plans: PlanCache,
    seed: int = 0,
    fit_grid: int | None = None,
) -> GridModel:
    """The grid model ``method`` fits on (:func:`method_grid`, with ``fit_grid``): the
    planner's own when the shapes agree, else one built from the task's planner settings on the
    smaller grid (its successors sampled from ``seed`` on a stochastic env, as
    :func:`planner_of`'s)."""
    shape = method_grid(task, method, fit_grid)
    if shape == tuple(task.planner.grid_shape):
        return plans.model
    spec = replace(task.planner, grid_shape=shape)
    return GridModel.from_spec(task.env, spec, rng=seed)


def _fit_on_clone(method: str, task: ContinuousTask, demos: Any, seed: int) -> LinearReward:
    """``lp`` or ``likelihood``: the value basis of the clone at the demonstrated states (on a
    stochastic env each successor sampled as often as the task's planner samples one)."""
    from irlkit.irl.demo_methods import DemoPairs, demonstrated_pairs
    from irlkit.values import successor_values

    rng = np.random.default_rng(seed)
    gamma, features = task.planner.gamma, task.features
    policy: BatchedPolicy = clone(task, demos, int(rng.integers(2**31)))
    pairs = demonstrated_pairs(demos, task.env)
    if len(pairs) > N_STATES:
        pick = np.sort(rng.choice(len(pairs), N_STATES, replace=False))
        pairs = DemoPairs(
            pairs.states[pick], pairs.actions[pick], pairs.episode[pick], pairs.t[pick]
        )
    succ = successor_values(
        task.env,
        policy,
        features,
        pairs.states,
        gamma=gamma,
        horizon=task.horizon,
        n_samples=None if task.env.deterministic else task.planner.n_samples,
        rng=None if task.env.deterministic else rng,
    )
    if method == "lp":
        from irlkit.irl.lp_sampled import SampledLPIRL

        lp = SampledLPIRL(gamma=gamma).fit_values(succ, policy(pairs.states), features)
        return lp.reward_
    from irlkit.irl.likelihood import LikelihoodIRL

    est = LikelihoodIRL(gamma=gamma, intervals=False)
    return est.fit_values(succ, pairs.actions, features, groups=pairs.episode).reward_


def _fit_finite(method: str, task: FiniteTask, demos: Any) -> FloatArray:
    if method == "lp":
        from irlkit.irl.lp_finite import FiniteLPIRL

        return np.asarray(FiniteLPIRL().fit(task.mdp, demos).reward_table_, dtype=np.float64)
    from irlkit.irl.maxent import MaxCausalEntIRL, MaxEntIRL

    cls = MaxCausalEntIRL if method == "mce" else MaxEntIRL
    return np.asarray(cls().fit(task.mdp, demos, task.features).reward_table_, dtype=np.float64)
