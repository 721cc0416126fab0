"""The shared pipeline of the sampled-state LP experiments (mountaincar, mountaincar-nr00, acrobot).

expert -> S0 -> value basis at every successor -> eq. 13 LP -> reward -> behaviour on the true
task (re-optimised by the planner, one-step improved over the expert), beside controls (the
negated reward, random rewards from the same basis) -> held-out checks, EPIC, correlations.

An experiment describes its run in frozen parts and hands them to :func:`run_pipeline`: the
:class:`Problem` (env, basis, expert, discount, horizon, true reward), the :class:`Recovery` (S0,
value estimator, penalty), the :class:`Starts` its policies are judged from and the
:class:`Controls`; the generator and the :class:`Stages` (timings, progress) are passed apart.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from irlkit._progress import piped_stage
from irlkit.envs.base import BatchedEnv, BatchedPolicy, FloatArray
from irlkit.evaluation import Behaviour, behaviour, centred_random_rewards, improved_behaviours
from irlkit.experiments._config import SampledConfig
from irlkit.experts import cloned_expert
from irlkit.features import Concat, FeatureMap
from irlkit.improve import greedy_keep_expert, tied_for_best
from irlkit.irl.lp_sampled import SampledLPIRL
from irlkit.metrics import epic_distance, pearson, spearman, state_reward_as_transition
from irlkit.planning import GridModel, plan_many
from irlkit.rewards import (
    LinearReward,
    ProjectedRewards,
    RewardFeature,
    RewardFn,
    paid_reward,
    task_state_reward,
)
from irlkit.values import successor_values

__all__ = [
    "VALUE_ESTIMATORS",
    "Controls",
    "PipelineResult",
    "Problem",
    "Recovery",
    "Stages",
    "Starts",
    "cloned_expert",
    "epic_true",
    "evaluate",
    "interval",
    "run_pipeline",
    "true_state_reward",
    "value_basis",
]

#: Names accepted by the configs' ``values`` field (``--values`` on the command line).
VALUE_ESTIMATORS = ("rollout", "td0", "td1", "gradient-mc")


#: Tie rule of the improved policies: the lowest action index, never the expert's action for
#: being the expert's (see :func:`irlkit.evaluation.improved_behaviours`).
IMPROVED_TIES: Literal["index"] = "index"


class Stages:
    """Timing of the pipeline's stages, with an optional rich progress display."""

    def __init__(self, progress: bool) -> None:
        self.progress = progress
        self.seconds: dict[str, float] = {}
        self._console: Any = None
        if progress:
            from rich.console import Console

            self._console = Console(stderr=True)

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        t0 = time.perf_counter()
        if self._console is not None:  # a spinner on a terminal, lines every few s when piped
            c = self._console
            with c.status(f"{name} ...") if c.is_terminal else piped_stage(name, c.file):
                yield
            self._console.log(f"{name}: {time.perf_counter() - t0:.1f} s")
        else:
            yield
        self.seconds[name] = time.perf_counter() - t0


#: The task's reward as a state reward (-1 until termination, 0 in terminal states).
true_state_reward = task_state_reward


def value_basis(
    env: BatchedEnv,
    expert: BatchedPolicy,
    features: FeatureMap,
    states: FloatArray,
    *,
    estimator: str,
    gamma: float,
    rng: np.random.Generator,
    n_episodes: int = 200,
    epsilon: float = 0.1,
    horizon: int | None = None,
    progress: bool = False,
) -> FloatArray:
    """``(n, A, d)`` the value basis at every successor of ``states``, by ``estimator``.

    ``rollout`` is exact for deterministic env and policy. The learned estimators (``td0``,
    ``td1`` = TD(lambda = 1), ``gradient-mc``) are fitted on ``n_episodes`` episodes of the
    expert with ``epsilon`` random actions from the start distribution, then predict at the
    successors; terminating successors are worth 0.
    """
    from irlkit.values import TD0, GradientMC, TDLambda, collect_transitions

    if estimator == "rollout":
        return successor_values(
            env, expert, features, states, gamma=gamma, horizon=horizon, progress=progress
        )
    if estimator not in VALUE_ESTIMATORS:
        raise ValueError(f"values must be one of {VALUE_ESTIMATORS}; got {estimator!r}")
    from irlkit.policies import EpsilonGreedy

    behaviour_policy = EpsilonGreedy(expert, epsilon, env.n_actions, rng) if epsilon else expert
    transitions = collect_transitions(env, behaviour_policy, rng, n_episodes)
    model: Any
    if estimator == "td0":
        model = TD0(features, gamma=gamma, sweeps=5)
    elif estimator == "td1":
        model = TDLambda(features, gamma=gamma, lam=1.0, sweeps=5)
    else:
        model = GradientMC(features, gamma=gamma, sweeps=5)
    model.fit(transitions)
    n, A, d = states.shape[0], env.n_actions, features.n_features
    rows = np.repeat(states, A, axis=0)
    actions = np.tile(np.arange(A, dtype=np.int64), n)
    res = env.step(rows, actions, rng)
    values = np.where(res.terminated[:, None], 0.0, model.predict(res.next_states))
    return np.asarray(values, dtype=np.float64).reshape(n, A, d)


@dataclass(frozen=True)
class Problem:
    """The task a sampled-LP experiment poses: the env, the reward basis, the expert whose
    behaviour is explained, the discount and rollout horizon of its values, and the task's own
    reward (what a recovered reward is compared with)."""

    env: BatchedEnv
    features: FeatureMap
    expert: BatchedPolicy
    gamma: float
    true_reward: RewardFn
    horizon: int | None = None


@dataclass(frozen=True)
class Starts:
    """The states a recovered reward is judged from.

    Attributes:
        heldout: states of the LP's sampler that are not in S0 (the held-out checks).
        improved: starts of the recovered reward's one-step-improved policy.
        control: starts of each control's improved policy (none: the controls are judged by
            re-optimisation only).
        reoptimized: starts of the expert and of the re-optimised policies.
        landscape: states the recovered and the true reward are correlated on.
    """

    heldout: FloatArray
    improved: FloatArray
    control: FloatArray
    reoptimized: FloatArray
    landscape: FloatArray

    @classmethod
    def draw(
        cls,
        env: BatchedEnv,
        rng: np.random.Generator,
        config: SampledConfig,
        *,
        heldout: FloatArray,
        landscape: FloatArray,
    ) -> Starts:
        """One draw of ``env``'s start distribution, sized for the largest of the config's
        ``n_improved``, ``n_control`` and ``n_eval``; each start set is a prefix of it, so the
        policies judged side by side start from the same states."""
        starts = env.reset(rng, max(config.n_eval, config.n_improved, config.n_control))
        return cls(
            heldout=heldout,
            improved=starts[: config.n_improved],
            control=starts[: config.n_control],
            reoptimized=starts[: config.n_eval],
            landscape=landscape,
        )


@dataclass(frozen=True)
class Controls:
    """What a recovered reward is judged against and with: ``n_random`` centred random rewards
    of the same basis (and its negation, always), and the planner ``model`` that re-optimises a
    policy under every reward at discount ``plan_gamma`` (none: no re-optimised policies)."""

    n_random: int
    model: GridModel | None
    plan_gamma: float


def evaluate(
    problem: Problem,
    fitted: SampledLPIRL,
    starts: Starts,
    controls: Controls,
    *,
    rng: np.random.Generator,
    stages: Stages,
) -> dict[str, Any]:
    """Every metric of a recovered reward (the keys: ``docs/metrics.md``).

    The improved policies of the recovered reward (from ``starts.improved``), its negation and
    the random rewards (from ``starts.control``) run as one batch; with a planner model, each
    reward is also re-optimised and run from ``starts.reoptimized``
    (:func:`_reoptimized_metrics`); then :func:`_heldout_metrics`, EPIC and correlations.
    """
    env, expert, features = problem.env, problem.expert, problem.features
    n_random, recovered = controls.n_random, fitted.reward_
    gamma, true_reward = problem.gamma, problem.true_reward
    seed = int(rng.integers(2**31))
    # The random controls are centred (no constant left; see centred_random_rewards): uniform
    # weights over step bases are mostly "every step costs" or "every step pays", not nulls.
    box = rng.uniform(env.state_low, env.state_high, size=(4096, env.state_dim))
    box = box[~np.asarray(env.is_terminal(box), dtype=bool)]
    randoms = centred_random_rewards(features, n_random, rng, box)
    rewards: list[LinearReward] = [recovered, -recovered, *randoms]
    names = ["", "control_negated_", *[f"control_random{i}_" for i in range(n_random)]]
    # With no control starts only the recovered reward's improved policy is run (the controls'
    # improved_* are then None): an expensive expert can still be judged by re-optimisation.
    n_imp = len(rewards) if starts.control.shape[0] else 1
    with stages.stage(f"improved policies of {n_imp} rewards"):
        alphas = np.stack([r.alpha for r in rewards[:n_imp]])
        imp = improved_behaviours(
            env, expert, features, alphas, [starts.improved] + [starts.control] * (n_imp - 1),
            gamma=gamma, horizon=problem.horizon, seed=seed, ties=IMPROVED_TIES,
        )  # fmt: skip
    out: dict[str, Any] = {"improved_ties": IMPROVED_TIES}
    for i, name in enumerate(names):
        out.update(_behaviour_metrics(name, "improved", imp[i] if i < n_imp else None))
    reopt, reoptimized = _reoptimized_metrics(
        env, rewards, names, starts.reoptimized, controls, seed=seed, stages=stages
    )
    out.update(reopt)
    # the random controls' success rates and lengths as their mean and their list
    for key in [
        f"{k}_{q}" for k in ("improved", "reoptimized") for q in ("success_rate", "mean_length")
    ]:
        each = [out.pop(f"control_random{i}_{key}") for i in range(n_random)]
        each = [v for v in each if v is not None]
        out[f"control_random_{key}"] = float(np.mean(each)) if each else None
        out[f"control_random_{key}_each"] = each
    with stages.stage("held-out checks"):
        out.update(_heldout_metrics(problem, recovered, starts.heldout, reoptimized, rng=rng))
    with stages.stage("EPIC and correlations"):
        out["epic_true"] = epic_true(env, recovered, true_reward, gamma=gamma, rng=rng)
        truth = paid_reward(env, true_reward, starts.landscape)
        mine = paid_reward(env, recovered, starts.landscape)
        out["pearson_true"] = pearson(mine, truth)
        out["spearman_true"] = spearman(mine, truth)
    return out


def _behaviour_metrics(name: str, kind: str, b: Behaviour | None) -> dict[str, Any]:
    """The ``{name}{kind}_*`` metrics of the behaviour ``b`` (None: not run): success rate and
    mean length, and for the rewards of :data:`WITH_INTERVAL` the episodes and the interval."""
    out: dict[str, Any] = {
        f"{name}{kind}_success_rate": None if b is None else b.success_rate,
        f"{name}{kind}_mean_length": None if b is None else b.mean_length,
    }
    if name in WITH_INTERVAL:
        out[f"{name}{kind}_episodes"] = 0 if b is None else b.n_episodes
        out[f"{name}{kind}_success_interval"] = None if b is None else interval(b)
    return out


def _reoptimized_metrics(
    env: BatchedEnv,
    rewards: list[LinearReward],
    names: list[str],
    starts: FloatArray,
    controls: Controls,
    *,
    seed: int,
    stages: Stages,
) -> tuple[dict[str, Any], BatchedPolicy | None]:
    """``(the {name}reoptimized_* metrics of every reward, the recovered reward's re-optimised
    policy)``: each reward's value iteration on ``controls.model`` (in threads), its policy run
    from ``starts (B, state_dim)``; without a model, None everywhere (and no policy)."""
    out: dict[str, Any] = {}
    if controls.model is None:
        for name in names:
            out.update(_behaviour_metrics(name, "reoptimized", None))
        return out, None
    with stages.stage(f"value iteration of {len(rewards)} rewards"):
        plans = plan_many(controls.model, rewards, gamma=controls.plan_gamma)
    reoptimized: BatchedPolicy | None = None
    for k, name in enumerate(names):
        with stages.stage(f"re-optimised policy ({name or 'recovered'})"):
            policy = plans[k].policy
            b = behaviour(env, policy, starts, seed=seed)
        if not name:
            reoptimized = policy
        out.update(_behaviour_metrics(name, "reoptimized", b))
    return out, reoptimized


def _heldout_metrics(
    problem: Problem,
    recovered: LinearReward,
    heldout: FloatArray,
    reoptimized: BatchedPolicy | None,
    *,
    rng: np.random.Generator,
) -> dict[str, Any]:
    """The held-out checks at ``heldout (B, state_dim)``: how often the recovered reward's
    improved policy keeps the expert's action (ties allowed, and strictly), the same under the
    true reward, and the re-optimised policy's agreement with the expert."""
    env, expert, features = problem.env, problem.expert, problem.features
    out: dict[str, Any] = {}
    expert_actions = expert(heldout)
    # One rollout batch values the recovered reward and the true one at every successor.
    both = Concat(
        (
            ProjectedRewards(features, recovered.alpha[None, :]),
            RewardFeature(problem.true_reward, env.state_dim, float(features.max_abs)),
        )
    )
    succ = successor_values(
        env, expert, both, heldout, gamma=problem.gamma, horizon=problem.horizon, rng=rng
    )
    q = succ[:, :, 0]
    chosen = greedy_keep_expert(q, expert_actions)
    # The improved policy keeps the expert's action exactly where every margin is >= 0.
    out["heldout_constraint_satisfaction"] = float(np.mean(chosen == expert_actions))
    # The same test under the true reward: how near optimal the expert is in the sense the
    # LP's constraints ask. Where it is low, a reward that explains the expert's choices
    # must differ from the task's, and improving on the expert under it misleads.
    out["expert_true_reward_satisfaction"] = float(
        np.mean(greedy_keep_expert(succ[:, :, 1], expert_actions) == expert_actions)
    )
    # Ties satisfy the constraints too (alpha = 0 satisfies them everywhere); the strict
    # share counts only states where the expert's action is better than every other.
    tied = tied_for_best(q)
    alone = tied[np.arange(q.shape[0]), expert_actions] & (tied.sum(axis=1) == 1)
    out["heldout_strict_satisfaction"] = float(np.mean(alone))
    out["policy_agreement_reoptimized"] = (
        float(np.mean(reoptimized(heldout) == expert_actions)) if reoptimized is not None else None
    )
    out["policy_agreement"] = (
        out["policy_agreement_reoptimized"]
        if out["policy_agreement_reoptimized"] is not None
        else out["heldout_constraint_satisfaction"]
    )
    out["n_heldout"] = int(heldout.shape[0])
    return out


#: The confidence level of the ``*_success_interval`` metrics (Wilson score intervals).
SUCCESS_LEVEL = 0.95
#: The rewards whose success rates get an interval and an episode count: the recovered reward
#: and its negation (the random control is a mean over draws).
WITH_INTERVAL = ("", "control_negated_")


def interval(b: Behaviour) -> list[float]:
    """``[low, high]``: the Wilson interval of ``b``'s success rate at :data:`SUCCESS_LEVEL`."""
    return list(b.success_interval(SUCCESS_LEVEL))


def epic_true(
    env: BatchedEnv,
    reward: RewardFn,
    true_reward: RewardFn,
    *,
    gamma: float,
    rng: np.random.Generator,
    n_transitions: int = 2000,
    n_samples: int = 256,
) -> float | None:
    """EPIC distance between ``reward`` and ``true_reward``.

    Coverage distribution: ``s`` uniform over the env's state box (terminal states included),
    ``a`` uniform, ``s' = next(s, a)`` (``s' = s`` when ``s`` is terminal: absorbing); ``D_S``
    uniform over the box and ``D_A`` uniform. Both rewards are taken as the MDP pays them: ``R(s)``
    for a non-terminal ``s`` and 0 in a terminal one.
    """
    lo, hi = env.state_low, env.state_high
    s = rng.uniform(lo, hi, size=(n_transitions, env.state_dim))
    a = rng.integers(0, env.n_actions, size=n_transitions)
    term = env.is_terminal(s)
    s_next = np.where(term[:, None], s, env.step(s, a, rng).next_states)

    def paid(fn: RewardFn) -> RewardFn:
        return lambda x: np.where(env.is_terminal(x), 0.0, fn(x))

    return epic_distance(
        state_reward_as_transition(paid(reward)),
        state_reward_as_transition(paid(true_reward)),
        s,
        a,
        s_next,
        gamma=gamma,
        state_samples=rng.uniform(lo, hi, size=(n_samples, env.state_dim)),
        next_state_samples=rng.uniform(lo, hi, size=(n_samples, env.state_dim)),
        action_samples=rng.integers(0, env.n_actions, size=n_samples),
    )


@dataclass(frozen=True)
class Recovery:
    """How the reward is recovered: the LP of eq. 13 (penalty ``penalty``) on the value basis
    at the states ``S0``, estimated by ``values`` (one of :data:`VALUE_ESTIMATORS`)."""

    S0: FloatArray
    values: str
    penalty: float


@dataclass
class PipelineResult:
    """The fitted estimator and the flat metrics of one run."""

    fitted: SampledLPIRL
    metrics: dict[str, Any]


def run_pipeline(
    name: str,
    problem: Problem,
    recovery: Recovery,
    starts: Starts,
    controls: Controls,
    *,
    expert_info: dict[str, Any],
    rng: np.random.Generator,
    stages: Stages,
) -> PipelineResult:
    """Value basis, LP, and every metric of experiment ``name`` (``expert_info`` describes the
    expert in the metrics)."""
    env, expert, S0 = problem.env, problem.expert, recovery.S0
    with stages.stage(f"value basis ({recovery.values}) at {S0.shape[0]} states"):
        succ = value_basis(
            env,
            expert,
            problem.features,
            S0,
            estimator=recovery.values,
            gamma=problem.gamma,
            rng=rng,
            horizon=problem.horizon,
            progress=stages.progress,
        )
    with stages.stage("LP (eq. 13)"):
        fitted = SampledLPIRL(gamma=problem.gamma, penalty=recovery.penalty).fit_values(
            succ, expert(S0), problem.features
        )
    with stages.stage("expert on the true task"):
        eb = behaviour(env, expert, starts.reoptimized)
    metrics: dict[str, Any] = {
        "experiment": name,
        "expert_success_rate": eb.success_rate,
        "expert_success_interval": interval(eb),
        "expert_mean_length": eb.mean_length,
        "lp_objective": fitted.result_.objective,
        "lp_max_violation": fitted.result_.max_violation,
        "lp_status": fitted.result_.status,
        "lp_solver": fitted.solver,
        "lp_relative_gap": (
            fitted.result_.certificate.relative_gap
            if fitted.result_.certificate is not None
            else None
        ),
        "n_states": fitted.result_.n_states_used,
        "n_states_dropped": fitted.result_.n_states_dropped,
        "n_rows": fitted.result_.n_rows,
        "n_features": problem.features.n_features,
        "s0_constraint_satisfaction": fitted.result_.satisfied_fraction,
        "alpha": fitted.alpha_.tolist(),
        # alpha = 0 is always feasible with objective 0: the LP found no reward in the span
        # under which the expert's choices are better than the alternatives overall.
        "lp_trivial": bool(np.all(np.abs(fitted.alpha_) <= 1e-9)),
        "degenerate": fitted.degenerate_,  # the estimator's own flag (alpha = 0)
        **expert_info,
    }
    metrics.update(evaluate(problem, fitted, starts, controls, rng=rng, stages=stages))
    return PipelineResult(fitted=fitted, metrics=metrics)
