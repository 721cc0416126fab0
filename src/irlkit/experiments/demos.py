"""IRL from demonstrations as they are (a person's play or the human-like demonstrator) on
MountainCar and Acrobot: five methods, one table, controls that are nulls.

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
  Boltzmann choices under the planned action values, a reaction delay and the prior chosen by
  cross-validation (:class:`irlkit.irl.likelihood.GridLikelihoodIRL`).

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

import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from irlkit._io import atomic_dir, check_free, write_json
from irlkit.data.trajectory import demonstration_warnings
from irlkit.envs.base import BatchedEnv, BatchedPolicy, FloatArray
from irlkit.experiments.report import markdown_table

__all__ = [
    "DEFAULT_METHOD",
    "METHODS",
    "DemoRunConfig",
    "consistency_warnings",
    "demonstration_warnings",
    "explains_demonstrated_success",
    "run_demos",
]

#: The methods of ``--method`` (``all`` runs each).
METHODS = ("lp", "trajectory-lp", "likelihood", "mce", "mlirl")
#: The methods fitted on the value basis of the cloned policy (shared, and drawn from the run's
#: generator); the others are fitted from the demonstrations and the planner's model alone.
CLONE_METHODS = ("lp", "likelihood")
#: The method ``--demos`` uses when none is named, per task (chosen from the measured table:
#: see the README). ``mlirl``: on 20 human-like episodes (seeds 0, 1, 2) it reaches the goal
#: from every one of 1,000 starts, quicker than the demonstrator, on both tasks, where
#: trajectory-lp fell to 0.77 on a MountainCar seed and its EPIC stayed above 0.6.
DEFAULT_METHOD = {"mountaincar": "mlirl", "acrobot": "mlirl"}


#: The largest grid (nodes per dimension) ``mlirl`` fits on, per task; the recovered reward is
#: judged on the planner's grid as every other. On Acrobot the value basis (144 step bases) is
#: solved iteratively on the 4-D grid, about 2.6 s per basis function on 21^4 nodes, which would
#: take the fit past ten minutes; 15^4 nodes cut that about fourfold.
MLIRL_MAX_GRID: dict[str, int] = {"acrobot": 15}


def explains_demonstrated_success(demonstrated: float, planned: float) -> bool | None:
    """Whether a recovered reward is consistent with how often the demonstrations reach the goal.

    ``demonstrated``: the share of the demonstrated episodes that reach the env's goal (its own
    termination); ``planned``: the share of the episodes of the reward's planned policy, from the
    demonstrated episodes' starts, that do. False when the demonstrations mostly reach the goal
    (more than :data:`irlkit.irl.likelihood.GOAL_SHARE` of them, the share mlirl's
    ``goal="prefer"`` uses) and the planned policy mostly does not (at most that share): the
    reward does not explain the demonstrated play. None when the demonstrations mostly do not
    reach the goal (there is no success to explain); True otherwise.
    """
    for name, v in (("demonstrated", demonstrated), ("planned", planned)):
        if not 0.0 <= v <= 1.0:
            raise ValueError(f"{name} must be a share in [0, 1]; got {v}")
    from irlkit.irl.likelihood import GOAL_SHARE

    if demonstrated <= GOAL_SHARE:
        return None
    return planned > GOAL_SHARE


def consistency_warnings(metrics: dict[str, dict[str, Any]]) -> list[str]:
    """One warning per method whose reward does not explain the demonstrated successes
    (``explains_demonstrated_success`` false in its metrics)."""
    out = []
    for method, m in metrics.items():
        if m.get("explains_demonstrated_success") is False:
            out.append(
                f"{method}: the demonstrations reach the goal in "
                f"{m['demonstrator_success_rate']:.0%} of their episodes, the policy planned "
                "for its reward in "
                f"{m['planned_success_rate_from_demonstrated_starts']:.0%} from the same starts: "
                "the reward does not explain the demonstrated play"
            )
    return out


@dataclass(frozen=True)
class DemoRunConfig:
    """Settings of ``irlkit run mountaincar|acrobot --demos D --method M``.

    Attributes:
        env: ``mountaincar`` or ``acrobot``.
        demos: the demonstrations (npz or Minari).
        method: one of :data:`METHODS`, ``all``, or ``default`` (:data:`DEFAULT_METHOD`).
        heldout_episodes: episodes held out of fitting for held-out satisfaction (0: none;
            at most a fifth of them, and at least one episode stays for fitting).
        gamma: discount of the value bases, the planner and the methods.
        planner_grid: nodes per dimension of the planner (re-optimisation, trajectory-LP);
            default 150 (MountainCar) or 21 (Acrobot, the 21^4 planner).
        mce_grid: nodes per dimension of MCE's grid model; default 60 or 9.
        n_cells: step bases per dimension (MountainCar: cells of width 0.2 over position, 9;
            Acrobot: 12 per angle).
        n_states: demonstrated states used by lp and likelihood (all when fewer).
        trajectory_iterations: iterations of the trajectory LP.
        n_eval: start states of every re-optimised policy.
        n_random: centred random rewards in the control.
        mlirl_first_key: how mlirl counts each episode's first key
            (:class:`~irlkit.irl.GridLikelihoodIRL`'s ``first_key``: ``bias``, the default,
            ``choice``, the default before, ``free`` or ``lapse``).
        mlirl_goal: mlirl's ``goal``: ``prefer`` (default) or ``ignore`` (the held-out score
            alone, the rule before).
        seed: seeds everything.
    """

    env: str
    demos: str
    method: str = "default"
    heldout_episodes: int = 4
    gamma: float = 0.99
    planner_grid: int | None = None
    mce_grid: int | None = None
    n_cells: int | None = None
    n_states: int = 3000
    trajectory_iterations: int = 10
    n_eval: int = 1000
    n_random: int = 5
    mlirl_first_key: str = "bias"
    mlirl_goal: str = "prefer"
    seed: int = 0

    def __post_init__(self) -> None:
        if self.env not in DEFAULT_METHOD:
            raise ValueError(f"env must be one of {', '.join(DEFAULT_METHOD)}; got {self.env!r}")
        allowed = (*METHODS, "all", "default")
        if self.method not in allowed:
            raise ValueError(f"method must be one of {', '.join(allowed)}; got {self.method!r}")
        for name in ("n_states", "trajectory_iterations", "n_eval"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1; got {getattr(self, name)}")
        if self.n_random < 0 or self.heldout_episodes < 0:
            raise ValueError("n_random and heldout_episodes must be >= 0")
        from irlkit.irl.likelihood import FIRST_KEYS, GOALS

        if self.mlirl_first_key not in FIRST_KEYS:
            raise ValueError(
                f"mlirl_first_key must be one of {', '.join(FIRST_KEYS)}; "
                f"got {self.mlirl_first_key!r}"
            )
        if self.mlirl_goal not in GOALS:
            raise ValueError(
                f"mlirl_goal must be one of {', '.join(GOALS)}; got {self.mlirl_goal!r}"
            )

    @classmethod
    def quick(cls, **overrides: Any) -> DemoRunConfig:
        """A small variant for tests and CI."""
        base: dict[str, Any] = {
            "n_eval": 100,
            "n_random": 2,
            "n_states": 800,
            "trajectory_iterations": 4,
        }
        env = overrides.get("env")
        if env == "mountaincar":
            base.update(planner_grid=80, mce_grid=40)
        elif env == "acrobot":
            base.update(planner_grid=15, mce_grid=7, n_cells=6)
        return cls(**{**base, **overrides})

    def resolved(self) -> DemoRunConfig:
        """The config with every default filled in."""
        mc = self.env == "mountaincar"
        return replace(
            self,
            planner_grid=self.planner_grid or (150 if mc else 21),
            mce_grid=self.mce_grid or (60 if mc else 9),
            n_cells=self.n_cells or (9 if mc else 12),
        )

    @property
    def methods(self) -> tuple[str, ...]:
        if self.method == "all":
            return METHODS
        if self.method == "default":
            return (DEFAULT_METHOD[self.env],)
        return (self.method,)


@dataclass
class DemoRunResult:
    """Per-method metrics (``metrics[method]``), the shared ones, and the run folder."""

    metrics: dict[str, dict[str, Any]]
    shared: dict[str, Any]
    rewards: dict[str, Any] = field(default_factory=dict)
    out: Path | None = None


def _features(env: BatchedEnv, n_cells: int) -> Any:
    from irlkit.features import StepGrid

    if env.name == "mountaincar":
        return StepGrid.from_bounds((-1.2,), (0.6,), n_cells, dims=(0,))
    return StepGrid.from_bounds((-np.pi, -np.pi), (np.pi, np.pi), n_cells, dims=(0, 1))


def _model(env: BatchedEnv, n: int) -> Any:
    from irlkit.planning import PLANNER_DEFAULTS, GridModel

    if env.name == "acrobot":
        d = PLANNER_DEFAULTS["acrobot"]
        return GridModel.build(env, (n,) * 4, low=d["low"], high=d["high"])  # type: ignore[arg-type]
    return GridModel.build(env, (n, n))


def _split(demos: Any, k: int) -> tuple[Any, Any | None]:
    from irlkit.data import Demonstrations

    n = len(demos)
    k = min(k, n // 5)
    if k == 0:
        return demos, None
    fit = Demonstrations(demos.trajectories[: n - k], env_id=demos.env_id, metadata=demos.metadata)
    held = Demonstrations(demos.trajectories[n - k :], env_id=demos.env_id, metadata=demos.metadata)
    return fit, held


def run_demos(
    config: DemoRunConfig, out: Path | None = None, *, progress: bool = False
) -> DemoRunResult:
    """Fit every method of ``config`` and judge each recovered reward (module docstring).

    Every plan of the run goes through one :class:`~irlkit.planning.PlanCache`, so a reward is
    planned once (the trajectory LP's selected reward is not planned again to judge it) and each
    batch of new rewards (the random controls; a reward and its negation) is planned in threads.
    With several methods, each that needs no clone (the trajectory LP, whose plans follow one
    another; MCE, whose time is its sparse LUs) is fitted in a thread of its own beside the
    others, so that a run uses more than one core. Every metric is what the one-method-at-a-time
    loop gave: plans and episodes are deterministic, and the run's generator is drawn in the same
    order (starts, reference states, random controls, the clone, then EPIC method by method).
    """
    from irlkit.data import load_demonstrations
    from irlkit.envs import make
    from irlkit.evaluation import centred_random_rewards
    from irlkit.experiments._sampled import Stages, epic_true, true_state_reward
    from irlkit.irl.demo_methods import demonstrated_starts
    from irlkit.planning import PlanCache

    check_free(out)
    cfg = config.resolved()
    assert cfg.planner_grid is not None and cfg.mce_grid is not None and cfg.n_cells is not None
    t_run, cpu_run = time.perf_counter(), time.process_time()
    env = make(cfg.env)
    demos = load_demonstrations(cfg.demos)
    if demos.env_id is not None and env.gym_id is not None and demos.env_id != env.gym_id:
        raise ValueError(f"{cfg.demos} holds {demos.env_id} demonstrations, not {env.gym_id}")
    rng = np.random.default_rng(cfg.seed)
    st = Stages(progress)
    features = _features(env, cfg.n_cells)
    fit_demos, held = _split(demos, cfg.heldout_episodes)
    with st.stage(f"planner model {cfg.planner_grid}^{env.state_dim}"):
        model = _model(env, cfg.planner_grid)
    plans = PlanCache(model, gamma=cfg.gamma)
    starts = env.reset(rng, cfg.n_eval)
    demo_starts = demonstrated_starts(demos, env)
    box = rng.uniform(env.state_low, env.state_high, size=(8192, env.state_dim))
    box = box[~np.asarray(env.is_terminal(box), dtype=bool)]
    randoms = centred_random_rewards(features, cfg.n_random, rng, box)
    shared: dict[str, Any] = {
        "env": env.name,
        "demos": cfg.demos,
        "n_episodes": len(demos),
        "n_fit_episodes": len(fit_demos),
        "n_heldout_episodes": 0 if held is None else len(held),
        "demonstrator_success_rate": float(np.mean([t.terminated for t in demos])),
        "demonstrator_mean_length": float(np.mean([len(t) for t in demos])),
        "warnings": demonstration_warnings(demos, env.n_actions),
        "n_features": features.n_features,
    }
    # The methods that need neither the clone nor the run's generator (the trajectory LP, whose
    # plans follow one another, and MCE, whose time is its sparse LUs) are fitted each in a
    # thread beside the rest when several methods run (daemons: an interrupted run does not
    # wait for them); the clone's methods, the controls and the judging run in this thread.
    jobs = {
        method: _Job(partial(_timed_fit, method, cfg, env, features, fit_demos, plans))
        for method in cfg.methods
        if method not in CLONE_METHODS
    }
    background = len(cfg.methods) > 1
    if background:
        for job in jobs.values():
            job.start()
    with st.stage(f"{cfg.n_random} centred random controls"):
        each = _behaviours(env, plans, randoms, starts, progress, "random controls")
    shared["control_random_reoptimized_success_rate_each"] = [b.success_rate for b in each]
    shared["control_random_reoptimized_mean_length_each"] = [b.mean_length for b in each]
    shared["control_random_reoptimized_success_rate"] = (
        float(np.mean([b.success_rate for b in each])) if each else None
    )
    shared["control_random_kind"] = "centred"
    clone: BatchedPolicy | None = None
    succ: FloatArray | None = None
    pairs: Any = None
    vb_owner = ""
    metrics: dict[str, dict[str, Any]] = {}
    rewards: dict[str, Any] = {}
    # the clone's methods first (their fits run here), then those fitted in the background
    order = [m for m in cfg.methods if m in CLONE_METHODS]
    order += [m for m in cfg.methods if m not in CLONE_METHODS]
    for method in order:
        t0 = time.perf_counter()
        info: dict[str, Any] = {"method": method}
        if method in CLONE_METHODS and succ is None:
            clone, succ, pairs, acc = _value_basis(cfg, env, features, fit_demos, rng, progress)
            shared["clone_test_accuracy"] = acc
            shared["value_basis_seconds"] = time.perf_counter() - t0
            vb_owner = method  # its seconds include the value basis
        if method in jobs:
            job = jobs[method]
            with st.stage(f"fit: {method}" + (" (in the background)" if background else "")):
                if not background:
                    job.run()
                reward, job_info, fit_seconds = job.result()
            info.update(job_info)
        else:
            with st.stage(f"fit: {method}"):
                reward = _fit(
                    method, cfg, env, features, fit_demos, plans, clone, succ, pairs, info
                )
            fit_seconds = time.perf_counter() - t0
        rewards[method] = reward
        t1 = time.perf_counter()
        with st.stage(f"judge: {method}"):
            m = _judge(env, plans, reward, starts, held, progress, demo_starts)
        m.update(info)
        m["alpha"] = np.asarray(reward.alpha).tolist()
        m["fit_seconds"] = fit_seconds
        m["judge_seconds"] = time.perf_counter() - t1
        m["seconds"] = fit_seconds + m["judge_seconds"]
        metrics[method] = m
    with st.stage("EPIC to the task's reward"):
        for method in cfg.methods:  # in the methods' order: the generator's draws as before
            metrics[method]["epic_true"] = epic_true(
                env, rewards[method], true_state_reward(env), gamma=cfg.gamma, rng=rng
            )
    metrics = {method: metrics[method] for method in cfg.methods}
    shared["plans_run"] = plans.planned
    shared["plans_reused"] = plans.reused
    shared["planning_seconds"] = plans.seconds
    shared["run_seconds"] = time.perf_counter() - t_run
    shared["run_cpu_seconds"] = time.process_time() - cpu_run
    for method, m in metrics.items():
        m.update(shared)
        m["explains_demonstrated_success"] = explains_demonstrated_success(
            shared["demonstrator_success_rate"], m["planned_success_rate_from_demonstrated_starts"]
        )
        if method in CLONE_METHODS:
            m["seconds_including_value_basis"] = m["seconds"] + (
                shared["value_basis_seconds"] if method != vb_owner else 0.0
            )
    res = DemoRunResult(metrics=metrics, shared=shared, rewards=rewards)
    if out is not None:
        res.out = _write(out, cfg, res)
    return res


class _Job:
    """A call run once, in a daemon thread (:meth:`start`) or in the caller's (:meth:`run`);
    :meth:`result` waits for it and returns its value or raises its exception."""

    def __init__(self, fn: Callable[[], Any]) -> None:
        self._fn = fn
        self._value: Any = None
        self._error: BaseException | None = None
        self._thread: threading.Thread | None = None

    def run(self) -> None:
        try:
            self._value = self._fn()
        except BaseException as err:  # re-raised by result() in the caller's thread
            self._error = err

    def start(self) -> None:
        self._thread = threading.Thread(target=self.run, daemon=True)
        self._thread.start()

    def result(self) -> Any:
        if self._thread is not None:
            self._thread.join()
        if self._error is not None:
            raise self._error
        return self._value


def _timed_fit(
    method: str, cfg: DemoRunConfig, env: BatchedEnv, features: Any, demos: Any, plans: Any
) -> tuple[Any, dict[str, Any], float]:
    """``(reward, info, seconds)`` of a method that needs no clone (:data:`CLONE_METHODS`)."""
    t0 = time.perf_counter()
    info: dict[str, Any] = {}
    reward = _fit(method, cfg, env, features, demos, plans, None, None, None, info)
    return reward, info, time.perf_counter() - t0


def _value_basis(
    cfg: DemoRunConfig,
    env: BatchedEnv,
    features: Any,
    demos: Any,
    rng: np.random.Generator,
    progress: bool,
) -> tuple[BatchedPolicy, FloatArray, Any, float]:
    """The clone, its value basis at (at most ``n_states``) demonstrated states, those pairs
    and the clone's held-out accuracy: what lp and likelihood share."""
    from irlkit.experiments._sampled import Stages
    from irlkit.irl.demo_methods import DemoPairs, clone_expert, demonstrated_pairs
    from irlkit.values import successor_values

    with Stages(progress).stage("clone and value basis at the demonstrated states"):
        clone, acc = clone_expert(demos, env, seed=int(rng.integers(2**31)))
        pairs = demonstrated_pairs(demos, env)
        if len(pairs) > cfg.n_states:
            pick = np.sort(rng.choice(len(pairs), cfg.n_states, replace=False))
            pairs = DemoPairs(
                pairs.states[pick], pairs.actions[pick], pairs.episode[pick], pairs.t[pick]
            )
        succ = successor_values(
            env,
            clone,
            features,
            pairs.states,
            gamma=cfg.gamma,
            horizon=env.max_episode_steps,
            progress=progress,
        )
    return clone, succ, pairs, acc


def _behaviours(
    env: BatchedEnv,
    plans: Any,
    rewards: list[Any],
    starts: FloatArray,
    progress: bool,
    what: str,
) -> list[Any]:
    """The re-optimised policy of each reward (planned in threads, each reward once) run on
    the true task from ``starts``."""
    from irlkit._progress import ProgressBar
    from irlkit.evaluation import behaviour

    planned = plans.plan_many(rewards, progress=progress, description=f"value iteration: {what}")
    out = []
    bar = ProgressBar(progress and len(rewards) > 1, f"episodes: {what}", total=len(rewards))
    try:
        for p in planned:
            out.append(behaviour(env, p.policy, starts))
            bar.step()
    finally:
        bar.close()
    return out


def _fit(
    method: str,
    cfg: DemoRunConfig,
    env: BatchedEnv,
    features: Any,
    demos: Any,
    plans: Any,
    clone: Any,
    succ: Any,
    pairs: Any,
    info: dict[str, Any],
) -> Any:
    model = plans.model
    if method == "lp":
        from irlkit.irl.lp_sampled import SampledLPIRL

        lp = SampledLPIRL(gamma=cfg.gamma).fit_values(succ, clone(pairs.states), features)
        info.update(
            lp_objective=lp.result_.objective,
            lp_status=lp.result_.status,
            lp_max_violation=lp.result_.max_violation,
            lp_trivial=bool(np.all(np.abs(lp.alpha_) <= 1e-9)),
            degenerate=lp.degenerate_,
            n_states=int(pairs.states.shape[0]),
        )
        return lp.reward_
    if method == "likelihood":
        from irlkit.irl.likelihood import LikelihoodIRL

        est = LikelihoodIRL(gamma=cfg.gamma, intervals=features.n_features <= 40).fit_values(
            succ, pairs.actions, features, groups=pairs.episode
        )
        info.update(
            converged=est.converged_,
            grad_norm=est.grad_norm_,
            l2=est.l2_,
            cv_scores=est.cv_scores_,
            newton_iterations=est.n_iter_,
            choice_accuracy=est.accuracy_,
            mean_log_likelihood=est.mean_log_likelihood_,
            n_states=int(pairs.states.shape[0]),
        )
        if est.intervals_ is not None:
            info["alpha_interval_lower"] = est.intervals_.lower.tolist()
            info["alpha_interval_upper"] = est.intervals_.upper.tolist()
            info["alpha_interval_level"] = est.level
        return est.reward_
    if method == "trajectory-lp":
        from irlkit.irl.demo_methods import DemoTrajectoryLPIRL

        tl = DemoTrajectoryLPIRL(gamma=cfg.gamma, n_iterations=cfg.trajectory_iterations).fit(
            demos, env, features, planner=lambda r: plans.plan(r).policy
        )
        info.update(
            iterations=cfg.trajectory_iterations,
            lp_objective=tl.history_[-1]["objective"],
            lp_status=tl.history_[-1]["status"],
            new_policy_margin=tl.history_[-1]["new_policy_margin"],
            selected_iteration=tl.selected_ + 1,
        )
        return tl.reward_
    if method == "mlirl":
        from irlkit.irl.likelihood import GridLikelihoodIRL

        n = min(cfg.planner_grid or 0, MLIRL_MAX_GRID.get(env.name, cfg.planner_grid or 0))
        ml_model = model if n == cfg.planner_grid else _model(env, n)
        ml = GridLikelihoodIRL(
            gamma=cfg.gamma, first_key=cfg.mlirl_first_key, goal=cfg.mlirl_goal
        ).fit(demos, ml_model, features)
        info.update(
            converged=ml.converged_,
            settled=ml.settled_,
            iterations=ml.n_iter_,
            selected_iteration=ml.selected_ + 1,
            l2=ml.l2_,
            lag=ml.lag_,
            n_decisions=len(ml.events_),
            first_key=ml.first_key,
            key_bias=None if ml.key_bias_ is None else ml.key_bias_.tolist(),
            mlirl_grid=n,
            choice_accuracy=ml.accuracy_,
            mean_log_likelihood=ml.mean_log_likelihood_,
            history=[
                {k: (np.asarray(v).tolist() if k == "alpha" else v) for k, v in h.items()}
                for h in ml.history_
            ],
        )
        return ml.reward_
    from irlkit.irl.demo_methods import GridMCEIRL

    assert cfg.mce_grid is not None
    mce_model = model if cfg.mce_grid == cfg.planner_grid else _model(env, cfg.mce_grid)
    est2 = GridMCEIRL(gamma=cfg.gamma).fit(demos, mce_model, features)
    info.update(
        converged=est2.converged_,
        grad_norm=est2.grad_norm_,
        lbfgs_iterations=est2.n_iter_,
        mce_grid=cfg.mce_grid,
        optimizer_message=est2.message_,
    )
    return est2.reward_


def _judge(
    env: BatchedEnv,
    plans: Any,
    reward: Any,
    starts: FloatArray,
    held: Any,
    progress: bool,
    demo_starts: FloatArray,
) -> dict[str, Any]:
    """Re-optimised success of ``reward`` and of its negation (planned together), the
    re-optimised policy's success from the demonstrated starts, and held-out satisfaction; EPIC
    is added by the caller."""
    from irlkit.evaluation import behaviour
    from irlkit.improve import tied_for_best

    out: dict[str, Any] = {}
    mine, negated = plans.plan_many([reward, -reward], progress=progress)
    for prefix, pol in (("", mine.policy), ("control_negated_", negated.policy)):
        b = behaviour(env, pol, starts)
        out[f"{prefix}reoptimized_success_rate"] = b.success_rate
        out[f"{prefix}reoptimized_mean_length"] = b.mean_length
        out[f"{prefix}reoptimized_success_interval"] = list(b.success_interval(0.95))
        out[f"{prefix}reoptimized_episodes"] = b.n_episodes
    own = behaviour(env, mine.policy, demo_starts)
    out["planned_success_rate_from_demonstrated_starts"] = own.success_rate
    out["planned_mean_length_from_demonstrated_starts"] = own.mean_length
    out["heldout_satisfaction"] = None
    if held is not None:
        from irlkit.irl.demo_methods import demonstrated_pairs

        hp = demonstrated_pairs(held, env)
        best = tied_for_best(mine.policy.q_values(hp.states))
        out["heldout_satisfaction"] = float(np.mean(best[np.arange(len(hp)), hp.actions]))
        out["heldout_steps"] = len(hp)
    return out


#: The table's columns: (label, key or callable of the metrics).
def _row(method: str, m: dict[str, Any]) -> list[str]:
    from irlkit.experiments.report import fmt

    lo, hi = m["reoptimized_success_interval"]
    rand = m.get("control_random_reoptimized_success_rate_each", [])
    return [
        method,
        f"{m['reoptimized_success_rate']:.3f} ({lo:.3f} to {hi:.3f})",
        f"{m['reoptimized_mean_length']:.1f}",
        f"{m['control_negated_reoptimized_success_rate']:.3f}",
        f"{fmt(m.get('control_random_reoptimized_success_rate'))} "
        f"({', '.join(f'{v:.2f}' for v in rand)})",
        fmt(m.get("epic_true")),
        fmt(m.get("heldout_satisfaction")),
        f"{m['seconds']:.0f}",
    ]


HEADER = [
    "method",
    "re-optimised success (95% interval)",
    "mean length",
    "negated",
    "centred random: mean (each)",
    "EPIC",
    "held-out satisfaction",
    "seconds",
]


def report_table(metrics: dict[str, dict[str, Any]]) -> str:
    """The markdown table of every method's metrics."""
    return "\n".join(markdown_table(HEADER, [_row(k, m) for k, m in metrics.items()]))


def _write(out: Path, cfg: DemoRunConfig, res: DemoRunResult) -> Path:
    from irlkit._io import atomic_write_text

    sh = res.shared
    with atomic_dir(out) as tmp:
        write_json(tmp / "config.json", {"experiment": f"{cfg.env}-demos", **asdict(cfg)})
        for method, m in res.metrics.items():
            (tmp / method).mkdir()
            write_json(tmp / method / "metrics.json", m)
        lines = [
            f"# {cfg.env}: IRL from demonstrations",
            "",
            f"{sh['n_episodes']} demonstrated episodes from `{cfg.demos}` "
            f"({sh['n_fit_episodes']} fitted, {sh['n_heldout_episodes']} held out); the "
            f"demonstrator reaches the goal in {sh['demonstrator_success_rate']:.0%} of them, "
            f"in {sh['demonstrator_mean_length']:.1f} steps on average. Step bases: "
            f"{sh['n_features']}. Every reward is re-optimised by the {cfg.planner_grid}-node "
            f"per dimension planner and run from {cfg.n_eval} starts; the random controls are "
            "centred (no constant left) and shared by all methods.",
            "",
        ]
        for w in sh["warnings"]:
            lines += [f"**Warning:** {w}.", ""]
        lines += [report_table(res.metrics), ""]
        for w in consistency_warnings(res.metrics):
            lines += [f"**Warning:** {w}.", ""]
        lines += [
            "Consistency with the demonstrations (the env's own termination, not the task's "
            "reward): each method's re-optimised policy run from the starts of the "
            f"{sh['n_episodes']} demonstrated episodes reaches the goal from "
            + ", ".join(
                f"{m['planned_success_rate_from_demonstrated_starts']:.0%} ({method})"
                for method, m in res.metrics.items()
            )
            + f" of them, the demonstrations in {sh['demonstrator_success_rate']:.0%}.",
            "",
        ]
        lines += [
            "Seconds: each method's fit and judging, wall clock"
            + (
                "; the methods that need no clone were fitted in threads beside the others, "
                "so their seconds overlap"
                if len(res.metrics) > 1
                else ""
            )
            + f". The whole run: {sh['run_seconds']:.0f} s, {sh['run_cpu_seconds']:.0f} CPU s; "
            f"{sh['plans_run']} rewards planned, {sh['plans_reused']} plans reused.",
            "",
        ]
        atomic_write_text(tmp / "report.md", "\n".join(lines))
    return out
