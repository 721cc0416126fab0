"""REINFORCE with a learned state-value baseline: a linear softmax policy over RBF features.

A policy-gradient expert (Williams 1992; Sutton & Barto 2018, section 13.4).
Plain numpy, batched episodes through a :class:`~irlkit.envs.base.BatchedEnv`, seeded. It is not
irlkit's default expert (the planner and the energy controllers are); it is here to measure how far
a policy gradient gets on the same tasks with a bounded budget.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from irlkit._progress import ProgressBar
from irlkit.envs.base import BatchedEnv, FloatArray, IntArray, as_generator

__all__ = [
    "RBFFeatures",
    "Reinforce",
    "SoftmaxPolicy",
    "discounted_returns",
    "softmax_probs",
]


@dataclass(frozen=True, eq=False)
class RBFFeatures:
    """Gaussian radial basis functions on a regular grid over a state box, plus a constant.

    ``phi(s)_k = exp(-0.5 * sum_d ((s_d - c_kd) / w_d)**2)`` with centres ``c`` on a grid of
    ``n_per_dim`` points per dimension and widths ``w_d = (high_d - low_d) / (n_per_dim - 1)``
    (``/ n_per_dim`` on periodic dimensions, where the difference wraps to ``[-pi*, pi*)``).
    The last feature is the constant 1. Calling it maps ``(B, n) -> (B, n_features)``.
    """

    low: FloatArray
    high: FloatArray
    n_per_dim: int
    periodic: NDArray[np.bool_] | None = None

    def __post_init__(self) -> None:
        low = np.asarray(self.low, dtype=np.float64).reshape(-1)
        high = np.asarray(self.high, dtype=np.float64).reshape(-1)
        if low.shape != high.shape or not np.all(high > low):
            raise ValueError(f"RBF box needs high > low per dimension; got {low} and {high}")
        if self.n_per_dim < 2:
            raise ValueError(f"n_per_dim must be >= 2; got {self.n_per_dim}")
        per = np.zeros(low.shape, dtype=bool) if self.periodic is None else self.periodic
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)
        object.__setattr__(self, "periodic", np.asarray(per, dtype=bool).reshape(low.shape))

    @property
    def n_features(self) -> int:
        return int(self.n_per_dim ** self.low.shape[0]) + 1

    def _centres_widths(self) -> tuple[FloatArray, FloatArray]:
        assert self.periodic is not None
        k = self.n_per_dim
        axes, widths = [], []
        for d in range(self.low.shape[0]):
            span = self.high[d] - self.low[d]
            if self.periodic[d]:
                axes.append(self.low[d] + span * np.arange(k) / k)
                widths.append(span / k)
            else:
                axes.append(np.linspace(self.low[d], self.high[d], k))
                widths.append(span / (k - 1))
        mesh = np.meshgrid(*axes, indexing="ij")
        return np.stack([m.reshape(-1) for m in mesh], axis=1), np.asarray(widths)

    def __call__(self, states: FloatArray) -> FloatArray:
        s = np.asarray(states, dtype=np.float64)
        if s.ndim != 2 or s.shape[1] != self.low.shape[0]:
            raise ValueError(f"states must have shape (B, {self.low.shape[0]}); got {s.shape}")
        assert self.periodic is not None
        centres, widths = self._centres_widths()
        diff = s[:, None, :] - centres[None, :, :]  # (B, K, n)
        span = self.high - self.low
        wrapped = np.mod(diff + span / 2, span) - span / 2
        diff = np.where(self.periodic, wrapped, diff)
        phi = np.exp(-0.5 * np.sum((diff / widths) ** 2, axis=2))
        return np.concatenate([phi, np.ones((s.shape[0], 1))], axis=1)


def softmax_probs(phi: FloatArray, theta: FloatArray) -> FloatArray:
    """``(B, A)`` action probabilities of a linear softmax policy: ``softmax(phi @ theta)``.

    ``phi`` is ``(B, d)`` and ``theta`` ``(d, A)``.
    """
    logits = phi @ theta
    logits -= logits.max(axis=1, keepdims=True)
    e = np.exp(logits)
    out: FloatArray = e / e.sum(axis=1, keepdims=True)
    return out


def discounted_returns(rewards: FloatArray, alive: NDArray[np.bool_], gamma: float) -> FloatArray:
    """``(T, B)`` returns ``G_t = sum_k gamma**k r_{t+k}`` over the steps that were taken.

    ``rewards`` and ``alive`` are ``(T, B)``; rewards where ``alive`` is False are ignored.
    """
    r = np.where(alive, rewards, 0.0)
    G = np.zeros_like(r)
    acc = np.zeros(r.shape[1])
    for t in range(r.shape[0] - 1, -1, -1):  # loop over time steps of a batched rollout
        acc = r[t] + gamma * acc
        G[t] = acc
    return G


class SoftmaxPolicy:
    """A linear softmax policy over ``features``.

    With ``greedy=True`` it takes the most probable action (ties to the lowest index) and is
    deterministic; otherwise it samples with its own generator ``rng`` (a Generator or seed),
    which sampling requires (``probs`` works without one).
    """

    def __init__(
        self,
        features: RBFFeatures,
        theta: FloatArray,
        *,
        greedy: bool = False,
        rng: np.random.Generator | int | None = None,
    ) -> None:
        self.features = features
        self.theta = np.asarray(theta, dtype=np.float64)
        self.greedy = greedy
        self.deterministic = greedy
        self._rng = as_generator(rng, "SoftmaxPolicy")

    def probs(self, states: FloatArray) -> FloatArray:
        """``(B, A)`` action probabilities."""
        return softmax_probs(self.features(states), self.theta)

    def __call__(self, states: FloatArray) -> IntArray:
        p = self.probs(states)
        if self.greedy:
            return np.argmax(p, axis=1).astype(np.int64)
        if self._rng is None:
            raise ValueError(
                "SoftmaxPolicy: sampling needs rng (a numpy.random.Generator or an int seed); "
                "pass rng=... or use greedy=True"
            )
        return _sample(p, self._rng)


def _sample(p: FloatArray, rng: np.random.Generator) -> IntArray:
    """One action per row of ``p`` ``(B, A)`` by inverse CDF."""
    u = rng.random((p.shape[0],))
    c = np.cumsum(p, axis=1)
    return np.minimum((u[:, None] > c).sum(axis=1), p.shape[1] - 1).astype(np.int64)


class Reinforce:
    """REINFORCE with a linear state-value baseline (scikit-learn style: ``fit`` returns self).

    Args:
        features: state features (``(B, n) -> (B, d)``), e.g. :class:`RBFFeatures`.
        gamma: discount of the returns.
        learning_rate: step of the policy parameters (Adam).
        baseline_learning_rate: step of the baseline weights (Adam).
        batch_size: episodes per update, run as one batch.
        n_iterations: updates.
        max_steps: episode limit (defaults to the env's ``max_episode_steps``).
        seed: seed of the generator for start states, actions and env noise.
        progress: show a rich progress bar.

    Learned attributes: ``theta_`` ``(d, A)``, ``baseline_`` ``(d,)``, ``history_`` (mean
    undiscounted return of the training batch per iteration), ``lengths_`` (mean length).
    """

    def __init__(
        self,
        features: RBFFeatures,
        *,
        gamma: float = 0.99,
        learning_rate: float = 0.05,
        baseline_learning_rate: float = 0.1,
        batch_size: int = 64,
        n_iterations: int = 100,
        max_steps: int | None = None,
        seed: int = 0,
        progress: bool = False,
    ) -> None:
        self.features = features
        self.gamma = gamma
        self.learning_rate = learning_rate
        self.baseline_learning_rate = baseline_learning_rate
        self.batch_size = batch_size
        self.n_iterations = n_iterations
        self.max_steps = max_steps
        self.seed = seed
        self.progress = progress

    def fit(self, env: BatchedEnv) -> Reinforce:
        """Train on ``env``; returns ``self``."""
        if not 0.0 <= self.gamma <= 1.0:
            raise ValueError(f"gamma must be in [0, 1]; got {self.gamma}")
        if self.batch_size < 1 or self.n_iterations < 0:
            raise ValueError("batch_size must be >= 1 and n_iterations >= 0")
        horizon = self.max_steps if self.max_steps is not None else env.max_episode_steps
        if horizon is None or horizon < 1:
            raise ValueError(f"env {env.name!r} has no time limit: pass max_steps >= 1")
        rng = np.random.default_rng(self.seed)
        d = self.features.n_features
        theta = np.zeros((d, env.n_actions))
        w = np.zeros(d)
        adam_t = _Adam(theta.shape, self.learning_rate)
        adam_w = _Adam(w.shape, self.baseline_learning_rate)
        history, lengths = [], []
        bar = ProgressBar(self.progress, "REINFORCE", total=self.n_iterations)
        try:
            for _ in range(self.n_iterations):
                phi, actions, rewards, alive = _rollout(
                    env, self.features, theta, rng, self.batch_size, horizon
                )
                G = discounted_returns(rewards, alive, self.gamma)  # (T, B)
                m = alive.astype(np.float64)
                n = max(m.sum(), 1.0)
                value = phi @ w  # (T, B)
                adv = (G - value) * m
                # baseline: gradient of the mean squared error 0.5 (G - phi w)^2
                grad_w = -np.einsum("tb,tbd->d", adv, phi) / n
                # policy: gradient of -sum (G - b) log pi(a|s)
                probs = softmax_probs(phi.reshape(-1, d), theta).reshape(*phi.shape[:2], -1)
                onehot = np.eye(env.n_actions)[actions]
                scale = adv / (np.sqrt(np.sum(adv**2) / n) + 1e-8)
                grad_t = -np.einsum("tbd,tba->da", phi * scale[..., None], onehot - probs) / n
                theta = theta - adam_t.step(grad_t)
                w = w - adam_w.step(grad_w)
                history.append(float(np.sum(rewards * m) / self.batch_size))
                lengths.append(float(m.sum() / self.batch_size))
                bar.step(f"REINFORCE (return {history[-1]:.1f})")
        finally:
            bar.close()
        self.theta_ = theta
        self.baseline_ = w
        self.history_ = np.asarray(history)
        self.lengths_ = np.asarray(lengths)
        return self

    def policy(
        self, *, greedy: bool = False, rng: np.random.Generator | int | None = None
    ) -> SoftmaxPolicy:
        """The learned policy (sampling with ``rng``, or greedy and deterministic).

        A sampling policy (``greedy=False``) needs ``rng`` (a Generator or int seed) to be called.
        """
        if not hasattr(self, "theta_"):
            raise ValueError("Reinforce is not fitted: call fit(env) first")
        return SoftmaxPolicy(self.features, self.theta_, greedy=greedy, rng=rng)


class _Adam:
    """Adam (Kingma & Ba 2015) on one parameter array; ``step(grad)`` returns the update."""

    def __init__(self, shape: tuple[int, ...], lr: float) -> None:
        self.lr, self.t = lr, 0
        self.m = np.zeros(shape)
        self.v = np.zeros(shape)

    def step(self, grad: FloatArray) -> FloatArray:
        self.t += 1
        self.m = 0.9 * self.m + 0.1 * grad
        self.v = 0.999 * self.v + 0.001 * grad**2
        m_hat = self.m / (1 - 0.9**self.t)
        v_hat = self.v / (1 - 0.999**self.t)
        out: FloatArray = self.lr * m_hat / (np.sqrt(v_hat) + 1e-8)
        return out


def _rollout(
    env: BatchedEnv,
    features: RBFFeatures,
    theta: FloatArray,
    rng: np.random.Generator,
    n: int,
    horizon: int,
) -> tuple[FloatArray, IntArray, FloatArray, NDArray[np.bool_]]:
    """``n`` episodes of at most ``horizon`` steps: ``phi (T, n, d)``, actions, rewards, alive."""
    states = env.reset(rng, n)
    d = features.n_features
    phi = np.zeros((horizon, n, d))
    actions = np.zeros((horizon, n), dtype=np.int64)
    rewards = np.zeros((horizon, n))
    alive = np.zeros((horizon, n), dtype=bool)
    running = np.ones(n, dtype=bool)
    T = 0
    for t in range(horizon):  # loop over time steps of the batched rollout
        if not running.any():
            break
        f = features(states)
        a = _sample(softmax_probs(f, theta), rng)
        res = env.step(states, a, rng if not env.deterministic else None)
        phi[t], actions[t], rewards[t], alive[t] = f, a, res.reward, running
        states = np.where(running[:, None], res.next_states, states)
        running = running & ~np.asarray(res.terminated, dtype=bool)
        T = t + 1
    return phi[:T], actions[:T], rewards[:T], alive[:T]
