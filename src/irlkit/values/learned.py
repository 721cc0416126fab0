"""Learned value bases: gradient Monte Carlo, TD(0) and TD(lambda) with linear function
approximation, fitted on recorded :class:`Transitions`.

The convention is :mod:`irlkit.values`'s; the learned estimators bootstrap from the next state when
an episode was truncated. Their updates are sequential, so they loop over transitions with vector
operations over the ``d`` bases (and over the active value features).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal, Self

import numpy as np

from irlkit.envs.base import (
    BatchedEnv,
    BatchedPolicy,
    BoolArray,
    FloatArray,
    IntArray,
    as_generator,
)
from irlkit.features import FeatureMap, TileCoding, check_states
from irlkit.values.rollouts import check_gamma

__all__ = ["TD0", "GradientMC", "TDLambda", "Transitions", "collect_transitions"]


@dataclass(frozen=True, eq=False)
class Transitions:
    """Batched transitions, episode after episode, each episode in time order.

    Attributes:
        states: ``(N, n)`` state at each step.
        next_states: ``(N, n)`` the state the step led to.
        terminated: ``(N,)`` the step entered a terminal state (its value is 0).
        truncated: ``(N,)`` the episode was cut here by a time limit (bootstrapped from
            ``next_states``).

    Episode boundaries: an episode ends at a row with ``terminated`` or ``truncated``; the next row
    starts the next episode, so within an episode ``next_states[i] == states[i + 1]``, which is
    checked. The last row must end an episode.
    """

    states: FloatArray
    next_states: FloatArray
    terminated: BoolArray
    truncated: BoolArray

    def __post_init__(self) -> None:
        s = np.asarray(self.states, dtype=np.float64)
        ns = np.asarray(self.next_states, dtype=np.float64)
        if s.ndim != 2 or s.shape[0] < 1:
            raise ValueError(f"states must have shape (N, n) with N >= 1; got {s.shape}")
        N = s.shape[0]
        if ns.shape != s.shape:
            raise ValueError(f"next_states has shape {ns.shape}; states has {s.shape}")
        flags = []
        for name in ("terminated", "truncated"):
            f = np.asarray(getattr(self, name))
            if f.shape != (N,) or f.dtype != np.bool_:
                raise ValueError(f"{name} must be a ({N},) bool array; got {f.dtype} {f.shape}")
            flags.append(f)
        ends = flags[0] | flags[1]
        if not ends[-1]:
            raise ValueError("the last transition must end an episode (terminated or truncated)")
        cont = np.flatnonzero(~ends[:-1])
        gap = np.any(ns[cont] != s[cont + 1], axis=1)
        if gap.any():
            i = int(cont[np.argmax(gap)])
            raise ValueError(
                f"next_states[{i}] != states[{i + 1}] but transition {i} does not end an episode"
            )
        object.__setattr__(self, "states", s)
        object.__setattr__(self, "next_states", ns)
        object.__setattr__(self, "terminated", flags[0])
        object.__setattr__(self, "truncated", flags[1])

    def __len__(self) -> int:
        return int(self.states.shape[0])

    @property
    def episode_bounds(self) -> IntArray:
        """``(E + 1,)`` row offsets: episode ``e`` is rows ``bounds[e]:bounds[e + 1]``."""
        ends = np.flatnonzero(self.terminated | self.truncated) + 1
        return np.concatenate([[0], ends]).astype(np.int64)


def collect_transitions(
    env: BatchedEnv,
    policy: BatchedPolicy,
    rng: np.random.Generator | int,
    n_episodes: int,
    *,
    max_steps: int | None = None,
    start_states: FloatArray | None = None,
) -> Transitions:
    """Run ``n_episodes`` episodes of ``policy`` in ``env`` at once and record their transitions.

    Episodes start from ``env.reset(rng, n_episodes)`` (or ``start_states``, ``(n_episodes, n)``)
    and run until they terminate or reach ``max_steps`` (default ``env.max_episode_steps``), where
    they are marked truncated. Rows are ordered episode by episode.
    """
    gen = as_generator(rng)
    if gen is None:
        raise ValueError("collect_transitions needs rng (a Generator or an int seed)")
    if int(n_episodes) != n_episodes or n_episodes < 1:
        raise ValueError(f"n_episodes must be a positive integer; got {n_episodes}")
    E = int(n_episodes)
    T = env.max_episode_steps if max_steps is None else int(max_steps)
    if T is None or T < 1:
        raise ValueError("give max_steps >= 1 (the env has no max_episode_steps)")
    if start_states is None:
        cur = np.asarray(env.reset(gen, E), dtype=np.float64)
    else:
        cur = np.array(start_states, dtype=np.float64)
        if cur.shape != (E, env.state_dim):
            raise ValueError(f"start_states has shape {cur.shape}; expected ({E}, {env.state_dim})")
    n = env.state_dim
    S = np.zeros((E, T, n))
    NS = np.zeros((E, T, n))
    term = np.zeros((E, T), dtype=np.bool_)
    valid = np.zeros((E, T), dtype=np.bool_)
    idx = np.arange(E)
    for t in range(T):  # loop over time steps; every live episode is stepped at once
        if idx.size == 0:
            break
        x = cur[idx]
        res = env.step(x, np.asarray(policy(x)), gen)
        S[idx, t], NS[idx, t] = x, res.next_states
        term[idx, t] = res.terminated
        valid[idx, t] = True
        cur[idx] = res.next_states
        idx = idx[~np.asarray(res.terminated, dtype=np.bool_)]
    trunc = np.zeros((E, T), dtype=np.bool_)
    trunc[idx, T - 1] = True
    return Transitions(S[valid], NS[valid], term[valid], trunc[valid])


# --------------------------------------------------------------------------------------------
# Learned estimators: linear function approximation, vector-valued over the d reward bases
# --------------------------------------------------------------------------------------------


class _Codes:
    """The value features of recorded states, specialised once per fit for the sequential loops.

    Maps with an ``active`` method (tile coding, one-hot) are kept as their ``(N, m)`` active
    indices (value 1), any other map as its dense ``(N, k)`` matrix.
    """

    def __init__(self, value_features: FeatureMap, states: FloatArray) -> None:
        N, k = states.shape[0], value_features.n_features
        active = getattr(value_features, "active", None)
        self.binary = active is not None
        if active is not None:
            idx = np.asarray(active(states), dtype=np.int64)
            if idx.ndim != 2 or idx.shape[0] != N:
                raise ValueError(f"value_features.active returned shape {idx.shape} for {N} states")
            self.idx = idx
            self.X = np.ones((N, 0))
        else:
            X = np.asarray(value_features(states), dtype=np.float64)
            if X.shape != (N, k):
                raise ValueError(
                    f"value_features returned shape {X.shape} for {N} states; expected ({N}, {k})"
                )
            self.idx = np.broadcast_to(np.arange(k, dtype=np.int64), (N, k))
            self.X = X
        self.one = self.binary and self.idx.shape[1] == 1
        # Python ints (one-hot) or per-row index arrays: the cheapest keys for numpy indexing.
        self.keys: list[Any] = self.idx[:, 0].tolist() if self.one else list(self.idx)

    def mean_sq_norm(self) -> float:
        """Mean ``||x(s)||^2`` over the rows."""
        return float(self.idx.shape[1]) if self.binary else float(np.mean(np.sum(self.X**2, 1)))

    def value(self, W: FloatArray, i: int) -> FloatArray:
        """``(d,)`` estimate ``x(s_i) @ W`` (a read-only view for one-hot features)."""
        if self.one:
            return W[self.keys[i]]
        if self.binary:
            return np.asarray(W[self.keys[i]].sum(axis=0))
        return self.X[i] @ W

    def add(self, W: FloatArray, i: int, delta: FloatArray) -> None:
        """``W += x(s_i) delta^T`` in place."""
        if self.binary:
            W[self.keys[i]] += delta
        else:
            W += self.X[i][:, None] * delta[None, :]


def default_value_features(transitions: Transitions) -> TileCoding:
    """8 tilings of 8 tiles per dimension over the box spanned by the recorded states."""
    both = np.concatenate([transitions.states, transitions.next_states])
    lo, hi = both.min(axis=0), both.max(axis=0)
    hi = np.where(hi > lo, hi, lo + 1.0)
    return TileCoding.from_bounds(lo, hi, 8, 8, dims=tuple(range(both.shape[1])))


class _IterateAverage:
    """The mean of the iterates ``W_0 .. W_{T-1}`` of a run of updates (Polyak-Ruppert).

    With ``W_{t+1} = W_t + dW_t``, ``sum_{j<T} W_j = T W_0 + (T - 1)(W_T - W_0) - sum_t t dW_t``,
    so only ``U = sum_t t dW_t`` is kept, updated on the same rows as ``W`` (sparse updates stay
    sparse).
    """

    def __init__(self, W: FloatArray) -> None:
        self.W0 = W.copy()
        self.U = np.zeros_like(W)
        self.t = 0

    def mean(self, W: FloatArray) -> FloatArray:
        T = self.t
        if T == 0:
            return W.copy()
        return self.W0 + ((T - 1) * (W - self.W0) - self.U) / T


@dataclass(eq=False)
class _Data:
    phi: FloatArray  # (N, d) rewards phi(s_t)
    now: _Codes  # value features of s_t
    nxt: _Codes  # value features of s_{t+1}
    terminated: BoolArray
    truncated: BoolArray
    gamma: float
    average: _IterateAverage | None = None

    def add(self, W: FloatArray, i: int, delta: FloatArray) -> None:
        """``W += x(s_i) delta^T``, keeping the iterate average when one is running."""
        self.now.add(W, i, delta)
        avg = self.average
        if avg is not None:
            if avg.t:
                self.now.add(avg.U, i, avg.t * delta)
            avg.t += 1


class _LinearValueEstimator:
    """Shared fitting loop: ``V_hat(s) = x(s) @ W`` with ``W`` of shape ``(k, d)``.

    Step size: ``alpha / mean ||x(s)||^2`` (for tile coding, ``alpha / n_tilings``; for one-hot
    features, ``alpha``), divided by ``1 + e`` in sweep ``e`` (harmonic decay over sweeps).
    ``alpha=None`` takes the class's ``default_alpha``: 0.5 for TD(0) (Sutton & Barto's
    mountain-car choice), 0.1 for gradient MC and TD(lambda), whose trace multiplies the effective
    step by up to ``1 / (1 - gamma lam)`` (0.5 diverged there on MountainCar). With
    ``average=True`` (the default) the learned ``W_`` is the mean of the iterates over the final
    sweep (Polyak-Ruppert averaging: the iterates are the named algorithm's, their average has
    far less step-size noise); ``average=False`` returns the last iterate. Each sweep visits the
    episodes in an order shuffled by ``seed``, each episode in time order. Fitting starts from
    ``W = 0`` every time.
    The updates are sequential (each changes the next estimate), so fitting loops over
    transitions in Python with vector operations over the ``d`` bases
    (``benchmarks/bench_values.py`` measures the cost).
    """

    def __init__(
        self,
        features: FeatureMap,
        *,
        gamma: float,
        value_features: FeatureMap | None = None,
        alpha: float | None = None,
        sweeps: int = 1,
        average: bool = True,
        seed: int = 0,
    ) -> None:
        self.features = features
        self.gamma = gamma
        self.value_features = value_features
        self.alpha = alpha
        self.sweeps = sweeps
        self.average = average
        self.seed = seed

    def fit(self, transitions: Transitions) -> Self:
        """Learn ``W_`` (``(k, d)``) from ``transitions``; returns ``self``."""
        if not isinstance(transitions, Transitions):
            raise ValueError(f"fit needs a Transitions object; got {type(transitions).__name__}")
        g = check_gamma(self.gamma)
        alpha = self.default_alpha if self.alpha is None else float(self.alpha)
        if not alpha > 0:
            raise ValueError(f"alpha must be > 0; got {self.alpha}")
        if int(self.sweeps) != self.sweeps or self.sweeps < 1:
            raise ValueError(f"sweeps must be a positive integer; got {self.sweeps}")
        self._check_params()
        tr = transitions
        N, d = len(tr), self.features.n_features
        phi = np.asarray(self.features(check_states(tr.states, self.features.dims)))
        if phi.shape != (N, d):
            raise ValueError(
                f"features returned shape {phi.shape} for {N} states; expected ({N}, {d})"
            )
        vf = self.value_features if self.value_features is not None else default_value_features(tr)
        now = _Codes(vf, check_states(tr.states, vf.dims))
        nxt = _Codes(vf, check_states(tr.next_states, vf.dims))
        step0 = alpha / max(now.mean_sq_norm(), 1e-12)
        W = np.zeros((vf.n_features, d))
        gen = np.random.default_rng(self.seed)
        bounds = tr.episode_bounds
        data = _Data(phi, now, nxt, tr.terminated, tr.truncated, g)
        for e in range(int(self.sweeps)):
            step = step0 / (1.0 + e)
            if self.average and e == int(self.sweeps) - 1:
                data.average = _IterateAverage(W)
            for ep in gen.permutation(bounds.size - 1):
                self._episode(W, data, int(bounds[ep]), int(bounds[ep + 1]), step)
        if data.average is not None:
            W = data.average.mean(W)
        if not np.all(np.isfinite(W)):
            raise FloatingPointError("weights diverged (NaN or inf): lower alpha")
        self.W_ = W
        self.value_features_ = vf
        self.n_updates_ = int(self.sweeps) * N
        return self

    def predict(self, states: FloatArray) -> FloatArray:
        """``(B, d)`` estimated ``V_i(s)`` for every state and basis."""
        if not hasattr(self, "W_"):
            raise ValueError(f"{type(self).__name__} is not fitted: call fit first")
        vf = self.value_features_
        x = check_states(states, vf.dims)
        active = getattr(vf, "active", None)
        if active is not None:
            return np.asarray(self.W_[np.asarray(active(x), dtype=np.int64)].sum(axis=1))
        X = np.asarray(vf(x), dtype=np.float64)
        if X.shape != (x.shape[0], vf.n_features):
            raise ValueError(f"value_features returned shape {X.shape}")
        return X @ self.W_

    default_alpha = 0.1

    def _check_params(self) -> None:
        """Validate the estimator's own parameters (subclasses)."""

    def _episode(self, W: FloatArray, data: _Data, lo: int, hi: int, step: float) -> None:
        raise NotImplementedError


class TD0(_LinearValueEstimator):
    """Semi-gradient TD(0) (Sutton & Barto 2018, section 9.3), one update per transition.

    ``delta = phi(s) + gamma * V_hat(s') - V_hat(s)`` (``V_hat(s') = 0`` when the step
    terminated, the estimate at ``s'`` when it was truncated), ``W += step * x(s) delta^T``: a
    ``(d,)`` TD error, one per basis, for one shared feature vector.
    """

    default_alpha = 0.5

    def _episode(self, W: FloatArray, data: _Data, lo: int, hi: int, step: float) -> None:
        g, phi, now, nxt, term = data.gamma, data.phi, data.now, data.nxt, data.terminated
        for i in range(lo, hi):  # sequential: each update changes the next estimate
            if term[i]:
                delta = phi[i] - now.value(W, i)
            else:
                delta = phi[i] + g * nxt.value(W, i) - now.value(W, i)
            delta *= step
            data.add(W, i, delta)


class GradientMC(_LinearValueEstimator):
    """Gradient Monte Carlo (Sutton & Barto 2018, section 9.3), every visit.

    Targets are the discounted returns ``G_t = sum_{k >= t} gamma^(k - t) phi(s_k)`` to the end of
    the episode; an episode cut by a time limit is completed with ``gamma^(T - t) V_hat(s_T)``
    from the weights when the episode is processed. ``W += step * x(s_t) (G_t - V_hat(s_t))^T``.
    """

    def _episode(self, W: FloatArray, data: _Data, lo: int, hi: int, step: float) -> None:
        g, now = data.gamma, data.now
        rewards = data.phi[lo:hi]
        G = np.empty_like(rewards)
        acc = np.zeros(rewards.shape[1])
        if data.truncated[hi - 1] and not data.terminated[hi - 1]:
            acc = np.array(data.nxt.value(W, hi - 1))  # complete a cut return from V_hat(s_T)
        for t in range(hi - lo - 1, -1, -1):  # G_t = phi(s_t) + gamma G_{t+1}, backwards
            acc *= g
            acc += rewards[t]
            G[t] = acc
        if G.shape != rewards.shape:
            raise ValueError(f"returns have shape {G.shape}; expected {rewards.shape}")
        for t, i in enumerate(range(lo, hi)):
            delta = G[t] - now.value(W, i)
            delta *= step
            data.add(W, i, delta)


class TDLambda(_LinearValueEstimator):
    """Semi-gradient TD(lambda), backward view (Sutton & Barto 2018, section 12.2).

    ``z <- gamma lam z + x(s_t)`` (``trace="accumulating"``, the default) or, for binary
    features, ``z[active] <- 1`` after the decay (``"replacing"``); ``W += step * z delta^T`` with
    the ``(d,)`` TD error of TD(0). The trace is shared by all ``d`` bases (the gradient of a
    linear estimate does not depend on the reward) and is reset at each episode start.
    ``lam = 1`` is TD(1), whose accumulating-trace updates sum over an episode to the Monte Carlo
    return's (when the weights change only at the episode's end).
    """

    def __init__(
        self,
        features: FeatureMap,
        *,
        gamma: float,
        lam: float = 1.0,
        trace: Literal["accumulating", "replacing"] = "accumulating",
        value_features: FeatureMap | None = None,
        alpha: float | None = None,
        sweeps: int = 1,
        average: bool = True,
        seed: int = 0,
    ) -> None:
        super().__init__(
            features,
            gamma=gamma,
            value_features=value_features,
            alpha=alpha,
            sweeps=sweeps,
            average=average,
            seed=seed,
        )
        self.lam = lam
        self.trace = trace

    def _check_params(self) -> None:
        if not 0.0 <= float(self.lam) <= 1.0:
            raise ValueError(f"lam must be in [0, 1]; got {self.lam}")
        if self.trace not in ("accumulating", "replacing"):
            raise ValueError(f"trace must be 'accumulating' or 'replacing'; got {self.trace!r}")

    def _episode(self, W: FloatArray, data: _Data, lo: int, hi: int, step: float) -> None:
        g, decay, phi, term = data.gamma, data.gamma * float(self.lam), data.phi, data.terminated
        # Only the value features active in this episode are read or written, so the updates run
        # on those rows of W (the trace is zero elsewhere) and are written back at the end.
        now_idx, nxt_idx = data.now.idx[lo:hi], data.nxt.idx[lo:hi]
        rows = np.unique(np.concatenate([now_idx.ravel(), nxt_idx.ravel()]))
        loc = np.searchsorted(rows, now_idx)
        nloc = np.searchsorted(rows, nxt_idx)
        avg = data.average
        Ul = np.zeros((rows.size, W.shape[1])) if avg is not None else None
        t0 = avg.t if avg is not None else 0
        Wl = W[rows]
        z = np.zeros(rows.size)
        replacing = self.trace == "replacing"
        binary, one = data.now.binary, data.now.one
        X, NX = data.now.X, data.nxt.X
        loc_keys: list[Any] = loc[:, 0].tolist() if one else list(loc)
        nloc_keys: list[Any] = nloc[:, 0].tolist() if one else list(nloc)
        for t, i in enumerate(range(lo, hi)):
            a, b = loc_keys[t], nloc_keys[t]
            if one:
                v = Wl[a]
                x: Any = 1.0
            elif binary:
                v = Wl[a].sum(axis=0)
                x = 1.0
            else:
                x = X[i]
                v = x @ Wl[a]
            if term[i]:
                delta = phi[i] - v
            else:
                vn = Wl[b] if one else Wl[b].sum(axis=0) if binary else NX[i] @ Wl[b]
                delta = phi[i] + g * vn - v
            z *= decay
            if replacing:
                z[a] = x
            else:
                z[a] += x
            delta *= step
            dW = z[:, None] * delta[None, :]
            Wl += dW
            if Ul is not None:
                dW *= t0 + t
                Ul += dW
        W[rows] = Wl
        if avg is not None and Ul is not None:
            avg.U[rows] += Ul
            avg.t += hi - lo
