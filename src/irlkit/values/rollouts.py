"""The value basis by exact batched rollouts: ``V_i^pi`` at given states and at every successor.

The convention (the reward of the state occupied, terminal states worth nothing, the horizon
``H``) is :mod:`irlkit.values`'s. The rollouts step every live trajectory of a batch at once with
the batched simulator and drop trajectories as they terminate, so the cost falls as episodes end.
"""

from __future__ import annotations

import math
from contextlib import nullcontext
from typing import Any

import numpy as np

from irlkit.envs.base import BatchedEnv, BatchedPolicy, BoolArray, FloatArray, as_generator
from irlkit.features import FeatureMap, check_states

__all__ = [
    "DEFAULT_MAX_BATCH",
    "check_gamma",
    "discounted_feature_sums",
    "horizon_for",
    "rollout_values",
    "successor_values",
]

#: Trajectories simulated at once: bounds memory at about ``DEFAULT_MAX_BATCH * d * 16`` bytes.
DEFAULT_MAX_BATCH = 65_536


def check_gamma(gamma: float) -> float:
    """``gamma`` as a float in ``[0, 1]``."""
    g = float(gamma)
    if not 0.0 <= g <= 1.0:
        raise ValueError(f"gamma must be in [0, 1]; got {gamma}")
    return g


def horizon_for(gamma: float, eps: float = 1e-3, r_max: float = 1.0) -> int:
    """NR00's ``H_eps = ceil(log_gamma(eps (1 - gamma) / R_max))`` (at least 1).

    Truncating after ``H_eps`` steps changes a discounted sum of rewards bounded by ``R_max`` by at
    most ``eps``: the tail is at most ``gamma^H R_max / (1 - gamma) <= eps``.
    """
    g = check_gamma(gamma)
    if g >= 1.0:
        raise ValueError("gamma = 1 has no H_eps: give the horizon explicitly")
    if not eps > 0 or not r_max >= 0:
        raise ValueError(f"eps must be > 0 and r_max >= 0; got eps={eps}, r_max={r_max}")
    if g == 0.0 or r_max == 0.0:
        return 1
    ratio = eps * (1.0 - g) / r_max
    if ratio >= 1.0:
        return 1
    return max(1, math.ceil(math.log(ratio) / math.log(g) - 1e-12))


def _resolve_horizon(
    gamma: float, horizon: int | None, eps: float, features: FeatureMap
) -> tuple[float, int]:
    g = check_gamma(gamma)
    if horizon is None:
        if g >= 1.0:
            raise ValueError("gamma = 1 needs an explicit horizon (H_eps is infinite)")
        return g, horizon_for(g, eps, features.max_abs)
    h = int(horizon)
    if h != horizon or h < 1:
        raise ValueError(f"horizon must be a positive integer; got {horizon}")
    return g, h


def _is_stochastic(env: BatchedEnv, policy: BatchedPolicy) -> bool:
    """True if the env or the policy is stochastic.

    A policy without a ``deterministic`` attribute counts as deterministic (the planner's and
    cloned policies, plain functions); stochastic policies must set ``deterministic = False``.
    """
    return not bool(env.deterministic) or not bool(getattr(policy, "deterministic", True))


def _samples(stochastic: bool, n: int | None, what: str) -> int:
    if not stochastic:
        return 1
    if n is None:
        raise ValueError(f"the env or the policy is stochastic: give {what} (samples per state)")
    if int(n) != n or n < 1:
        raise ValueError(f"{what} must be a positive integer; got {n}")
    return int(n)


def _prepare(
    env: BatchedEnv,
    policy: BatchedPolicy,
    features: FeatureMap,
    states: Any,
    gamma: float,
    horizon: int | None,
    eps: float,
    n: int | None,
    what: str,
    rng: np.random.Generator | int | None,
) -> tuple[FloatArray, float, int, int, np.random.Generator | None]:
    """The checked ``(states, gamma, horizon, samples per state, generator)`` of a rollout call;
    ``what`` names the samples argument in the errors."""
    x = _check_env_states(env, states, features)
    g, H = _resolve_horizon(gamma, horizon, eps, features)
    m = _samples(_is_stochastic(env, policy), n, what)
    gen = as_generator(rng)
    if m > 1 and gen is None:
        raise ValueError(f"a stochastic rollout needs rng (a Generator or an int seed) with {what}")
    return x, g, H, m, gen


def _initially_terminal(env: BatchedEnv, states: FloatArray, terminal: Any) -> BoolArray:
    B = states.shape[0]
    if terminal is None:
        is_terminal = getattr(env, "is_terminal", None)
        if is_terminal is None:
            return np.zeros(B, dtype=np.bool_)
        terminal = is_terminal(states)
    t = np.asarray(terminal)
    if t.shape != (B,) or t.dtype != np.bool_:
        raise ValueError(f"terminal must be a (B,) = ({B},) bool array; got {t.dtype} {t.shape}")
    return t


def _check_env_states(env: BatchedEnv, states: Any, features: FeatureMap) -> FloatArray:
    x = check_states(states, features.dims)
    if x.shape[1] != env.state_dim:
        raise ValueError(
            f"states have {x.shape[1]} columns; env {env.name!r} has state_dim {env.state_dim}"
        )
    return x


def _progress(enabled: bool, total: int, description: str) -> Any:
    if not enabled:
        return nullcontext(None)
    from rich.progress import Progress

    class _Bar:
        def __init__(self) -> None:
            self.progress = Progress(transient=True)

        def __enter__(self) -> Any:
            self.progress.__enter__()
            self.task = self.progress.add_task(description, total=total)
            return self

        def __exit__(self, *exc: object) -> None:
            self.progress.__exit__(None, None, None)

        def advance(self, n: int = 1) -> None:
            self.progress.advance(self.task, n)

    return _Bar()


def discounted_feature_sums(
    env: BatchedEnv,
    policy: BatchedPolicy,
    features: FeatureMap,
    states: FloatArray,
    *,
    gamma: float,
    horizon: int,
    live: BoolArray | None = None,
    rng: np.random.Generator | None = None,
) -> FloatArray:
    """``(M, d)``: ``sum_{t < min(T, H)} gamma^t phi(s_t)`` along one trajectory per row.

    Row ``j`` starts at ``states[j]`` (``(M, n)``) and follows ``policy``; rows with
    ``live[j] = False`` are already terminal and get 0. No reward is paid at or after the terminal
    state. All live trajectories are stepped together. A trajectory that terminates gets weight
    0 at once and is dropped from the batch when the finished ones make up an eighth of it (so
    the arrays are not copied at every step); until then it is stepped along, unrewarded.

    A policy with a ``compiled_feature_sums(env, features, states, *, gamma, horizon, live)``
    method (:class:`irlkit.improve.RolloutExpert`, and a planner's
    :class:`~irlkit.planning.GridPolicy` on MountainCar or Acrobot with Gaussian or step-grid
    bases, over threads) may compute the same sums in compiled code (for a deterministic env);
    where it returns None, the loop below, the reference, runs (``IRLKIT_KERNELS=numpy`` or a
    numpy-backend policy or env selects it).
    """
    compiled = getattr(policy, "compiled_feature_sums", None)
    if compiled is not None and env.deterministic:
        sums = compiled(env, features, states, gamma=gamma, horizon=horizon, live=live)
        if sums is not None:
            return np.asarray(sums, dtype=np.float64)
    M = states.shape[0]
    d = features.n_features
    out = np.zeros((M, d))
    idx = np.arange(M) if live is None else np.flatnonzero(live)
    cur = states if idx.size == M else states[idx]
    acc = np.zeros((idx.size, d))  # running sums of the rows in ``idx``
    weight = np.ones(idx.size)  # gamma^t for live rows, 0 for rows that have terminated
    n_dead = 0
    for t in range(horizon):
        L = idx.size
        if L == 0:
            break
        phi = features(cur)
        if phi.shape != (L, d):
            raise ValueError(
                f"features returned shape {phi.shape} for {L} states; expected ({L}, {d})"
            )
        phi *= weight[:, None]
        acc += phi
        if t == horizon - 1:
            break
        actions = np.asarray(policy(cur))
        if actions.shape != (L,):
            raise ValueError(
                f"policy returned shape {actions.shape} for {L} states; expected ({L},)"
            )
        res = env.step(cur, actions, rng)
        cur = res.next_states
        term = np.asarray(res.terminated, dtype=np.bool_)
        if term.shape != (L,) or cur.shape != (L, states.shape[1]):
            raise ValueError(
                f"env.step returned next_states {cur.shape} and terminated {term.shape} for "
                f"{L} states"
            )
        weight *= gamma
        newly = term & (weight > 0)
        if newly.any():
            weight[newly] = 0.0
            n_dead += int(np.count_nonzero(newly))
            # Drop finished rows once they are an eighth of the batch: compacting on every
            # termination would copy the accumulators at nearly every step.
            if n_dead * 8 >= L:
                dead = weight == 0.0
                out[idx[dead]] = acc[dead]
                keep = ~dead
                idx, cur, acc, weight = idx[keep], cur[keep], acc[keep], weight[keep]
                n_dead = 0
    out[idx] = acc
    return out


def rollout_values(
    env: BatchedEnv,
    policy: BatchedPolicy,
    features: FeatureMap,
    states: FloatArray,
    *,
    gamma: float,
    horizon: int | None = None,
    n_rollouts: int | None = None,
    rng: np.random.Generator | int | None = None,
    eps: float = 1e-3,
    terminal: BoolArray | None = None,
    max_batch: int = DEFAULT_MAX_BATCH,
    progress: bool = False,
) -> FloatArray:
    """``(B, d)`` Monte Carlo values ``V_i^pi(s)`` of every basis at every queried state.

    Args:
        env: batched simulator.
        policy: ``states (L, n) -> actions (L,)``; a ``deterministic = False`` attribute marks a
            stochastic policy (without the attribute it counts as deterministic).
        features: the reward bases ``phi`` (``d = features.n_features``).
        states: ``(B, n)`` queried states.
        gamma: discount in ``[0, 1]``.
        horizon: steps per trajectory; default ``H_eps`` (:func:`horizon_for` with
            ``R_max = features.max_abs``); required when ``gamma = 1``.
        n_rollouts: trajectories per state, averaged; required when the env or the policy is
            stochastic (one trajectory per state otherwise, which is then exact up to ``eps``).
        rng: Generator or int seed for stochastic envs (passed to ``env.step``).
        eps: tolerance of the default horizon.
        terminal: ``(B,)`` bool, queried states already terminal (value 0); default
            ``env.is_terminal(states)`` (none are terminal for an env without that method).
        max_batch: trajectories simulated at once (memory bound).
        progress: show a rich progress bar over batches.
    """
    x, g, H, m, gen = _prepare(
        env, policy, features, states, gamma, horizon, eps, n_rollouts, "n_rollouts", rng
    )
    done = _initially_terminal(env, x, terminal)
    B, d = x.shape[0], features.n_features
    out = np.zeros((B, d))
    per_chunk = max(1, int(max_batch) // m)
    n_chunks = -(-B // per_chunk)
    with _progress(progress, n_chunks, "rollout values") as bar:
        for lo in range(0, B, per_chunk):
            hi = min(B, lo + per_chunk)
            rows = np.repeat(x[lo:hi], m, axis=0) if m > 1 else x[lo:hi]
            live = np.repeat(~done[lo:hi], m)
            sums = discounted_feature_sums(
                env, policy, features, rows, gamma=g, horizon=H, live=live, rng=gen
            )
            out[lo:hi] = sums.reshape(hi - lo, m, d).mean(axis=1) if m > 1 else sums
            if bar is not None:
                bar.advance()
    return out


def successor_values(
    env: BatchedEnv,
    policy: BatchedPolicy,
    features: FeatureMap,
    states: FloatArray,
    *,
    gamma: float,
    horizon: int | None = None,
    n_samples: int | None = None,
    rng: np.random.Generator | int | None = None,
    eps: float = 1e-3,
    max_batch: int = DEFAULT_MAX_BATCH,
    progress: bool = False,
) -> FloatArray:
    """``(B, A, d)``: ``E[V_i^pi(next(s, a))]`` for every queried state, action and basis.

    This is what the sampled-state LP needs: ``beta_sa = V(next(s, pi(s))) - V(next(s, a))``.
    Every state is stepped under every action; a successor that terminates has value 0; the
    others are valued by one rollout each (:func:`discounted_feature_sums`). When the env or the
    policy is stochastic, each ``(s, a)`` draws ``n_samples`` successors, each continued by one
    trajectory, and the result is their mean (an unbiased estimate of the expectation).
    """
    x, g, H, m, gen = _prepare(
        env, policy, features, states, gamma, horizon, eps, n_samples, "n_samples", rng
    )
    B, A, d = x.shape[0], int(env.n_actions), features.n_features
    out = np.zeros((B, A, d))
    per_chunk = max(1, int(max_batch) // (A * m))
    action_pattern = np.repeat(np.arange(A, dtype=np.int64), m)  # (A * m,)
    n_chunks = -(-B // per_chunk)
    with _progress(progress, n_chunks, "successor values") as bar:
        for lo in range(0, B, per_chunk):
            hi = min(B, lo + per_chunk)
            rows = np.repeat(x[lo:hi], A * m, axis=0)  # row (b * A + a) * m + k
            actions = np.tile(action_pattern, hi - lo)
            res = env.step(rows, actions, gen)
            term = np.asarray(res.terminated, dtype=np.bool_)
            if res.next_states.shape != rows.shape or term.shape != (rows.shape[0],):
                raise ValueError(
                    f"env.step returned next_states {res.next_states.shape} and terminated "
                    f"{term.shape} for {rows.shape[0]} states"
                )
            sums = discounted_feature_sums(
                env, policy, features, res.next_states, gamma=g, horizon=H, live=~term, rng=gen
            )
            out[lo:hi] = sums.reshape(hi - lo, A, m, d).mean(axis=2)
            if bar is not None:
                bar.advance()
    return out


# --------------------------------------------------------------------------------------------
# Recorded transitions
# --------------------------------------------------------------------------------------------
