"""The demonstration methods as a table: one fit function per method (:data:`METHODS`).

A fit function takes :class:`FitInputs` (the env, the demonstrations, the reward basis, the run's
:class:`~irlkit.planning.PlanCache` and, for the methods fitted on a grid model, that model) and
returns :class:`Fitted` (the recovered reward and what the fit reports). It builds neither the
basis nor a model: a caller with a task's own basis and planner model passes them in. The clone's
methods (:data:`CLONE_METHODS`) also need the cloned expert's value basis (:func:`clone_basis`),
which draws from the run's generator and is shared by them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from irlkit.envs.base import BatchedEnv, BatchedPolicy, FloatArray
from irlkit.irl.demo_methods import DemoPairs

__all__ = [
    "CLONE_METHODS",
    "METHODS",
    "CloneBasis",
    "FitFn",
    "FitInputs",
    "Fitted",
    "MethodSettings",
    "clone_basis",
    "fit_method",
]


@dataclass(frozen=True)
class MethodSettings:
    """The methods' settings: the discount, the trajectory LP's iterations, and mlirl's
    ``first_key`` and ``goal`` (:class:`~irlkit.irl.GridLikelihoodIRL`)."""

    gamma: float = 0.99
    trajectory_iterations: int = 10
    first_key: str = "bias"
    goal: str = "prefer"


@dataclass(frozen=True, eq=False)
class CloneBasis:
    """The cloned expert, the demonstrated pairs it is valued at (at most ``n_states``), the
    value basis at their successors ``(n, A, d)``, and the clone's held-out accuracy."""

    clone: BatchedPolicy
    pairs: DemoPairs
    successor_values: FloatArray
    accuracy: float


@dataclass(frozen=True, eq=False)
class FitInputs:
    """What a fit function gets.

    Attributes:
        env: the task's batched env.
        demos: the demonstrations fitted on (:class:`~irlkit.data.Demonstrations`).
        features: the reward basis.
        plans: the run's plan cache; its model is the planner's grid model.
        model: the grid model ``mce`` and ``mlirl`` fit on (None: ``plans.model``).
        basis: the clone's value basis, needed by :data:`CLONE_METHODS` (None otherwise).
        settings: the methods' settings.
        progress: a progress bar over the grid methods' iterations (``mce``, ``mlirl``).
    """

    env: BatchedEnv
    demos: Any
    features: Any
    plans: Any
    model: Any = None
    basis: CloneBasis | None = None
    settings: MethodSettings = field(default_factory=MethodSettings)
    progress: bool = False

    @property
    def grid_model(self) -> Any:
        """The grid model a grid method fits on: ``model``, or the planner's."""
        return self.plans.model if self.model is None else self.model

    def needs_basis(self, method: str) -> CloneBasis:
        """The clone's value basis (ValueError naming ``method`` when it was not given)."""
        if self.basis is None:
            raise ValueError(
                f"method {method!r} needs the clone's value basis: give FitInputs.basis "
                "(clone_basis)"
            )
        return self.basis


@dataclass(frozen=True, eq=False)
class Fitted:
    """A fit's recovered reward (a :class:`~irlkit.rewards.LinearReward`) and its report."""

    reward: Any
    info: dict[str, Any]


#: A fit function: :class:`FitInputs` to :class:`Fitted`.
FitFn = Callable[[FitInputs], Fitted]


def clone_basis(
    env: BatchedEnv,
    demos: Any,
    features: Any,
    rng: np.random.Generator,
    *,
    gamma: float,
    n_states: int,
    progress: bool = False,
) -> CloneBasis:
    """The clone (seeded from ``rng``), its value basis at (at most ``n_states``, drawn from
    ``rng``) demonstrated states, by exact rollouts to the env's time limit."""
    from irlkit.irl.demo_methods import clone_expert, demonstrated_pairs
    from irlkit.values import successor_values

    clone, acc = clone_expert(demos, env, seed=int(rng.integers(2**31)))
    pairs = demonstrated_pairs(demos, env)
    if len(pairs) > n_states:
        pick = np.sort(rng.choice(len(pairs), n_states, replace=False))
        pairs = DemoPairs(
            pairs.states[pick], pairs.actions[pick], pairs.episode[pick], pairs.t[pick]
        )
    succ = successor_values(
        env,
        clone,
        features,
        pairs.states,
        gamma=gamma,
        horizon=env.max_episode_steps,
        progress=progress,
    )
    return CloneBasis(clone, pairs, succ, acc)


def fit_lp(inputs: FitInputs) -> Fitted:
    """``lp``: eq. 13 on the clone's value basis (:class:`~irlkit.irl.SampledLPIRL`)."""
    from irlkit.irl.lp_sampled import SampledLPIRL

    b = inputs.needs_basis("lp")
    lp = SampledLPIRL(gamma=inputs.settings.gamma).fit_values(
        b.successor_values, b.clone(b.pairs.states), inputs.features
    )
    info = {
        "lp_objective": lp.result_.objective,
        "lp_status": lp.result_.status,
        "lp_max_violation": lp.result_.max_violation,
        "lp_trivial": bool(np.all(np.abs(lp.alpha_) <= 1e-9)),
        "degenerate": lp.degenerate_,
        "n_states": int(b.pairs.states.shape[0]),
    }
    return Fitted(lp.reward_, info)


def fit_likelihood(inputs: FitInputs) -> Fitted:
    """``likelihood``: the Boltzmann version of eq. 13 on the clone's value basis
    (:class:`~irlkit.irl.LikelihoodIRL`; profile intervals up to 40 features)."""
    from irlkit.irl.likelihood import LikelihoodIRL

    b, features = inputs.needs_basis("likelihood"), inputs.features
    est = LikelihoodIRL(gamma=inputs.settings.gamma, intervals=features.n_features <= 40)
    est.fit_values(b.successor_values, b.pairs.actions, features, groups=b.pairs.episode)
    info: dict[str, Any] = {
        "converged": est.converged_,
        "grad_norm": est.grad_norm_,
        "l2": est.l2_,
        "cv_scores": est.cv_scores_,
        "newton_iterations": est.n_iter_,
        "choice_accuracy": est.accuracy_,
        "mean_log_likelihood": est.mean_log_likelihood_,
        "n_states": int(b.pairs.states.shape[0]),
    }
    if est.intervals_ is not None:
        info["alpha_interval_lower"] = est.intervals_.lower.tolist()
        info["alpha_interval_upper"] = est.intervals_.upper.tolist()
        info["alpha_interval_level"] = est.level
        iv = est.intervals_
        if iv.stalled_lower is not None and iv.stalled_upper is not None:
            stalled = iv.stalled_lower | iv.stalled_upper
            if stalled.any():  # ends inside the interval: it is at least that wide
                info["alpha_interval_stalled"] = stalled.tolist()
    return Fitted(est.reward_, info)


def fit_trajectory_lp(inputs: FitInputs) -> Fitted:
    """``trajectory-lp``: NR00 section 5 from the demonstrated returns, the run's planner as
    the inner step (:class:`~irlkit.irl.DemoTrajectoryLPIRL`)."""
    from irlkit.irl.demo_methods import DemoTrajectoryLPIRL

    s, plans = inputs.settings, inputs.plans
    tl = DemoTrajectoryLPIRL(gamma=s.gamma, n_iterations=s.trajectory_iterations).fit(
        inputs.env, inputs.demos, inputs.features, planner=lambda r: plans.plan(r).policy
    )
    info = {
        "iterations": s.trajectory_iterations,
        "lp_objective": tl.history_[-1].objective,
        "lp_status": tl.history_[-1].status,
        "new_policy_margin": tl.history_[-1].new_policy_margin,
        "selected_iteration": tl.selected_ + 1,
    }
    return Fitted(tl.reward_, info)


def _nodes_per_dimension(model: Any) -> int:
    return int(model.grid.shape[0])


def fit_mlirl(inputs: FitInputs) -> Fitted:
    """``mlirl``: maximum-likelihood IRL on the grid model
    (:class:`~irlkit.irl.GridLikelihoodIRL`)."""
    from irlkit.irl.likelihood import GridLikelihoodIRL

    s, model = inputs.settings, inputs.grid_model
    ml = GridLikelihoodIRL(gamma=s.gamma, first_key=s.first_key, goal=s.goal)
    ml.fit(model, inputs.demos, inputs.features, progress=inputs.progress)
    info = {
        "converged": ml.converged_,
        "settled": ml.settled_,
        "iterations": ml.n_iter_,
        "selected_iteration": ml.selected_ + 1,
        "l2": ml.l2_,
        "lag": ml.lag_,
        "n_decisions": len(ml.events_),
        "first_key": ml.first_key,
        "key_bias": None if ml.key_bias_ is None else ml.key_bias_.tolist(),
        "mlirl_grid": _nodes_per_dimension(model),
        "choice_accuracy": ml.accuracy_,
        "mean_log_likelihood": ml.mean_log_likelihood_,
        "history": [h.as_dict() for h in ml.history_],
    }
    return Fitted(ml.reward_, info)


def mce_horizon(demos: Any, limit: int | None) -> int | None:
    """The horizon ``mce`` fits over: the env's step limit when every episode ended at a
    terminal state or at that limit (the episodes the finite-horizon model describes), else
    None (the stationary model; e.g. episodes stopped early by the person recording them)."""
    if limit is None:
        return None
    for traj in demos.trajectories:
        if not traj.terminated and len(traj.actions) != int(limit):
            return None
    return int(limit)


def fit_mce(inputs: FitInputs) -> Fitted:
    """``mce``: maximum causal entropy IRL on the grid model (:class:`~irlkit.irl.GridMCEIRL`),
    over the horizon of :func:`mce_horizon` (``mce_horizon`` in its info; None: stationary)."""
    from irlkit.irl.demo_methods import GridMCEIRL

    model = inputs.grid_model
    horizon = mce_horizon(inputs.demos, inputs.env.max_episode_steps)
    est = GridMCEIRL(gamma=inputs.settings.gamma, horizon=horizon).fit(
        model, inputs.demos, inputs.features, progress=inputs.progress
    )
    info = {
        "mce_horizon": horizon,
        "converged": est.converged_,
        "grad_norm": est.grad_norm_,
        "lbfgs_iterations": est.n_iter_,
        "mce_grid": _nodes_per_dimension(model),
        "optimizer_message": est.message_,
    }
    return Fitted(est.reward_, info)


#: The methods of ``--method`` (``all`` runs each, in this order), by name.
METHODS: dict[str, FitFn] = {
    "lp": fit_lp,
    "trajectory-lp": fit_trajectory_lp,
    "likelihood": fit_likelihood,
    "mce": fit_mce,
    "mlirl": fit_mlirl,
}
#: The methods fitted on the value basis of the cloned policy (shared, and drawn from the run's
#: generator); the others are fitted from the demonstrations and a grid model alone.
CLONE_METHODS = ("lp", "likelihood")


def fit_method(method: str, inputs: FitInputs) -> Fitted:
    """``METHODS[method](inputs)``; ValueError naming an unknown method and the known ones."""
    fn = METHODS.get(method)
    if fn is None:
        raise ValueError(f"unknown method {method!r}; known: {', '.join(METHODS)}")
    return fn(inputs)
