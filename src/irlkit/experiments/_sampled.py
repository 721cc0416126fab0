"""The shared pipeline of the sampled-state LP experiments (mountaincar, mountaincar-nr00, acrobot).

expert -> S0 -> value basis at every successor -> eq. 13 LP -> reward -> behaviour on the true
task (re-optimised by the planner, one-step improved over the expert), beside controls (the
negated reward, random rewards from the same basis) -> held-out checks, EPIC, correlations.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from irlkit.envs.base import BatchedEnv, BatchedPolicy, FloatArray
from irlkit.evaluation import Behaviour, behaviour, centred_random_rewards, improved_behaviours
from irlkit.features import Concat, FeatureMap
from irlkit.improve import TIE_RTOL, greedy_keep_expert
from irlkit.irl.lp_sampled import SampledLPIRL
from irlkit.metrics import epic_distance, pearson, spearman, state_reward_as_transition
from irlkit.planning import GridModel, plan
from irlkit.rewards import (
    LinearReward,
    ProjectedRewards,
    RewardFeature,
    RewardFn,
    paid_reward,
    task_state_reward,
)
from irlkit.values import successor_values

#: Names accepted by the configs' ``values`` field (``--values`` on the command line).
VALUE_ESTIMATORS = ("rollout", "td0", "td1", "gradient-mc")


#: Count fields of the experiment configs that must be at least 1.
COUNT_FIELDS = (
    "n_states",
    "n_heldout",
    "n_eval",
    "n_improved",
    "n_control",
    "n_demo_episodes",
    "n_cells",
    "n_gaussians",
)


#: Tie rule of the improved policies: the lowest action index, never the expert's action for
#: being the expert's (see :func:`irlkit.evaluation.improved_behaviours`).
IMPROVED_TIES: Literal["index"] = "index"

#: Count fields that may be 0: no control starts skips the controls' improved policies.
ZERO_ALLOWED = ("n_control",)


def check_config(config: Any, **choices: tuple[str, ...]) -> None:
    """Validate an experiment config: every count field it has is >= 1 (``n_control`` >= 0),
    and each field named in ``choices`` holds one of its allowed values (``ValueError`` naming
    the field otherwise)."""
    for name in COUNT_FIELDS:
        value = getattr(config, name, None)
        least = 0 if name in ZERO_ALLOWED else 1
        if value is not None and value < least:
            raise ValueError(f"{name} must be >= {least}; got {value}")
    for name, allowed in choices.items():
        value = getattr(config, name)
        if value not in allowed:
            raise ValueError(f"{name} must be one of {', '.join(allowed)}; got {value!r}")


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
        if self._console is not None:
            with self._console.status(f"{name} ..."):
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


def evaluate(
    env: BatchedEnv,
    expert: BatchedPolicy,
    fitted: SampledLPIRL,
    features: FeatureMap,
    *,
    gamma: float,
    rng: np.random.Generator,
    heldout: FloatArray,
    improved_starts: FloatArray,
    control_starts: FloatArray,
    reoptimized_starts: FloatArray,
    model: GridModel | None,
    plan_gamma: float,
    n_random: int,
    landscape_states: FloatArray,
    stages: Stages,
    true_reward: RewardFn,
    horizon: int | None = None,
) -> dict[str, Any]:
    """Every metric of a recovered reward (see the README's metrics table).

    The improved policies of the recovered reward (from ``improved_starts``), its negation and
    ``n_random`` random rewards (from ``control_starts``) run as one batch; with a planner
    ``model``, each reward is also re-optimised and run from ``reoptimized_starts``.
    """
    recovered = fitted.reward_
    seed = int(rng.integers(2**31))
    # The random controls are centred (no constant left; see centred_random_rewards): uniform
    # weights over step bases are mostly "every step costs" or "every step pays", not nulls.
    box = rng.uniform(env.state_low, env.state_high, size=(4096, env.state_dim))
    box = box[~np.asarray(env.is_terminal(box), dtype=bool)]
    randoms = centred_random_rewards(features, n_random, rng, box)
    rewards: list[LinearReward] = [recovered, -recovered, *randoms]
    names = ["", "control_negated_", *[f"control_random{i}_" for i in range(n_random)]]
    out: dict[str, Any] = {}
    # With no control starts only the recovered reward's improved policy is run (the controls'
    # improved_* are then None): an expensive expert can still be judged by re-optimisation.
    n_imp = len(rewards) if control_starts.shape[0] else 1
    with stages.stage(f"improved policies of {n_imp} rewards"):
        imp = improved_behaviours(
            env,
            expert,
            features,
            np.stack([r.alpha for r in rewards[:n_imp]]),
            [improved_starts] + [control_starts] * (n_imp - 1),
            gamma=gamma,
            horizon=horizon,
            seed=seed,
            ties=IMPROVED_TIES,
        )
    out["improved_ties"] = IMPROVED_TIES
    for i, name in enumerate(names):
        b = imp[i] if i < n_imp else None
        out[f"{name}improved_success_rate"] = None if b is None else b.success_rate
        out[f"{name}improved_mean_length"] = None if b is None else b.mean_length
        if name in WITH_INTERVAL:
            out[f"{name}improved_episodes"] = 0 if b is None else b.n_episodes
            out[f"{name}improved_success_interval"] = None if b is None else interval(b)
    reoptimized: BatchedPolicy | None = None
    for name, r in zip(names, rewards, strict=True):
        if model is None:
            out[f"{name}reoptimized_success_rate"] = None
            out[f"{name}reoptimized_mean_length"] = None
            if name in WITH_INTERVAL:
                out[f"{name}reoptimized_episodes"] = 0
                out[f"{name}reoptimized_success_interval"] = None
            continue
        with stages.stage(f"re-optimised policy ({name or 'recovered'})"):
            policy = plan(model, r, gamma=plan_gamma).policy
            b = behaviour(env, policy, reoptimized_starts, seed=seed)
        if not name:
            reoptimized = policy
        out[f"{name}reoptimized_success_rate"] = b.success_rate
        out[f"{name}reoptimized_mean_length"] = b.mean_length
        if name in WITH_INTERVAL:
            out[f"{name}reoptimized_episodes"] = b.n_episodes
            out[f"{name}reoptimized_success_interval"] = interval(b)
    for key in (
        "improved_success_rate",
        "improved_mean_length",
        "reoptimized_success_rate",
        "reoptimized_mean_length",
    ):
        each = [out.pop(f"control_random{i}_{key}") for i in range(n_random)]
        each = [v for v in each if v is not None]
        out[f"control_random_{key}"] = float(np.mean(each)) if each else None
        out[f"control_random_{key}_each"] = each

    with stages.stage("held-out checks"):
        expert_actions = expert(heldout)
        # One rollout batch values the recovered reward and the true one at every successor.
        both = Concat(
            (
                ProjectedRewards(features, recovered.alpha[None, :]),
                RewardFeature(true_reward, env.state_dim, float(features.max_abs)),
            )
        )
        succ = successor_values(env, expert, both, heldout, gamma=gamma, horizon=horizon, rng=rng)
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
        others = q.copy()
        others[np.arange(q.shape[0]), expert_actions] = -np.inf
        gap = q[np.arange(q.shape[0]), expert_actions] - others.max(axis=1)
        scale = np.maximum(1.0, np.abs(q).max(axis=1))
        out["heldout_strict_satisfaction"] = float(np.mean(gap > TIE_RTOL * scale))
        out["policy_agreement_reoptimized"] = (
            float(np.mean(reoptimized(heldout) == expert_actions))
            if reoptimized is not None
            else None
        )
        out["policy_agreement"] = (
            out["policy_agreement_reoptimized"]
            if out["policy_agreement_reoptimized"] is not None
            else out["heldout_constraint_satisfaction"]
        )
        out["n_heldout"] = int(heldout.shape[0])
    with stages.stage("EPIC and correlations"):
        out["epic_true"] = epic_true(env, recovered, true_reward, gamma=gamma, rng=rng)
        truth = paid_reward(env, true_reward, landscape_states)
        mine = paid_reward(env, recovered, landscape_states)
        out["pearson_true"] = pearson(mine, truth)
        out["spearman_true"] = spearman(mine, truth)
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


__all__ = [
    "VALUE_ESTIMATORS",
    "Stages",
    "epic_true",
    "evaluate",
    "true_state_reward",
    "value_basis",
]


@dataclass
class Setup:
    """Everything an experiment hands to :func:`run_pipeline`."""

    name: str
    env: BatchedEnv
    features: FeatureMap
    expert: BatchedPolicy
    expert_info: dict[str, Any]
    S0: FloatArray
    heldout: FloatArray
    gamma: float
    penalty: float
    values: str
    improved_starts: FloatArray
    control_starts: FloatArray
    reoptimized_starts: FloatArray
    model: GridModel | None
    plan_gamma: float
    n_random: int
    landscape_states: FloatArray
    rng: np.random.Generator
    stages: Stages
    true_reward: RewardFn
    horizon: int | None = None


@dataclass
class PipelineResult:
    """The fitted estimator and the flat metrics of one run."""

    fitted: SampledLPIRL
    metrics: dict[str, Any]


def run_pipeline(setup: Setup, *, progress: bool = False) -> PipelineResult:
    """Value basis, LP, and every metric, for an experiment's :class:`Setup`."""
    st = setup.stages
    with st.stage(f"value basis ({setup.values}) at {setup.S0.shape[0]} states"):
        succ = value_basis(
            setup.env,
            setup.expert,
            setup.features,
            setup.S0,
            estimator=setup.values,
            gamma=setup.gamma,
            rng=setup.rng,
            horizon=setup.horizon,
            progress=progress,
        )
    with st.stage("LP (eq. 13)"):
        fitted = SampledLPIRL(gamma=setup.gamma, penalty=setup.penalty).fit_values(
            succ, setup.expert(setup.S0), setup.features
        )
    with st.stage("expert on the true task"):
        eb = behaviour(setup.env, setup.expert, setup.reoptimized_starts)
    metrics: dict[str, Any] = {
        "experiment": setup.name,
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
        "n_features": setup.features.n_features,
        "s0_constraint_satisfaction": fitted.result_.satisfied_fraction,
        "alpha": fitted.alpha_.tolist(),
        # alpha = 0 is always feasible with objective 0: the LP found no reward in the span
        # under which the expert's choices are better than the alternatives overall.
        "lp_trivial": bool(np.all(np.abs(fitted.alpha_) <= 1e-9)),
        "degenerate": fitted.degenerate_,  # the estimator's own flag (alpha = 0)
        **setup.expert_info,
    }
    metrics.update(
        evaluate(
            setup.env,
            setup.expert,
            fitted,
            setup.features,
            gamma=setup.gamma,
            rng=setup.rng,
            heldout=setup.heldout,
            improved_starts=setup.improved_starts,
            control_starts=setup.control_starts,
            reoptimized_starts=setup.reoptimized_starts,
            model=setup.model,
            plan_gamma=setup.plan_gamma,
            n_random=setup.n_random,
            landscape_states=setup.landscape_states,
            stages=st,
            true_reward=setup.true_reward,
            horizon=setup.horizon,
        )
    )
    return PipelineResult(fitted=fitted, metrics=metrics)


def cloned_expert(
    env: BatchedEnv,
    teacher: BatchedPolicy | None,
    *,
    demos: str | None,
    n_episodes: int,
    rng: np.random.Generator,
    hidden: tuple[int, ...] = (64, 64),
    teacher_name: str = "planner",
) -> tuple[BatchedPolicy, dict[str, Any], list[Any]]:
    """A behaviour-cloned expert: from a user's demonstrations (``demos``), else from
    ``n_episodes`` synthetic episodes of ``teacher``. Returns the policy, a description, and the
    trajectories it was cloned from."""
    from irlkit.cloning import ClonedPolicy, expert_trajectories, trajectory_arrays

    if demos is not None:
        from irlkit.data import load_demonstrations

        loaded = load_demonstrations(demos)
        if loaded.env_id is not None and env.gym_id is not None and loaded.env_id != env.gym_id:
            raise ValueError(f"{demos} holds {loaded.env_id} demonstrations, not {env.gym_id}")
        from irlkit.envs.gymnasium_adapter import with_action_indices

        trajectories = with_action_indices(env, loaded.trajectories)
        source = f"demonstrations from {demos}"
    else:
        if teacher is None:
            raise ValueError("no demonstrations and no teacher to make synthetic ones")
        trajectories = expert_trajectories(env, teacher, n_episodes, rng=rng)
        source = f"{n_episodes} synthetic {teacher_name} episodes"
    obs, acts = trajectory_arrays(trajectories)
    cloned = ClonedPolicy(hidden, seed=int(rng.integers(2**31))).fit(obs, acts)
    info = {
        "expert": "cloned",
        "expert_source": source,
        "clone_test_accuracy": float(cloned.test_accuracy_),
        "n_demo_steps": int(obs.shape[0]),
    }
    return cloned.as_policy(env), info, trajectories
