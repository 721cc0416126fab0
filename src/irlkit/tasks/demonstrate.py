"""Demonstrators under a task's true reward, and the rollouts that score behaviour by it.

:func:`demonstrate` makes :class:`~irlkit.data.Demonstrations` on a task from one of
:data:`DEMONSTRATORS`:

- ``"planner"``: the optimal policy of the task's true reward (the grid planner of
  :mod:`irlkit.planning` with the task's :class:`~irlkit.planning.spec.PlannerSpec`; on a
  :class:`~irlkit.tasks.base.FiniteTask`, value iteration of :mod:`irlkit.mdp`);
- ``"boltzmann"``: Boltzmann-rational over that planner's Q, ``P(a | s) ∝ exp(Q(s, a) / T)``
  (option ``temperature``, default :data:`DEFAULT_TEMPERATURE`);
- ``"human"``: :class:`~irlkit.experts.HumanLikePolicy` (held keys, a reaction delay, slips),
  its strategy the true reward's planner (MountainCar and Acrobot tasks; option ``params``).

The demonstrations record the task's *true* reward as their rewards (``true_reward(s_t)`` for
the state occupied at step ``t``, 0 in an absorbing state), never the env's own. A
ContinuousTask's observations are the env's Gymnasium observations; a FiniteTask's are state
indices (as :mod:`irlkit.irl.lp_finite` and :mod:`irlkit.irl.maxent` read them), its episodes
``horizon`` steps long (option, default :data:`FINITE_HORIZON`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from irlkit.data import Demonstrations, Trajectory
from irlkit.data.synthetic import _observation_dtype
from irlkit.envs.base import BatchedEnv, FloatArray, IntArray
from irlkit.mdp import FiniteMDP, ValueIterationResult, value_iteration
from irlkit.planning import GridModel, PlanResult, plan
from irlkit.rewards import RewardFn
from irlkit.tasks.base import ContinuousTask, FiniteTask

__all__ = [
    "DEFAULT_TEMPERATURE",
    "DEMONSTRATORS",
    "FINITE_HORIZON",
    "Rollouts",
    "boltzmann_actions",
    "demonstrate",
    "finite_rollouts",
    "plan_reward",
    "rollouts",
    "task_model",
]

DEMONSTRATORS = ("planner", "boltzmann", "human")
#: Temperature of the Boltzmann demonstrator, in units of the task's reward per step.
DEFAULT_TEMPERATURE = 1.0
#: Steps per episode on a finite task (NR00's grid world reaches its goal in about 12).
FINITE_HORIZON = 50

Task = ContinuousTask | FiniteTask


def task_model(task: ContinuousTask, env: BatchedEnv | None = None, seed: int = 0) -> GridModel:
    """The planner's grid model of ``task`` (of ``env``, e.g. ``task.changed_env``, if given);
    ``seed`` draws a stochastic env's successor samples."""
    spec = task.planner
    return GridModel.build(
        task.env if env is None else env,
        spec.grid_shape,
        low=spec.low,
        high=spec.high,
        n_samples=spec.n_samples,
        rng=seed,
    )


def plan_reward(
    task: ContinuousTask, reward: RewardFn, model: GridModel | None = None
) -> PlanResult:
    """The planner's plan of ``reward`` on ``task`` (at the task's discount)."""
    return plan(task_model(task) if model is None else model, reward, gamma=task.planner.gamma)


@dataclass(frozen=True, eq=False)
class Rollouts:
    """A batch of ``B`` episodes of at most ``T`` steps, scored by a task's true reward.

    Attributes:
        states: ``(T + 1, B, n)`` internal states (a finished episode's last state repeats);
            ``(T + 1, B)`` state indices on a finite task.
        actions: ``(T, B)`` actions taken. rewards: ``(T, B)`` the true reward paid (0 after
            the end). lengths: ``(B,)`` steps of each episode. terminated: ``(B,)`` whether it
            reached a terminal state (on a fixed horizon it then stays there, paid 0).
    """

    states: np.ndarray
    actions: IntArray
    rewards: FloatArray
    lengths: IntArray
    terminated: np.ndarray

    @property
    def returns(self) -> FloatArray:
        """``(B,)`` the undiscounted true return of each episode."""
        return np.asarray(self.rewards.sum(axis=0), dtype=np.float64)


def rollouts(
    task: ContinuousTask,
    policy: Callable[[FloatArray], IntArray],
    starts: FloatArray,
    rng: np.random.Generator | int = 0,
    *,
    env: BatchedEnv | None = None,
) -> Rollouts:
    """``policy`` from each of ``starts`` ``(B, n)`` on ``task`` under its horizon rule.

    Not fixed: an episode ends when the env terminates or after ``task.horizon`` steps. Fixed:
    every episode runs ``task.horizon`` steps and a terminal state absorbs (the state stays,
    pays 0; the policy is still asked and its action recorded). ``env`` replaces ``task.env``
    (``task.changed_env`` for transfer); ``rng`` drives a stochastic env's noise.
    """
    dyn = task.env if env is None else env
    gen = np.random.default_rng(rng)
    s = np.array(starts, dtype=np.float64)
    B, T = s.shape[0], int(task.horizon)
    states = np.empty((T + 1, B, s.shape[1]))
    actions = np.zeros((T, B), dtype=np.int64)
    rewards = np.zeros((T, B))
    states[0] = s
    ended = np.asarray(dyn.is_terminal(s), dtype=bool).copy()
    running = ~ended if not task.fixed_horizon else np.ones(B, dtype=bool)
    lengths = np.zeros(B, dtype=np.int64)
    for t in range(T):  # the batch steps together, one time step per pass
        if not running.any():
            states[t + 1 :] = s
            break
        a = np.asarray(policy(s), dtype=np.int64)
        rewards[t] = np.where(running & ~ended, np.asarray(task.true_reward(s), np.float64), 0.0)
        res = dyn.step(s, a, None if dyn.deterministic else gen)
        moves = running & ~ended
        s = np.where(moves[:, None], res.next_states, s)
        ended |= moves & np.asarray(res.terminated, dtype=bool)
        actions[t] = np.where(running, a, 0)
        lengths += running
        if not task.fixed_horizon:
            running &= ~ended
        states[t + 1] = s
    return Rollouts(states, actions, rewards, lengths, ended)


def finite_rollouts(
    mdp: FiniteMDP,
    true_reward: FloatArray,
    policy: Callable[[IntArray], IntArray],
    n_episodes: int,
    horizon: int,
    rng: np.random.Generator,
) -> Rollouts:
    """``n_episodes`` of ``horizon`` steps on ``mdp`` from ``mdp.initial``, ``policy`` mapping
    state indices ``(B,)`` to actions ``(B,)``; rewards are ``true_reward`` of the state
    occupied."""
    S = mdp.n_states
    assert mdp.initial is not None
    s = rng.choice(S, size=n_episodes, p=mdp.initial)
    states = np.empty((horizon + 1, n_episodes), dtype=np.int64)
    actions = np.empty((horizon, n_episodes), dtype=np.int64)
    rewards = np.empty((horizon, n_episodes))
    states[0] = s
    for t in range(horizon):  # the batch steps together
        a = np.asarray(policy(s), dtype=np.int64)
        rewards[t] = true_reward[s]
        cdf = np.cumsum(mdp.P[a, s], axis=1)
        u = rng.random(n_episodes) * cdf[:, -1]
        s = np.minimum((cdf <= u[:, None]).sum(axis=1), S - 1)
        actions[t] = a
        states[t + 1] = s
    lengths = np.full(n_episodes, horizon, dtype=np.int64)
    return Rollouts(states, actions, rewards, lengths, np.zeros(n_episodes, dtype=bool))


def boltzmann_actions(q: FloatArray, temperature: float, rng: np.random.Generator) -> IntArray:
    """``(B,)`` actions drawn from ``softmax(q / temperature)`` over the rows of ``q (B, A)``."""
    z = np.asarray(q, dtype=np.float64) / temperature
    z -= z.max(axis=1, keepdims=True)
    p = np.exp(z)
    cdf = np.cumsum(p, axis=1)
    u = rng.random(z.shape[0]) * cdf[:, -1]
    return np.minimum((cdf <= u[:, None]).sum(axis=1), z.shape[1] - 1).astype(np.int64)


def _check_demonstrator(demonstrator: str, n_episodes: int, options: dict[str, Any]) -> None:
    if demonstrator not in DEMONSTRATORS:
        raise ValueError(
            f"unknown demonstrator {demonstrator!r}; known: {', '.join(DEMONSTRATORS)}"
        )
    if int(n_episodes) < 1:
        raise ValueError(f"n_episodes must be >= 1; got {n_episodes}")
    known = {"planner": {"plan"}, "boltzmann": {"plan", "temperature"}, "human": {"plan", "params"}}
    extra = set(options) - known[demonstrator] - {"horizon"}
    if extra:
        raise ValueError(
            f"demonstrator {demonstrator!r} takes no option(s) {sorted(extra)}; it takes "
            f"{sorted(known[demonstrator])}"
        )
    temperature = options.get("temperature", DEFAULT_TEMPERATURE)
    if not (np.isfinite(temperature) and temperature > 0):
        raise ValueError(f"temperature must be a positive finite number; got {temperature}")


def demonstrate(
    task: Task, demonstrator: str, n_episodes: int, seed: int, **options: Any
) -> Demonstrations:
    """``n_episodes`` demonstrations of ``demonstrator`` on ``task``, recording its true reward.

    Args:
        task: a :class:`ContinuousTask` or :class:`FiniteTask` (e.g. from
            :func:`irlkit.tasks.get_task`).
        demonstrator: one of :data:`DEMONSTRATORS`.
        n_episodes: episodes to make (>= 1).
        seed: seeds the starts and the env's noise (``default_rng(seed)``), and the
            demonstrator's own draws (``default_rng([seed, 1])``).
        options: ``plan`` (the truth's :class:`~irlkit.planning.PlanResult` or, on a finite
            task, :class:`~irlkit.mdp.ValueIterationResult`, planned once for many calls);
            ``temperature`` (boltzmann); ``params`` (human:
            :class:`~irlkit.experts.HumanLikeParams`); ``horizon`` (a finite task's episode
            length, default :data:`FINITE_HORIZON`; on a continuous task, ``task.horizon``).

    Returns:
        :class:`~irlkit.data.Demonstrations` whose metadata names the task, the demonstrator,
        the seed and the options.
    """
    _check_demonstrator(demonstrator, n_episodes, options)
    meta: dict[str, Any] = {
        "synthetic": True,
        "task": task.name,
        "demonstrator": demonstrator,
        "seed": int(seed),
        "rewards": f"the true reward of task {task.name}",
    }
    if "temperature" in options or demonstrator == "boltzmann":
        meta["temperature"] = float(options.get("temperature", DEFAULT_TEMPERATURE))
    if isinstance(task, FiniteTask):
        return _finite_demonstrations(task, demonstrator, int(n_episodes), int(seed), options, meta)
    return _continuous_demonstrations(task, demonstrator, int(n_episodes), int(seed), options, meta)


def _continuous_demonstrations(
    task: ContinuousTask,
    demonstrator: str,
    n: int,
    seed: int,
    options: dict[str, Any],
    meta: dict[str, Any],
) -> Demonstrations:
    if "horizon" in options and int(options["horizon"]) != task.horizon:
        raise ValueError(
            f"task {task.name!r} has horizon {task.horizon}; a continuous task's episodes "
            "follow it (horizon is an option of finite tasks)"
        )
    truth = options.get("plan")
    if truth is None:
        truth = plan_reward(task, task.true_reward, task_model(task, seed=seed))
    own = np.random.default_rng([seed, 1])
    policy: Callable[[FloatArray], IntArray]
    if demonstrator == "planner":
        policy = truth.policy
    elif demonstrator == "boltzmann":
        temp = float(options.get("temperature", DEFAULT_TEMPERATURE))
        policy = _boltzmann_policy(truth, temp, own)
    else:
        from irlkit.experts import HumanLikePolicy

        human = HumanLikePolicy(
            task.env.name,
            options.get("params"),
            seed=seed + 1,
            strategy=truth.policy,
            strategy_name=f"planner of the true reward of {task.name}",
        )
        policy = human
        meta.update(human.metadata())
        meta["demonstrator"] = "human"
    gen = np.random.default_rng(seed)
    ro = rollouts(task, policy, task.sample_starts(gen, n), gen)
    obs_dtype = _observation_dtype(task.env)
    trajs = []
    for i in range(n):  # one Trajectory per episode
        T = int(ro.lengths[i])
        if T == 0:
            raise ValueError(f"task {task.name!r}: episode {i} starts in a terminal state")
        obs = task.env.state_to_obs(ro.states[: T + 1, i]).astype(obs_dtype)
        ended = bool(ro.terminated[i]) and not task.fixed_horizon
        trajs.append(
            Trajectory(
                observations=obs,
                actions=ro.actions[:T, i],
                rewards=ro.rewards[:T, i],
                terminated=ended,
                truncated=not ended,
                action_space=task.env.n_actions,
            )
        )
    meta["horizon"] = task.horizon
    meta["fixed_horizon"] = task.fixed_horizon
    return Demonstrations(tuple(trajs), env_id=task.env.gym_id, metadata=meta)


def _boltzmann_policy(
    truth: PlanResult, temperature: float, rng: np.random.Generator
) -> Callable[[FloatArray], IntArray]:
    def act(states: FloatArray) -> IntArray:
        return boltzmann_actions(truth.policy.q_values(states), temperature, rng)

    return act


def _finite_demonstrations(
    task: FiniteTask,
    demonstrator: str,
    n: int,
    seed: int,
    options: dict[str, Any],
    meta: dict[str, Any],
) -> Demonstrations:
    if demonstrator == "human":
        raise ValueError(
            f"task {task.name!r} is finite: the human-like player needs a MountainCar or "
            "Acrobot task"
        )
    horizon = int(options.get("horizon", FINITE_HORIZON))
    if horizon < 1:
        raise ValueError(f"horizon must be >= 1; got {horizon}")
    truth: ValueIterationResult = options.get("plan") or value_iteration(task.mdp, task.true_reward)
    own = np.random.default_rng([seed, 1])
    if demonstrator == "planner":
        pi = truth.policy

        def policy(s: IntArray) -> IntArray:
            return pi[s]
    else:
        temp = float(options.get("temperature", DEFAULT_TEMPERATURE))

        def policy(s: IntArray) -> IntArray:
            return boltzmann_actions(truth.Q[s], temp, own)

    ro = finite_rollouts(
        task.mdp, task.true_reward, policy, n, horizon, np.random.default_rng(seed)
    )
    trajs = tuple(
        Trajectory(
            observations=ro.states[:, i],
            actions=ro.actions[:, i],
            rewards=ro.rewards[:, i],
            truncated=True,
            action_space=task.mdp.n_actions,
        )
        for i in range(n)
    )
    meta["horizon"] = horizon
    return Demonstrations(trajs, env_id=None, metadata=meta)
