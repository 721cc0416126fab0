"""Tests of irlkit.irl.maxent: exact soft values, gradients against finite differences, recovery."""

from __future__ import annotations

import numpy as np
import pytest

import irlkit.irl.maxent as me
from irlkit.irl.maxent import (
    MaxCausalEntIRL,
    MaxEntIRL,
    discounted_objective,
    finite_horizon_objective,
    time_indexed_counts,
    transition_counts,
)
from irlkit.irl.soft_bellman import (
    maxent_partition_fh,
    maxent_soft_vi,
    mce_partition_fh,
    mce_soft_vi,
    state_action_features,
    visitation_fh,
)
from irlkit.mdp import FiniteMDP


def random_mdp(rng: np.random.Generator, S: int = 6, A: int = 3) -> np.ndarray:
    P = rng.random((A, S, S)) ** 3
    return P / P.sum(axis=2, keepdims=True)


def deterministic_mdp(rng: np.random.Generator, S: int = 6, A: int = 3) -> np.ndarray:
    P = np.zeros((A, S, S))
    P[np.arange(A)[:, None], np.arange(S)[None, :], rng.integers(0, S, size=(A, S))] = 1.0
    return P


def test_single_state_closed_form() -> None:
    # One state, A self-loops, reward r: V = (r + log A) / (1 - gamma), pi uniform.
    A, r, gamma = 3, 0.7, 0.9
    P = np.ones((A, 1, 1))
    sol = mce_soft_vi(P, np.array([r]), gamma)
    assert sol.V[0] == pytest.approx((r + np.log(A)) / (1 - gamma), rel=1e-12)
    np.testing.assert_allclose(sol.pi, np.full((1, A), 1 / A))
    fh = mce_partition_fh(P, np.array([r]), horizon=4)
    np.testing.assert_allclose(fh.V[:, 0], [(r + np.log(A)) * k for k in (4, 3, 2, 1, 0)])


def test_two_state_choice_closed_form() -> None:
    # From state 0, action 0 stays, action 1 goes to absorbing state 1 (reward 0, one action).
    # Horizon 1: V0 = log(e^{r0} + e^{r0}) = r0 + log 2 regardless; horizon 2 differs by branch.
    P = np.zeros((2, 2, 2))
    P[0, 0, 0] = 1.0
    P[1, 0, 1] = 1.0
    P[:, 1, 1] = 1.0
    r = np.array([1.0, -1.0])
    fh = mce_partition_fh(P, r, horizon=2)
    v1 = np.array([1.0 + np.log(2), -1.0 + np.log(2)])
    assert fh.V[1] == pytest.approx(v1)
    q0 = np.array([1.0 + v1[0], 1.0 + v1[1]])
    assert fh.V[0, 0] == pytest.approx(np.logaddexp(*q0))
    assert fh.pi[0, 0] == pytest.approx(np.exp(q0 - np.logaddexp(*q0)))


def test_soft_vi_is_a_fixed_point() -> None:
    rng = np.random.default_rng(0)
    P = random_mdp(rng)
    r = rng.normal(size=(6, 3))
    sol = mce_soft_vi(P, r, 0.9)
    Q = r + 0.9 * np.einsum("ast,t->sa", P, sol.V)
    np.testing.assert_allclose(sol.V, np.log(np.exp(Q).sum(axis=1)), atol=1e-10)
    me = maxent_soft_vi(P, r, 0.9)
    rhs = np.log(np.einsum("ast,sa,t->s", P, np.exp(r), np.exp(0.9 * me.V)))
    np.testing.assert_allclose(me.V, rhs, atol=1e-10)
    assert me.joint is not None
    np.testing.assert_allclose(me.joint.sum(axis=(1, 2)), 1.0, atol=1e-12)


def test_maxent_equals_mce_with_deterministic_dynamics() -> None:
    rng = np.random.default_rng(1)
    P = deterministic_mdp(rng)
    r = rng.normal(size=6)
    a, b = mce_soft_vi(P, r, 0.8), maxent_soft_vi(P, r, 0.8)
    np.testing.assert_allclose(a.V, b.V, atol=1e-10)
    np.testing.assert_allclose(a.pi, b.pi, atol=1e-10)
    c, d = mce_partition_fh(P, r, 5), maxent_partition_fh(P, r, 5)
    np.testing.assert_allclose(c.V, d.V, atol=1e-10)


def test_maxent_is_optimistic_with_stochastic_dynamics() -> None:
    # log E exp >= E (Jensen): MaxEnt's values are at least MCE's.
    rng = np.random.default_rng(2)
    P = random_mdp(rng)
    r = rng.normal(size=6)
    assert np.all(maxent_soft_vi(P, r, 0.9).V >= mce_soft_vi(P, r, 0.9).V - 1e-10)


@pytest.mark.parametrize("kind", ["mce", "maxent"])
@pytest.mark.parametrize("horizon", [None, 5])
@pytest.mark.parametrize("sa_features", [False, True])
@pytest.mark.parametrize("seed", [0, 1])
def test_gradient_matches_finite_differences(
    kind: str, horizon: int | None, sa_features: bool, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    S, A, d = 6, 3, 4
    P = random_mdp(rng, S, A)
    feats = rng.normal(size=(S, A, d)) if sa_features else rng.normal(size=(S, d))
    phi = state_action_features(feats, S, A)
    theta = rng.normal(size=d)
    if horizon is None:
        N = rng.integers(0, 5, size=(S, A, S)).astype(float) * (P.transpose(1, 0, 2) > 0)

        def f(t: np.ndarray) -> tuple[float, np.ndarray]:
            return discounted_objective(t, P, 0.9, phi, N, kind)  # type: ignore[arg-type]
    else:
        Nt = rng.integers(0, 5, size=(horizon, S, A)).astype(float)

        def f(t: np.ndarray) -> tuple[float, np.ndarray]:
            return finite_horizon_objective(t, P, phi, Nt, kind)  # type: ignore[arg-type]

    _, grad = f(theta)
    eps = 1e-6
    fd = np.array([(f(theta + eps * e)[0] - f(theta - eps * e)[0]) / (2 * eps) for e in np.eye(d)])
    np.testing.assert_allclose(grad, fd, atol=1e-6, rtol=1e-5)


def test_visitation_sums_to_one_per_step() -> None:
    rng = np.random.default_rng(3)
    P = random_mdp(rng)
    sol = mce_partition_fh(P, rng.normal(size=6), 7)
    D = visitation_fh(P, sol.pi, np.full(6, 1 / 6))
    np.testing.assert_allclose(D.sum(axis=(1, 2)), 1.0)


def _centre(x: np.ndarray) -> np.ndarray:
    return x - x.mean()


@pytest.mark.parametrize("cls", [MaxCausalEntIRL, MaxEntIRL])
def test_discounted_recovery_from_expected_counts(cls: type) -> None:
    # Counts proportional to the exact soft-optimal step distribution: the reward is recovered
    # up to the constant that a state reward cannot pin down.
    rng = np.random.default_rng(4)
    S, A = 6, 3
    P = random_mdp(rng, S, A)
    r_true = rng.normal(size=S)
    mdp = FiniteMDP(P, 0.9)
    mass = np.full(S, 1000.0)
    if cls is MaxCausalEntIRL:
        pi = mce_soft_vi(P, r_true, 0.9).pi
        N = mass[:, None, None] * pi[:, :, None] * P.transpose(1, 0, 2)
    else:
        q = maxent_soft_vi(P, r_true, 0.9).joint
        assert q is not None
        N = mass[:, None, None] * q
    est = cls(gtol=1e-12, l2=0.0).fit(mdp, N)
    np.testing.assert_allclose(_centre(est.reward_table_), _centre(r_true), atol=1e-5)
    assert est.converged_
    assert est.history_[-1] <= est.history_[0]


def test_finite_horizon_recovery_matches_feature_expectations() -> None:
    rng = np.random.default_rng(5)
    S, A, T = 5, 2, 6
    P = random_mdp(rng, S, A)
    feats = rng.normal(size=(S, 3))
    theta_true = np.array([0.5, -1.0, 0.3])
    init = np.full(S, 1 / S)
    sol = mce_partition_fh(P, feats @ theta_true, T)
    counts = 500.0 * visitation_fh(P, sol.pi, init)
    est = MaxCausalEntIRL(features=feats, horizon=T, gtol=1e-12, l2=0.0, gamma=1.0).fit(
        FiniteMDP(P, 0.9), counts
    )
    np.testing.assert_allclose(est.alpha_, theta_true, atol=1e-5)
    assert est.policy_.shape == (T, S, A)


def test_state_action_features_give_sa_reward_and_fit_is_repeatable() -> None:
    rng = np.random.default_rng(6)
    P = random_mdp(rng, 4, 2)
    feats = rng.normal(size=(4, 2, 3))
    N = rng.integers(1, 9, size=(4, 2, 4)).astype(float)
    a = MaxCausalEntIRL(features=feats, l2=0.1).fit(FiniteMDP(P, 0.9), N)
    b = MaxCausalEntIRL(features=feats, l2=0.1).fit(FiniteMDP(P, 0.9), N)
    assert a.reward_table_.shape == (4, 2)
    np.testing.assert_array_equal(a.alpha_, b.alpha_)
    c = a.fit(FiniteMDP(P, 0.9), N)
    np.testing.assert_array_equal(c.alpha_, b.alpha_)


def test_counts_helpers_and_errors() -> None:
    N = transition_counts(np.array([0, 1, 1]), np.array([1, 0, 0]), np.array([1, 0, 0]), 2, 2)
    assert N[0, 1, 1] == 1 and N[1, 0, 0] == 2 and N.sum() == 3
    with pytest.raises(ValueError, match="action 5"):
        transition_counts(np.array([0]), np.array([5]), np.array([0]), 2, 2)
    Nt = time_indexed_counts(np.array([[0, 1], [0, 0]]), np.array([[1, 1], [0, 1]]), 2, 2)
    assert Nt.shape == (2, 2, 2) and Nt[0, 0].tolist() == [1, 1] and Nt[1].sum() == 2
    mdp = FiniteMDP(np.ones((2, 2, 2)) / 2, 0.9)
    with pytest.raises(ValueError, match="counts have shape"):
        MaxEntIRL().fit(mdp, np.ones((2, 2)))
    with pytest.raises(ValueError, match="all zero"):
        MaxCausalEntIRL().fit(mdp, np.zeros((2, 2, 2)))
    with pytest.raises(ValueError, match="horizon"):
        MaxCausalEntIRL(horizon=0).fit(mdp, np.ones((1, 2, 2)))


def test_compare_with_finite_lp_on_nr00_gridworld() -> None:
    """MCE and MaxEnt against NR00's finite LP on the 5x5 grid world, same metrics."""
    lp_finite = pytest.importorskip("irlkit.irl.lp_finite")
    gw = pytest.importorskip("irlkit.envs.gridworld")
    from irlkit.mdp import value_iteration
    from irlkit.metrics import expected_value_difference, pearson, policy_agreement

    mdp = gw.nr00_gridworld(gamma=0.9)
    expert = value_iteration(mdp).policy
    # Demonstrations: the deterministic expert's steps from every state (1 per state-action seen).
    _S, A = mdp.n_states, mdp.n_actions
    N = 100.0 * np.eye(A)[expert][:, :, None] * mdp.P.transpose(1, 0, 2)
    results = {}
    for name, est in (
        ("mce", MaxCausalEntIRL(l2=1e-3)),
        ("maxent", MaxEntIRL(l2=1e-3)),
        ("lp", lp_finite.FiniteLPIRL(lam="auto", r_max=1.0)),
    ):
        if name == "lp":
            reward = est.fit(mdp, expert).reward_table_
        else:
            reward = est.fit(mdp, N).reward_table_
        results[name] = (
            policy_agreement(mdp, reward, expert),
            expected_value_difference(mdp, reward, expert),
            pearson(reward, mdp.reward),
        )
    for name, (agree, evd, corr) in results.items():
        assert agree >= 0.9, (name, results)
        assert evd <= 0.05, (name, results)
        assert corr is not None and corr > 0.3, (name, results)


def test_sparse_and_dense_solves_agree() -> None:
    from irlkit.irl.soft_bellman import SPARSE_MIN_STATES, discounted_visitation, solve_discounted

    rng = np.random.default_rng(7)
    S = SPARSE_MIN_STATES + 10
    K = np.zeros((S, S))
    K[np.arange(S), (np.arange(S) + 1) % S] = 0.7
    K[np.arange(S), rng.integers(0, S, size=S)] += 0.3
    b = rng.normal(size=S)
    dense = np.linalg.solve(np.eye(S) - 0.9 * K, b)
    np.testing.assert_allclose(solve_discounted(K, 0.9, b), dense, atol=1e-10)
    dense_t = np.linalg.solve((np.eye(S) - 0.9 * K).T, b)
    np.testing.assert_allclose(solve_discounted(K, 0.9, b, transpose=True), dense_t, atol=1e-10)
    d = discounted_visitation(K, np.full(S, 1 / S), 0.9)
    assert d.sum() == pytest.approx(1 / (1 - 0.9))


def test_history_reuses_the_last_evaluation(monkeypatch: pytest.MonkeyPatch) -> None:

    rng = np.random.default_rng(8)
    S, A = 5, 2
    P = random_mdp(rng, S, A)
    N = rng.integers(1, 9, size=(S, A, S)).astype(float)
    calls = [0]
    iterates: list[np.ndarray] = []
    nfev = [0]
    real_objective, real_minimize = me.discounted_objective, me.minimize

    def counting_objective(*args, **kwargs):  # type: ignore[no-untyped-def]
        calls[0] += 1
        return real_objective(*args, **kwargs)

    def recording_minimize(fun, x0, callback, **kwargs):  # type: ignore[no-untyped-def]
        def cb(xk):  # type: ignore[no-untyped-def]
            iterates.append(np.array(xk))
            callback(xk)

        res = real_minimize(fun, x0, callback=cb, **kwargs)
        nfev[0] = res.nfev
        return res

    monkeypatch.setattr(me, "discounted_objective", counting_objective)
    monkeypatch.setattr(me, "minimize", recording_minimize)
    est = MaxCausalEntIRL(l2=0.1).fit(FiniteMDP(P, 0.9), N)
    assert est.n_iter_ >= 2 and len(est.history_) == est.n_iter_ + 1 == len(iterates) + 1
    # one evaluation for history_[0], then only the optimiser's own: none for the callback
    assert calls[0] == 1 + nfev[0]
    for h, th in zip(est.history_[1:], iterates, strict=True):
        loss, _ = real_objective(th, P, 0.9, state_action_features(None, S, A), N, "mce")
        assert h == pytest.approx(loss + 0.05 * float(th @ th), rel=1e-9)
    assert est.history_[-1] == pytest.approx(est.objective_, rel=1e-12)


def test_state_rewards_must_be_finite() -> None:
    P = np.ones((2, 3, 3)) / 3
    for bad in (np.array([0.0, np.nan, 1.0]), np.array([np.inf, 0.0, 0.0])):
        with pytest.raises(ValueError, match="NaN or infinite"):
            mce_soft_vi(P, bad, 0.9)
        with pytest.raises(ValueError, match="NaN or infinite"):
            maxent_soft_vi(P, bad, 0.9)
    with pytest.raises(ValueError, match="NaN or infinite"):
        mce_soft_vi(P, np.full((3, 2), np.nan), 0.9)


def _gridworld_demos(T: int = 10, n: int = 100) -> tuple[FiniteMDP, np.ndarray]:
    """``n`` sampled trajectories of NR00's grid world under its deterministic expert."""
    from irlkit.envs.gridworld import nr00_gridworld
    from irlkit.mdp import value_iteration

    mdp = nr00_gridworld(gamma=0.9)
    pi = value_iteration(mdp).policy
    rng = np.random.default_rng(0)
    S, A = mdp.n_states, mdp.n_actions
    states, actions = np.zeros((n, T), dtype=np.int64), np.zeros((n, T), dtype=np.int64)
    for ep in range(n):
        s = int(rng.integers(S))
        for t in range(T):
            states[ep, t], actions[ep, t] = s, pi[s]
            s = int(rng.choice(S, p=mdp.P[pi[s], s]))
    return mdp, time_indexed_counts(states, actions, S, A)


def test_the_default_keeps_rewards_bounded_and_a_diverging_fit_is_not_converged() -> None:
    mdp, counts = _gridworld_demos()
    free = MaxCausalEntIRL(horizon=10, l2=0.0).fit(mdp, counts)
    assert free.reward_range_ > 1e6  # the unregularised fit drifts toward infinity
    assert not free.converged_ and "no finite maximiser" in free.message_
    est = MaxCausalEntIRL(horizon=10).fit(mdp, counts)  # default l2 = DEFAULT_L2 > 0
    assert est.l2 == me.DEFAULT_L2 > 0
    assert est.converged_ and est.grad_norm_ <= est.tol
    assert np.all(np.isfinite(est.reward_table_)) and est.reward_range_ < me.MAX_REWARD_RANGE
    assert est.policy_[counts > 0].min() > 0  # every demonstrated action keeps probability > 0


@pytest.mark.parametrize("cls", [MaxCausalEntIRL, MaxEntIRL])
def test_converged_means_a_small_gradient_whatever_lbfgs_says(cls: type) -> None:
    """The real optimiser, in the two cases where its own flag and the gradient disagree."""
    rng = np.random.default_rng(4)
    P = random_mdp(rng, 6, 3)
    N = 1000.0 * mce_soft_vi(P, rng.normal(size=6), 0.9).pi[:, :, None] * P.transpose(1, 0, 2)
    mdp = FiniteMDP(P, 0.9)
    best = cls(l2=0.0).fit(mdp, N)
    assert best.converged_ and best.grad_norm_ <= best.tol
    # Started a hair from the optimum with one iteration allowed, L-BFGS-B stops at its
    # iteration limit (it reports failure) where the gradient is already far below tol.
    near = best.alpha_ + 1e-6 * np.random.default_rng(1).normal(size=best.alpha_.shape)
    warm = cls(l2=0.0, max_iter=1, theta0=near).fit(mdp, N)
    assert "ITERATIONS REACHED LIMIT" in warm.message_  # L-BFGS-B's own word: not converged
    assert warm.n_iter_ == 1 and warm.grad_norm_ < 1e-7
    assert warm.converged_
    # With a loose gtol, L-BFGS-B reports convergence while the gradient is still large.
    loose = cls(l2=0.0, gtol=1e-2).fit(mdp, N)
    assert "CONVERGENCE: NORM OF PROJECTED GRADIENT <= PGTOL" in loose.message_
    assert loose.grad_norm_ > loose.tol
    assert not loose.converged_
    # One iteration from zero: both say not converged.
    early = cls(l2=0.0, max_iter=1).fit(mdp, N)
    assert "ITERATIONS REACHED LIMIT" in early.message_
    assert early.grad_norm_ > early.tol and not early.converged_


def test_the_finite_horizon_path_honours_the_discount() -> None:
    rng = np.random.default_rng(5)
    S, A, T = 5, 2, 6
    P = random_mdp(rng, S, A)
    feats = rng.normal(size=(S, 3))
    theta_true = np.array([0.5, -1.0, 0.3])
    sol = mce_partition_fh(P, feats @ theta_true, T, 0.8)
    counts = 500.0 * visitation_fh(P, sol.pi, np.full(S, 1 / S))
    mdp = FiniteMDP(P, 0.8)
    est = MaxCausalEntIRL(features=feats, horizon=T, gtol=1e-12, l2=0.0).fit(mdp, counts)
    np.testing.assert_allclose(est.alpha_, theta_true, atol=1e-5)
    np.testing.assert_allclose(est.policy_, mce_partition_fh(P, est.reward_table_, T, 0.8).pi)
    with pytest.raises(ValueError, match=r"gamma must be in \[0, 1\) for the discounted"):
        MaxCausalEntIRL(gamma=1.0).fit(mdp, np.ones((S, A, S)))
