"""Ng & Russell's finite-state LP IRL (NR00 section 3), with the lambda phase-transition search.

For an expert policy ``pi`` (``a1 = pi(s)``) in a finite MDP with known ``P`` and ``gamma``, with
``G = (I - gamma P_a1)^-1`` and ``M_a = (P_a1 - P_a) G`` (rows of the non-expert actions), the LP is

    maximize    sum_s  min_{a != a1(s)}  (M_a R)_s  -  lambda * ||R||_1
    subject to  (M_a R)_s >= 0   for every s and a != a1(s),     |R_s| <= R_max.

It is written with auxiliary variables ``t_s`` (the per-state minimum) and ``u_s >= |R_s|``
(two-sided: ``u >= R`` and ``u >= -R``) as one sparse LP over ``x = (R, t, u)`` and solved by HiGHS.
``G`` is never formed: ``M_a`` comes from one LU solve with ``(I - gamma P_a1)^T``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import scipy.linalg
import scipy.sparse as sp
from numpy.typing import NDArray

from irlkit._arrays import FloatArray
from irlkit.irl._lp import solve_lp
from irlkit.mdp import FiniteMDP, check_policy, policy_transitions

__all__ = [
    "DEGENERATE_MARGIN",
    "ZERO_REWARD_NORM",
    "FiniteLPIRL",
    "FiniteLPResult",
    "FloatArray",
    "PhaseTransition",
    "find_phase_transition",
    "margin_matrix",
    "solve_finite_lp",
]


#: Rewards with an L1 norm at or below this count as zero (the phase transition's "R = 0").
ZERO_REWARD_NORM = 1e-8
#: A solution is degenerate when its summed minimum margin is at most this times ``r_max * S``:
#: no state then prefers the expert's action strictly (a constant reward, under which every
#: policy is optimal, is the typical case), so the reward says nothing about the policy.
DEGENERATE_MARGIN = 1e-7


def margin_matrix(
    mdp: FiniteMDP, policy: NDArray[np.int64]
) -> tuple[FloatArray, NDArray[np.int64]]:
    """The NR00 constraint rows ``M`` (K, S) and the state each row belongs to (K,).

    Row ``k`` is ``(P_a1(s) - P_a(s)) (I - gamma P_a1)^-1`` for one state ``s`` and one non-expert
    action ``a``, so ``M @ R`` holds every margin of the expert over a deviation.
    """
    pi = check_policy(policy, mdp)
    S, A = mdp.n_states, mdp.n_actions
    if A < 2:
        raise ValueError("the MDP has a single action; there is nothing to be optimal against")
    P_pi = policy_transitions(mdp, pi)  # (S, S)
    # D[a, s] = P_pi[s] - P_a[s], kept only for a != pi(s).
    D = P_pi[None, :, :] - mdp.P  # (A, S, S)
    mask = np.arange(A)[:, None] != pi[None, :]  # (A, S)
    rows = D[mask]  # (K, S), ordered by action then state
    owner = np.broadcast_to(np.arange(S)[None, :], (A, S))[mask].astype(np.int64)
    # rows @ G = solve(G^-T, rows^T)^T with G^-1 = I - gamma P_pi.
    lhs = (np.eye(S) - mdp.gamma * P_pi).T
    M = scipy.linalg.solve(lhs, rows.T).T
    return np.asarray(M, dtype=np.float64), owner


@dataclass(frozen=True)
class FiniteLPResult:
    """One solve of the NR00 section 3 LP.

    Attributes:
        reward: ``(S,)`` recovered reward.
        lam: the L1 weight used.
        objective: the LP objective at the optimum (sum of minimum margins minus lam * ||R||_1).
        sum_min_margin: the first term of the objective alone.
        l1_norm: ``||R||_1``.
        status: HiGHS's status message.
        max_violation: the certificate: the largest violation of any constraint or bound.
        min_margin: ``(S,)`` the expert's smallest margin over a deviation in each state.
        degenerate: True when no state prefers the expert's action strictly (summed minimum
            margin at most ``DEGENERATE_MARGIN * r_max * S``): e.g. a constant or zero reward,
            under which every policy is optimal. "Optimal" then certifies nothing about the policy.
    """

    reward: FloatArray
    lam: float
    objective: float
    sum_min_margin: float
    l1_norm: float
    status: str
    max_violation: float
    min_margin: FloatArray
    degenerate: bool = False


def solve_finite_lp(
    mdp: FiniteMDP,
    policy: NDArray[np.int64],
    *,
    lam: float = 0.0,
    r_max: float = 1.0,
    method: str = "highs",
) -> FiniteLPResult:
    """Solve NR00's section 3 LP for one ``lam`` (see the module docstring)."""
    if not np.isfinite(lam) or lam < 0:
        raise ValueError(f"lam must be a finite number >= 0; got {lam}")
    if not np.isfinite(r_max) or r_max <= 0:
        raise ValueError(f"r_max must be a finite number > 0; got {r_max}")
    M, owner = margin_matrix(mdp, policy)
    return _solve(M, owner, mdp.n_states, lam=float(lam), r_max=float(r_max), method=method)


def _solve(
    M: FloatArray, owner: NDArray[np.int64], S: int, *, lam: float, r_max: float, method: str
) -> FiniteLPResult:
    K = M.shape[0]
    # Variables x = (R (S), t (S), u (S)).
    Ms = sp.csr_matrix(M)
    sel_t = sp.csr_matrix((np.ones(K), (np.arange(K), owner)), shape=(K, S))
    eye = sp.identity(S, format="csr")
    zero_ks = sp.csr_matrix((K, S))
    zero_ss = sp.csr_matrix((S, S))
    A_ub = sp.vstack(
        [
            sp.hstack([-Ms, sel_t, zero_ks]),  # t_s <= (M R)_k
            sp.hstack([-Ms, zero_ks, zero_ks]),  # (M R)_k >= 0
            sp.hstack([eye, zero_ss, -eye]),  # R - u <= 0
            sp.hstack([-eye, zero_ss, -eye]),  # -R - u <= 0
        ],
        format="csr",
    )
    b_ub = np.zeros(A_ub.shape[0])
    c = np.concatenate([np.zeros(S), np.ones(S), np.full(S, -lam)])
    lower = np.concatenate([np.full(S, -r_max), np.full(S, -np.inf), np.zeros(S)])
    upper = np.concatenate([np.full(S, r_max), np.full(S, np.inf), np.full(S, r_max)])
    sol = solve_lp(c, lower=lower, upper=upper, A_ub=A_ub, b_ub=b_ub, method=method)
    R = sol.x[:S] + 0.0  # copy, and turn -0.0 into 0.0
    margins = M @ R
    min_margin = np.full(S, np.inf)
    np.minimum.at(min_margin, owner, margins)
    sum_min = float(np.sum(min_margin))
    l1 = float(np.sum(np.abs(R)))
    degenerate = sum_min <= DEGENERATE_MARGIN * r_max * S
    return FiniteLPResult(
        reward=R,
        lam=lam,
        objective=sol.objective,
        sum_min_margin=sum_min,
        l1_norm=l1,
        status=sol.status,
        max_violation=sol.max_violation,
        min_margin=min_margin,
        degenerate=bool(degenerate),
    )


@dataclass(frozen=True)
class PhaseTransition:
    """Result of the bisection for lambda0: ``lo`` gives a nonzero reward, ``hi`` gives R = 0."""

    lo: float
    hi: float
    evaluations: int

    @property
    def lambda0(self) -> float:
        """The estimate of the phase transition (midpoint of the final bracket)."""
        return 0.5 * (self.lo + self.hi)


def find_phase_transition(
    mdp: FiniteMDP,
    policy: NDArray[np.int64],
    *,
    r_max: float = 1.0,
    rtol: float = 1e-3,
    method: str = "highs",
    max_evaluations: int = 200,
) -> PhaseTransition:
    """Bisect for ``lambda0``, above which the LP's solution is ``R = 0``.

    The bracket starts at ``[0, 1]`` and doubles its upper end until the reward vanishes, then
    halves until ``hi - lo <= rtol * hi``. Raises ``ValueError`` when even ``lam = 0`` gives a
    degenerate answer (R = 0 or a constant: the expert is optimal for no reward that prefers its
    actions anywhere, so there is no transition to find), after one solve.
    """
    if not 0 < rtol < 1:
        raise ValueError(f"rtol must be in (0, 1); got {rtol}")
    M, owner = margin_matrix(mdp, policy)
    S = mdp.n_states

    def is_zero(lam: float) -> bool:
        res = _solve(M, owner, S, lam=lam, r_max=r_max, method=method)
        return res.l1_norm <= ZERO_REWARD_NORM

    evaluations = 1
    first = _solve(M, owner, S, lam=0.0, r_max=r_max, method=method)
    if first.degenerate or first.l1_norm <= ZERO_REWARD_NORM:
        raise ValueError(
            "no non-degenerate reward exists: at lam = 0 the LP's best reward makes no state "
            f"prefer the expert's action (summed minimum margin {first.sum_min_margin:.3g}); the "
            "policy is optimal only for constant rewards, under which every policy is optimal"
        )
    lo, hi = 0.0, 1.0
    while not is_zero(hi):
        evaluations += 1
        lo, hi = hi, 2.0 * hi
        if evaluations >= max_evaluations:
            raise RuntimeError(
                f"no lambda up to {lo} makes the reward vanish in {max_evaluations} LP solves"
            )
    evaluations += 1
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        evaluations += 1
        if is_zero(mid):
            hi = mid
        else:
            lo = mid
        if evaluations >= max_evaluations:
            raise RuntimeError(f"bisection did not converge in {max_evaluations} LP solves")
    return PhaseTransition(lo=lo, hi=hi, evaluations=evaluations)


@dataclass
class FiniteLPIRL:
    """NR00 section 3 LP IRL as an estimator.

    Args:
        lam: L1 weight, a float >= 0, or ``"auto"``: bisect for the phase transition ``lambda0``
            (relative tolerance ``rtol``) and use the largest bracketed lambda below it, which still
            gives a nonzero reward (NR00 suggests lambda just below lambda0).
        r_max: bound on ``|R_s|`` (not in NR00; default 1).
        rtol: relative tolerance of the bisection for ``lam="auto"``.
        method: HiGHS method (``"highs"``, ``"highs-ds"``, ``"highs-ipm"``).

    Attributes (after ``fit``):
        reward_: ``(S,)`` recovered reward.
        lam_: the lambda used.
        lambda0_: the phase transition estimate (``None`` unless ``lam="auto"``).
        result_: the full :class:`FiniteLPResult`.
        degenerate_: ``result_.degenerate``: True when the reward makes no state prefer the
            expert's action (a constant reward, say); ``lam="auto"`` raises instead.
    """

    lam: float | Literal["auto"] = 0.0
    r_max: float = 1.0
    rtol: float = 1e-3
    method: str = "highs"

    reward_: FloatArray = field(init=False, repr=False)
    lam_: float = field(init=False, repr=False)
    lambda0_: float | None = field(init=False, repr=False)
    result_: FiniteLPResult = field(init=False, repr=False)
    transition_: PhaseTransition | None = field(init=False, repr=False)
    degenerate_: bool = field(init=False, repr=False)

    def fit(self, mdp: FiniteMDP, expert: Any, features: None = None) -> FiniteLPIRL:
        """Recover a reward under which the expert is optimal in ``mdp``; returns ``self``.

        ``expert`` is a policy ``(S,)`` of action indices, or
        :class:`~irlkit.data.Demonstrations` whose observations are state indices (their most
        frequent action per state; every state must be visited). The finite LP recovers one
        reward per state: ``features`` must be ``None`` (it is in the signature so that every
        estimator takes ``(problem, expert, features)``).
        """
        from irlkit.irl.inputs import finite_policy, is_demonstrations

        if features is not None:
            raise ValueError("the finite LP recovers a tabular reward: features must be None")
        policy = (
            finite_policy(expert, mdp.n_states, mdp.n_actions)
            if is_demonstrations(expert)
            else np.asarray(expert, dtype=np.int64)
        )
        if isinstance(self.lam, str):
            if self.lam != "auto":
                raise ValueError(f"lam must be a number >= 0 or 'auto'; got {self.lam!r}")
            transition = find_phase_transition(
                mdp, policy, r_max=self.r_max, rtol=self.rtol, method=self.method
            )
            lam = transition.lo
            self.lambda0_ = transition.lambda0
            self.transition_ = transition
        else:
            lam = float(self.lam)
            self.lambda0_ = None
            self.transition_ = None
        self.result_ = solve_finite_lp(mdp, policy, lam=lam, r_max=self.r_max, method=self.method)
        self.reward_ = self.result_.reward
        self.degenerate_ = self.result_.degenerate
        self.lam_ = lam
        return self
