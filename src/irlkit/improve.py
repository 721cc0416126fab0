"""One step of policy improvement: over an expert, under a reward, by rollouts.

:class:`ImprovedPolicy` takes at each state the action whose successor has the highest value of
the reward under the expert; :func:`improved_q` values several linear rewards in one rollout
batch; :class:`RolloutExpert` is the same step for the task's own reward of a deterministic env,
by racing the rollouts. The tie rules (:func:`greedy_keep_expert`, :func:`greedy_by_index`) say
which of several best actions is taken.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from irlkit.envs.base import BatchedEnv, BatchedPolicy, FloatArray, IntArray
from irlkit.rewards import ProjectedRewards, RewardFeature, RewardFn, reward_bound
from irlkit.values import horizon_for, successor_values

__all__ = [
    "TIE_RTOL",
    "ImprovedPolicy",
    "RolloutExpert",
    "check_ties",
    "greedy_by_index",
    "greedy_keep_expert",
    "improved_actions",
    "improved_q",
    "tied_for_best",
]

#: Successor values within this relative distance of the best count as ties for the best.
TIE_RTOL = 1e-9


class ImprovedPolicy:
    """One step of policy improvement over ``expert`` under ``reward`` (batched, deterministic).

    At state ``s`` it takes ``argmax_a E[V_R^expert(next(s, a))]`` (a terminating successor is
    worth 0; ``R(s)`` itself is common to every action). Values come from
    :func:`irlkit.values.successor_values` rollouts.

    ``ties="expert"`` (the default) keeps the expert's action wherever it ties for the best, the
    rule of policy iteration and of the rollout algorithm; ``ties="index"`` takes the lowest
    tied action index, the rule :func:`improved_behaviours` measures rewards with.
    """

    deterministic = True

    def __init__(
        self,
        env: BatchedEnv,
        expert: BatchedPolicy,
        reward: RewardFn,
        *,
        gamma: float,
        horizon: int | None = None,
        n_samples: int | None = None,
        seed: int = 0,
        bound: float | None = None,
        ties: Literal["expert", "index"] = "expert",
    ) -> None:
        check_ties(ties)
        self.ties = ties
        self.env = env
        self.expert = expert
        rng = np.random.default_rng(seed)
        b = reward_bound(reward, env, rng) if bound is None else bound
        self.feature = RewardFeature(reward, env.state_dim, b)
        self.gamma = gamma
        self.horizon = horizon
        self.n_samples = n_samples
        self.rng = rng

    def q_values(self, states: FloatArray) -> FloatArray:
        """``(B, A)`` the reward's value under the expert at each action's successor."""
        succ = successor_values(
            self.env,
            self.expert,
            self.feature,
            states,
            gamma=self.gamma,
            horizon=self.horizon,
            n_samples=self.n_samples if not self.env.deterministic else None,
            rng=self.rng,
        )
        return succ[:, :, 0]

    def __call__(self, states: FloatArray) -> IntArray:
        x = np.asarray(states, dtype=np.float64)
        if x.shape[0] == 0:
            return np.zeros(0, dtype=np.int64)
        return improved_actions(self.q_values(x), self.ties, self.expert, x)


def greedy_by_index(q: FloatArray) -> IntArray:
    """Argmax of ``q`` ``(B, A)`` per row, the lowest action index among the ties for the best.

    Ties are values within ``TIE_RTOL`` (relative) of the row's best, as in
    :func:`greedy_keep_expert`, but no action is preferred for being the expert's.
    """
    return np.argmax(tied_for_best(q), axis=1).astype(np.int64)


def tied_for_best(q: FloatArray) -> NDArray[np.bool_]:
    """``(B, A)``: the actions within ``TIE_RTOL`` (relative to the row's scale) of the best."""
    best = q.max(axis=1)
    scale = np.maximum(1.0, np.abs(q).max(axis=1))
    return np.asarray(q >= (best - TIE_RTOL * scale)[:, None])


def check_ties(ties: str) -> None:
    if ties not in ("index", "expert"):
        raise ValueError(f"ties must be 'index' or 'expert'; got {ties!r}")


def improved_actions(
    q: FloatArray, ties: str, expert: BatchedPolicy, states: FloatArray
) -> IntArray:
    """The improved policy's actions from ``q`` under the tie rule ``ties``."""
    if ties == "expert":
        return greedy_keep_expert(q, expert(states))
    return greedy_by_index(q)


def greedy_keep_expert(q: FloatArray, expert_actions: IntArray) -> IntArray:
    """Argmax of ``q`` ``(B, A)`` per row, the expert's action wherever it ties for the best."""
    ea = np.asarray(expert_actions, dtype=np.int64)
    keep = tied_for_best(q)[np.arange(q.shape[0]), ea]
    return np.where(keep, ea, np.argmax(q, axis=1)).astype(np.int64)


def improved_q(
    env: BatchedEnv,
    expert: BatchedPolicy,
    features: Any,
    alphas: FloatArray,
    states: FloatArray,
    owner: IntArray,
    *,
    gamma: float,
    horizon: int | None = None,
    n_samples: int | None = None,
    rng: np.random.Generator | None = None,
) -> FloatArray:
    """``(B, A)``: at each state, the value under the expert of every action's successor for the
    reward ``features @ alphas[owner[b]]`` (one rollout batch for all rewards; terminating
    successors are worth 0)."""
    rewards = ProjectedRewards(features, np.asarray(alphas, dtype=np.float64))
    succ = successor_values(
        env,
        expert,
        rewards,
        states,
        gamma=gamma,
        horizon=horizon,
        n_samples=n_samples,
        rng=rng,
    )  # (B, A, K): every reward's value at every successor
    return np.asarray(succ[np.arange(states.shape[0]), :, owner], dtype=np.float64)


class RolloutExpert:
    """The rollout algorithm for a deterministic env and base policy, by racing the rollouts.

    Under a reward of -1 per step until termination, the value of a successor under ``base`` is
    ``-(1 - gamma**T) / (1 - gamma)`` for the ``T`` non-terminal states ``base`` passes through
    from it (``T`` is capped at ``horizon``; a successor that terminates has ``T = 0``). That is
    decreasing in ``T``, so the best action is the one whose rollout ends first. All
    ``n_actions`` rollouts of a state run side by side, and the state is decided at the first
    step where one of them ends: the actions whose rollouts end at that step tie for the best,
    and ``base``'s action wins the tie if it is among them, else the lowest index. A state none
    of whose rollouts ends within the horizon ties every action, so ``base``'s is taken.

    These are the actions of ``ImprovedPolicy(env, base, task_state_reward(env), ...)``, at a
    fraction of the cost: a state costs as many steps as its *fastest* successor needs, not its
    slowest, and decided states leave the batch. (Values at distinct ``T`` differ by at least
    ``gamma**horizon``; ``ImprovedPolicy`` would merge them into a tie only past its tolerance,
    ``TIE_RTOL / (1 - gamma)``: 1e-7 at gamma 0.99, against 0.0066 at the default horizon.)

    Args:
        env: deterministic batched env (``env.deterministic``).
        base: deterministic batched policy ``(B, n) -> (B,)``.
        gamma: discount in ``(0, 1]`` (any such value ranks the actions alike; it is checked and
            kept for the record).
        horizon: steps of the rollouts, counting the successor; ``None`` gives NR00's
            ``H_eps`` for ``gamma`` and ``|R| <= 1`` (``gamma < 1`` only).
    """

    deterministic = True

    def __init__(
        self,
        env: BatchedEnv,
        base: BatchedPolicy,
        *,
        gamma: float = 0.99,
        horizon: int | None = 500,
    ) -> None:
        from irlkit.rewards import pays_unit_cost

        if not env.deterministic:
            raise ValueError(f"RolloutExpert needs a deterministic env; {env.name!r} is not")
        if not pays_unit_cost(env):
            raise ValueError(
                f"RolloutExpert assumes -1 per step until termination; {env.name!r} pays its own "
                "reward (env.state_reward): use rollout_expert, which values it in full"
            )
        if not bool(getattr(base, "deterministic", True)):
            raise ValueError("RolloutExpert needs a deterministic base policy")
        if not 0.0 < gamma <= 1.0:
            raise ValueError(f"gamma must be in (0, 1]; got {gamma}")
        if horizon is None:
            if gamma >= 1.0:
                raise ValueError("gamma = 1 needs an explicit horizon (H_eps is infinite)")
            horizon = horizon_for(gamma, 1e-3, 1.0)
        if int(horizon) != horizon or horizon < 1:
            raise ValueError(f"horizon must be a positive integer; got {horizon}")
        self.env = env
        self.base = base
        self.gamma = float(gamma)
        self.horizon = int(horizon)
        from irlkit._improve_kernels import RaceMemo

        self._memo = RaceMemo()  # exact: the expert is a function of the state's bits

    def compiled_feature_sums(
        self,
        env: BatchedEnv,
        features: Any,
        states: FloatArray,
        *,
        gamma: float,
        horizon: int,
        live: NDArray[np.bool_] | None = None,
    ) -> FloatArray | None:
        """:func:`irlkit.values.discounted_feature_sums` under this expert, compiled.

        The whole rollout of each row (the expert's memoized races, the env's steps and the
        step-grid rewards) runs in one numba kernel
        (:func:`irlkit._improve_kernels.expert_sums_kernel`), with the reference loop's
        arithmetic in its order, so the sums are the reference's bit for bit. None where it does
        not apply (another env, a base or an env on the numpy backend, features that are not a
        :class:`~irlkit.features.StepGrid` or :class:`~irlkit.rewards.ProjectedRewards` over
        one): the caller then runs the reference loop.
        """
        if env is not self.env:
            return None
        return self._memo.feature_sums(
            self, features, states, gamma=gamma, horizon=horizon, live=live
        )

    def finish_times(self, states: FloatArray) -> IntArray:
        """``(B, A)``: how many non-terminal states ``base`` passes through after each action.

        Exact for the actions whose rollouts end first (the race's winners); every other entry
        is ``horizon``, meaning only "later" (the race stops at the first finish).
        """
        x = np.asarray(states, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != self.env.state_dim:
            raise ValueError(f"states must have shape (B, {self.env.state_dim}); got {x.shape}")
        L, n = x.shape
        A = int(self.env.n_actions)
        H = self.horizon
        finish = np.full((L, A), H, dtype=np.int64)
        if L == 0:
            return finish
        from irlkit._improve_kernels import race_finish_times

        compiled = race_finish_times(self.env, self.base, x, H)  # None: not a known pair
        if compiled is not None:
            return compiled
        res = self.env.step(np.repeat(x, A, axis=0), np.tile(np.arange(A, dtype=np.int64), L))
        ended = np.asarray(res.terminated, dtype=bool).reshape(L, A)
        finish[ended] = 0
        active = np.flatnonzero(~ended.any(axis=1))  # states still racing
        cur = res.next_states.reshape(L, A, n)[active].reshape(-1, n)
        for t in range(1, H):  # loop over time steps; every racing rollout steps at once
            if active.size == 0:
                break
            step = self.env.step(cur, np.asarray(self.base(cur), dtype=np.int64))
            ended = np.asarray(step.terminated, dtype=bool).reshape(-1, A)
            won = ended.any(axis=1)
            if won.any():
                finish[active[won]] = np.where(ended[won], t, H)
                active = active[~won]
                cur = step.next_states.reshape(-1, A, n)[~won].reshape(-1, n)
            else:
                cur = step.next_states
        return finish

    def __call__(self, states: FloatArray) -> IntArray:
        x = np.asarray(states, dtype=np.float64)
        memoized = self._memo.actions(self, x)  # compiled and memoized, where it applies
        if memoized is not None:
            return memoized
        finish = self.finish_times(x)
        if finish.shape[0] == 0:
            return np.zeros(0, dtype=np.int64)
        base_actions = np.asarray(self.base(x), dtype=np.int64)
        tied = finish == finish.min(axis=1, keepdims=True)
        keep = tied[np.arange(finish.shape[0]), base_actions]
        return np.where(keep, base_actions, np.argmax(tied, axis=1)).astype(np.int64)
