"""The finite LP's solver: NR00's constraint rows, the LP over ``(alpha, t, u)`` and the
most-margin LP over its optimal face (see :mod:`irlkit.irl.lp_finite`, which exports these).

Only the states a policy is known in own rows: ``margin_matrix(..., constrained=...)`` keeps the
rows of those states, and a state that owns no row has no margin variable in the objective
(``t_s`` fixed at 0, its ``min_margin`` NaN).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import scipy.sparse as sp
from numpy.typing import NDArray

from irlkit._arrays import FloatArray
from irlkit.irl._lp import LPSolution, solve_lp
from irlkit.mdp import FiniteMDP, check_policy, policy_transitions

__all__ = [
    "DEGENERATE_MARGIN",
    "FACE_RTOL",
    "ZERO_REWARD_NORM",
    "ZERO_ROW",
    "FiniteLPResult",
    "margin_matrix",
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
    mdp: FiniteMDP,
    policy: NDArray[np.int64],
    constrained: NDArray[np.bool_] | None = None,
) -> tuple[FloatArray, NDArray[np.int64]]:
    """The NR00 constraint rows ``M`` (K, S) and the state each row belongs to (K,).

    Row ``k`` is ``(P_a1(s) - P_a(s)) (I - gamma P_a1)^-1`` for one state ``s`` and one non-expert
    action ``a``, so ``M @ R`` holds every margin of the expert over a deviation. ``policy`` is
    complete (``G`` needs an action everywhere); ``constrained`` ``(S,)`` keeps only the rows of
    the states marked True (default: every state's).
    """
    pi = check_policy(policy, mdp)
    S, A = mdp.n_states, mdp.n_actions
    if A < 2:
        raise ValueError("the MDP has a single action; there is nothing to be optimal against")
    P_pi = policy_transitions(mdp, pi)  # (S, S)
    # D[a, s] = P_pi[s] - P_a[s], kept only for a != pi(s).
    D = P_pi[None, :, :] - mdp.P  # (A, S, S)
    mask = np.arange(A)[:, None] != pi[None, :]  # (A, S)
    if constrained is not None:
        mask &= np.asarray(constrained, dtype=bool)[None, :]
    rows = D[mask]  # (K, S), ordered by action then state
    owner = np.broadcast_to(np.arange(S)[None, :], (A, S))[mask].astype(np.int64)
    # rows @ G = solve(G^-T, rows^T)^T with G^-1 = I - gamma P_pi.
    lhs = (np.eye(S) - mdp.gamma * P_pi).T
    M = scipy.linalg.solve(lhs, rows.T).T if rows.shape[0] else np.zeros((0, S))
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
        min_margin: ``(S,)`` the expert's smallest margin over a deviation in each state (NaN
            in a free state: one that holds no constraint).
        degenerate: True when no state prefers the expert's action strictly (summed minimum
            margin at most ``DEGENERATE_MARGIN * r_max * n`` over the ``n`` constrained
            states): e.g. a constant or zero reward,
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
        free_states: ``(F,)`` the states whose action was not given (never demonstrated):
            they hold no constraint and no margin of the objective; empty for a full policy.
        policy: ``(S,)`` the policy the rows were built on: the given actions, and in the free
            states the recovered reward's own greedy action (see
            :func:`irlkit.irl.lp_finite.solve_finite_lp`); ``None`` when not recorded.
        completion_rounds: LP solves (first and face LP each) the completion of the free
            states' actions took (1 for a full policy).
        completed: whether the completion reached its fixed point (the policy above is
            greedy for its own values under ``reward`` in every free state, so the given
            actions are optimal under ``reward``); True for a full policy.
        held: True when, without a fixed point, the last solve held the free states to the
            best round's completion (their rows constraints, not in the objective; see
            :mod:`irlkit.irl.lp_finite`).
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
    free_states: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    policy: NDArray[np.int64] | None = None
    completion_rounds: int = 1
    completed: bool = True
    held: bool = False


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
    scored: NDArray[np.bool_] | None = None,
) -> FiniteLPResult:
    """Both LPs on the rows ``M``; ``scored`` ``(S,)``: the states whose minimum margin is in
    the objective (default: every state that owns a row; the others' rows still hold)."""
    MF = M if table is None else M @ table  # margins are MF @ alpha
    d = MF.shape[1]
    A_ub = _lp_rows(MF, owner, S)
    b_ub = np.zeros(A_ub.shape[0])
    owns = np.bincount(owner, minlength=S) > 0  # a free state owns no row: its t_s is 0
    if scored is not None:
        owns &= np.asarray(scored, dtype=bool)
    c = np.concatenate([np.zeros(d), owns.astype(np.float64), np.full(d, -lam)])
    t_bound = np.where(owns, np.inf, 0.0)
    lower = np.concatenate([np.full(d, -r_max), -t_bound, np.zeros(d)])
    upper = np.concatenate([np.full(d, r_max), t_bound, np.full(d, r_max)])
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
    min_margin[~owns] = np.nan
    sum_min = float(np.sum(min_margin[owns]))
    degenerate = sum_min <= DEGENERATE_MARGIN * r_max * max(int(owns.sum()), 1)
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
