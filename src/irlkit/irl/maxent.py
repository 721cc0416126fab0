"""Maximum-entropy (Ziebart et al. 2008) and maximum-causal-entropy (Ziebart et al. 2010) IRL.

Pure functions first: the soft Bellman backups, partition functions and visitation
(:mod:`irlkit.irl.soft_bellman`), then the exact objectives with their gradients; the estimators
:class:`MaxEntIRL` and :class:`MaxCausalEntIRL` sit on top. Conventions follow
:mod:`irlkit.mdp`: ``P`` has shape ``(A, S, S)``; a reward is ``(S, A)`` here (a state reward
``(S,)`` is broadcast over actions). Rewards are in "nats": the modelled agent picks actions with
probability ``exp(Q - V)`` (temperature 1).

Models (write ``r = phi @ theta``):

* MCE (Ziebart, Bagnell & Dey 2010, soft Bellman equations of their section 5):
  ``Q(s, a) = r(s, a) + gamma * sum_s' P(s'|s, a) V(s')``, ``V(s) = log sum_a exp Q(s, a)``,
  ``pi(a|s) = exp(Q(s, a) - V(s))``. Finite horizon: ``V_T = 0``; the estimators use the MDP's
  ``gamma`` unless given ``gamma`` (``1.0`` for the undiscounted model, which ``FiniteMDP`` cannot
  hold); the pure functions take ``gamma = 1`` by default.
* MaxEnt (Ziebart, Maas, Bagnell & Dey 2008, Algorithm 1, backward pass in log space): the
  distribution over trajectories ``p(zeta) ∝ prod P(s'|s, a) exp(sum r)`` (their eq. 4), whose
  partition function satisfies ``V(s) = log sum_a sum_s' P(s'|s, a) exp(r(s, a) + gamma V(s'))``;
  it chooses action *and* successor jointly, ``q(a, s'|s) = P(s'|s, a) exp(r + gamma V(s') - V(s))``
  (optimistic about the dynamics; it equals MCE when transitions are deterministic). The 2008
  paper's forward pass uses the untilted ``P``; we use ``q``, which is the exact gradient of the
  likelihood (checked against finite differences in the tests).

Objectives (minimised, mean over the data, plus ``l2 / 2 * |theta|^2``):

* finite horizon ``T``: the dual ``E_{s0~D}[V_0(s0)] - theta . F~ / n`` (convex; Ziebart 2010
  Thm. 3 / Ziebart 2008 eq. 6), with features discounted by ``gamma**t`` when the MDP's
  ``gamma`` is below 1. Gradient: expected minus empirical feature counts, so its minimiser
  matches the demonstrations' feature counts. It equals the mean negative (causal)
  log-likelihood of the ``n`` demonstrations only for deterministic dynamics and ``gamma = 1``
  (then ``sum_t log pi_t(a_t|s_t)`` telescopes to ``theta . F(zeta) - V_0(s_0)``); with stochastic
  dynamics the two differ by ``sum_t (E_P[V_{t+1}] - V_{t+1}(s_{t+1}))``, a theta-dependent term
  that vanishes only in expectation over the dynamics.
* discounted: the negative causal log-likelihood of every observed step,
  ``-(1/N) sum N(s, a) log pi(a|s)`` for MCE and ``-(1/N) sum N(s, a, s') log q(a, s'|s)`` for
  MaxEnt. Each step counts as the start of its own demonstration, so long logs (hours of minutes
  with ``gamma`` 0.95) use all their data. Smooth, not convex in general (it is when the start
  weights ``N(s) - gamma N'(s)`` are non-negative); minimised from ``theta = 0`` by L-BFGS.

Identification: a constant added to a state reward (discounted or finite horizon) leaves every
policy unchanged, and state-action rewards are identified only up to potential shaping; use ``l2``
or compare rewards after centring.

Boundedness: when the data never show some action (a deterministic expert), the likelihood has
no finite maximiser and, with ``l2 = 0``, L-BFGS drives rewards apart without bound (to 1e15 on
NR00's grid world) until demonstrated actions get probability 0 in float64. The estimators'
default ``l2`` is therefore :data:`DEFAULT_L2` (``1e-3`` per step), a Gaussian prior that keeps
every reward finite; pass ``l2=0`` for the unregularised maximum-likelihood fit.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar, Literal, Self

import numpy as np
from scipy.optimize import minimize

from irlkit._arrays import FloatArray, IntArray
from irlkit.irl._estimator import Estimator, finite_basis, learned
from irlkit.irl.soft_bellman import (
    SoftSolution,
    _check_horizon,
    _policy_kernel,
    _row_mix,
    maxent_partition_fh,
    maxent_soft_vi,
    mce_partition_fh,
    mce_soft_vi,
    solve_discounted,
    state_action_features,
    visitation_fh,
)
from irlkit.mdp import FiniteMDP
from irlkit.rewards import LinearReward

__all__ = [
    "DEFAULT_L2",
    "DEFAULT_TOL",
    "MAX_REWARD_RANGE",
    "FloatArray",
    "IntArray",
    "Kind",
    "MaxCausalEntIRL",
    "MaxEntIRL",
    "SoftSolution",
    "discounted_objective",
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


Kind = Literal["mce", "maxent"]

#: Default weight of ``l2 / 2 * |theta|^2``: keeps rewards bounded when the data never show an
#: action (see the module docstring).
DEFAULT_L2 = 1e-3
#: Default bound on the final gradient's largest entry for ``converged_``.
DEFAULT_TOL = 1e-6
#: A reward range above this (nats) makes float64 probabilities underflow to 0: a fit that gets
#: there has drifted toward an infinite maximiser and is not reported as converged.
MAX_REWARD_RANGE = 700.0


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


@dataclass(kw_only=True, eq=False)
class _SoftIRL(Estimator):
    _kind: ClassVar[Kind] = "mce"

    features: Any = None
    horizon: int | None = None
    l2: float = DEFAULT_L2
    max_iter: int = 500
    gtol: float = 1e-9
    tol: float = DEFAULT_TOL
    theta0: FloatArray | None = None
    gamma: float | None = None

    alpha_: FloatArray = learned()
    reward_: LinearReward = learned()
    reward_table_: FloatArray = learned()
    features_: Any = learned()
    policy_: FloatArray = learned()
    objective_: float = learned()
    history_: FloatArray = learned()
    n_iter_: int = learned()
    grad_norm_: float = learned()
    reward_range_: float = learned()
    converged_: bool = learned()
    message_: str = learned()

    def fit(self, mdp: FiniteMDP, expert: Any, features: Any = None) -> Self:
        """Fit to the expert's observed steps of ``mdp``'s dynamics.

        ``expert``: :class:`~irlkit.data.Demonstrations` whose observations are state indices
        (their ``N(s, a, s')``; discounted model only), or counts. Discounted (``horizon=None``,
        ``mdp.gamma``): ``N(s, a, s')`` (S, A, S) (see :func:`transition_counts`; MCE also
        takes ``N(s, a)`` (S, A)); finite horizon: ``N_t(s, a)`` (T, S, A) with ``T = horizon``
        (see :func:`time_indexed_counts`).

        ``features``: the reward basis, as in the constructor (``None``, ``(S, d)``, ``(S, A, d)``
        or a feature map of the state index); given here, it is used instead of the
        constructor's (which stays as it is), and kept as ``features_``.
        """
        from irlkit.irl.inputs import finite_counts, is_demonstrations

        chosen = self.features if features is None else features
        A, S = mdp.n_actions, mdp.n_states
        basis, table = finite_basis(chosen, S)
        if is_demonstrations(expert):
            if self.horizon is not None:
                raise ValueError(
                    "finite-horizon fitting needs time-indexed counts N_t(s, a) "
                    "(time_indexed_counts), not demonstrations"
                )
            expert = finite_counts(expert, S, A)
        phi = state_action_features(table, S, A)
        if not np.isfinite(self.l2) or self.l2 < 0:
            raise ValueError(f"l2 must be a finite number >= 0; got {self.l2}")
        if not np.isfinite(self.tol) or self.tol <= 0:
            raise ValueError(f"tol must be a finite number > 0; got {self.tol}")
        gamma = mdp.gamma if self.gamma is None else float(self.gamma)
        top = 1.0 if self.horizon is not None else np.nextafter(1.0, 0.0)
        if not 0.0 <= gamma <= top:
            raise ValueError(
                f"gamma must be in [0, {'1]' if self.horizon is not None else '1)'} for "
                f"{'a finite horizon' if self.horizon is not None else 'the discounted model'}; "
                f"got {gamma}"
            )
        res, history = self._minimise(self._loss(mdp, expert, phi, gamma), phi.shape[2])
        theta = np.asarray(res.x, dtype=np.float64)
        self.alpha_ = theta
        self.features_ = chosen
        self.reward_ = LinearReward(basis, theta)
        r_sa = phi @ theta
        self.reward_table_ = r_sa[:, 0].copy() if table.ndim == 2 else r_sa
        if self.horizon is None:
            solver: Callable[..., SoftSolution] = (
                mce_soft_vi if self._kind == "mce" else maxent_soft_vi
            )
            self.policy_ = solver(mdp.P, r_sa, gamma).pi
        else:
            solver = mce_partition_fh if self._kind == "mce" else maxent_partition_fh
            self.policy_ = solver(mdp.P, r_sa, int(self.horizon), gamma).pi
        self._report(res, history, float(np.ptp(r_sa)))
        return self

    def _loss(
        self, mdp: FiniteMDP, expert: Any, phi: FloatArray, gamma: float
    ) -> Callable[[FloatArray], tuple[float, FloatArray]]:
        """The data's objective and gradient at ``theta``, after checking the counts."""
        A, S = mdp.n_actions, mdp.n_states
        c = np.asarray(expert, dtype=np.float64)
        if np.any(~np.isfinite(c)) or np.any(c < 0):
            raise ValueError("counts must be finite and non-negative")
        if self.horizon is None:
            if c.shape == (S, A) and self._kind == "mce":
                c = np.concatenate([c[:, :, None], np.zeros((S, A, S - 1))], axis=2)
            if c.shape != (S, A, S):
                raise ValueError(
                    f"counts have shape {c.shape}; expected ({S}, {A}, {S}) N(s, a, s')"
                )
            cache: dict[str, FloatArray] = {}

            def f(th: FloatArray) -> tuple[float, FloatArray]:
                return discounted_objective(th, mdp.P, gamma, phi, c, self._kind, cache)

        else:
            T = _check_horizon(self.horizon)
            if c.shape != (T, S, A):
                raise ValueError(f"counts have shape {c.shape}; expected ({T}, {S}, {A}) N_t(s, a)")

            def f(th: FloatArray) -> tuple[float, FloatArray]:
                return finite_horizon_objective(th, mdp.P, phi, c, self._kind, gamma)

        if c.sum() <= 0:
            raise ValueError("counts are all zero: no demonstrations")
        return f

    def _minimise(
        self, f: Callable[[FloatArray], tuple[float, FloatArray]], d: int
    ) -> tuple[Any, list[float]]:
        """L-BFGS-B on ``f`` plus the L2 prior from ``theta0``: scipy's result and the
        objective at every accepted iterate."""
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
        return res, history

    def _report(self, res: Any, history: list[float], reward_range: float) -> None:
        """The fit's diagnostics: objective, history, gradient, convergence and its message."""
        final_grad = np.asarray(res.jac, dtype=np.float64)  # the gradient at res.x
        self.objective_ = float(res.fun)
        self.history_ = np.asarray(history)
        self.n_iter_ = int(res.nit)
        self.grad_norm_ = float(np.max(np.abs(final_grad))) if final_grad.size else 0.0
        self.reward_range_ = reward_range
        small = bool(np.isfinite(self.grad_norm_) and self.grad_norm_ <= self.tol)
        bounded = bool(np.isfinite(self.reward_range_) and self.reward_range_ <= MAX_REWARD_RANGE)
        self.converged_ = small and bounded
        if not bounded:
            self.message_ = (
                f"rewards drifted {self.reward_range_:.3g} nats apart (over {MAX_REWARD_RANGE}): "
                "the likelihood has no finite maximiser; use l2 > 0"
            )
        elif not small:
            self.message_ = (
                f"gradient {self.grad_norm_:.3g} is above tol {self.tol:g} ({res.message})"
            )
        else:
            self.message_ = f"gradient {self.grad_norm_:.3g} <= tol {self.tol:g} ({res.message})"


@dataclass(kw_only=True, eq=False)
class MaxCausalEntIRL(_SoftIRL):
    """Maximum causal entropy IRL (Ziebart, Bagnell & Dey 2010) for a finite MDP.

    Args:
        features: None (one-hot state reward), ``(S, d)`` state features, ``(S, A, d)``
            state-action features or a feature map of the state index; the reward is
            ``features @ alpha_``. ``fit``'s own ``features`` argument, when given, is used
            instead (this setting is never written by ``fit``).
        horizon: None for the discounted infinite-horizon model, else ``T``.
        gamma: the discount; None (default) uses ``mdp.gamma`` on both paths. ``FiniteMDP``
            holds ``gamma < 1`` only, so the undiscounted finite-horizon model (Ziebart 2008)
            needs ``gamma=1.0`` here; the discounted path needs ``gamma < 1``.
        l2: weight of ``l2 / 2 * |theta|^2`` added to the mean negative log-likelihood
            (default :data:`DEFAULT_L2` = 1e-3, which keeps rewards bounded when the data never
            show some action; 0 for the unregularised fit, which may diverge).
        max_iter, gtol: L-BFGS-B limits (scipy.optimize.minimize on the exact gradient).
        tol: ``converged_`` requires the final gradient's largest entry to be at most this
            (default :data:`DEFAULT_TOL` = 1e-6), whatever L-BFGS-B's own stopping reason.
        theta0: starting point (zeros by default).

    Attributes after ``fit``: ``alpha_`` (d,), ``reward_`` (a
    :class:`~irlkit.rewards.LinearReward` over the basis: :class:`~irlkit.features.Tabular`
    for ``None``, :class:`~irlkit.irl._estimator.FeatureTable` for a table, whose state-action
    rows are ``[s, a]``), ``reward_table_`` (the reward in every state, (S,) for state features,
    (S, A) otherwise), ``features_`` (the basis used), ``policy_`` (soft-optimal, (S, A) or
    (T, S, A)), ``objective_``, ``history_`` (objective per L-BFGS iteration), ``n_iter_``,
    ``grad_norm_`` (largest entry of the final gradient), ``reward_range_`` (nats),
    ``converged_`` (True exactly when ``grad_norm_ <= tol`` and ``reward_range_ <=
    MAX_REWARD_RANGE``: a fit whose rewards drifted toward infinity is not converged even when
    its gradient vanished), ``message_``.
    """

    _kind: ClassVar[Kind] = "mce"


@dataclass(kw_only=True, eq=False)
class MaxEntIRL(_SoftIRL):
    """Maximum entropy IRL (Ziebart, Maas, Bagnell & Dey 2008) for a finite MDP.

    Same arguments and attributes as :class:`MaxCausalEntIRL`; the model is the 2008
    trajectory distribution (see the module docstring). Discounted fitting needs ``N(s, a, s')``.
    """

    _kind: ClassVar[Kind] = "maxent"
