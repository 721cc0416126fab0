"""MountainCar experiments: step bases over position with a cloned expert, and NR00's (26
Gaussians, planner expert, both of NR00's tasks)."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Literal

import numpy as np

from irlkit import plots
from irlkit._io import check_free
from irlkit._run_folder import run_folder
from irlkit.envs.base import BatchedPolicy, FloatArray
from irlkit.envs.mountaincar import MountainCar
from irlkit.experiments._config import SampledConfig, check_config
from irlkit.experiments._sampled import (
    VALUE_ESTIMATORS,
    Controls,
    PipelineResult,
    Problem,
    Recovery,
    Stages,
    Starts,
    cloned_expert,
    run_pipeline,
    true_state_reward,
)
from irlkit.experiments.report import metrics_table, write_report
from irlkit.features import FeatureMap, GaussianGrid, StepGrid
from irlkit.irl.samplers import demonstration_states, on_policy_states, uniform_states
from irlkit.planning import GridModel, plan
from irlkit.rewards import RewardFeature, paid_reward

X_LOW, X_HIGH = -1.2, 0.6


#: What the quick variants (tests, CI) change: fewer states, episodes and controls, a coarser
#: planner.
QUICK: dict[str, Any] = {
    "n_states": 600,
    "n_heldout": 200,
    "n_eval": 100,
    "n_improved": 50,
    "n_control": 20,
    "n_random": 2,
    "planner_grid": 80,
}


@dataclass(frozen=True)
class _MountainCarFields:
    """The fields of :class:`MountainCarConfig` before the shared ones (see
    :class:`~irlkit.experiments._config.SampledConfig`)."""

    step_width: float = 0.2
    seed_exact: bool = False
    values: str = "rollout"
    demos: str | None = None
    n_demo_episodes: int = 20
    sampler: Literal["uniform", "on-policy", "demos"] = "uniform"
    epsilon: float = 0.2
    n_states: int = 5000
    n_heldout: int = 1000
    gamma: float = 0.99
    penalty: float = 2.0


@dataclass(frozen=True)
class MountainCarConfig(SampledConfig, _MountainCarFields):
    """Settings of ``irlkit run mountaincar``: step bases over position, an expert cloned from
    demonstrations, the sampled-state LP (eq. 13).

    Attributes:
        step_width: width of the step bases over position (eq. 14).
        seed_exact: use 8 step bases over [-1.2, 0.4] instead of 9 covering the whole range
            [-1.2, 0.6] (the goal region x >= 0.5 then has no basis).
        values: value-basis estimator: rollout (exact), td0, td1 or gradient-mc.
        demos: demonstrations to clone the expert from (npz or Minari); default synthetic
            episodes of the planner.
        n_demo_episodes: synthetic planner episodes to clone from when ``demos`` is not given.
        sampler: where S0 comes from: uniform over the state box, on-policy (the expert with
            ``epsilon`` random actions), or the demonstrations.
        epsilon: random-action probability of the on-policy sampler.
        n_states: |S0| (before dropping states whose constraints are all zero).
        n_heldout: held-out states (same sampler, not in S0) for the held-out checks.
        gamma: discount of the value basis (the true task is undiscounted; 0.99 as NR00's task 2).
        penalty: c in p(x) = min(x, c x).
        planner_grid: planner resolution per dimension (for the teacher and re-optimisation).
        n_eval: start states for the re-optimised policies and the expert.
        n_improved: start states for the one-step-improved policy (each step runs rollouts).
        n_control: start states for each control's improved policy.
        n_random: random rewards in the control.
        seed: seeds everything.
    """

    QUICK: ClassVar[dict[str, Any]] = QUICK

    def __post_init__(self) -> None:
        check_config(self, values=VALUE_ESTIMATORS, sampler=("uniform", "on-policy", "demos"))
        if self.step_width <= 0:
            raise ValueError(f"step_width must be > 0; got {self.step_width}")


@dataclass(frozen=True)
class _NR00Fields:
    """The fields of :class:`MountainCarNR00Config` before the shared ones."""

    task: Literal["steps", "bump"] = "steps"
    n_gaussians: int = 26
    sigma: float | None = None
    n_states: int = 5000
    n_heldout: int = 1000
    gamma: float = 0.99
    penalty: float = 2.0


@dataclass(frozen=True)
class MountainCarNR00Config(SampledConfig, _NR00Fields):
    """Settings of ``irlkit run mountaincar-nr00`` (NR00 section 4, their Fig. 4).

    Attributes:
        task: ``steps``: the true reward is -1 per step until the flag (NR00's task 1);
            ``bump``: reward 1 for position in [-0.72, -0.32], 0 elsewhere (their task 2).
        n_gaussians: Gaussian bases evenly spaced over position (NR00: 26).
        sigma: their width. NR00 gives none; the default is one centre spacing,
            range / (n_gaussians - 1), so that the bases' sum is nearly flat and a constant
            reward is in their span (a narrower width leaves gaps between the bumps).
        n_states: |S0| uniform over the state box (NR00: 5000).
        planner_grid: discretisation of the expert's planner (NR00: 120x120).
        gamma: discount of the value basis and of the bump task (NR00's task 2: 0.99).
        (the rest as in :class:`MountainCarConfig`)
    """

    planner_grid: int = 120
    QUICK: ClassVar[dict[str, Any]] = QUICK

    def __post_init__(self) -> None:
        check_config(self, task=("steps", "bump"))
        if self.sigma is not None and not self.sigma > 0:
            raise ValueError(f"sigma must be > 0; got {self.sigma}")


def step_bases(width: float, seed_exact: bool) -> StepGrid:
    """The step bases of eq. 14 over position (dimension 0)."""
    high = -1.2 + 8 * 0.2 if seed_exact else X_HIGH
    if seed_exact:
        return StepGrid.from_bounds((X_LOW,), (high,), 8, dims=(0,))
    return StepGrid.from_width((X_LOW,), (high,), width, dims=(0,))


def bump_reward(states: FloatArray) -> FloatArray:
    """NR00's task 2: 1 for position in [-0.72, -0.32], 0 elsewhere."""
    x = np.asarray(states)[:, 0]
    return ((x >= -0.72) & (x <= -0.32)).astype(np.float64)


@dataclass
class MountainCarResult:
    """The metrics and run folder of a MountainCar run."""

    metrics: dict[str, Any]
    pipeline: PipelineResult
    out: Path | None


def _positions() -> FloatArray:
    x = np.linspace(X_LOW, X_HIGH, 361)
    return np.column_stack([x, np.zeros_like(x)])


def _sample_pool(
    env: MountainCar,
    expert: BatchedPolicy,
    sampler: str,
    n: int,
    rng: np.random.Generator,
    epsilon: float,
    demos: list[FloatArray] | None,
) -> FloatArray:
    """``n`` distinct states from ``sampler``; the caller splits them into S0 and held-out."""
    if sampler == "uniform":
        return uniform_states(env, n, rng)
    if sampler == "on-policy":
        return on_policy_states(env, expert, n, rng, epsilon=epsilon)
    assert demos is not None
    return demonstration_states(env, demos, n, rng)


def run(
    config: MountainCarConfig | MountainCarNR00Config,
    out: Path | None = None,
    *,
    progress: bool = False,
) -> MountainCarResult:
    """Run a MountainCar experiment and write its run folder."""
    check_free(out)  # before the work, not after it
    t0 = time.perf_counter()
    name = "mountaincar-nr00" if isinstance(config, MountainCarNR00Config) else "mountaincar"
    env = MountainCar()
    rng = np.random.default_rng(config.seed)
    st = Stages(progress)
    with st.stage(f"planner {config.planner_grid}x{config.planner_grid}"):
        model = GridModel.build(env, (config.planner_grid, config.planner_grid))
        bump = isinstance(config, MountainCarNR00Config) and config.task == "bump"
        teacher = plan(model, bump_reward if bump else "task", gamma=config.gamma).policy
    features: FeatureMap
    expert: BatchedPolicy
    if isinstance(config, MountainCarNR00Config):
        sigma = config.sigma
        if sigma is None:
            sigma = (X_HIGH - X_LOW) / max(1, config.n_gaussians - 1)
        features = GaussianGrid.from_bounds(
            (X_LOW,), (X_HIGH,), config.n_gaussians, dims=(0,), sigma=sigma
        )
        expert, info = teacher, {"expert": "planner", "expert_source": "planner"}
        pool = uniform_states(env, config.n_states + config.n_heldout, rng)
        values = "rollout"
    else:
        features = step_bases(config.step_width, config.seed_exact)
        with st.stage("behaviour cloning"):
            expert, info, trajectories = cloned_expert(
                env, teacher, demos=config.demos, n_episodes=config.n_demo_episodes, rng=rng
            )
        demo_obs = [t.observations for t in trajectories]
        pool = _sample_pool(
            env,
            expert,
            config.sampler,
            config.n_states + config.n_heldout,
            rng,
            config.epsilon,
            demo_obs,
        )
        values = config.values
    # One pool, split: the held-out states are never in S0.
    S0, heldout = pool[: config.n_states], pool[config.n_states :]
    judged_from = Starts.draw(env, rng, config, heldout=heldout, landscape=_positions())
    problem = Problem(
        env=env,
        features=features,
        expert=expert,
        gamma=config.gamma,
        true_reward=bump_reward if bump else true_state_reward(env),
    )
    result = run_pipeline(
        name,
        problem,
        Recovery(S0=S0, values=values, penalty=config.penalty),
        judged_from,
        Controls(n_random=config.n_random, model=model, plan_gamma=config.gamma),
        expert_info=info,
        rng=rng,
        stages=st,
    )
    metrics = result.metrics
    if bump:
        # The bump task never asks for the flag: success rates above only describe reaching it.
        # What counts is the discounted bump reward the policies collect.
        metrics["task"] = "bump"
        metrics.update(
            _bump_returns(env, expert, result, model, judged_from.reoptimized, config.gamma)
        )
    metrics["seconds"] = time.perf_counter() - t0
    metrics["stage_seconds"] = dict(st.seconds)
    res = MountainCarResult(metrics=metrics, pipeline=result, out=None)
    if out is not None:
        res.out = _write(out, config, name, env, expert, features, res)
    return res


def _bump_returns(
    env: MountainCar,
    expert: BatchedPolicy,
    result: PipelineResult,
    model: GridModel,
    starts: FloatArray,
    gamma: float,
) -> dict[str, float]:
    """Mean discounted bump reward from ``starts`` of the expert and of the policies planned
    for the recovered reward and its negation."""
    from irlkit.values import rollout_values

    feature = RewardFeature(bump_reward, 2, 1.0)
    recovered = result.fitted.reward_
    out: dict[str, float] = {}
    for key, policy in (
        ("expert_true_return", expert),
        ("reoptimized_true_return", plan(model, recovered, gamma=gamma).policy),
        ("control_negated_reoptimized_true_return", plan(model, -recovered, gamma=gamma).policy),
    ):
        out[key] = float(rollout_values(env, policy, feature, starts, gamma=gamma)[:, 0].mean())
    return out


def _write(
    out: Path,
    config: Any,
    name: str,
    env: MountainCar,
    expert: Any,
    features: FeatureMap,
    res: MountainCarResult,
) -> Path:
    fitted = res.pipeline.fitted
    pos = _positions()
    bump = isinstance(config, MountainCarNR00Config) and config.task == "bump"
    truth = paid_reward(env, bump_reward if bump else true_state_reward(env), pos)
    with run_folder(out, config, experiment=name, metrics=res.metrics) as tmp:
        figs = tmp / "figures"
        # The report's Fig. 4: the expert's value under the true reward over (x, v).
        xs = np.linspace(X_LOW, X_HIGH, 61)
        vs = np.linspace(-0.07, 0.07, 41)
        X, Vv = np.meshgrid(xs, vs)
        grid = np.column_stack([X.ravel(), Vv.ravel()])
        from irlkit.values import rollout_values

        live = ~env.is_terminal(grid)
        V = np.zeros(grid.shape[0])
        feat = RewardFeature(true_state_reward(env), 2, 1.0)
        V[live] = rollout_values(env, expert, feat, grid[live], gamma=config.gamma)[:, 0]
        plots.save_figure(
            plots.field_heatmaps(
                [("expert's value under the task's -1 per step", V.reshape(X.shape))],
                extent=(X_LOW, X_HIGH, -0.07, 0.07),
                xlabel="position",
                ylabel="velocity",
            ),
            figs / "value_function.png",
        )
        # The report's Fig. 5 / NR00's Fig. 4: recovered reward over position beside the truth.
        plots.save_figure(
            plots.line_panels(
                pos[:, 0],
                [
                    ("true reward", truth, "R(x)"),
                    (
                        f"recovered reward ({features.n_features} bases; 0 where terminal)",
                        paid_reward(env, fitted.reward_, pos),
                        "R(x)",
                    ),
                ],
                xlabel="position",
            ),
            figs / "reward.png",
        )
        write_report(
            tmp / "report.md",
            title=f"{name}: sampled-state LP IRL",
            intro=_intro(config, name),
            metrics=res.metrics,
            figures=[("value_function.png", "Expert's value"), ("reward.png", "Rewards")],
        )
    return out


def _intro(config: Any, name: str) -> str:
    if name == "mountaincar":
        return (
            "MountainCar with step bases: cells of width "
            f"{config.step_width} over position, the expert cloned from demonstrations, value "
            f"basis by {config.values}, |S0| = {config.n_states} ({config.sampler}), the LP of "
            "eq. 13 with penalty 2, and the recovered reward judged by the behaviour it produces."
        )
    return (
        f"NR00 section 4 on MountainCar, task {config.task}: {config.n_gaussians} Gaussian bases "
        f"over position, the planner's expert on a {config.planner_grid}x{config.planner_grid} "
        f"grid, |S0| = {config.n_states} uniform states, exact rollout values."
    )


__all__ = [
    "MountainCarConfig",
    "MountainCarNR00Config",
    "MountainCarResult",
    "bump_reward",
    "metrics_table",
    "run",
    "step_bases",
]
