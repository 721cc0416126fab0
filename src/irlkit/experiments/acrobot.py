"""The Acrobot experiment: the sampled-state LP with step bases over theta1 x theta2, exact
rollout values, on-policy S0, and an expert that is either the rollout expert (the planner
improved by exact lookahead, the default) or cloned from demonstrations."""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from irlkit import plots
from irlkit._io import check_free
from irlkit._run_folder import run_folder
from irlkit.envs.acrobot import Acrobot
from irlkit.envs.base import BatchedPolicy, FloatArray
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
from irlkit.experiments.report import write_report
from irlkit.features import StepGrid
from irlkit.irl.samplers import demonstration_states, on_policy_states
from irlkit.planning import GridModel
from irlkit.policies import AcrobotEnergyPolicy
from irlkit.rewards import paid_reward

__all__ = [
    "AcrobotConfig",
    "AcrobotResult",
    "angle_grid",
    "expert_phrase",
    "run",
]


@dataclass(frozen=True)
class _AcrobotFields:
    """The fields of :class:`AcrobotConfig` before the shared ones (see
    :class:`~irlkit.experiments._config.SampledConfig`)."""

    n_cells: int = 12
    values: str = "rollout"
    expert: str = "rollout"
    teacher: str = "planner"
    demos: str | None = None
    n_demo_episodes: int = 20
    sampler: str = "on-policy"
    epsilon: float = 0.0
    n_states: int = 2000
    n_heldout: int = 300
    gamma: float = 0.99
    horizon: int | None = 500
    penalty: float = 2.0
    reoptimize: bool = True


@dataclass(frozen=True)
class AcrobotConfig(SampledConfig, _AcrobotFields):
    """Settings of ``irlkit run acrobot``.

    Attributes:
        n_cells: step bases per angle over [-pi, pi] (12 gives 0.52-rad cells, about the
            report's 0.5; d = n_cells ** 2).
        values: value-basis estimator: rollout (exact), td0, td1 or gradient-mc.
        expert: ``rollout`` (default): the 21^4 planner improved by one step of exact lookahead
            (:func:`irlkit.experts.rollout_expert`, about 65 steps); ``cloned``: a network
            cloned from demonstrations (``demos``, else synthetic episodes of ``teacher``).
            The LP needs an expert whose action is best under its own values (on held-out
            states, under the task's reward, the rollout expert's mostly is; the planner's and
            its clones' often are not, and then no reward in the span explains the clone: see
            the docs' Acrobot page for the measurements and their commands). A decision of the
            rollout expert runs the planner from its three successors until the first of them
            finishes (:class:`irlkit.improve.RolloutExpert`), so the counts below are sized for
            it (nearly all of the run's time is the controls' improved policies, which a cloned
            expert runs far faster; ``stage_seconds`` in ``metrics.json`` records what a run
            took).
        teacher: whose synthetic episodes the expert is cloned from when ``expert`` is
            ``cloned`` and ``demos`` is not given: ``planner``
            (:func:`irlkit.experts.acrobot_expert`) or ``controller`` (the energy-pumping
            :class:`irlkit.policies.AcrobotEnergyPolicy`).
        demos: demonstrations to clone the expert from (a user's or a recording); needs
            ``expert="cloned"``.
        n_demo_episodes: synthetic episodes when ``demos`` is not given.
        sampler: S0 from ``on-policy`` states (the cloned expert with ``epsilon`` random actions)
            or from the ``demos``. (Uniform states over the velocity box give the trivial
            alpha = 0: the expert's choices there carry no information.)
        epsilon: random-action probability of the on-policy sampler. 0 by default: with 0.2
            the states off the expert's path, where it acts poorly, outweigh the rest and the LP
            returns alpha = 0 (the docs' Acrobot page).
        n_states, n_heldout: |S0| and the held-out states (same sampler, not in S0).
        gamma: discount of the value basis and of the improvement step. With 0.95 the
            expert's values are flat (gamma^80 is 0.017) and the LP returns alpha = 0; 0.99 keeps
            "reaching the goal sooner" visible.
        horizon: rollout horizon. Default 500, Acrobot's time limit: gamma^500 < 0.007, and
            NR00's H_eps (1146 steps at gamma 0.99) would make every decision of the improved
            policies more than twice as expensive for a tail the task never runs.
        penalty: c in p(x) = min(x, c x).
        reoptimize: also re-optimise a policy from scratch with the 4-D planner under each reward
            (the recovered one and every control), run from ``n_eval`` starts. On by default:
            it does not run the expert, so it is the controls' cheap test.
        planner_grid: nodes per dimension of that planner.
        n_eval, n_improved: start states for the re-optimised / improved policies.
        n_control: start states for each control's improved policy (10). The controls'
            improved policies seldom end before the 500-step limit, and each of their steps
            runs the rollout expert from every successor, so with that expert they dominate
            the run's time; with ``expert="cloned"`` they are cheap (e.g. 100). 0
            skips them (their ``improved_*`` are then ``None``) and leaves the controls to
            re-optimisation (``control_*_reoptimized_*``).
        n_random: random rewards in the control.
        seed: seeds everything.
    """

    planner_grid: int = 21
    n_improved: int = 100
    n_control: int = 10
    QUICK: ClassVar[dict[str, Any]] = {
        "n_cells": 6,
        "expert": "cloned",
        "reoptimize": False,
        "teacher": "controller",
        "n_states": 500,
        "n_heldout": 200,
        "n_eval": 30,
        "n_improved": 30,
        "n_control": 10,
        "n_random": 2,
        "horizon": 100,
    }

    def __post_init__(self) -> None:
        check_config(
            self,
            values=VALUE_ESTIMATORS,
            sampler=("on-policy", "demos"),
            teacher=("planner", "controller"),
            expert=("rollout", "cloned"),
        )
        if self.demos is not None and self.expert != "cloned":
            raise ValueError("demos are cloned into the expert: pass expert='cloned' with them")
        if self.sampler == "demos" and self.expert != "cloned":
            raise ValueError("sampler='demos' draws S0 from demonstrations: needs expert='cloned'")
        if self.horizon is not None and self.horizon < 1:
            raise ValueError(f"horizon must be >= 1 or None; got {self.horizon}")


@dataclass
class AcrobotResult:
    """The metrics and run folder of an Acrobot run."""

    metrics: dict[str, Any]
    pipeline: PipelineResult
    out: Path | None


def angle_grid(n: int = 73) -> tuple[FloatArray, tuple[int, int]]:
    """States on an ``n x n`` grid over (theta1, theta2), velocities 0, for landscapes."""
    t = np.linspace(-np.pi, np.pi, n)
    T1, T2 = np.meshgrid(t, t)
    states = np.column_stack([T1.ravel(), T2.ravel(), np.zeros(n * n), np.zeros(n * n)])
    return states, (n, n)


def run(config: AcrobotConfig, out: Path | None = None, *, progress: bool = False) -> AcrobotResult:
    """Run the Acrobot experiment and write its run folder."""
    from irlkit.experts import acrobot_expert

    check_free(out)  # before the work, not after it
    t0 = time.perf_counter()
    env = Acrobot()
    rng = np.random.default_rng(config.seed)
    st = Stages(progress)
    features = StepGrid.from_bounds((-np.pi, -np.pi), (np.pi, np.pi), config.n_cells, dims=(0, 1))
    teacher: BatchedPolicy | None = None
    trajectories: list[Any] = []
    if config.expert == "rollout":
        with st.stage("rollout expert (planner + exact lookahead)"):
            expert = acrobot_expert(env, kind="rollout")
            info: dict[str, Any] = {
                "expert": "rollout",
                "expert_source": "the 21^4 planner improved by one step of exact lookahead",
            }
    else:
        with st.stage(f"teacher ({config.teacher})"):
            if config.demos is None:
                teacher = (
                    acrobot_expert(env)
                    if config.teacher == "planner"
                    else AcrobotEnergyPolicy("dtheta1")
                )
        with st.stage("behaviour cloning"):
            expert, info, trajectories = cloned_expert(
                env,
                teacher,
                demos=config.demos,
                n_episodes=config.n_demo_episodes,
                rng=rng,
                teacher_name=config.teacher,
            )
    with st.stage("sampling S0 and held-out states"):
        if config.sampler == "on-policy":
            pool = on_policy_states(
                env, expert, config.n_states + config.n_heldout, rng, epsilon=config.epsilon
            )
        else:
            pool = demonstration_states(
                env, [t.observations for t in trajectories], config.n_states + config.n_heldout, rng
            )
        S0, heldout = pool[: config.n_states], pool[config.n_states :]
    model = None
    if config.reoptimize:
        with st.stage(f"planner model {config.planner_grid}^4"):
            spec = replace(env.planner, grid_shape=(config.planner_grid,) * 4)
            model = GridModel.from_spec(env, spec)  # the env's planner box, the config's grid
    landscape, shape = angle_grid()
    judged_from = Starts.draw(env, rng, config, heldout=heldout, landscape=landscape)
    problem = Problem(
        env=env,
        features=features,
        expert=expert,
        gamma=config.gamma,
        true_reward=true_state_reward(env),
        horizon=config.horizon,
    )
    result = run_pipeline(
        "acrobot",
        problem,
        Recovery(S0=S0, values=config.values, penalty=config.penalty),
        judged_from,
        Controls(n_random=config.n_random, model=model, plan_gamma=config.gamma),
        expert_info=info,
        rng=rng,
        stages=st,
    )
    metrics = result.metrics
    metrics["seconds"] = time.perf_counter() - t0
    metrics["stage_seconds"] = dict(st.seconds)
    res = AcrobotResult(metrics=metrics, pipeline=result, out=None)
    if out is not None:
        res.out = _write(out, config, env, res, landscape, shape)
    return res


def _write(
    out: Path,
    config: AcrobotConfig,
    env: Acrobot,
    res: AcrobotResult,
    landscape: FloatArray,
    shape: tuple[int, int],
) -> Path:
    fitted = res.pipeline.fitted
    m = res.metrics
    truth = paid_reward(env, true_state_reward(env), landscape).reshape(shape)
    mine = paid_reward(env, fitted.reward_, landscape).reshape(shape)

    def corr(key: str) -> str:
        v = m.get(key)
        return "undefined" if v is None else f"{v:.3f}"

    with run_folder(out, config, experiment="acrobot", metrics=m) as tmp:
        figs = tmp / "figures"
        plots.save_figure(
            plots.field_heatmaps(
                [
                    ("true reward (report's Fig. 7)", truth),
                    (
                        f"recovered (Fig. 8): Pearson {corr('pearson_true')}, "
                        f"EPIC {corr('epic_true')}",
                        mine,
                    ),
                ],
                extent=(-np.pi, np.pi, -np.pi, np.pi),
                xlabel="theta1",
                ylabel="theta2",
                suptitle="Acrobot reward landscapes (velocities 0; terminal states pay 0)",
            ),
            figs / "landscapes.png",
        )
        write_report(
            tmp / "report.md",
            title="acrobot: sampled-state LP IRL",
            intro=(
                f"Acrobot-v1 with {config.n_cells}x{config.n_cells} step bases over theta1 x "
                f"theta2, the expert {expert_phrase(m)}, value basis by "
                f"{config.values}, |S0| = {config.n_states} {config.sampler} states, gamma "
                f"{config.gamma}. A reward is judged here by the behaviour it produces on the "
                "true task, beside controls that must fail."
            ),
            metrics=m,
            figures=[("landscapes.png", "Reward landscapes")],
        )
    return out


def expert_phrase(metrics: dict[str, Any]) -> str:
    """How the report names the expert: the rollout expert, or what it was cloned from."""
    source = str(metrics.get("expert_source", "demonstrations"))
    if metrics.get("expert") == "rollout":
        return f"is {source}"
    return f"cloned from {source}"
