"""``irlkit run gym ENV_ID``: the sampled-state LP on any state-settable Gymnasium env.

The env comes through :func:`irlkit.envs.from_gymnasium` (continuous actions discretised). The
expert is cloned from the user's demonstrations (``demos``), or is the planner itself for the
env's own reward. Step bases over two state dimensions, exact rollout values of the expert at
every successor of on-policy states, the eq. 13 LP; then each reward (the recovered one, its
negation, and centred random rewards from the same basis) is re-optimised by the planner and
run on the true task from the same starts. The recovered reward works when its policy's true
return clearly beats its controls'.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from irlkit import plots
from irlkit._io import check_free
from irlkit._run_folder import run_folder
from irlkit.envs.base import BatchedEnv, FloatArray
from irlkit.envs.gymnasium_adapter import GymnasiumEnv, from_gymnasium
from irlkit.evaluation import behaviour, centred_random_rewards
from irlkit.experiments._config import QuickConfig
from irlkit.experiments._sampled import Stages, cloned_expert, epic_true, interval
from irlkit.experiments.report import write_report
from irlkit.features import StepGrid
from irlkit.irl.lp_sampled import SampledLPIRL
from irlkit.irl.samplers import on_policy_states
from irlkit.metrics import pearson, spearman
from irlkit.planning import GridModel, plan
from irlkit.rewards import LinearReward, paid_reward, task_state_reward
from irlkit.values import successor_values

__all__ = ["GymConfig", "GymResult", "PeriodicSteps", "run"]


@dataclass(frozen=True)
class GymConfig(QuickConfig):
    """Settings of ``irlkit run gym``.

    Attributes:
        env_id: a Gymnasium id whose state can be set (e.g. CartPole-v1, Pendulum-v1).
        demos: demonstrations to clone the expert from (npz or Minari); without them the expert
            is the planner for the env's own reward.
        n_levels: values of each continuous action dimension (Pendulum's torque).
        feature_dims: the two state dimensions the step bases cover (default: the env's
            preset, else the first two).
        n_cells: step bases per covered dimension (d = n_cells ** 2).
        n_states, n_heldout: |S0| and held-out states, on-policy (the expert, ``epsilon``
            random actions).
        epsilon: random-action probability of the on-policy sampler.
        gamma: discount of the value basis, the LP and the planner.
        horizon: rollout horizon (default: the env's time limit).
        penalty: c in p(x) = min(x, c x).
        planner_grid: nodes per state dimension of the planner (default: the env's preset).
        n_eval: start states of every re-optimised policy and of the expert.
        n_random: random rewards in the control.
        seed: seeds everything.
    """

    QUICK: ClassVar[dict[str, Any]] = {
        "n_cells": 4,
        "n_states": 60,
        "n_heldout": 20,
        "n_eval": 10,
        "n_random": 2,
        "horizon": 60,
    }

    env_id: str = "CartPole-v1"
    demos: str | None = None
    n_levels: int = 5
    feature_dims: tuple[int, ...] | None = None
    n_cells: int = 8
    n_states: int = 300
    n_heldout: int = 100
    epsilon: float = 0.1
    gamma: float = 0.99
    horizon: int | None = None
    penalty: float = 2.0
    planner_grid: tuple[int, ...] | None = None
    n_eval: int = 100
    n_random: int = 5
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("n_levels", "n_cells", "n_states", "n_heldout", "n_eval"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1; got {getattr(self, name)}")
        if self.n_random < 0:
            raise ValueError(f"n_random must be >= 0; got {self.n_random}")
        if not 0.0 < self.gamma < 1.0:
            raise ValueError(f"gamma must be in (0, 1); got {self.gamma}")
        if not 0.0 <= self.epsilon <= 1.0:
            raise ValueError(f"epsilon must be in [0, 1]; got {self.epsilon}")
        if self.horizon is not None and self.horizon < 1:
            raise ValueError(f"horizon must be >= 1 or None; got {self.horizon}")
        for name in ("feature_dims", "planner_grid"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, tuple(int(v) for v in value))


@dataclass(frozen=True, eq=False)
class PeriodicSteps:
    """Step bases over state dimensions where the angles are first wrapped into their box.

    A Gymnasium pendulum's angle is unbounded (it counts full turns); its reward is periodic,
    and so are these features.
    """

    steps: StepGrid
    low: FloatArray
    high: FloatArray
    periodic: np.ndarray

    @property
    def n_features(self) -> int:
        return self.steps.n_features

    @property
    def dims(self) -> tuple[int, ...]:
        return self.steps.dims

    @property
    def names(self) -> tuple[str, ...]:
        return self.steps.names

    @property
    def max_abs(self) -> float:
        return self.steps.max_abs

    def __call__(self, states: FloatArray) -> FloatArray:
        x = np.array(states, dtype=np.float64)
        span = self.high - self.low
        wrapped = self.low + np.mod(x - self.low, span)
        x = np.where(self.periodic, wrapped, x)
        return self.steps(x)


@dataclass
class GymResult:
    """The metrics, fitted estimator and run folder of a ``gym`` run."""

    metrics: dict[str, Any]
    fitted: SampledLPIRL
    out: Path | None


#: The state dimensions the step bases cover by default, per Gymnasium id.
FEATURE_DIMS: dict[str, tuple[int, int]] = {"CartPole-v1": (0, 2), "Pendulum-v1": (0, 1)}


def _features(env: GymnasiumEnv, config: GymConfig) -> PeriodicSteps:
    dims = config.feature_dims or FEATURE_DIMS.get(env.gym_id or "", (0, min(1, env.state_dim - 1)))
    if any(not 0 <= d < env.state_dim for d in dims) or len(set(dims)) != len(dims):
        raise ValueError(f"feature_dims {dims} are not distinct dimensions of {env.state_dim}")
    lo, hi = env.state_low[list(dims)], env.state_high[list(dims)]
    steps = StepGrid.from_bounds(lo, hi, config.n_cells, dims=dims)
    return PeriodicSteps(steps, env.state_low, env.state_high, env.periodic)


def _landscape(env: BatchedEnv, dims: tuple[int, ...], n: int = 61) -> tuple[FloatArray, Any]:
    lo, hi = env.state_low, env.state_high
    axes = [np.linspace(lo[d], hi[d], n) for d in dims[:2]]
    A, B = np.meshgrid(*axes)
    states = np.zeros((n * n, env.state_dim))
    states[:, dims[0]] = A.ravel()
    if len(dims) > 1:
        states[:, dims[1]] = B.ravel()
    return states, (n, n)


def _reoptimized(
    env: GymnasiumEnv,
    model: GridModel,
    features: PeriodicSteps,
    config: GymConfig,
    rng: np.random.Generator,
    starts: FloatArray,
    seed: int,
    recovered: LinearReward,
    st: Stages,
    metrics: dict[str, Any],
) -> Any:
    """The recovered reward and its controls (its negation, centred random rewards)
    re-optimised by the planner and run on the true task, into ``metrics``; returns the
    recovered reward's policy."""
    # The random controls are centred (no constant left; see centred_random_rewards): uniform
    # weights over step bases are mostly "every step costs" or "every step pays", not nulls.
    box = rng.uniform(env.state_low, env.state_high, size=(4096, env.state_dim))
    box = box[~np.asarray(env.is_terminal(box), dtype=bool)]
    rewards: list[LinearReward] = [
        recovered,
        -recovered,
        *centred_random_rewards(features, config.n_random, rng, box),
    ]
    names = ["", "control_negated_", *[f"control_random{i}_" for i in range(config.n_random)]]
    reoptimized: Any = None
    for name, r in zip(names, rewards, strict=True):
        with st.stage(f"re-optimised policy ({name or 'recovered'})"):
            policy = plan(model, r, gamma=config.gamma).policy
            b = behaviour(env, policy, starts, seed=seed)
        if not name:
            reoptimized = policy
        metrics[f"{name}reoptimized_mean_return"] = b.mean_return
        metrics[f"{name}reoptimized_mean_length"] = b.mean_length
        metrics[f"{name}reoptimized_success_rate"] = b.success_rate
        if name in ("", "control_negated_"):
            metrics[f"{name}reoptimized_episodes"] = b.n_episodes
            metrics[f"{name}reoptimized_success_interval"] = interval(b)
    for key in ("mean_return", "mean_length", "success_rate"):
        each = [metrics.pop(f"control_random{i}_reoptimized_{key}") for i in range(config.n_random)]
        metrics[f"control_random_reoptimized_{key}"] = float(np.mean(each)) if each else None
        metrics[f"control_random_reoptimized_{key}_each"] = each
    return reoptimized


def run(config: GymConfig, out: Path | None = None, *, progress: bool = False) -> GymResult:
    """Run the experiment and, with ``out``, write its run folder."""
    check_free(out)
    t0 = time.perf_counter()
    env = from_gymnasium(config.env_id, n_levels=config.n_levels)
    rng = np.random.default_rng(config.seed)
    st = Stages(progress)
    features = _features(env, config)
    preset: Any = env.planner_defaults.get("grid_shape", ())
    grid = config.planner_grid or tuple(int(g) for g in preset)
    if len(grid) != env.state_dim:
        raise ValueError(
            f"{config.env_id}: planner_grid needs {env.state_dim} entries (no preset); got {grid}"
        )
    horizon = config.horizon or env.max_episode_steps
    with st.stage(f"planner model {'x'.join(map(str, grid))}"):
        model = GridModel.build(env, grid)
    if config.demos is None:
        with st.stage("planner expert"):
            expert: Any = plan(model, "task", gamma=config.gamma).policy
        info: dict[str, Any] = {"expert": "planner", "expert_source": "the planner (env reward)"}
    else:
        with st.stage("behaviour cloning"):
            expert, info, _ = cloned_expert(env, None, demos=config.demos, n_episodes=0, rng=rng)
    with st.stage("sampling S0 and held-out states"):
        pool = on_policy_states(
            env, expert, config.n_states + config.n_heldout, rng, epsilon=config.epsilon
        )
        S0, heldout = pool[: config.n_states], pool[config.n_states :]
    with st.stage(f"value basis (rollout) at {S0.shape[0]} states"):
        succ = successor_values(
            env, expert, features, S0, gamma=config.gamma, horizon=horizon, progress=progress
        )
    with st.stage("LP (eq. 13)"):
        fitted = SampledLPIRL(gamma=config.gamma, penalty=config.penalty).fit_values(
            succ, expert(S0), features
        )
    starts = env.reset(rng, config.n_eval)
    seed = int(rng.integers(2**31))
    with st.stage("expert on the true task"):
        eb = behaviour(env, expert, starts, seed=seed)
    recovered = fitted.reward_
    metrics: dict[str, Any] = {
        "experiment": "gym",
        "env_id": config.env_id,
        "n_actions": env.n_actions,
        **info,
        "expert_mean_return": eb.mean_return,
        "expert_mean_length": eb.mean_length,
        "expert_success_rate": eb.success_rate,
        "lp_objective": fitted.result_.objective,
        "lp_status": fitted.result_.status,
        "lp_max_violation": fitted.result_.max_violation,
        "n_states": fitted.result_.n_states_used,
        "n_features": features.n_features,
        "s0_constraint_satisfaction": fitted.result_.satisfied_fraction,
        "alpha": fitted.alpha_.tolist(),
        "lp_trivial": bool(np.all(np.abs(fitted.alpha_) <= 1e-9)),
        "degenerate": fitted.degenerate_,  # the estimator's own flag (alpha = 0)
        "control_random_kind": "centred",
    }
    reoptimized = _reoptimized(
        env, model, features, config, rng, starts, seed, recovered, st, metrics
    )
    truth = task_state_reward(env)
    with st.stage("held-out agreement, EPIC and correlations"):
        metrics["policy_agreement_reoptimized"] = float(
            np.mean(reoptimized(heldout) == expert(heldout))
        )
        # EPIC evaluates the rewards on ~10^6 states: the env's reward there is read off the
        # planner's grid (its step reward at the nodes, mean over actions, interpolated), not
        # stepped state by state.
        node_reward = np.where(
            model.terminal_nodes is not None and model.terminal_nodes,
            0.0,
            model.step_reward.mean(axis=0),
        )

        def grid_truth(x: FloatArray) -> FloatArray:
            return model.grid.interpolate(node_reward, x)

        metrics["epic_true"] = epic_true(env, recovered, grid_truth, gamma=config.gamma, rng=rng)
        landscape, _ = _landscape(env, features.dims)
        metrics["pearson_true"] = pearson(
            paid_reward(env, recovered, landscape), paid_reward(env, truth, landscape)
        )
        metrics["spearman_true"] = spearman(
            paid_reward(env, recovered, landscape), paid_reward(env, truth, landscape)
        )
    metrics["seconds"] = time.perf_counter() - t0
    metrics["stage_seconds"] = dict(st.seconds)
    res = GymResult(metrics=metrics, fitted=fitted, out=None)
    if out is not None:
        res.out = _write(out, config, env, res, features)
    return res


def _write(
    out: Path, config: GymConfig, env: GymnasiumEnv, res: GymResult, features: PeriodicSteps
) -> Path:
    dims = features.dims
    landscape, shape = _landscape(env, dims)
    truth = paid_reward(env, task_state_reward(env), landscape).reshape(shape)
    mine = paid_reward(env, res.fitted.reward_, landscape).reshape(shape)
    lo, hi = env.state_low, env.state_high
    m = res.metrics
    with run_folder(out, config, experiment="gym", metrics=m) as tmp:
        figs = tmp / "figures"
        plots.save_figure(
            plots.field_heatmaps(
                [("the env's reward (mean over actions)", truth), ("recovered", mine)],
                extent=(lo[dims[0]], hi[dims[0]], lo[dims[1]], hi[dims[1]]),
                xlabel=f"state[{dims[0]}]",
                ylabel=f"state[{dims[1]}]",
                suptitle=f"{config.env_id} reward landscapes (other state dimensions 0)",
            ),
            figs / "landscapes.png",
        )
        write_report(
            tmp / "report.md",
            title=f"gym {config.env_id}: sampled-state LP IRL",
            intro=(
                f"{config.env_id} through irlkit's Gymnasium adapter ({env.n_actions} actions), "
                f"{config.n_cells}x{config.n_cells} step bases over state dimensions {dims}, the "
                f"expert {m['expert_source']}, |S0| = {config.n_states} on-policy states, gamma "
                f"{config.gamma}. Each reward is re-optimised by the planner and judged by the "
                "env's own return from the same starts."
            ),
            metrics=m,
            figures=[("landscapes.png", "Reward landscapes")],
        )
    return out
