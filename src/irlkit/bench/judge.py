"""The judge: a recovered reward scored by the behaviour it produces under the task's *true*
reward, beside the nulls scored the same way from the same starts.

For a :class:`~irlkit.tasks.ContinuousTask` the planner (``task.planner``, one
:class:`~irlkit.planning.PlanCache`: each reward planned once) optimises a policy under the
reward; it runs from the same ``n_starts`` starts (``task.sample_starts``, seeded), all at once
(:func:`irlkit.envs.run_episodes`), and each start's true return is
``sum_t task.true_reward(s_t)`` over the states occupied before the episode ends (at most
``task.horizon`` steps; terminal states absorb with reward 0, so a fixed-horizon episode that
reaches the goal early earns nothing more). The nulls:

- ``constant``: the constant reward, the headline null. On a task that ends at the goal it is
  -1 per step (the shortest way to the goal); on a fixed-horizon task a constant reward makes
  every policy equally good, so its policy is the planner's under a constant: every action tied,
  ties to the lowest action (the planner under the zero reward). On a task that ends at the
  goal any negative constant is judged as this null (a positive one plans to stay away).
- ``negated``: the negated truth; ``random``: centred random rewards over the task's features
  (:func:`irlkit.evaluation.centred_random_rewards`), each and their mean; ``clone``: behaviour
  cloning's own true return (the imitation baseline), when a clone is given.

Every reward is paid as the planner pays it (and as the methods fit it): in the states
occupied before the goal, 0 in the absorbing goal. So on a fixed-horizon task only the zero
reward is the constant null; a negative constant pays less than the goal and plans to reach it
(on seals' MountainCar, -1 per step with the goal worth 0, that is the truth).

The share of the gap closed is ``(method - constant) / (optimum - constant)`` with ``optimum``
the planner under the truth; its 95% interval is a seeded paired bootstrap over the starts of
that ratio of means (the same resampled starts for every policy of one judge). EPIC to the
truth (:func:`irlkit.experiments._sampled.epic_true`) is reported beside it: with absorbing
goals EPIC depends on the ratio of the step cost to the extra cost. **Transfer**: the reward
re-planned under ``task.changed_env``, the clone run there and the truth re-planned there.

A :class:`~irlkit.tasks.FiniteTask` is judged exactly (value iteration under the reward, ties
to the lowest action; the greedy policy's true value from ``mdp.initial``; EVD to the truth's
optimum): no start is sampled, so the gap closed's interval is degenerate (its spread is over
the demonstration seeds, in the bench's table).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from irlkit.envs.base import BatchedEnv, FloatArray, IntArray, run_episodes
from irlkit.mdp import FiniteMDP, evaluate_policy, value_iteration
from irlkit.metrics import maximisers
from irlkit.planning import GridModel, PlanCache
from irlkit.rewards import RewardFn
from irlkit.tasks import ContinuousTask, FiniteTask

__all__ = [
    "BOOTSTRAP_INTERVAL",
    "EXACT_INTERVAL",
    "ContinuousJudge",
    "FiniteJudge",
    "GapClosed",
    "Judgement",
    "Score",
    "bootstrap_indices",
    "constant_reward",
    "finite_greedy_policy",
    "finite_true_value",
    "gap_closed",
    "make_judge",
    "true_returns",
]

BOOTSTRAP_INTERVAL = "paired bootstrap over starts of the ratio of mean differences, percentile"
EXACT_INTERVAL = "exact values (no sampled starts): the interval is degenerate"


@dataclass(frozen=True)
class GapClosed:
    """``(method - constant) / (optimum - constant)`` and its interval (NaN when the optimum
    and the constant tie: the task does not separate rewards)."""

    estimate: float
    lower: float
    upper: float


@dataclass(frozen=True)
class Score:
    """One policy judged by the true reward: its mean true return (and success rate, for a
    continuous task) and the share of the gap it closes."""

    mean_return: float
    gap: GapClosed
    success_rate: float | None = None


@dataclass(frozen=True)
class Judgement:
    """Everything the judge says of one recovered reward (:meth:`to_dict` for JSON).

    ``scores`` holds ``method``, ``optimum``, ``constant``, ``negated``, ``random_k`` (each
    centred random reward), ``clone`` (when given); ``transfer`` the same under the changed
    dynamics (``method``, ``optimum``, ``constant``, ``clone``), empty when the task has none.
    """

    task: str
    kind: str
    interval: str
    level: float
    scores: dict[str, Score]
    transfer: dict[str, Score] = field(default_factory=dict)
    epic: float | None = None
    evd: float | None = None
    random_gap_mean: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def bootstrap_indices(rng: np.random.Generator, n: int, n_boot: int) -> IntArray:
    """``(n_boot, n)`` start indices drawn with replacement: one paired resample per row."""
    if n < 1 or n_boot < 1:
        raise ValueError(f"need n >= 1 and n_boot >= 1; got n={n}, n_boot={n_boot}")
    return rng.integers(0, n, size=(n_boot, n))


def gap_closed(
    method: FloatArray,
    constant: FloatArray,
    optimum: FloatArray,
    resamples: IntArray | None = None,
    level: float = 0.95,
) -> GapClosed:
    """The share of the gap closed from per-start true returns ``(B,)`` of the same starts.

    ``resamples`` (:func:`bootstrap_indices`) gives the percentile interval of the ratio of the
    resampled mean differences (paired: the same starts for the three); ``None`` gives the
    degenerate interval of exact values. NaN where the optimum's mean equals the constant's.
    """
    m, c, o = (np.asarray(x, dtype=np.float64).reshape(-1) for x in (method, constant, optimum))
    if not m.shape == c.shape == o.shape:
        raise ValueError(f"returns must share one shape; got {m.shape}, {c.shape}, {o.shape}")
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1); got {level}")
    gain, gap = float(np.mean(m - c)), float(np.mean(o - c))
    est = gain / gap if gap != 0.0 else float("nan")
    if resamples is None or not np.isfinite(est):
        return GapClosed(est, est, est)
    gains = (m - c)[resamples].mean(axis=1)
    gaps = (o - c)[resamples].mean(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratios = np.where(gaps != 0.0, gains / gaps, np.nan)
    if np.all(gains == 0.0):  # the method is the constant on every start: no spread at all
        return GapClosed(est, est, est)
    lo, hi = np.nanpercentile(ratios, [50 * (1 - level), 50 * (1 + level)])
    return GapClosed(est, float(lo), float(hi))


def constant_reward(fixed_horizon: bool) -> RewardFn:
    """The headline null: -1 per step where the episode ends at the goal; 0 on a fixed-horizon
    task (every policy equally good: the planner ties every action, ties to the lowest)."""
    value = 0.0 if fixed_horizon else -1.0
    return lambda states: np.full(np.asarray(states).shape[0], value)


def true_returns(
    env: BatchedEnv,
    true_reward: RewardFn,
    policy: Callable[[FloatArray], IntArray],
    starts: FloatArray,
    horizon: int,
    rng: np.random.Generator | None = None,
) -> tuple[FloatArray, FloatArray]:
    """``(returns, reached)``: per start, ``sum_t true_reward(s_t)`` over the states occupied
    before the episode ends (termination or ``horizon`` steps; terminal states pay 0), and
    whether it reached the goal. Batched over the starts."""
    total = np.zeros(np.asarray(starts).shape[0])

    def add(live: IntArray, states: FloatArray, actions: IntArray, result: Any) -> None:
        del actions, result
        total[live] += np.asarray(true_reward(states), dtype=np.float64)

    stats = run_episodes(env, policy, starts, max_steps=int(horizon), rng=rng, on_step=add)
    return total, np.asarray(stats.success, dtype=np.float64)


#: A reward whose spread over the nodes is at most this share of its size is a constant (the
#: rounding of a fitted constant's weights leaves a few ulps).
CONSTANT_RTOL = 1e-9


def _constant_value(r: FloatArray) -> float | None:
    """The mean of the node rewards ``r`` if they are constant (:data:`CONSTANT_RTOL`)."""
    if r.size == 0 or np.ptp(r) > CONSTANT_RTOL * float(np.max(np.abs(r))):
        return None
    return float(np.mean(r))


def _shifted(reward: RewardFn, shift: float) -> RewardFn:
    return lambda states: np.asarray(reward(states), dtype=np.float64) - shift


class _Planned:
    """One env's planner (model and plan cache) and its episodes from the judge's starts."""

    def __init__(self, task: ContinuousTask, env: BatchedEnv, starts: FloatArray, seed: int):
        spec = task.planner
        self.task, self.env, self.starts, self.seed = task, env, starts, seed
        self.model = GridModel.build(
            env, spec.grid_shape, low=spec.low, high=spec.high, n_samples=spec.n_samples, rng=seed
        )
        self.plans = PlanCache(self.model, gamma=spec.gamma)
        term = self.model.terminal_nodes
        self.goal = np.zeros(self.model.n_nodes, bool) if term is None else np.asarray(term, bool)

    def canonical(self, reward: RewardFn) -> RewardFn:
        """What the planner plans for ``reward``: a reward constant over the non-terminal nodes
        becomes -1, 0 or +1 per step (the same policy as any constant of its sign: the plan of
        the null, from the cache, bit for bit)."""
        r = self.model.state_reward(reward)
        c = _constant_value(r[~self.goal])
        if c is None:
            return reward
        if abs(c) <= CONSTANT_RTOL:
            return constant_reward(True)
        return constant_reward(False) if c < 0 else _shifted(constant_reward(False), -2.0)

    def run(self, policy: Callable[[FloatArray], IntArray]) -> tuple[FloatArray, FloatArray]:
        rng = None if self.env.deterministic else np.random.default_rng(self.seed)
        t = self.task
        return true_returns(self.env, t.true_reward, policy, self.starts, t.horizon, rng)

    def returns(self, rewards: list[RewardFn]) -> list[tuple[FloatArray, FloatArray]]:
        """Per reward, the planned policy's ``(true returns, reached)``."""
        planned = self.plans.plan_many([self.canonical(r) for r in rewards])
        return [self.run(p.policy) for p in planned]


class ContinuousJudge:
    """The judge of one :class:`~irlkit.tasks.ContinuousTask`: the starts, the resamples, the
    planner and the nulls are built once (``seed``), then :meth:`judge` scores each reward."""

    def __init__(
        self,
        task: ContinuousTask,
        *,
        n_starts: int = 1000,
        n_random: int = 5,
        n_boot: int = 1000,
        level: float = 0.95,
        seed: int = 0,
    ) -> None:
        from irlkit.evaluation import centred_random_rewards

        if n_starts < 1 or n_random < 0:
            raise ValueError(f"need n_starts >= 1, n_random >= 0; got {n_starts}, {n_random}")
        rng = np.random.default_rng(seed)
        self.task, self.level = task, float(level)
        self.starts = task.sample_starts(rng, n_starts)
        self.resamples = bootstrap_indices(rng, n_starts, n_boot)
        box = rng.uniform(task.env.state_low, task.env.state_high, (4096, task.env.state_dim))
        box = box[~np.asarray(task.env.is_terminal(box), dtype=bool)]
        try:
            self.randoms = centred_random_rewards(task.features, n_random, rng, box)
        except ValueError:  # a basis without the constant: no centred random rewards
            self.randoms = []
        self.epic_seed = int(rng.integers(2**31))
        self.here = _Planned(task, task.env, self.starts, seed)
        truth, const = self.here.returns([task.true_reward, constant_reward(task.fixed_horizon)])
        self.optimum, self.constant = truth, const
        self.nulls = {"negated": self.here.returns([_negated(task.true_reward)])[0]}
        randoms = self.here.returns(list(self.randoms))
        self.nulls.update({f"random_{k}": v for k, v in enumerate(randoms)})
        self.there: _Planned | None = None
        if task.changed_env is not None:
            self.there = _Planned(task, task.changed_env, self.starts, seed)
            self.there_optimum, self.there_constant = self.there.returns(
                [task.true_reward, constant_reward(task.fixed_horizon)]
            )

    @property
    def plans(self) -> PlanCache:
        """The task's planner (its grid model and plan cache), for the methods to share."""
        return self.here.plans

    def score(self, run: tuple[FloatArray, FloatArray], changed: bool = False) -> Score:
        """A policy's per-start ``(returns, reached)`` as a :class:`Score`."""
        c, o = (
            (self.there_constant, self.there_optimum) if changed else (self.constant, self.optimum)
        )
        gap = gap_closed(run[0], c[0], o[0], self.resamples, self.level)
        return Score(float(np.mean(run[0])), gap, float(np.mean(run[1])))

    def judge(
        self,
        reward: RewardFn,
        clone: Callable[[FloatArray], IntArray] | None = None,
        *,
        epic: bool = True,
    ) -> Judgement:
        """Score ``reward`` (and the ``clone`` policy, if given) beside the nulls."""
        from irlkit.experiments._sampled import epic_true

        t = self.task
        scores = {
            "method": self.score(self.here.returns([reward])[0]),
            "optimum": self.score(self.optimum),
            "constant": self.score(self.constant),
        }
        scores.update({k: self.score(v) for k, v in self.nulls.items()})
        if clone is not None:
            scores["clone"] = self.score(self.here.run(clone))
        transfer: dict[str, Score] = {}
        if self.there is not None:
            transfer["method"] = self.score(self.there.returns([reward])[0], True)
            transfer["optimum"] = self.score(self.there_optimum, True)
            transfer["constant"] = self.score(self.there_constant, True)
            if clone is not None:
                transfer["clone"] = self.score(self.there.run(clone), True)
        rnd = [scores[k].gap.estimate for k in scores if k.startswith("random_")]
        d = None
        if epic:
            rng = np.random.default_rng(self.epic_seed)
            d = epic_true(t.env, reward, t.true_reward, gamma=t.planner.gamma, rng=rng)
        return Judgement(
            task=t.name,
            kind="continuous",
            interval=BOOTSTRAP_INTERVAL,
            level=self.level,
            scores=scores,
            transfer=transfer,
            epic=d,
            random_gap_mean=float(np.mean(rnd)) if rnd else None,
        )


def _negated(reward: RewardFn) -> RewardFn:
    return lambda states: -np.asarray(reward(states), dtype=np.float64)


def finite_greedy_policy(mdp: FiniteMDP, reward: FloatArray) -> IntArray:
    """``(S,)`` a policy optimal for ``reward``, ties (within :func:`irlkit.metrics.maximisers`'
    tolerance) to the lowest action: a constant reward gives action 0 everywhere."""
    r = np.asarray(reward, dtype=np.float64)
    if np.ptp(r) <= CONSTANT_RTOL * float(np.max(np.abs(r))):
        return np.zeros(mdp.n_states, dtype=np.int64)
    best = maximisers(value_iteration(mdp, r).Q)
    return np.argmax(best, axis=1).astype(np.int64)


def finite_true_value(mdp: FiniteMDP, policy: IntArray, true_reward: FloatArray) -> float:
    """The policy's exact discounted true value from ``mdp.initial``."""
    if mdp.initial is None:
        raise ValueError("the task's MDP needs a start distribution (mdp.initial)")
    return float(mdp.initial @ evaluate_policy(mdp, policy, true_reward))


class FiniteJudge:
    """The judge of one :class:`~irlkit.tasks.FiniteTask`: exact values, the nulls (constant,
    negated truth, centred random rewards over the features) and transfer to ``changed_mdp``."""

    def __init__(
        self, task: FiniteTask, *, n_random: int = 5, level: float = 0.95, seed: int = 0
    ) -> None:
        rng = np.random.default_rng(seed)
        self.task, self.level = task, float(level)
        phi = task.features
        self.randoms = []
        for _ in range(n_random):  # centred over the states: no constant left
            r = phi @ rng.uniform(-1.0, 1.0, phi.shape[1])
            self.randoms.append(r - r.mean())
        self.mdps = {"here": task.mdp}
        if task.changed_mdp is not None:  # judged from the task's own start distribution
            m = task.changed_mdp
            self.mdps["there"] = FiniteMDP(m.P, m.gamma, initial=task.mdp.initial)
        self.refs = {
            where: (
                self._value(where, task.true_reward),
                self._value(where, np.zeros_like(phi[:, 0])),
            )
            for where in self.mdps
        }

    def _mdp(self, where: str) -> FiniteMDP:
        return self.mdps[where]

    def _value(self, where: str, reward: FloatArray) -> float:
        mdp = self._mdp(where)
        return finite_true_value(mdp, finite_greedy_policy(mdp, reward), self.task.true_reward)

    def score_value(self, value: float, where: str = "here") -> Score:
        opt, const = self.refs[where]
        gap = gap_closed(np.array([value]), np.array([const]), np.array([opt]), None, self.level)
        return Score(value, gap)

    def judge(
        self, reward: FloatArray, clone: IntArray | None = None, *, epic: bool = False
    ) -> Judgement:
        """Score the ``(S,)`` reward (and the ``clone`` policy ``(S,)``, if given); ``epic`` is
        accepted for the judges' common call and ignored (no EPIC on a finite task)."""
        del epic
        t = self.task
        r = np.asarray(reward, dtype=np.float64)
        if r.shape != (t.mdp.n_states,):
            raise ValueError(
                f"a reward of task {t.name!r} has {t.mdp.n_states} states; got {r.shape}"
            )
        scores: dict[str, Score] = {}
        transfer: dict[str, Score] = {}
        for where, out in (("here", scores), ("there", transfer)):
            if where not in self.mdps:
                continue
            opt, const = self.refs[where]
            out["method"] = self.score_value(self._value(where, r), where)
            out["optimum"] = self.score_value(opt, where)
            out["constant"] = self.score_value(const, where)
            if clone is not None:
                v = finite_true_value(self._mdp(where), np.asarray(clone), t.true_reward)
                out["clone"] = self.score_value(v, where)
        scores["negated"] = self.score_value(self._value("here", -t.true_reward))
        for k, rr in enumerate(self.randoms):
            scores[f"random_{k}"] = self.score_value(self._value("here", rr))
        rnd = [scores[f"random_{k}"].gap.estimate for k in range(len(self.randoms))]
        return Judgement(
            task=t.name,
            kind="finite",
            interval=EXACT_INTERVAL,
            level=self.level,
            scores=scores,
            transfer=transfer,
            evd=scores["optimum"].mean_return - scores["method"].mean_return,
            random_gap_mean=float(np.mean(rnd)) if rnd else None,
        )


def make_judge(task: ContinuousTask | FiniteTask, **options: Any) -> ContinuousJudge | FiniteJudge:
    """The judge of ``task`` (``options``: ``seed``, ``n_random``, ``level``, and for a
    continuous task ``n_starts`` and ``n_boot``)."""
    if isinstance(task, FiniteTask):
        return FiniteJudge(task, **options)
    return ContinuousJudge(task, **options)
