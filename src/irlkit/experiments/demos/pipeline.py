"""The demonstration run: the task's basis and planner, the shared controls (the constant reward
among them), each method fitted (:data:`~irlkit.experiments.demos.methods.METHODS`) and judged,
the intervals on its alpha (:mod:`~irlkit.experiments.demos.intervals`), EPIC, the verdict
(:mod:`~irlkit.experiments.demos.verdict`), the run folder."""

from __future__ import annotations

import time
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from irlkit._io import check_free
from irlkit.data.trajectory import demonstration_warnings
from irlkit.envs.base import BatchedEnv
from irlkit.experiments.demos.config import MLIRL_MAX_GRID, DemoRunConfig
from irlkit.experiments.demos.intervals import (
    MIN_EPISODES,
    START_RESAMPLES,
    episode_halves,
    half_sample_intervals,
    is_constant,
    profile_intervals_of,
    refit_alphas,
    varying_part,
)
from irlkit.experiments.demos.judge import (
    ConstantNull,
    behaviours,
    constant_null,
    explains_demonstrated_success,
    judge,
)
from irlkit.experiments.demos.methods import (
    CLONE_METHODS,
    METHODS,
    FitInputs,
    Fitted,
    clone_basis,
    fit_method,
)
from irlkit.experiments.demos.verdict import demos_verdict

__all__ = ["DemoRunResult", "run", "run_demos", "task_features", "task_model"]


@dataclass
class DemoRunResult:
    """Per-method metrics (``metrics[method]``), the shared ones, and the run folder."""

    metrics: dict[str, dict[str, Any]]
    shared: dict[str, Any]
    rewards: dict[str, Any] = field(default_factory=dict)
    out: Path | None = None


def task_features(env: BatchedEnv, n_cells: int) -> Any:
    """The step bases of the task: MountainCar's over position, Acrobot's over its two angles."""
    from irlkit.features import StepGrid

    if env.name == "mountaincar":
        return StepGrid.from_bounds((-1.2,), (0.6,), n_cells, dims=(0,))
    return StepGrid.from_bounds((-np.pi, -np.pi), (np.pi, np.pi), n_cells, dims=(0, 1))


def task_model(env: BatchedEnv, n: int) -> Any:
    """The task's planner grid model (the env's own :class:`~irlkit.envs.spec.PlannerSpec`: its
    box and samples) with ``n`` nodes per dimension."""
    from dataclasses import replace

    from irlkit.envs.base import planner_spec
    from irlkit.planning import GridModel

    spec = planner_spec(env)
    if spec is None:
        raise ValueError(f"env {env.name!r} has no planner settings (env.planner)")
    return GridModel.from_spec(env, replace(spec, grid_shape=(n,) * env.state_dim))


def _split(demos: Any, k: int) -> tuple[Any, Any | None]:
    """The demonstrations fitted on and the last ``k`` episodes held out (at most a fifth)."""
    from irlkit.data import Demonstrations

    n = len(demos)
    k = min(k, n // 5)
    if k == 0:
        return demos, None
    fit = Demonstrations(demos.trajectories[: n - k], env_id=demos.env_id, metadata=demos.metadata)
    held = Demonstrations(demos.trajectories[n - k :], env_id=demos.env_id, metadata=demos.metadata)
    return fit, held


def _grid_size(cfg: DemoRunConfig, env: BatchedEnv, method: str) -> int:
    """Nodes per dimension of the grid model ``method`` fits on (the planner's for the others)."""
    assert cfg.planner_grid is not None and cfg.mce_grid is not None
    if method == "mce":
        return cfg.mce_grid
    if method == "mlirl":
        return min(cfg.planner_grid, MLIRL_MAX_GRID.get(env.name, cfg.planner_grid))
    return cfg.planner_grid


def _fit_timed(method: str, inputs: FitInputs, cfg: DemoRunConfig) -> tuple[Fitted, float]:
    """``(fitted, seconds)``; a grid method's own model is built first when its size is not
    the planner's."""
    t0 = time.perf_counter()
    return fit_method(method, _own_model(method, inputs, cfg)), time.perf_counter() - t0


def _own_model(method: str, inputs: FitInputs, cfg: DemoRunConfig) -> FitInputs:
    """``inputs`` with the grid model of ``method`` when its size is not the planner's."""
    n = _grid_size(cfg, inputs.env, method)
    return inputs if n == cfg.planner_grid else replace(inputs, model=task_model(inputs.env, n))


@dataclass
class _Run:
    """The state of one run that the fits and the judging share."""

    cfg: DemoRunConfig
    env: BatchedEnv
    inputs: FitInputs
    held: Any
    starts: Any
    demo_starts: Any
    rng: np.random.Generator
    progress: bool
    shared: dict[str, Any]
    null: ConstantNull | None = None


def _shared(cfg: DemoRunConfig, env: BatchedEnv, demos: Any, fit: Any, held: Any) -> dict:
    return {
        "env": env.name,
        "demos": cfg.demos,
        "n_episodes": len(demos),
        "n_fit_episodes": len(fit),
        "n_heldout_episodes": 0 if held is None else len(held),
        "demonstrator_success_rate": float(np.mean([t.terminated for t in demos])),
        "demonstrator_mean_length": float(np.mean([len(t) for t in demos])),
        "warnings": demonstration_warnings(demos, env.n_actions),
    }


def _controls(run: _Run, st: Any, randoms: list[Any]) -> None:
    """The centred random rewards re-optimised and run: the control shared by every method."""
    with st.stage(f"{run.cfg.n_random} centred random controls"):
        each = behaviours(
            run.env, run.inputs.plans, randoms, run.starts, run.progress, "random controls"
        )
    sh = run.shared
    sh["control_random_reoptimized_success_rate_each"] = [b.success_rate for b in each]
    sh["control_random_reoptimized_mean_length_each"] = [b.mean_length for b in each]
    sh["control_random_reoptimized_success_rate"] = (
        float(np.mean([b.success_rate for b in each])) if each else None
    )
    sh["control_random_kind"] = "centred"
    with st.stage("the constant reward (-1 per step)"):
        run.null = constant_null(
            run.env, run.inputs.plans, run.starts, _generator(run.cfg, "starts"), START_RESAMPLES
        )
    sh.update(run.null.metrics())


def _generator(cfg: DemoRunConfig, what: str, index: int = 0) -> np.random.Generator:
    """A generator of its own for the intervals (the run's draws stay as they were), seeded by
    the run's seed, what it draws and (for a method's refits) the method's index."""
    return np.random.default_rng((cfg.seed, 29, {"starts": 0, "episodes": 1}[what], index))


def _fit_and_judge(
    run: _Run, st: Any, jobs: dict[str, Future[tuple[Fitted, float]]]
) -> tuple[dict[str, dict[str, Any]], dict[str, Any], str]:
    """Every method fitted (those in ``jobs`` by a worker, the others here) and judged, the
    clone's first; ``(metrics, rewards, the method whose seconds include the value basis)``."""
    cfg, metrics, rewards, vb_owner = run.cfg, {}, {}, ""
    order = [m for m in cfg.methods if m in CLONE_METHODS]
    order += [m for m in cfg.methods if m not in CLONE_METHODS]
    for method in order:
        t0 = time.perf_counter()
        if method in CLONE_METHODS and run.inputs.basis is None:
            with st.stage("clone and value basis at the demonstrated states"):
                basis = clone_basis(
                    run.env, run.inputs.demos, run.inputs.features, run.rng,
                    gamma=cfg.gamma, n_states=cfg.n_states, progress=run.progress,
                )  # fmt: skip
            run.inputs = replace(run.inputs, basis=basis)
            run.shared["clone_test_accuracy"] = basis.accuracy
            run.shared["value_basis_seconds"] = time.perf_counter() - t0
            vb_owner = method  # its seconds include the value basis
        with st.stage(f"fit: {method}" + (" (in the background)" if method in jobs else "")):
            if method in jobs:
                fitted, fit_seconds = jobs[method].result()
            elif method in CLONE_METHODS:
                fitted = fit_method(method, run.inputs)
                fit_seconds = time.perf_counter() - t0
            else:  # one method alone: fitted here
                fitted, fit_seconds = _fit_timed(method, run.inputs, cfg)
        rewards[method] = fitted.reward
        t1 = time.perf_counter()
        with st.stage(f"judge: {method}"):
            m = judge(
                run.env, run.inputs.plans, fitted.reward, run.starts, run.held, run.progress,
                run.demo_starts, run.null,
            )  # fmt: skip
        m.update({"method": method, **fitted.info})
        m["alpha"] = np.asarray(fitted.reward.alpha).tolist()
        m.update(_constant_part(fitted.reward, run.starts))
        m["fit_seconds"] = fit_seconds
        m["judge_seconds"] = time.perf_counter() - t1
        m["seconds"] = fit_seconds + m["judge_seconds"]
        metrics[method] = m
    return metrics, rewards, vb_owner


def _constant_part(reward: Any, starts: Any) -> dict[str, Any]:
    """Whether the reward is the constant (its varying part, its level at the starts)."""
    alpha = np.asarray(reward.alpha, dtype=np.float64)
    level = float(np.mean(reward(starts))) if is_constant(alpha) else None
    return {
        "alpha_varying": varying_part(alpha).tolist(),
        "reward_is_constant": is_constant(alpha),
        "reward_level": level,
    }


def _refit(method: str, inputs: FitInputs) -> Any:
    return fit_method(method, inputs).reward


def _intervals(run: _Run, st: Any, metrics: dict[str, dict[str, Any]], rewards: dict) -> None:
    """Every method's intervals on alpha: its profile likelihood's if it has one, else
    ``alpha_resamples`` refits on halves of the fitted episodes (none when 0, or with fewer
    than :data:`~irlkit.experiments.demos.intervals.MIN_EPISODES`)."""
    cfg = run.cfg
    n = len(run.inputs.demos)
    for method, m in metrics.items():
        t0 = time.perf_counter()
        iv = profile_intervals_of(m)
        if iv is None and cfg.alpha_resamples > 0 and n >= MIN_EPISODES:
            rs = episode_halves(
                _generator(cfg, "episodes", list(METHODS).index(method)), n, cfg.alpha_resamples
            )
            with st.stage(f"{cfg.alpha_resamples} refits on halves of the episodes: {method}"):
                draws, failed = refit_alphas(
                    partial(_refit, method), _own_model(method, run.inputs, cfg), method, rs,
                    progress=run.progress,
                )  # fmt: skip
            iv = half_sample_intervals(rewards[method].alpha, draws, n, failed=failed)
            m["alpha_resamples"], m["alpha_resamples_failed"] = cfg.alpha_resamples, failed
        if iv is not None:
            m.update(iv.to_metrics())
        m["alpha_interval_seconds"] = time.perf_counter() - t0


def _finish(run: _Run, metrics: dict[str, dict[str, Any]], vb_owner: str) -> None:
    """The shared metrics into every method's, and the consistency check."""
    for method, m in metrics.items():
        m.update(run.shared)
        m["explains_demonstrated_success"] = explains_demonstrated_success(
            run.shared["demonstrator_success_rate"],
            m["planned_success_rate_from_demonstrated_starts"],
        )
        if method in CLONE_METHODS:
            m["seconds_including_value_basis"] = m["seconds"] + (
                run.shared["value_basis_seconds"] if method != vb_owner else 0.0
            )


def run_demos(
    config: DemoRunConfig, out: Path | None = None, *, progress: bool = False
) -> DemoRunResult:
    """Fit every method of ``config`` and judge each recovered reward (package docstring).

    Every plan of the run goes through one :class:`~irlkit.planning.PlanCache`, so a reward is
    planned once and each batch of new rewards is planned in threads. With several methods, each
    that needs no clone (the trajectory LP, MCE, mlirl) is fitted in a worker thread
    (:mod:`concurrent.futures`) beside the others. Plans and episodes are deterministic and the
    run's generator is drawn in the same order (starts, reference states, random controls, the
    clone, then EPIC method by method), so every metric is what the one-method-at-a-time loop
    gives, with one exception: BLAS's thread count is process-wide, and the clone's training and
    the LP solves set it to one while they run (:mod:`irlkit.cloning`,
    :mod:`irlkit.irl.sampled_solver`). So that no worker's matrix product depends on when those
    windows fall, a run of several methods holds BLAS to one thread throughout: it repeats bit
    for bit, and mlirl's iterates there can differ from a run of its own in their last digits
    (a product rounds differently on one BLAS thread than on several).
    """
    from threadpoolctl import threadpool_limits

    from irlkit.data import load_demonstrations
    from irlkit.envs import make
    from irlkit.evaluation import centred_random_rewards
    from irlkit.experiments._sampled import Stages, epic_true, true_state_reward
    from irlkit.irl.demo_methods import demonstrated_starts
    from irlkit.planning import PlanCache

    check_free(out)
    if config.alpha_resamples < 0:
        raise ValueError(f"alpha_resamples must be >= 0; got {config.alpha_resamples}")
    cfg = config.resolved()
    assert cfg.planner_grid is not None and cfg.n_cells is not None
    t_run, cpu_run = time.perf_counter(), time.process_time()
    env = make(cfg.env)
    demos = load_demonstrations(cfg.demos)
    if demos.env_id is not None and env.gym_id is not None and demos.env_id != env.gym_id:
        raise ValueError(f"{cfg.demos} holds {demos.env_id} demonstrations, not {env.gym_id}")
    rng = np.random.default_rng(cfg.seed)
    st = Stages(progress)
    features = task_features(env, cfg.n_cells)
    fit_demos, held = _split(demos, cfg.heldout_episodes)
    with st.stage(f"planner model {cfg.planner_grid}^{env.state_dim}"):
        plans = PlanCache(task_model(env, cfg.planner_grid), gamma=cfg.gamma)
    starts = env.reset(rng, cfg.n_eval)
    box = rng.uniform(env.state_low, env.state_high, size=(8192, env.state_dim))
    box = box[~np.asarray(env.is_terminal(box), dtype=bool)]
    randoms = centred_random_rewards(features, cfg.n_random, rng, box)
    run = _Run(
        cfg, env, FitInputs(
            env, fit_demos, features, plans, settings=cfg.settings(),
            progress=progress and len(cfg.methods) == 1,  # one bar: one method in the front
        ), held,
        starts, demonstrated_starts(demos, env), rng, progress,
        {**_shared(cfg, env, demos, fit_demos, held), "n_features": features.n_features},
    )  # fmt: skip
    background = len(cfg.methods) > 1
    own = [m for m in cfg.methods if m not in CLONE_METHODS]
    pool = ThreadPoolExecutor(max(1, len(own)), thread_name_prefix="demos-fit")
    # one BLAS thread for the whole of a several-method run (docstring); a no-op limit otherwise
    blas = threadpool_limits(limits=1 if background else None, user_api="blas")
    try:
        jobs = {m: pool.submit(_fit_timed, m, run.inputs, cfg) for m in own if background}
        _controls(run, st, randoms)
        metrics, rewards, vb_owner = _fit_and_judge(run, st, jobs)
        _intervals(run, st, metrics, rewards)
    finally:  # an interrupted run does not wait for the fits still queued
        pool.shutdown(wait=False, cancel_futures=True)
        blas.restore_original_limits()
    with st.stage("EPIC to the task's reward"):
        for method in cfg.methods:  # in the methods' order: the generator's draws fixed by it
            metrics[method]["epic_true"] = epic_true(
                env, rewards[method], true_state_reward(env), gamma=cfg.gamma, rng=rng
            )
    metrics = {method: metrics[method] for method in cfg.methods}
    run.shared.update(plans_run=plans.planned, plans_reused=plans.reused)
    run.shared["planning_seconds"] = plans.seconds
    run.shared["run_seconds"] = time.perf_counter() - t_run
    run.shared["run_cpu_seconds"] = time.process_time() - cpu_run
    _finish(run, metrics, vb_owner)
    for m in metrics.values():
        m["verdict"] = demos_verdict(m)
    res = DemoRunResult(metrics=metrics, shared=run.shared, rewards=rewards)
    if out is not None:
        from irlkit.experiments.demos.report import write_run

        res.out = write_run(Path(out), cfg, res, env, features, true_state_reward(env))
    return res


def run(config: DemoRunConfig, out: Path | None = None, *, progress: bool = False) -> Any:
    """:func:`run_demos` (the experiment's entry point, as :mod:`irlkit.runs` calls it)."""
    return run_demos(config, out, progress=progress)
