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

**A partial policy** (demonstrations that never act in some states, or a policy with
:data:`FREE` there): only the states with a known action are constrained (each one's rows and
its ``t_s``); the free states hold no constraint and no term of the objective. ``G`` still
needs an action in every state; a free state takes the recovered reward's own greedy action:
start from action 0, solve, set each free state's action to the best one under the reward's
values of that policy, and solve again until the actions stop changing (at most
:data:`COMPLETION_ROUNDS` solves). At that fixed point the completed policy is greedy for its
own values everywhere (by the constraints where the action is known, by construction where it
is not), so it is optimal under the reward and the known actions are optimal actions. Where
the actions cycle instead (or the rounds run out), the round whose reward makes the most known
actions optimal (value iteration) is taken, and one more solve holds the free states to its
completion (their rows become constraints, their margins stay out of the objective), which
makes every known action optimal; it is kept unless its reward is degenerate or makes fewer
known actions optimal. The result names the free states, the completed policy, whether the
fixed point was reached and whether the free states were held.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from irlkit._arrays import FloatArray
from irlkit.irl._estimator import Estimator, finite_basis, learned
from irlkit.irl._lp_finite_core import (
    DEGENERATE_MARGIN,
    FACE_RTOL,
    ZERO_REWARD_NORM,
    ZERO_ROW,
    FiniteLPResult,
    _solve,
    margin_matrix,
)
from irlkit.mdp import FiniteMDP, check_policy, q_of_policy, value_iteration
from irlkit.rewards import LinearReward

__all__ = [
    "COMPLETION_ROUNDS",
    "DEGENERATE_MARGIN",
    "FACE_RTOL",
    "FREE",
    "ZERO_REWARD_NORM",
    "ZERO_ROW",
    "FiniteLPIRL",
    "FiniteLPResult",
    "FloatArray",
    "PhaseTransition",
    "find_phase_transition",
    "margin_matrix",
    "partial_policy",
    "solve_finite_lp",
]

#: A partial policy's entry for a state whose action is unknown (never demonstrated).
FREE = -1
#: At most this many LP solves complete the free states' actions (see the module docstring).
COMPLETION_ROUNDS = 20


def partial_policy(
    policy: NDArray[np.int64], mdp: FiniteMDP
) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """``(policy, free)``: ``policy`` ``(S,)`` checked (actions, or :data:`FREE` where unknown)
    and the mask of its free states. ``ValueError`` naming the first bad entry, or when no
    state has an action."""
    pi = check_policy(policy, mdp, free=FREE)
    free = pi == FREE
    if free.all():
        raise ValueError(
            f"no state has a known action (every entry is {FREE}): the finite LP needs the "
            "expert's action in at least one state"
        )
    return pi, free


def _greedy_free(
    mdp: FiniteMDP, reward: FloatArray, current: NDArray[np.int64], free: NDArray[np.bool_]
) -> NDArray[np.int64]:
    """``current`` with each free state's action replaced by the best one under ``reward``'s
    values of ``current`` (the current action kept when it is within 1e-9 of the best)."""
    Q = q_of_policy(mdp, current, reward)  # (S, A)
    best = Q.max(axis=1)
    tol = 1e-9 * max(1.0, float(np.abs(Q).max()))
    keep = Q[np.arange(mdp.n_states), current] >= best - tol
    out = np.where(free & ~keep, np.argmax(Q, axis=1), current)
    return out.astype(np.int64)


def _share_optimal(mdp: FiniteMDP, reward: FloatArray, pi: NDArray[np.int64], known: Any) -> float:
    """The share of the ``known`` states whose action in ``pi`` is optimal under ``reward``
    (value iteration; within 1e-9 relative of the state's best Q)."""
    Q = value_iteration(mdp, reward).Q
    tol = 1e-9 * max(1.0, float(np.abs(Q).max()))
    ok = Q[np.arange(mdp.n_states), pi] >= Q.max(axis=1) - tol
    return float(np.mean(ok[known]))


def _completed_solve(
    mdp: FiniteMDP,
    pi: NDArray[np.int64],
    free: NDArray[np.bool_],
    *,
    rounds: int = COMPLETION_ROUNDS,
    start: NDArray[np.int64] | None = None,
    **options: Any,
) -> FiniteLPResult:
    """The LP constrained in the states with a known action, the free states' actions
    completed by the reward's own greedy ones from ``start`` (default action 0; see the module
    docstring). Without a non-degenerate fixed point (a cycle, or ``rounds`` spent) the best
    round (non-degenerate first, then the most known actions optimal, the latest of equals) or
    the free states held to its completion is returned."""
    init = np.zeros_like(pi) if start is None else np.asarray(start, dtype=np.int64)
    current = np.where(free, init, pi).astype(np.int64)
    seen: set[bytes] = set()
    best: tuple[tuple[bool, float], FiniteLPResult] | None = None
    for k in range(1, rounds + 1):
        M, owner = margin_matrix(mdp, current, ~free)
        res = _solve(M, owner, mdp.n_states, **options)
        if not free.any():
            return replace(res, policy=current)
        nxt = _greedy_free(mdp, res.reward, current, free)
        done = bool(np.array_equal(nxt, current))
        out = replace(
            res,
            free_states=np.flatnonzero(free).astype(np.int64),
            policy=current,
            completion_rounds=k,
            completed=done,
        )
        if done and not res.degenerate:
            return out
        key = (not res.degenerate, _share_optimal(mdp, res.reward, pi, ~free))
        if best is None or key >= best[0]:
            best = (key, out)
        seen.add(current.tobytes())
        if done or nxt.tobytes() in seen:  # a degenerate fixed point, or a cycle
            break
        current = nxt
    assert best is not None and best[1].policy is not None
    held = _held_solve(mdp, best[1].policy, free, **options)
    if (not held.degenerate, _share_optimal(mdp, held.reward, pi, ~free)) >= best[0]:
        return replace(
            held,
            free_states=best[1].free_states,
            completion_rounds=k + 1,
            completed=False,
            held=True,
        )
    return replace(best[1], completion_rounds=k)


def _held_solve(
    mdp: FiniteMDP, policy: NDArray[np.int64], free: NDArray[np.bool_], **options: Any
) -> FiniteLPResult:
    """The LP with the free states held to ``policy``'s actions (their rows constraints, their
    margins not in the objective): the reward then makes ``policy``, and so every known
    action, optimal."""
    M, owner = margin_matrix(mdp, policy)
    return replace(_solve(M, owner, mdp.n_states, scored=~free, **options), policy=policy)


def solve_finite_lp(
    mdp: FiniteMDP,
    policy: NDArray[np.int64],
    *,
    lam: float = 0.0,
    r_max: float = 1.0,
    method: str = "highs",
    max_margin: bool = True,
    table: FloatArray | None = None,
    rounds: int = COMPLETION_ROUNDS,
    start: NDArray[np.int64] | None = None,
) -> FiniteLPResult:
    """Solve NR00's section 3 LP for one ``lam`` (see the module docstring).

    With ``max_margin`` (the default) a second LP then picks, among the first LP's optimal
    solutions (its objective held to within :data:`FACE_RTOL` ``* |optimum|``), one that
    maximises the smallest margin of the expert over a deviation, so that the answer does not
    rest on ties. ``table`` ``(S, d)`` is a reward basis (``R = table @ alpha``, ``|alpha_i| <=
    r_max``); ``None`` is one weight per state, NR00's LP. ``policy`` may be partial
    (:data:`FREE` where the action is unknown): only the other states are constrained, the free
    ones' actions completed in at most ``rounds`` solves from ``start`` ``(S,)`` (its entries in
    the free states; default action 0), see the module docstring.
    """
    if not np.isfinite(lam) or lam < 0:
        raise ValueError(f"lam must be a finite number >= 0; got {lam}")
    if not np.isfinite(r_max) or r_max <= 0:
        raise ValueError(f"r_max must be a finite number > 0; got {r_max}")
    if int(rounds) < 1:
        raise ValueError(f"rounds must be >= 1; got {rounds}")
    pi, free = partial_policy(policy, mdp)
    if table is not None:
        table = np.asarray(table, dtype=np.float64)
        if table.ndim != 2 or table.shape[0] != mdp.n_states:
            raise ValueError(
                f"table has shape {table.shape}; expected ({mdp.n_states}, d) state features"
            )
    return _completed_solve(
        mdp,
        pi,
        free,
        rounds=int(rounds),
        start=start,
        lam=float(lam),
        r_max=float(r_max),
        method=method,
        max_margin=max_margin,
        table=table,
    )


@dataclass(frozen=True)
class PhaseTransition:
    """Result of the bisection for lambda0: ``lo`` gives a nonzero reward, ``hi`` gives R = 0."""

    lo: float
    hi: float
    evaluations: int
    #: the policy the rows were built on: a partial policy completed at ``lam = 0``
    policy: NDArray[np.int64] | None = None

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
    actions anywhere, so there is no transition to find), after one solve. A partial policy
    (:data:`FREE` entries) is completed once at ``lam = 0`` (see the module docstring) and the
    bisection runs on the rows of its known states under that completion (``policy`` of the
    result; ``FiniteLPIRL(lam="auto")`` starts its last solve's completion from it).
    """
    if not 0 < rtol < 1:
        raise ValueError(f"rtol must be in (0, 1); got {rtol}")
    pi, free = partial_policy(policy, mdp)
    if free.any():
        done = _completed_solve(mdp, pi, free, lam=0.0, r_max=r_max, method=method)
        assert done.policy is not None
        pi = done.policy
    M, owner = margin_matrix(mdp, pi, ~free)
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
    return PhaseTransition(lo=lo, hi=hi, evaluations=evaluations, policy=pi)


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
        rounds: at most this many LP solves complete the actions of the states a partial
            expert leaves free (:data:`COMPLETION_ROUNDS`; see the module docstring).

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
        free_states_: ``(F,)`` the states the expert gives no action in (never demonstrated):
            they hold no constraint (``result_.free_states``; empty for a full policy).
    """

    lam: float | Literal["auto"] = 0.0
    r_max: float = 1.0
    rtol: float = 1e-3
    method: str = "highs"
    max_margin: bool = True
    rounds: int = COMPLETION_ROUNDS

    alpha_: FloatArray = learned()
    reward_: LinearReward = learned()
    reward_table_: FloatArray = learned()
    lam_: float = learned()
    lambda0_: float | None = learned()
    result_: FiniteLPResult = learned()
    transition_: PhaseTransition | None = learned()
    degenerate_: bool = learned()
    free_states_: NDArray[np.int64] = learned()

    def fit(self, mdp: FiniteMDP, expert: Any, features: Any = None) -> FiniteLPIRL:
        """Recover a reward under which the expert is optimal in ``mdp``; returns ``self``.

        ``expert`` is a policy ``(S,)`` of action indices (:data:`FREE` where unknown), or
        :class:`~irlkit.data.Demonstrations` whose observations are state indices: the most
        frequent action of each state they act in; the states they never act in are free, they
        hold no constraint (``free_states_``; see the module docstring), and ``ValueError`` when
        they act in none. ``features`` is the reward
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
            else np.asarray(expert)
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
            rounds=self.rounds,
            start=None if transition is None else transition.policy,
        )
        assert result.alpha is not None
        self.transition_ = transition
        self.lambda0_ = None if transition is None else transition.lambda0
        self.result_ = result
        self.alpha_ = result.alpha
        self.reward_ = LinearReward(basis, result.alpha)
        self.reward_table_ = result.reward
        self.degenerate_ = result.degenerate
        self.free_states_ = result.free_states
        self.lam_ = lam
        return self
