"""IRL from demonstrations as they are (a person's play or the human-like demonstrator) on
MountainCar and Acrobot: five methods, one table, controls that are nulls.

The package: :mod:`~irlkit.experiments.demos.config` (the run's settings),
:mod:`~irlkit.experiments.demos.methods` (one fit function per method, :data:`METHODS`),
:mod:`~irlkit.experiments.demos.judge` (the judging), :mod:`~irlkit.experiments.demos.pipeline`
(the run), :mod:`~irlkit.experiments.demos.report` (the run folder). A run folder repeats with
``irlkit run --config RUN/config.json``.

Methods (``--method``):

- ``lp``: the baseline, eq. 13 on the policy cloned from the demonstrations, S0 the
  demonstrated states, exact rollout values (:class:`irlkit.irl.SampledLPIRL`).
- ``likelihood``: the same value basis at the same states, the demonstrated actions as
  Boltzmann-rational choices (:class:`irlkit.irl.likelihood.LikelihoodIRL`).
- ``trajectory-lp``: NR00 section 5 from the demonstrated returns, the grid planner as the inner
  step (:class:`irlkit.irl.demo_methods.DemoTrajectoryLPIRL`).
- ``mce``: maximum causal entropy IRL on the planner's grid model
  (:class:`irlkit.irl.demo_methods.GridMCEIRL`).
- ``mlirl``: maximum-likelihood IRL on the planner's grid model, the demonstrated key changes as
  Boltzmann choices under the planned action values, a reaction delay (cross-validated, or
  none) and the prior chosen by Akaike's criterion
  (:class:`irlkit.irl.likelihood.GridLikelihoodIRL`).

Every recovered reward is judged the same way: the planner optimises a policy under it, which
runs on the true task from ``n_eval`` starts (success with its Wilson interval, mean length);
the same for its negation and for ``n_random`` centred random rewards from the same basis
(:func:`irlkit.evaluation.centred_random_rewards`, shared by all methods); EPIC to the task's
reward; and held-out satisfaction: the share of the demonstrated steps of held-out episodes
whose action is among the best under the re-optimised policy's Q.

One check needs nothing a user lacks (the demonstrations and the env's own termination, never
the task's reward): whether the recovered reward explains that the demonstrations reach the goal
(:func:`explains_demonstrated_success`). The re-optimised policy is run from the demonstrated
episodes' own starts; when the demonstrations mostly reach the goal and that policy mostly does
not, the run says so (``explains_demonstrated_success`` false in ``metrics.json``, a warning in
``report.md`` and on the console: :func:`consistency_warnings`).
"""

from __future__ import annotations

from irlkit.data.trajectory import demonstration_warnings
from irlkit.experiments.demos.config import DEFAULT_METHOD, MLIRL_MAX_GRID, DemoRunConfig
from irlkit.experiments.demos.judge import (
    behaviours,
    consistency_warnings,
    explains_demonstrated_success,
    judge,
)
from irlkit.experiments.demos.methods import (
    CLONE_METHODS,
    METHODS,
    CloneBasis,
    FitFn,
    FitInputs,
    Fitted,
    MethodSettings,
    clone_basis,
    fit_method,
)
from irlkit.experiments.demos.pipeline import (
    DemoRunResult,
    run,
    run_demos,
    task_features,
    task_model,
)
from irlkit.experiments.demos.report import HEADER, report_table

__all__ = [
    "CLONE_METHODS",
    "DEFAULT_METHOD",
    "HEADER",
    "METHODS",
    "MLIRL_MAX_GRID",
    "CloneBasis",
    "DemoRunConfig",
    "DemoRunResult",
    "FitFn",
    "FitInputs",
    "Fitted",
    "MethodSettings",
    "behaviours",
    "clone_basis",
    "consistency_warnings",
    "demonstration_warnings",
    "explains_demonstrated_success",
    "fit_method",
    "judge",
    "report_table",
    "run",
    "run_demos",
    "task_features",
    "task_model",
]
