"""Ng & Russell's finite-state LP IRL (NR00 section 3), with the lambda phase-transition search.

For an expert policy ``pi`` (``a1 = pi(s)``) in a finite MDP with known ``P`` and ``gamma``, with
``G = (I - gamma P_a1)^-1`` and ``M_a = (P_a1 - P_a) G`` (rows of the non-expert actions), the LP is

    maximize    sum_s  min_{a != a1(s)}  (M_a R)_s  -  lambda * ||R||_1
    subject to  (M_a R)_s >= 0   for every s and a != a1(s),     |R_s| <= R_max.

It is written with auxiliary variables ``t_s`` (the per-state minimum) and ``u_s >= |R_s|``
(two-sided: ``u >= R`` and ``u >= -R``) as one sparse LP over ``x = (R, t, u)`` and solved by HiGHS.
``G`` is never formed: ``M_a`` comes from one LU solve with ``(I - gamma P_a1)^T``.

The LP's optimum is often a whole face, and HiGHS returns a vertex of it, where some margins
``(M_a R)_s`` are 0: the expert is then only weakly optimal there, and a learner that breaks the
tie the other way loses value. A second LP over the optimal face (the objective held to within
:data:`FACE_RTOL` of the optimum) maximises the smallest margin over the deviations a reward can
separate (rows of ``M`` that are not 0; ``Q(s, a1) - Q(s, a) = gamma (M_a R)_s``), so the answer
does not rest on ties. Where every exact optimum leaves a tie (NR00's grid world at lambda = 0),
the margin it finds is bought with that tolerance and is proportional to it.

A reward basis ``R = Phi alpha`` (``Phi`` a ``(S, d)`` table) gives the same LP in ``alpha``,
with ``M Phi`` for ``M`` and the bounds on ``alpha``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import scipy.linalg
import scipy.sparse as sp
from numpy.typing import NDArray

from irlkit._arrays import FloatArray
from irlkit.irl._estimator import Estimator, finite_basis, learned
from irlkit.irl._lp import LPSolution, solve_lp
from irlkit.mdp import FiniteMDP, check_policy, policy_transitions
from irlkit.rewards import LinearReward

__all__ = [
    "DEGENERATE_MARGIN",
    "FACE_RTOL",
    "ZERO_REWARD_NORM",
    "ZERO_ROW",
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
#: The most-margin LP keeps the first LP's objective within this times ``|optimum|`` of its
#: optimum (HiGHS's own feasibility tolerance, 1e-7, comes on top).
FACE_RTOL = 1e-6
#: A row of ``M`` whose largest entry is at most this times the largest of all is a tie of the
#: dynamics (the deviation's transitions equal the expert's): no reward separates it.
ZERO_ROW = 1e-12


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
    """One solve of the NR00 section 3 LP, with the most-margin point of its optimal face.

    Attributes:
        reward: ``(S,)`` recovered reward (``table @ alpha``).
        lam: the L1 weight used.
        objective: the LP objective at the returned point (sum of minimum margins minus
            lam * ||alpha||_1); within ``face_tolerance`` (and the solver's feasibility
            tolerance) of ``first_objective``.
        sum_min_margin: the first term of the objective alone.
        l1_norm: ``||alpha||_1`` (``||R||_1`` for the tabular basis).
        status: HiGHS's status message of the last LP solved.
        max_violation: the certificate of the returned point: the largest violation of any
            constraint or bound of the LP solved last (the face LP holds every constraint of
            the first LP).
        min_margin: ``(S,)`` the expert's smallest margin over a deviation in each state.
        degenerate: True when no state prefers the expert's action strictly (summed minimum
            margin at most ``DEGENERATE_MARGIN * r_max * S``): e.g. a constant or zero reward,
            under which every policy is optimal. "Optimal" then certifies nothing about the policy.
        alpha: ``(d,)`` the weights on the basis (the reward itself for the tabular basis).
        first_objective: the first LP's optimum, ``first_max_violation`` its certificate and
            ``first_smallest_margin`` the smallest margin of its point.
        smallest_margin: ``min_{s, a != pi(s)} (M_a R)_s`` over the rows that are not
            identically zero (a deviation with the expert's own transitions is a tie no reward
            can break) at the returned point; ``Q(s, pi(s)) - Q(s, a) = gamma (M_a R)_s``.
        face_tolerance: how far below ``first_objective`` the face LP could go
            (:data:`FACE_RTOL` ``* |first_objective|``); 0 when the first LP's point is returned
            (``max_margin=False``, a zero first reward, no row to separate, or a face point whose
            smallest margin is no larger than the first point's).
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
    alpha: FloatArray | None = None
    first_objective: float = float("nan")
    first_max_violation: float = float("nan")
    first_smallest_margin: float = float("nan")
    smallest_margin: float = float("nan")
    face_tolerance: float = 0.0


def solve_finite_lp(
    mdp: FiniteMDP,
    policy: NDArray[np.int64],
    *,
    lam: float = 0.0,
    r_max: float = 1.0,
    method: str = "highs",
    max_margin: bool = True,
    table: FloatArray | None = None,
) -> FiniteLPResult:
    """Solve NR00's section 3 LP for one ``lam`` (see the module docstring).

    With ``max_margin`` (the default) a second LP then picks, among the first LP's optimal
    solutions (its objective held to within :data:`FACE_RTOL` ``* |optimum|``), one that
    maximises the smallest margin of the expert over a deviation, so that the answer does not
    rest on ties. ``table`` ``(S, d)`` is a reward basis (``R = table @ alpha``, ``|alpha_i| <=
    r_max``); ``None`` is one weight per state, NR00's LP.
    """
    if not np.isfinite(lam) or lam < 0:
        raise ValueError(f"lam must be a finite number >= 0; got {lam}")
    if not np.isfinite(r_max) or r_max <= 0:
        raise ValueError(f"r_max must be a finite number > 0; got {r_max}")
    M, owner = margin_matrix(mdp, policy)
    if table is not None:
        table = np.asarray(table, dtype=np.float64)
        if table.ndim != 2 or table.shape[0] != mdp.n_states:
            raise ValueError(
                f"table has shape {table.shape}; expected ({mdp.n_states}, d) state features"
            )
    return _solve(
        M,
        owner,
        mdp.n_states,
        lam=float(lam),
        r_max=float(r_max),
        method=method,
        max_margin=max_margin,
        table=table,
    )


def _lp_rows(MF: FloatArray, owner: NDArray[np.int64], S: int) -> sp.csr_matrix:
    """``A_ub`` of the first LP over ``x = (alpha (d), t (S), u (d))``, with ``b_ub = 0``."""
    K, d = MF.shape
    Ms = sp.csr_matrix(MF)
    sel_t = sp.csr_matrix((np.ones(K), (np.arange(K), owner)), shape=(K, S))
    eye = sp.identity(d, format="csr")
    zero_kd = sp.csr_matrix((K, d))
    zero_ks = sp.csr_matrix((K, S))
    zero_ds = sp.csr_matrix((d, S))
    return sp.vstack(
        [
            sp.hstack([-Ms, sel_t, zero_kd]),  # t_s <= (M R)_k
            sp.hstack([-Ms, zero_ks, zero_kd]),  # (M R)_k >= 0
            sp.hstack([eye, zero_ds, -eye]),  # alpha - u <= 0
            sp.hstack([-eye, zero_ds, -eye]),  # -alpha - u <= 0
        ],
        format="csr",
    )


def _separable_rows(MF: FloatArray) -> NDArray[np.bool_]:
    """Rows of ``M`` that some reward can make nonzero (the others are ties of the dynamics)."""
    size = np.abs(MF).max(axis=1) if MF.size else np.zeros(MF.shape[0])
    return np.asarray(size > ZERO_ROW * max(1.0, float(size.max(initial=0.0))))


def _face_lp(
    c: FloatArray,
    A_ub: sp.csr_matrix,
    lower: FloatArray,
    upper: FloatArray,
    MF: FloatArray,
    optimum: float,
    r_max: float,
    method: str,
) -> tuple[LPSolution, float] | None:
    """The most-margin point of the first LP's optimal face, ``(solution over (x, m), tol)``.

    ``None`` when no row can be separated (every deviation ties with the expert's action)."""
    rows = _separable_rows(MF)
    m_max = r_max * float(np.abs(MF[rows]).sum(axis=1).max(initial=0.0))
    if not rows.any() or m_max <= 0:
        return None
    n = c.shape[0]
    d = MF.shape[1]
    tol = FACE_RTOL * abs(optimum)
    k = int(rows.sum())
    margin_rows = sp.hstack(
        [-sp.csr_matrix(MF[rows]), sp.csr_matrix((k, n - d)), sp.csr_matrix(np.ones((k, 1)))]
    )
    face_row = sp.csr_matrix(np.append(-c, 0.0)[None, :])  # c @ x >= optimum - tol
    A2 = sp.vstack([sp.hstack([A_ub, sp.csr_matrix((A_ub.shape[0], 1))]), margin_rows, face_row])
    b2 = np.concatenate([np.zeros(A_ub.shape[0] + k), [tol - optimum]])
    c2 = np.append(np.zeros(n), 1.0)
    sol = solve_lp(
        c2,
        lower=np.append(lower, 0.0),
        upper=np.append(upper, m_max),
        A_ub=A2.tocsr(),
        b_ub=b2,
        method=method,
    )
    return sol, tol


def _solve(
    M: FloatArray,
    owner: NDArray[np.int64],
    S: int,
    *,
    lam: float,
    r_max: float,
    method: str,
    max_margin: bool = True,
    table: FloatArray | None = None,
) -> FiniteLPResult:
    MF = M if table is None else M @ table  # margins are MF @ alpha
    d = MF.shape[1]
    A_ub = _lp_rows(MF, owner, S)
    b_ub = np.zeros(A_ub.shape[0])
    c = np.concatenate([np.zeros(d), np.ones(S), np.full(d, -lam)])
    lower = np.concatenate([np.full(d, -r_max), np.full(S, -np.inf), np.zeros(d)])
    upper = np.concatenate([np.full(d, r_max), np.full(S, np.inf), np.full(d, r_max)])
    first = solve_lp(c, lower=lower, upper=upper, A_ub=A_ub, b_ub=b_ub, method=method)
    rows = _separable_rows(MF)

    def smallest(alpha: FloatArray) -> float:
        return float(np.min(MF[rows] @ alpha, initial=np.inf)) if rows.any() else 0.0

    sol, tol = first, 0.0
    first_alpha = first.x[:d] + 0.0
    if max_margin and float(np.sum(np.abs(first_alpha))) > ZERO_REWARD_NORM:
        face = _face_lp(c, A_ub, lower, upper, MF, first.objective, r_max, method)
        # kept only when it separates the deviations better than the first LP's point did
        if face is not None and smallest(face[0].x[:d]) > max(smallest(first_alpha), 0.0):
            sol, tol = face
    alpha = sol.x[:d] + 0.0  # copy, and turn -0.0 into 0.0
    R = alpha if table is None else table @ alpha
    margins = MF @ alpha
    min_margin = np.full(S, np.inf)
    np.minimum.at(min_margin, owner, margins)
    sum_min = float(np.sum(min_margin))
    degenerate = sum_min <= DEGENERATE_MARGIN * r_max * S
    return FiniteLPResult(
        reward=R,
        lam=lam,
        objective=float(c @ sol.x[: c.shape[0]]),
        sum_min_margin=sum_min,
        l1_norm=float(np.sum(np.abs(alpha))),
        status=sol.status,
        max_violation=sol.max_violation,
        min_margin=min_margin,
        degenerate=bool(degenerate),
        alpha=alpha,
        first_objective=first.objective,
        first_max_violation=first.max_violation,
        first_smallest_margin=smallest(first_alpha),
        smallest_margin=smallest(alpha),
        face_tolerance=tol,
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
        res = _solve(M, owner, S, lam=lam, r_max=r_max, method=method, max_margin=False)
        return res.l1_norm <= ZERO_REWARD_NORM

    evaluations = 1
    first = _solve(M, owner, S, lam=0.0, r_max=r_max, method=method, max_margin=False)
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
class FiniteLPIRL(Estimator):
    """NR00 section 3 LP IRL as an estimator.

    Args:
        lam: L1 weight, a float >= 0, or ``"auto"``: bisect for the phase transition ``lambda0``
            (relative tolerance ``rtol``) and use the largest bracketed lambda below it, which still
            gives a nonzero reward (NR00 suggests lambda just below lambda0).
        r_max: bound on every weight ``|alpha_i|`` (on ``|R_s|`` for the tabular basis; not in
            NR00; default 1).
        rtol: relative tolerance of the bisection for ``lam="auto"``.
        method: HiGHS method (``"highs"``, ``"highs-ds"``, ``"highs-ipm"``).
        max_margin: among the LP's optimal solutions, return one with the largest smallest
            margin of the expert over a deviation (a second LP over the optimal face; default),
            so that the expert is strictly optimal wherever a reward can make it so; False
            returns the first LP's point (a vertex, which may leave ties).

    Attributes (after ``fit``):
        alpha_: ``(d,)`` the weights (the reward per state for the tabular basis).
        reward_: :class:`~irlkit.rewards.LinearReward` over the basis (``Tabular(S)`` by default).
        reward_table_: ``(S,)`` the reward in every state (``reward_`` at the index rows
            ``[[0], [1], ...]``).
        lam_: the lambda used.
        lambda0_: the phase transition estimate (``None`` unless ``lam="auto"``).
        result_: the full :class:`FiniteLPResult` (both LPs' objectives and certificates).
        transition_: the :class:`PhaseTransition` of ``lam="auto"`` (else ``None``).
        degenerate_: ``result_.degenerate``: True when the reward makes no state prefer the
            expert's action (a constant reward, say); ``lam="auto"`` raises instead.
    """

    lam: float | Literal["auto"] = 0.0
    r_max: float = 1.0
    rtol: float = 1e-3
    method: str = "highs"
    max_margin: bool = True

    alpha_: FloatArray = learned()
    reward_: LinearReward = learned()
    reward_table_: FloatArray = learned()
    lam_: float = learned()
    lambda0_: float | None = learned()
    result_: FiniteLPResult = learned()
    transition_: PhaseTransition | None = learned()
    degenerate_: bool = learned()

    def fit(self, mdp: FiniteMDP, expert: Any, features: Any = None) -> FiniteLPIRL:
        """Recover a reward under which the expert is optimal in ``mdp``; returns ``self``.

        ``expert`` is a policy ``(S,)`` of action indices, or
        :class:`~irlkit.data.Demonstrations` whose observations are state indices (their most
        frequent action per state; every state must be visited). ``features`` is the reward
        basis: ``None`` (one weight per state, NR00's LP), a state feature table ``(S, d)`` or a
        feature map of the state index (see :func:`irlkit.irl._estimator.finite_basis`).
        """
        from irlkit.irl.inputs import finite_policy, is_demonstrations

        basis, table = finite_basis(features, mdp.n_states)
        if table.ndim != 2:
            raise ValueError(
                f"features have shape {table.shape}; the finite LP takes state features "
                f"({mdp.n_states}, d)"
            )
        policy = (
            finite_policy(expert, mdp.n_states, mdp.n_actions)
            if is_demonstrations(expert)
            else np.asarray(expert, dtype=np.int64)
        )
        transition: PhaseTransition | None = None
        if isinstance(self.lam, str):
            if self.lam != "auto":
                raise ValueError(f"lam must be a number >= 0 or 'auto'; got {self.lam!r}")
            if features is not None:
                raise ValueError("lam='auto' bisects NR00's tabular LP: features must be None")
            transition = find_phase_transition(
                mdp, policy, r_max=self.r_max, rtol=self.rtol, method=self.method
            )
            lam = transition.lo
        else:
            lam = float(self.lam)
        result = solve_finite_lp(
            mdp,
            policy,
            lam=lam,
            r_max=self.r_max,
            method=self.method,
            max_margin=self.max_margin,
            table=None if features is None else table,
        )
        assert result.alpha is not None
        self.transition_ = transition
        self.lambda0_ = None if transition is None else transition.lambda0
        self.result_ = result
        self.alpha_ = result.alpha
        self.reward_ = LinearReward(basis, result.alpha)
        self.reward_table_ = result.reward
        self.degenerate_ = result.degenerate
        self.lam_ = lam
        return self
