"""Maximum-entropy (Ziebart et al. 2008) and maximum-causal-entropy (Ziebart et al. 2010) IRL.

Pure functions first: soft Bellman backups, partition functions, visitation and the exact
objectives with their gradients; the estimators :class:`MaxEntIRL` and :class:`MaxCausalEntIRL`
sit on top. Conventions follow :mod:`irlkit.mdp`: ``P`` has shape ``(A, S, S)``; a reward is
``(S, A)`` here (a state reward ``(S,)`` is broadcast over actions). Rewards are in "nats": the
modelled agent picks actions with probability ``exp(Q - V)`` (temperature 1).

Models (write ``r = phi @ theta``):

* MCE (Ziebart, Bagnell & Dey 2010, soft Bellman equations of their section 5):
  ``Q(s, a) = r(s, a) + gamma * sum_s' P(s'|s, a) V(s')``, ``V(s) = log sum_a exp Q(s, a)``,
  ``pi(a|s) = exp(Q(s, a) - V(s))``. Finite horizon: ``V_T = 0`` and ``gamma = 1`` by default.
* MaxEnt (Ziebart, Maas, Bagnell & Dey 2008, Algorithm 1, backward pass in log space): the
  distribution over trajectories ``p(zeta) ∝ prod P(s'|s, a) exp(sum r)`` (their eq. 4), whose
  partition function satisfies ``V(s) = log sum_a sum_s' P(s'|s, a) exp(r(s, a) + gamma V(s'))``;
  it chooses action *and* successor jointly, ``q(a, s'|s) = P(s'|s, a) exp(r + gamma V(s') - V(s))``
  (optimistic about the dynamics; it equals MCE when transitions are deterministic). The 2008
  paper's forward pass uses the untilted ``P``; we use ``q``, which is the exact gradient of the
  likelihood (checked against finite differences in the tests).

Objectives (minimised, mean over the data, plus ``l2 / 2 * |theta|^2``):

* finite horizon ``T``: the dual ``E_{s0~D}[V_0(s0)] - theta . F~ / n`` (the negative
  log-likelihood of the ``n`` demonstrations up to a constant; convex, Ziebart 2010 Thm. 3 /
  Ziebart 2008 eq. 6). Gradient: expected minus empirical feature counts.
* discounted: the negative causal log-likelihood of every observed step,
  ``-(1/N) sum N(s, a) log pi(a|s)`` for MCE and ``-(1/N) sum N(s, a, s') log q(a, s'|s)`` for
  MaxEnt. Each step counts as the start of its own demonstration, so long logs (hours of minutes
  with ``gamma`` 0.95) use all their data. Smooth, not convex in general (it is when the start
  weights ``N(s) - gamma N'(s)`` are non-negative); minimised from ``theta = 0`` by L-BFGS.

Identification: a constant added to a state reward (discounted or finite horizon) leaves every
policy unchanged, and state-action rewards are identified only up to potential shaping; use ``l2``
or compare rewards after centring.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.linalg
from numpy.typing import NDArray
from scipy.optimize import minimize
from scipy.special import logsumexp

from irlkit.mdp import FiniteMDP

__all__ = [
    "SPARSE_MAX_DENSITY",
    "SPARSE_MIN_STATES",
    "FloatArray",
    "IntArray",
    "Kind",
    "MaxCausalEntIRL",
    "MaxEntIRL",
    "SoftSolution",
    "as_sa_reward",
    "discounted_objective",
    "discounted_visitation",
    "finite_horizon_objective",
    "maxent_partition_fh",
    "maxent_soft_vi",
    "mce_partition_fh",
    "mce_soft_vi",
    "solve_discounted",
    "state_action_features",
    "time_indexed_counts",
    "transition_counts",
    "visitation_fh",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

Kind = Literal["mce", "maxent"]


@dataclass(frozen=True)
class SoftSolution:
    """Soft-optimal values. Discounted: ``V`` (S,), ``Q`` (S, A), ``pi`` (S, A); finite horizon:
    ``V`` (T+1, S), ``Q`` (T, S, A), ``pi`` (T, S, A). ``joint`` is MaxEnt's ``q(a, s'|s)``,
    ``(S, A, S)`` or ``(T, S, A, S)``, and None for MCE."""

    V: FloatArray
    Q: FloatArray
    pi: FloatArray
    joint: FloatArray | None = None


def as_sa_reward(reward: FloatArray, n_states: int, n_actions: int) -> FloatArray:
    """A state ``(S,)`` or state-action ``(S, A)`` reward as ``(S, A)``."""
    r = np.asarray(reward, dtype=np.float64)
    if r.shape not in ((n_states,), (n_states, n_actions)):
        raise ValueError(
            f"reward has shape {r.shape}; expected ({n_states},) or ({n_states}, {n_actions})"
        )
    if not np.all(np.isfinite(r)):
        raise ValueError("reward contains NaN or infinite entries")
    if r.ndim == 1:
        return np.broadcast_to(r[:, None], (n_states, n_actions)).copy()
    return r


def _check_P(P: FloatArray) -> FloatArray:
    P = np.asarray(P, dtype=np.float64)
    if P.ndim != 3 or P.shape[1] != P.shape[2]:
        raise ValueError(f"P must have shape (A, S, S); got {P.shape}")
    return P


def _pv(P: FloatArray, V: FloatArray) -> FloatArray:
    """``(S, A)`` expected next value ``sum_s' P[a, s, s'] V[s']``."""
    return np.asarray(P @ V, dtype=np.float64).T


def _policy_kernel(pi: FloatArray, P: FloatArray) -> FloatArray:
    """``(S, S)`` kernel ``sum_a pi[s, a] P[a, s, :]``."""
    out = pi[:, :1] * P[0]
    for a in range(1, P.shape[0]):
        out += pi[:, a : a + 1] * P[a]
    return out


def _row_mix(w: FloatArray, P: FloatArray) -> FloatArray:
    """``(S,)`` ``sum_{s, a} w[s, a] P[a, s, :]``."""
    return np.asarray(sum(w[:, a] @ P[a] for a in range(P.shape[0])), dtype=np.float64)


#: Kernels with at least this many states and at most this density are solved as sparse matrices.
SPARSE_MIN_STATES = 150
SPARSE_MAX_DENSITY = 0.05


def solve_discounted(
    kernel: FloatArray, gamma: float, b: FloatArray, *, transpose: bool = False
) -> FloatArray:
    """Solve ``(I - gamma K) x = b`` (or its transpose) for a ``(S, S)`` kernel ``K``.

    Large sparse kernels (the activity MDP has a few successors per state) use a sparse LU.
    """
    S = kernel.shape[0]
    if S >= SPARSE_MIN_STATES and np.count_nonzero(kernel) <= SPARSE_MAX_DENSITY * S * S:
        M = scipy.sparse.identity(S, format="csc") - gamma * scipy.sparse.csc_matrix(kernel)
        lu = scipy.sparse.linalg.splu(M.T.tocsc() if transpose else M, permc_spec="MMD_ATA")
        return np.asarray(lu.solve(np.asarray(b, dtype=np.float64)), dtype=np.float64)
    A = np.eye(S) - gamma * kernel
    return np.asarray(scipy.linalg.solve(A.T if transpose else A, b), dtype=np.float64)


def _log(x: FloatArray) -> FloatArray:
    with np.errstate(divide="ignore"):
        return np.log(x)


def mce_soft_vi(
    P: FloatArray,
    reward: FloatArray,
    gamma: float,
    *,
    tol: float = 1e-12,
    max_iter: int = 200,
    V0: FloatArray | None = None,
) -> SoftSolution:
    """Discounted MCE soft values by soft policy iteration (exact evaluation, softmax improvement).

    ``P`` (A, S, S), ``reward`` (S,) or (S, A), ``gamma`` in [0, 1). Each evaluation solves
    ``(I - gamma P_pi) V = sum_a pi (r - log pi)``; iteration stops when ``V`` moves by < ``tol``
    (relative). ``V0`` warm-starts the iteration (e.g. from the previous optimiser step).
    """
    P = _check_P(P)
    A, S, _ = P.shape
    r = as_sa_reward(reward, S, A)
    if not 0.0 <= gamma < 1.0:
        raise ValueError(f"gamma must be in [0, 1); got {gamma}")
    V = logsumexp(r, axis=1) if V0 is None else np.asarray(V0, dtype=np.float64)
    for _ in range(max_iter):
        Q = r + gamma * _pv(P, V)
        logpi = Q - logsumexp(Q, axis=1, keepdims=True)
        pi = np.exp(logpi)
        P_pi = _policy_kernel(pi, P)
        b = np.sum(pi * (r - logpi), axis=1)
        V_new = solve_discounted(P_pi, gamma, b)
        delta = float(np.max(np.abs(V_new - V)))
        V = V_new
        if delta <= tol * max(1.0, float(np.max(np.abs(V)))):
            break
    else:
        raise RuntimeError(f"soft policy iteration did not converge in {max_iter} iterations")
    Q = r + gamma * _pv(P, V)
    Vs = logsumexp(Q, axis=1)
    return SoftSolution(V=Vs, Q=Q, pi=np.exp(Q - Vs[:, None]))


def maxent_soft_vi(
    P: FloatArray,
    reward: FloatArray,
    gamma: float,
    *,
    tol: float = 1e-12,
    max_iter: int = 200,
    V0: FloatArray | None = None,
) -> SoftSolution:
    """Discounted MaxEnt (2008) log partition ``V`` (S,) and joint choice ``q(a, s'|s)`` (S, A, S).

    Soft policy iteration over joint choices ``(a, s')`` with log base measure ``log P``.
    ``Q`` (S, A) is ``r + gamma * log sum_s' P exp V`` and ``pi = sum_s' q``.
    """
    P = _check_P(P)
    A, S, _ = P.shape
    r = as_sa_reward(reward, S, A)
    if not 0.0 <= gamma < 1.0:
        raise ValueError(f"gamma must be in [0, 1); got {gamma}")
    logP = _log(P.transpose(1, 0, 2))  # (S, A, S)
    V = logsumexp(r, axis=1) if V0 is None else np.asarray(V0, dtype=np.float64)
    for _ in range(max_iter):
        logits = r[:, :, None] + logP + gamma * V[None, None, :]
        lse = logsumexp(logits, axis=(1, 2))
        q = np.exp(logits - lse[:, None, None])
        M = q.sum(axis=1)
        # log q - log P = r + gamma V(s') - lse is finite even where P = 0.
        ent = -np.sum(
            q * (r[:, :, None] + gamma * V[None, None, :] - lse[:, None, None]), axis=(1, 2)
        )
        b = np.sum(q.sum(axis=2) * r, axis=1) + ent
        V_new = solve_discounted(M, gamma, b)
        delta = float(np.max(np.abs(V_new - V)))
        V = V_new
        if delta <= tol * max(1.0, float(np.max(np.abs(V)))):
            break
    else:
        raise RuntimeError(f"soft policy iteration did not converge in {max_iter} iterations")
    logits = r[:, :, None] + logP + gamma * V[None, None, :]
    Vs = logsumexp(logits, axis=(1, 2))
    q = np.exp(logits - Vs[:, None, None])
    Q = logsumexp(logits, axis=2)
    return SoftSolution(V=Vs, Q=Q, pi=q.sum(axis=2), joint=q)


def mce_partition_fh(
    P: FloatArray, reward: FloatArray, horizon: int, gamma: float = 1.0
) -> SoftSolution:
    """Finite-horizon MCE backward pass (Ziebart 2010 eq. for the soft Bellman recursion).

    Returns ``V`` (T+1, S) with ``V[T] = 0``, ``Q`` (T, S, A), ``pi`` (T, S, A).
    """
    P = _check_P(P)
    A, S, _ = P.shape
    r = as_sa_reward(reward, S, A)
    T = _check_horizon(horizon)
    V = np.zeros((T + 1, S))
    Q = np.zeros((T, S, A))
    for t in range(T - 1, -1, -1):
        Q[t] = r + gamma * _pv(P, V[t + 1])
        V[t] = logsumexp(Q[t], axis=1)
    return SoftSolution(V=V, Q=Q, pi=np.exp(Q - V[:T, :, None]))


def maxent_partition_fh(
    P: FloatArray, reward: FloatArray, horizon: int, gamma: float = 1.0
) -> SoftSolution:
    """Finite-horizon MaxEnt (2008) backward pass, Algorithm 1 in log space.

    ``V[t](s) = log sum_a sum_s' P(s'|s, a) exp(r(s, a) + gamma V[t+1](s'))`` with ``V[T] = 0``;
    ``joint[t]`` (S, A, S) is ``q_t(a, s'|s)``; ``pi[t] = sum_s' joint[t]`` (their ``Z_a / Z_s``).
    """
    P = _check_P(P)
    A, S, _ = P.shape
    r = as_sa_reward(reward, S, A)
    T = _check_horizon(horizon)
    logP = _log(P.transpose(1, 0, 2))
    V = np.zeros((T + 1, S))
    Q = np.zeros((T, S, A))
    joint = np.zeros((T, S, A, S))
    for t in range(T - 1, -1, -1):
        logits = r[:, :, None] + logP + gamma * V[t + 1][None, None, :]
        V[t] = logsumexp(logits, axis=(1, 2))
        Q[t] = logsumexp(logits, axis=2)
        joint[t] = np.exp(logits - V[t][:, None, None])
    return SoftSolution(V=V, Q=Q, pi=joint.sum(axis=3), joint=joint)


def _check_horizon(horizon: int) -> int:
    T = int(horizon)
    if T < 1 or T != horizon:
        raise ValueError(f"horizon must be a positive integer; got {horizon}")
    return T


def visitation_fh(
    P: FloatArray, pi: FloatArray, initial: FloatArray, *, joint: FloatArray | None = None
) -> FloatArray:
    """Expected state-action visitation ``D`` (T, S, A) of a time-indexed policy from ``initial``.

    Forward pass of Ziebart 2008 Algorithm 1: ``D_0(s) = initial(s)``,
    ``D_t(s, a) = D_t(s) pi_t(a|s)``,
    ``D_{t+1}(s') = sum_{s, a} D_t(s, a) P(s'|s, a)``; with ``joint`` (T, S, A, S) the successor
    follows MaxEnt's tilted ``q_t(a, s'|s)`` instead.
    """
    P = _check_P(P)
    T, S, A = pi.shape
    D = np.zeros((T, S, A))
    d = np.asarray(initial, dtype=np.float64)
    for t in range(T):
        D[t] = d[:, None] * pi[t]
        if joint is None:
            d = _row_mix(D[t], P)
        else:
            d = np.einsum("s,sat->t", d, joint[t])
    return D


def discounted_visitation(kernel: FloatArray, start: FloatArray, gamma: float) -> FloatArray:
    """``d = start^T (I - gamma K)^-1``: discounted state visitation (S,) under ``K`` (S, S)."""
    return solve_discounted(kernel, gamma, start, transpose=True)


# ---------------------------------------------------------------------------------------------
# Objectives with exact gradients. ``phi`` is (S, A, d).


def state_action_features(features: FloatArray | None, n_states: int, n_actions: int) -> FloatArray:
    """Features as ``(S, A, d)``: None -> one-hot states; ``(S, d)`` state features broadcast."""
    if features is None:
        return np.broadcast_to(np.eye(n_states)[:, None, :], (n_states, n_actions, n_states)).copy()
    f = np.asarray(features, dtype=np.float64)
    if f.ndim == 2 and f.shape[0] == n_states:
        return np.broadcast_to(f[:, None, :], (n_states, n_actions, f.shape[1])).copy()
    if f.ndim == 3 and f.shape[:2] == (n_states, n_actions):
        return f
    raise ValueError(
        f"features have shape {f.shape}; expected ({n_states}, d) or ({n_states}, {n_actions}, d)"
    )


def discounted_objective(
    theta: FloatArray,
    P: FloatArray,
    gamma: float,
    phi: FloatArray,
    counts: FloatArray,
    kind: Kind,
    cache: dict[str, FloatArray] | None = None,
) -> tuple[float, FloatArray]:
    """Negative mean causal log-likelihood and its gradient (d,), discounted case.

    ``counts`` is ``N(s, a, s')`` (S, A, S); MCE uses only ``N(s, a)``. ``cache`` (a dict kept
    between calls) warm-starts the soft value iteration from the last ``V``.
    """
    V0 = None if cache is None else cache.get("V")
    r = phi @ theta  # (S, A)
    N_sas = counts
    N_sa = N_sas.sum(axis=2)
    n = float(N_sa.sum())
    if kind == "mce":
        sol = mce_soft_vi(P, r, gamma, V0=V0)
        if cache is not None:
            cache["V"] = sol.V
        logpi = sol.Q - sol.V[:, None]
        loss = -float(np.sum(N_sa * logpi)) / n
        pi = sol.pi
        w = N_sa - N_sa.sum(axis=1, keepdims=True) * pi  # (S, A)
        dvec = _row_mix(w, P)
        P_pi = _policy_kernel(pi, P)
        u = solve_discounted(P_pi, gamma, dvec, transpose=True)
        phi_pi = np.einsum("sa,sad->sd", pi, phi)
        grad = -(np.einsum("sa,sad->d", w, phi) + gamma * u @ phi_pi) / n
        return loss, grad
    sol = maxent_soft_vi(P, r, gamma, V0=V0)
    if cache is not None:
        cache["V"] = sol.V
    assert sol.joint is not None
    q = sol.joint
    with np.errstate(divide="ignore"):
        logq = np.log(q)
    seen = N_sas > 0
    if np.any(seen & (q <= 0)):
        s, a, t = np.argwhere(seen & (q <= 0))[0]
        raise ValueError(f"observed transition ({s}, {a}) -> {t} has probability 0 under the MDP")
    loss = -float(np.sum(N_sas[seen] * logq[seen])) / n
    N_s = N_sa.sum(axis=1)
    N_next = N_sas.sum(axis=(0, 1))
    M = q.sum(axis=1)
    q_a = q.sum(axis=2)
    phi_q = np.einsum("sa,sad->sd", q_a, phi)
    u = solve_discounted(M, gamma, gamma * N_next - N_s, transpose=True)
    grad = -(np.einsum("sa,sad->d", N_sa, phi) + u @ phi_q) / n
    return loss, grad


def finite_horizon_objective(
    theta: FloatArray,
    P: FloatArray,
    phi: FloatArray,
    counts: FloatArray,
    kind: Kind,
    gamma: float = 1.0,
) -> tuple[float, FloatArray]:
    """The convex dual ``E_D[V_0] - theta . F~ / n`` and its gradient, finite horizon.

    ``counts`` is ``N_t(s, a)`` (T, S, A) from ``n`` demonstrations of length ``T``; ``D`` is the
    empirical start distribution ``N_0(s) / n``. With ``gamma < 1`` features are discounted by
    ``gamma**t`` in ``F~`` as in the model.
    """
    T = counts.shape[0]
    r = phi @ theta
    n = float(counts[0].sum())
    start = counts[0].sum(axis=1) / n
    disc = gamma ** np.arange(T)
    F_emp = np.einsum("t,tsa,sad->d", disc, counts, phi) / n
    sol = (mce_partition_fh if kind == "mce" else maxent_partition_fh)(P, r, T, gamma)
    loss = float(start @ sol.V[0] - theta @ F_emp)
    D = visitation_fh(P, sol.pi, start, joint=sol.joint)
    F_model = np.einsum("t,tsa,sad->d", disc, D, phi)
    return loss, F_model - F_emp


# ---------------------------------------------------------------------------------------------
# Data helpers


def transition_counts(
    states: IntArray, actions: IntArray, next_states: IntArray, n_states: int, n_actions: int
) -> FloatArray:
    """``N(s, a, s')`` (S, A, S) from ``(N,)`` arrays of observed steps."""
    s, a, t = (np.asarray(x, dtype=np.int64).ravel() for x in (states, actions, next_states))
    if not s.shape == a.shape == t.shape:
        raise ValueError("states, actions and next_states must have the same length")
    for name, x, hi in (
        ("state", s, n_states),
        ("action", a, n_actions),
        ("next state", t, n_states),
    ):
        bad = (x < 0) | (x >= hi)
        if bad.any():
            i = int(np.argmax(bad))
            raise ValueError(f"step {i}: {name} {x[i]} is out of range 0..{hi - 1}")
    flat = (s * n_actions + a) * n_states + t
    return (
        np.bincount(flat, minlength=n_states * n_actions * n_states)
        .astype(np.float64)
        .reshape(n_states, n_actions, n_states)
    )


def time_indexed_counts(
    states: IntArray, actions: IntArray, n_states: int, n_actions: int
) -> FloatArray:
    """``N_t(s, a)`` (T, S, A) from demonstrations ``states`` (n, T) and ``actions`` (n, T)."""
    s = np.asarray(states, dtype=np.int64)
    a = np.asarray(actions, dtype=np.int64)
    if s.ndim != 2 or s.shape != a.shape:
        raise ValueError(
            f"states and actions must both have shape (n, T); got {s.shape} and {a.shape}"
        )
    _n, T = s.shape
    if np.any((s < 0) | (s >= n_states)) or np.any((a < 0) | (a >= n_actions)):
        raise ValueError("a state or action index is out of range")
    flat = (np.arange(T)[None, :] * n_states + s) * n_actions + a
    return (
        np.bincount(flat.ravel(), minlength=T * n_states * n_actions)
        .astype(np.float64)
        .reshape(T, n_states, n_actions)
    )


# ---------------------------------------------------------------------------------------------
# Estimators


class _SoftIRL:
    _kind: Kind = "mce"

    def __init__(
        self,
        *,
        features: FloatArray | None = None,
        horizon: int | None = None,
        l2: float = 0.0,
        max_iter: int = 500,
        gtol: float = 1e-9,
        theta0: FloatArray | None = None,
    ) -> None:
        self.features = features
        self.horizon = horizon
        self.l2 = l2
        self.max_iter = max_iter
        self.gtol = gtol
        self.theta0 = theta0

    def fit(self, mdp: FiniteMDP, counts: FloatArray) -> _SoftIRL:
        """Fit to observed steps of ``mdp``'s dynamics.

        ``counts``: discounted (``horizon=None``, ``mdp.gamma``): ``N(s, a, s')`` (S, A, S) (see
        :func:`transition_counts`; MCE also takes ``N(s, a)`` (S, A)); finite horizon:
        ``N_t(s, a)`` (T, S, A) with ``T = horizon`` (see :func:`time_indexed_counts`).
        """
        A, S = mdp.n_actions, mdp.n_states
        phi = state_action_features(self.features, S, A)
        state_features = self.features is None or np.asarray(self.features).ndim == 2
        c = np.asarray(counts, dtype=np.float64)
        if np.any(~np.isfinite(c)) or np.any(c < 0):
            raise ValueError("counts must be finite and non-negative")
        if self.l2 < 0:
            raise ValueError(f"l2 must be >= 0; got {self.l2}")
        if self.horizon is None:
            if c.shape == (S, A) and self._kind == "mce":
                c = np.concatenate([c[:, :, None], np.zeros((S, A, S - 1))], axis=2)
            if c.shape != (S, A, S):
                raise ValueError(
                    f"counts have shape {c.shape}; expected ({S}, {A}, {S}) N(s, a, s')"
                )
            gamma = mdp.gamma
            cache: dict[str, FloatArray] = {}

            def f(th: FloatArray) -> tuple[float, FloatArray]:
                return discounted_objective(th, mdp.P, gamma, phi, c, self._kind, cache)

        else:
            T = _check_horizon(self.horizon)
            if c.shape != (T, S, A):
                raise ValueError(f"counts have shape {c.shape}; expected ({T}, {S}, {A}) N_t(s, a)")

            def f(th: FloatArray) -> tuple[float, FloatArray]:
                return finite_horizon_objective(th, mdp.P, phi, c, self._kind)

        if c.sum() <= 0:
            raise ValueError("counts are all zero: no demonstrations")
        d = phi.shape[2]
        lam = float(self.l2)

        last: list[tuple[FloatArray, float]] = []  # the last point evaluated and its objective

        def objective(th: FloatArray) -> tuple[float, FloatArray]:
            loss, grad = f(th)
            value = loss + 0.5 * lam * float(th @ th)
            last[:] = [(np.array(th, dtype=np.float64), value)]
            return value, grad + lam * th

        theta0 = np.zeros(d) if self.theta0 is None else np.asarray(self.theta0, dtype=np.float64)
        if theta0.shape != (d,):
            raise ValueError(f"theta0 has shape {theta0.shape}; expected ({d},)")
        history: list[float] = [objective(theta0)[0]]

        def record(xk: FloatArray) -> None:
            # L-BFGS-B reports the accepted iterate, its last evaluation: reuse that value
            if last and np.array_equal(last[0][0], xk):
                history.append(last[0][1])
            else:
                history.append(objective(xk)[0])

        res = minimize(
            objective,
            theta0,
            jac=True,
            method="L-BFGS-B",
            callback=record,
            options={"maxiter": self.max_iter, "gtol": self.gtol, "ftol": 1e-15},
        )
        theta = np.asarray(res.x, dtype=np.float64)
        self.theta_ = theta
        r_sa = phi @ theta
        self.reward_ = r_sa[:, 0].copy() if state_features else r_sa
        if self.horizon is None:
            solver: Callable[..., SoftSolution] = (
                mce_soft_vi if self._kind == "mce" else maxent_soft_vi
            )
            self.policy_ = solver(mdp.P, r_sa, mdp.gamma).pi
        else:
            solver = mce_partition_fh if self._kind == "mce" else maxent_partition_fh
            self.policy_ = solver(mdp.P, r_sa, int(self.horizon)).pi
        self.objective_ = float(res.fun)
        self.history_ = np.asarray(history)
        self.n_iter_ = int(res.nit)
        self.converged_ = bool(res.success)
        self.message_ = str(res.message)
        return self


class MaxCausalEntIRL(_SoftIRL):
    """Maximum causal entropy IRL (Ziebart, Bagnell & Dey 2010) for a finite MDP.

    Args:
        features: None (one-hot state reward), ``(S, d)`` state features or ``(S, A, d)``
            state-action features; the reward is ``features @ theta_``.
        horizon: None for the discounted infinite-horizon model (``mdp.gamma``), else ``T``.
        l2: weight of ``l2 / 2 * |theta|^2`` added to the mean negative log-likelihood.
        max_iter, gtol: L-BFGS-B limits (scipy.optimize.minimize on the exact gradient).
        theta0: starting point (zeros by default).

    Attributes after ``fit``: ``theta_`` (d,), ``reward_`` ((S,) for state features, (S, A)
    otherwise), ``policy_`` (soft-optimal, (S, A) or (T, S, A)), ``objective_``, ``history_``
    (objective per L-BFGS iteration), ``n_iter_``, ``converged_``, ``message_``.
    """

    _kind: Kind = "mce"


class MaxEntIRL(_SoftIRL):
    """Maximum entropy IRL (Ziebart, Maas, Bagnell & Dey 2008) for a finite MDP.

    Same arguments and attributes as :class:`MaxCausalEntIRL`; the model is the 2008
    trajectory distribution (see the module docstring). Discounted fitting needs ``N(s, a, s')``.
    """

    _kind: Kind = "maxent"
