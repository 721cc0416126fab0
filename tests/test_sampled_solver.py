"""Tests of the structured sampled-LP solver: plain HiGHS, hand-solved LPs, its own bounds."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

from irlkit.envs.gridworld import nr00_gridworld
from irlkit.experiments.gridworld import expert_policy
from irlkit.irl import sampled_solver as ss
from irlkit.irl._lp import LPError
from irlkit.irl.eq13 import (
    beta_from_successor_values,
    penalised,
    sampled_lp_objective,
    solve_sampled_lp,
)
from irlkit.irl.sampled_solver import (
    certificate_bounds,
    dual_bound,
    primal_value,
    solve_sampled_structured,
)
from irlkit.mdp import policy_transitions


def rel(a: float, b: float) -> float:
    return abs(a - b) / max(1.0, abs(b))


def assert_agrees(beta: np.ndarray, penalty: float = 2.0, alpha_unique: bool = False) -> None:
    """Structured and plain HiGHS agree; the certificate is valid and tight."""
    res, cert = solve_sampled_structured(beta, penalty=penalty)
    ref = solve_sampled_lp(beta, penalty=penalty)
    assert rel(res.objective, ref.objective) <= 1e-7
    assert res.objective == pytest.approx(sampled_lp_objective(beta, res.alpha, penalty), abs=1e-9)
    assert cert.lower <= ref.objective + 1e-7 * max(1.0, abs(ref.objective))
    assert cert.upper >= ref.objective - 1e-7 * max(1.0, abs(ref.objective))
    assert cert.relative_gap <= 1e-7 and cert.max_violation <= 1e-9
    assert res.max_violation <= 1e-9 and np.all(np.abs(res.alpha) <= 1.0)
    assert res.n_rows == ref.n_rows and res.n_states_used == ref.n_states_used
    np.testing.assert_array_equal(res.used, ref.used)
    np.testing.assert_allclose(res.margins, beta @ res.alpha)
    if alpha_unique:
        np.testing.assert_allclose(res.alpha, ref.alpha, atol=1e-7)


@pytest.mark.parametrize(
    ("n", "K", "d", "shift", "seed"),
    [(40, 2, 3, 0.0, 0), (300, 2, 12, 0.2, 1), (500, 1, 8, 0.1, 2), (200, 3, 10, -0.1, 3)],
)
def test_random_lps_agree_with_highs(n: int, K: int, d: int, shift: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    beta = rng.normal(size=(n, K, d)) + shift
    assert_agrees(beta, alpha_unique=True)


def test_hard_synthetic_low_rank_near_ties() -> None:
    """Low-rank beta plus small noise: many near-tied states, an interior optimum."""
    rng = np.random.default_rng(7)
    n, K, d, r = 2000, 2, 30, 3
    U = rng.normal(size=(n, K, r))
    beta = U @ rng.normal(size=(r, d)) + 1e-3 * rng.normal(size=(n, K, d)) + 0.05
    beta[::3, 1] = beta[::3, 0]  # exact ties between the two actions
    assert_agrees(beta)


@pytest.mark.parametrize("penalty", [1.0, 2.0, 10.0])
def test_penalties(penalty: float) -> None:
    rng = np.random.default_rng(11)
    assert_agrees(rng.normal(size=(150, 2, 6)) + 0.1, penalty=penalty, alpha_unique=True)


def test_chunking_does_not_change_the_answer() -> None:
    rng = np.random.default_rng(4)
    beta = rng.normal(size=(257, 2, 9)) + 0.1
    a, ca = solve_sampled_structured(beta, chunk=7, polish=False)
    b, cb = solve_sampled_structured(beta, polish=False)
    np.testing.assert_allclose(a.alpha, b.alpha, atol=1e-8)
    assert ca.iterations == cb.iterations
    again, _ = solve_sampled_structured(beta, polish=False)
    np.testing.assert_array_equal(again.alpha, b.alpha)  # deterministic


def finite_beta(pi: np.ndarray, basis: np.ndarray) -> np.ndarray:
    mdp = nr00_gridworld()
    P_pi = policy_transitions(mdp, pi)
    V = scipy.linalg.solve(np.eye(mdp.n_states) - mdp.gamma * P_pi, basis)
    return beta_from_successor_values(np.einsum("ast,td->sad", mdp.P, V), pi)


def test_gridworld_lp_agrees_with_highs() -> None:
    """Exact beta of NR00's grid world (a real, degenerate LP: an all-zero goal state, ties)."""
    mdp = nr00_gridworld()
    pi = expert_policy(mdp, np.random.default_rng(0))
    tab = finite_beta(pi, np.eye(mdp.n_states))
    assert_agrees(tab)
    assert_agrees(tab, penalty=1000.0)
    rng = np.random.default_rng(2)
    assert_agrees(finite_beta(pi, rng.normal(size=(mdp.n_states, 6))))


def pipeline_beta(name: str, n: int) -> np.ndarray:
    """A small real LP built like the benchmark's (on-policy states, rollout values)."""
    from irlkit.envs.acrobot import Acrobot
    from irlkit.envs.mountaincar import MountainCar
    from irlkit.features import GaussianGrid, StepGrid
    from irlkit.values import successor_values

    rng = np.random.default_rng(0)
    # Random actions while sampling make the Acrobot LP trivial (alpha = 0); none are taken there.
    explore = 0.0 if name == "acrobot" else 0.2
    if name == "acrobot":
        env = Acrobot()
        features = StepGrid.from_bounds(-math.pi, math.pi, 12, dims=(0, 1))

        def expert(s: np.ndarray) -> np.ndarray:
            return np.where(s[:, 3] > 0, 2, 0).astype(np.int64)

    else:
        env = MountainCar()
        features = GaussianGrid.from_bounds(-1.2, 0.6, 26)

        def expert(s: np.ndarray) -> np.ndarray:
            return np.where(s[:, 1] >= 0, 2, 0).astype(np.int64)

    cur = env.reset(rng, 64)
    seen = []
    for _ in range(60):
        seen.append(cur.copy())
        act = expert(cur)
        rand = rng.random(64) < explore
        act[rand] = rng.integers(0, 3, size=int(rand.sum()))
        out = env.step(cur, act)
        cur = out.next_states
        cur[out.terminated] = env.reset(rng, int(out.terminated.sum()))
    pool = np.concatenate(seen)
    states = pool[rng.choice(pool.shape[0], size=n, replace=False)]
    V = successor_values(env, expert, features, states, gamma=0.99)
    return beta_from_successor_values(V, expert(states))


@pytest.mark.parametrize(("name", "n"), [("acrobot", 300), ("mountaincar", 300)])
def test_pipeline_lps_agree_with_highs(name: str, n: int) -> None:
    beta = pipeline_beta(name, n)
    # a real LP with a nonzero optimum, not the trivial alpha = 0
    assert solve_sampled_lp(beta).objective > 1.0
    assert_agrees(beta)


def test_degenerate_cases() -> None:
    # all beta zero: every state dropped, alpha = 0
    res, cert = solve_sampled_structured(np.zeros((5, 2, 3)))
    assert res.n_states_used == 0 and res.n_states_dropped == 5 and res.n_rows == 0
    np.testing.assert_array_equal(res.alpha, 0.0)
    assert cert.relative_gap == 0.0
    # a single state, d = 1: alpha = 1, objective 2
    single, _ = solve_sampled_structured(np.array([[[2.0]]]))
    assert single.alpha[0] == pytest.approx(1.0, abs=1e-9)
    assert single.objective == pytest.approx(2.0, abs=1e-9)
    # alpha = 0 is the unique optimum: p(a) + p(-a) = -|a|
    zero, cz = solve_sampled_structured(np.array([[[1.0]], [[-1.0]]]))
    assert abs(zero.alpha[0]) <= 1e-9 and abs(zero.objective) <= 1e-9 and cz.upper <= 1e-7
    # ties: duplicated states and identical actions give the same optimum as the original
    rng = np.random.default_rng(3)
    base = rng.normal(size=(30, 1, 4)) + 0.2
    tied = np.concatenate([np.repeat(base, 2, axis=1)] * 2)  # (60, 2, 4)
    a, _ = solve_sampled_structured(base)
    b, _ = solve_sampled_structured(tied)
    assert b.objective == pytest.approx(2 * a.objective, rel=1e-9)
    np.testing.assert_allclose(b.alpha, a.alpha, atol=1e-7)
    # the seed's ordering bug: with d >= 10 alpha is read back by index
    d = 12
    beta = np.zeros((d, 1, d))
    signs = np.array([1, -1] * (d // 2), dtype=float)
    beta[np.arange(d), 0, np.arange(d)] = signs
    res, _ = solve_sampled_structured(beta)
    np.testing.assert_allclose(res.alpha, signs, atol=1e-9)
    # some dropped states among used ones
    mixed = rng.normal(size=(20, 2, 3))
    mixed[::4] = 0.0
    assert_agrees(mixed, alpha_unique=True)


def test_b_is_penalised_minimum_margin() -> None:
    rng = np.random.default_rng(8)
    beta = rng.normal(size=(100, 2, 5)) + 0.1
    beta[3] = 0.0
    res, _ = solve_sampled_structured(beta)
    used = res.used
    np.testing.assert_allclose(res.b[used], np.min(penalised(res.margins[used], 2.0), 1))
    assert res.b[3] == 0.0 and not used[3]
    assert res.objective == pytest.approx(float(res.b.sum()), abs=1e-9)


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    n=st.integers(1, 30),
    K=st.integers(1, 3),
    d=st.integers(1, 6),
    penalty=st.sampled_from([1.0, 2.0, 5.0]),
)
def test_bounds_bracket_the_optimum(seed: int, n: int, K: int, d: int, penalty: float) -> None:
    """Any alpha in the box and any per-state simplex y bracket HiGHS's optimum."""
    rng = np.random.default_rng(seed)
    beta = np.round(rng.normal(size=(n, K, d)), 1)  # rounding makes ties and zero rows
    ref = solve_sampled_lp(beta, penalty=penalty)
    P = 1 if penalty == 1.0 else 2
    lo, up = certificate_bounds(beta, rng.uniform(-1, 1, d), rng.random((n, K * P)) + 1e-3, penalty)
    scale = 1e-7 * max(1.0, abs(ref.objective))
    assert lo <= ref.objective + scale and up >= ref.objective - scale
    res, cert = solve_sampled_structured(beta, penalty=penalty)
    assert rel(res.objective, ref.objective) <= 1e-7
    assert cert.lower <= ref.objective + scale <= cert.upper + 2 * scale


def test_subnormal_entries_solve_without_overflow() -> None:
    """Entries near 1e-313 once made the step bounds ``-x / dx`` overflow, in the interior point
    method and in the dual polish (cases found by random search); the answer must match HiGHS."""
    t = 2.22507386e-313
    polish = np.full((5, 2, 2), t)
    polish[0] = [[-1.0, 2.0], [1.0, t]]
    polish[4, 0, 1] = -1.0
    for beta in (np.array([[[t, 1.0]]]), polish):
        res, _ = solve_sampled_structured(beta)
        ref = solve_sampled_lp(beta)
        assert rel(res.objective, ref.objective) <= 1e-7


def test_bound_functions_by_hand() -> None:
    beta = np.array([[[1.0, 0.0], [0.0, 1.0]], [[-1.0, 2.0], [0.0, 0.0]]])  # (2, 2, 2)
    alpha = np.array([0.5, -1.0])
    # state 0: margins (0.5, -1) -> min(0.5, 1, -1, -2) = -2; state 1: (-2.5, 0) -> -5
    np.testing.assert_allclose(primal_value(beta, alpha), [-2.0, -5.0])
    y = np.zeros((2, 4))
    y[0, 0] = 1.0  # state 0 puts weight on row (action 0, piece 1): g += (1, 0)
    y[1, 3] = 2.0  # state 1 on (action 1, piece 2), normalised to 1: g += 2 * (0, 0)
    assert dual_bound(beta, y) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="all zero"):
        dual_bound(beta, np.zeros((2, 4)))


def test_newton_direction_matches_dense_kkt_solve() -> None:
    """The pivot-relative reduced solve equals a dense solve of the full Newton system."""
    rng = np.random.default_rng(5)
    m, K, d = 7, 2, 3
    coefs = np.array([1.0, 2.0])
    J = K * 2
    beta = rng.normal(size=(m, K, d))
    state = {
        "alpha": rng.uniform(-0.5, 0.5, d),
        "b": rng.normal(size=m),
        "z": rng.uniform(1e-3, 2, (m, J)),
        "y": rng.uniform(1e-3, 2, (m, J)),
        "zu": rng.uniform(0.1, 1, d),
        "zl": rng.uniform(0.1, 1, d),
        "u": rng.uniform(0.1, 1, d),
        "l": rng.uniform(0.1, 1, d),
    }
    res = ss._residuals(beta, coefs, state)
    w = state["y"] / state["z"]
    S = w.sum(axis=1)
    fr = ss._Frame(
        w,
        np.argmax(w, 1),
        S,
        w / S[:, None],
        state["u"] / state["zu"],
        state["l"] / state["zl"],
        (np.empty(0), False),
    )
    fr.chol = ss._factor(ss._schur(beta, coefs, fr, chunk=3))
    rc = (rng.normal(size=(m, J)), rng.normal(size=d), rng.normal(size=d))
    got = ss._direction(beta, coefs, fr, state, res, rc)
    # dense: G x + z = h with x = (alpha, b); rows -a_r alpha + b_s, then +alpha, -alpha
    A = (beta[:, :, None, :] * coefs[None, None, :, None]).reshape(m * J, d)
    E = np.repeat(np.eye(m), J, axis=0)
    G = np.block([[-A, E], [np.eye(d), np.zeros((d, m))], [-np.eye(d), np.zeros((d, m))]])
    z = np.concatenate([state["z"].ravel(), state["zu"], state["zl"]])
    lam = np.concatenate([state["y"].ravel(), state["u"], state["l"]])
    rp = np.concatenate([res["rp"].ravel(), res["rpu"], res["rpl"]])
    rd = np.concatenate([res["rda"], res["rdb"]])
    rcv = np.concatenate([rc[0].ravel(), rc[1], rc[2]])
    nx, nz = d + m, z.size
    # unknowns (dx, dz, dlam): G^T dlam = -rd; G dx + dz = -rp; Lam dz + Z dlam = -rc
    K_ = np.zeros((nx + 2 * nz, nx + 2 * nz))
    K_[:nx, nx + nz :] = G.T
    K_[nx : nx + nz, :nx] = G
    K_[nx : nx + nz, nx : nx + nz] = np.eye(nz)
    K_[nx + nz :, nx : nx + nz] = np.diag(lam)
    K_[nx + nz :, nx + nz :] = np.diag(z)
    sol = np.linalg.solve(K_, -np.concatenate([rd, rp, rcv]))
    np.testing.assert_allclose(got["alpha"], sol[:d], rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(got["b"], sol[d:nx], rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(got["z"].ravel(), sol[nx : nx + m * J], rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(
        got["y"].ravel(), sol[nx + nz : nx + nz + m * J], rtol=1e-7, atol=1e-9
    )
    np.testing.assert_allclose(
        got["u"], sol[nx + nz + m * J : nx + nz + m * J + d], rtol=1e-7, atol=1e-9
    )


def test_bad_input_and_unreached_gap() -> None:
    with pytest.raises(ValueError, match="shape"):
        solve_sampled_structured(np.zeros((5, 3)))
    with pytest.raises(ValueError, match="NaN"):
        solve_sampled_structured(np.full((2, 1, 1), np.nan))
    with pytest.raises(ValueError, match="penalty"):
        solve_sampled_structured(np.ones((2, 1, 1)), penalty=0.5)
    with pytest.raises(ValueError, match="d = 0"):
        solve_sampled_structured(np.ones((2, 1, 0)))
    with pytest.raises(ValueError, match="tol"):
        solve_sampled_structured(np.ones((2, 1, 1)), tol=0.0)
    rng = np.random.default_rng(0)
    beta = rng.random(size=(50, 2, 4)) + 0.1  # OPT > 0: the zero-optimum polish cannot help
    with pytest.raises(LPError, match="relative gap"):
        solve_sampled_structured(beta, max_iter=1, polish=False, require=1e-12, fallback=None)
    # with the default fallback plain HiGHS answers, and says so
    res, cert = solve_sampled_structured(beta, max_iter=1, polish=False, require=1e-12)
    assert cert.fallback and "HiGHS" in res.status
    assert rel(res.objective, solve_sampled_lp(beta).objective) <= 1e-9


def test_fallback_status_reports_the_ipm_gap_and_an_honest_certificate() -> None:
    beta = np.random.default_rng(0).random(size=(50, 2, 4)) + 0.1
    kw = {"max_iter": 1, "polish": False}
    _, ipm = solve_sampled_structured(beta, require=1e9, **kw)  # the IPM alone, no fallback
    assert not ipm.fallback and ipm.relative_gap > 1e-3
    res, cert = solve_sampled_structured(beta, require=1e-12, **kw)
    assert cert.fallback
    assert f"stalled at gap {ipm.relative_gap:.2e}" in res.status
    # HiGHS's alpha, certified by the IPM's (valid) dual bound
    assert cert.upper == ipm.upper and cert.lower == res.objective
    assert cert.lower >= ipm.lower and cert.upper >= cert.lower
    assert cert.relative_gap == ss._rel_gap(cert.lower, cert.upper)
    assert cert.relative_gap < ipm.relative_gap
    assert f"certified relative gap {cert.relative_gap:.2e}" in res.status


def test_fallback_without_a_valid_bound_says_uncertified(monkeypatch: pytest.MonkeyPatch) -> None:
    beta = np.random.default_rng(1).random(size=(30, 2, 3)) + 0.1
    real_ipm = ss._ipm

    def broken_ipm(*args, **kwargs):  # type: ignore[no-untyped-def]
        alpha, y, lo, up, it = real_ipm(*args, **kwargs)
        return alpha, np.full_like(y, np.nan), lo, up, it  # a dual that bounds nothing

    monkeypatch.setattr(ss, "_ipm", broken_ipm)
    res, cert = solve_sampled_structured(beta, polish=False)
    assert cert.fallback and math.isinf(cert.upper) and math.isinf(cert.relative_gap)
    assert "uncertified" in res.status and "certified relative gap" not in res.status
    assert rel(res.objective, solve_sampled_lp(beta).objective) <= 1e-9


def test_zero_optimum_is_certified_without_fallback() -> None:
    """Every state paired with its mirror image: f(alpha) <= 0, alpha = 0 optimal, all rows tied
    there (the degenerate LP that pipeline-built Acrobot LPs turned out to be)."""
    rng = np.random.default_rng(9)
    half = rng.normal(size=(400, 2, 20))
    beta = np.concatenate([half, -half[:, ::-1]])
    res, cert = solve_sampled_structured(beta)
    assert not cert.fallback and cert.lower == 0.0 and cert.upper <= 1e-8
    np.testing.assert_array_equal(res.alpha, 0.0)
    assert abs(solve_sampled_lp(beta).objective) <= 1e-7
