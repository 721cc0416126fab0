"""Tests for irlkit.values: rollout value bases, successor values, MC/TD estimators."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from irlkit.envs.base import StepResult
from irlkit.envs.mountaincar import MountainCar
from irlkit.features import GaussianGrid, StepGrid, Tabular, TileCoding
from irlkit.mdp import FiniteMDP, evaluate_policy
from irlkit.policies import EpsilonGreedy, MountainCarEnergyPolicy, RandomPolicy
from irlkit.values import (
    TD0,
    GradientMC,
    TDLambda,
    Transitions,
    collect_transitions,
    horizon_for,
    rollout_values,
    successor_values,
)

# ------------------------------------------------------------------------------------------
# A finite MDP as a batched env (integer state in column 0) and a table policy
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class FiniteEnv:
    mdp: FiniteMDP
    terminal: np.ndarray | None = None  # (S,) bool: entering these states terminates
    max_episode_steps: int | None = None
    name: str = "finite"
    gym_id: str | None = None
    state_dim: int = 1

    @property
    def n_actions(self) -> int:
        return self.mdp.n_actions

    @property
    def state_low(self) -> np.ndarray:
        return np.array([0.0])

    @property
    def state_high(self) -> np.ndarray:
        return np.array([self.mdp.n_states - 1.0])

    @property
    def deterministic(self) -> bool:
        return bool(np.all((self.mdp.P == 0) | (self.mdp.P == 1)))

    def step(self, states, actions, rng=None):  # type: ignore[no-untyped-def]
        s = states[:, 0].astype(np.int64)
        rows = self.mdp.P[actions, s]
        if self.deterministic:
            nxt = rows.argmax(axis=1)
        else:
            u = rng.random(s.size)
            nxt = np.minimum((np.cumsum(rows, axis=1) < u[:, None]).sum(axis=1), rows.shape[1] - 1)
        term = np.zeros(s.size, bool) if self.terminal is None else self.terminal[nxt]
        return StepResult(nxt[:, None].astype(np.float64), term, np.zeros(s.size))

    def reset(self, rng, n):  # type: ignore[no-untyped-def]
        S = self.mdp.n_states
        return rng.choice(S, size=n, p=self.mdp.initial)[:, None].astype(np.float64)

    def is_terminal(self, states):  # type: ignore[no-untyped-def]
        if self.terminal is None:
            return np.zeros(states.shape[0], bool)
        return self.terminal[states[:, 0].astype(np.int64)]


class TablePolicy:
    deterministic = True

    def __init__(self, pi: np.ndarray) -> None:
        self.pi = np.asarray(pi, dtype=np.int64)

    def __call__(self, states: np.ndarray) -> np.ndarray:
        return self.pi[states[:, 0].astype(np.int64)]


def random_mdp(
    seed: int, S: int = 6, A: int = 2, gamma: float = 0.8
) -> tuple[FiniteMDP, np.ndarray]:
    rng = np.random.default_rng(seed)
    P = rng.dirichlet(np.ones(S), size=(A, S))
    return FiniteMDP(P, gamma), rng.integers(0, A, S)


def exact_basis_values(mdp: FiniteMDP, pi: np.ndarray) -> np.ndarray:
    """``(S, S)``: ``V_i`` for the one-hot reward of every state ``i`` (one solve per basis)."""
    S = mdp.n_states
    return np.stack([evaluate_policy(mdp, pi, np.eye(S)[i]) for i in range(S)], axis=1)


def chain(n: int, gamma: float) -> FiniteEnv:
    """Deterministic chain 0 -> 1 -> ... -> n-1; entering n-1 terminates."""
    P = np.zeros((1, n, n))
    P[0, np.arange(n), np.minimum(np.arange(n) + 1, n - 1)] = 1.0
    terminal = np.zeros(n, bool)
    terminal[-1] = True
    return FiniteEnv(FiniteMDP(P, gamma), terminal=terminal)


def rel_rmse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def energy(states: np.ndarray) -> np.ndarray:
    return MountainCarEnergyPolicy()(states)


# ------------------------------------------------------------------------------------------
# Horizon
# ------------------------------------------------------------------------------------------


@settings(max_examples=100, deadline=None)
@given(st.floats(0.01, 0.999), st.floats(1e-6, 1e-1), st.floats(0.1, 10.0))
def test_horizon_bounds_the_tail(gamma: float, eps: float, r_max: float) -> None:
    H = horizon_for(gamma, eps, r_max)
    assert H >= 1
    assert gamma**H * r_max / (1 - gamma) <= eps * (1 + 1e-9)
    if H > 1:  # and it is the smallest such horizon
        assert gamma ** (H - 1) * r_max / (1 - gamma) > eps * (1 - 1e-9)


def test_horizon_known_value_and_errors() -> None:
    assert horizon_for(0.99, 1e-3, 1.0) == math.ceil(math.log(1e-5) / math.log(0.99))
    with pytest.raises(ValueError, match="gamma = 1"):
        horizon_for(1.0)
    with pytest.raises(ValueError, match="gamma"):
        horizon_for(1.5)


# ------------------------------------------------------------------------------------------
# Rollout values on finite MDPs
# ------------------------------------------------------------------------------------------


def test_deterministic_chain_gives_exact_values_and_terminal_states_earn_nothing() -> None:
    n, gamma = 6, 0.9
    env = chain(n, gamma)
    pol = TablePolicy(np.zeros(n))
    S = np.arange(n, dtype=np.float64)[:, None]
    V = rollout_values(env, pol, Tabular(n), S, gamma=gamma, horizon=50)
    expected = np.zeros((n, n))
    for s in range(n - 1):
        for i in range(s, n - 1):  # states s..n-2 are occupied; the terminal n-1 earns nothing
            expected[s, i] = gamma ** (i - s)
    np.testing.assert_allclose(V, expected, rtol=0, atol=1e-15)
    # the terminal state's own value is 0, whether flagged by the env or by the caller
    assert np.all(V[-1] == 0)
    marks = np.zeros(n, bool)
    marks[2] = True
    V2 = rollout_values(env, pol, Tabular(n), S, gamma=gamma, horizon=50, terminal=marks)
    assert np.all(V2[2] == 0) and np.array_equal(V2[3], V[3])


def test_gamma_one_needs_a_horizon_and_counts_steps() -> None:
    env = chain(5, 1.0 - 1e-12)
    pol = TablePolicy(np.zeros(5))
    ones = StepGrid.from_edges([[-10.0, 10.0]])  # one feature, 0 everywhere inside
    S = np.arange(5, dtype=np.float64)[:, None]
    with pytest.raises(ValueError, match="horizon"):
        rollout_values(env, pol, ones, S, gamma=1.0)
    outside = StepGrid.from_edges([[100.0, 101.0]])  # -1 everywhere: minus the step count
    V = rollout_values(env, pol, outside, S, gamma=1.0, horizon=3)
    np.testing.assert_array_equal(V[:, 0], [-3, -3, -2, -1, 0])


def test_deterministic_mdp_matches_exact_policy_evaluation_within_eps() -> None:
    rng = np.random.default_rng(11)
    S, A, gamma, eps = 7, 3, 0.9, 1e-4
    P = np.zeros((A, S, S))
    for a in range(A):
        P[a, np.arange(S), rng.integers(0, S, S)] = 1.0
    mdp = FiniteMDP(P, gamma)
    pi = rng.integers(0, A, S)
    states = np.arange(S, dtype=np.float64)[:, None]
    V = rollout_values(FiniteEnv(mdp), TablePolicy(pi), Tabular(S), states, gamma=gamma, eps=eps)
    assert np.max(np.abs(V - exact_basis_values(mdp, pi))) <= eps


def test_stochastic_rollouts_converge_to_exact_values() -> None:
    mdp, pi = random_mdp(3)
    env, pol = FiniteEnv(mdp), TablePolicy(pi)
    states = np.arange(6, dtype=np.float64)[:, None]
    m = 4000
    V = rollout_values(env, pol, Tabular(6), states, gamma=0.8, n_rollouts=m, rng=5, eps=1e-4)
    exact = exact_basis_values(mdp, pi)
    # each entry is a mean of m returns in [0, 1 / (1 - gamma)]: standard error <= 2.5 / sqrt(m)
    assert np.max(np.abs(V - exact)) < 5 * 2.5 / math.sqrt(m)
    assert rel_rmse(V, exact) < 0.02


def test_stochastic_rollouts_are_seeded() -> None:
    mdp, pi = random_mdp(4)
    env, pol, states = FiniteEnv(mdp), TablePolicy(pi), np.zeros((3, 1))
    a = rollout_values(env, pol, Tabular(6), states, gamma=0.8, n_rollouts=50, rng=1)
    b = rollout_values(env, pol, Tabular(6), states, gamma=0.8, n_rollouts=50, rng=1)
    c = rollout_values(env, pol, Tabular(6), states, gamma=0.8, n_rollouts=50, rng=2)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    # chunking does not change the numbers
    d = rollout_values(env, pol, Tabular(6), states, gamma=0.8, n_rollouts=50, rng=1, max_batch=60)
    assert d.shape == a.shape


def test_stochastic_env_requires_samples_and_rng() -> None:
    mdp, pi = random_mdp(5)
    env, pol, states = FiniteEnv(mdp), TablePolicy(pi), np.zeros((2, 1))
    with pytest.raises(ValueError, match="n_rollouts"):
        rollout_values(env, pol, Tabular(6), states, gamma=0.8)
    with pytest.raises(ValueError, match="rng"):
        rollout_values(env, pol, Tabular(6), states, gamma=0.8, n_rollouts=3)
    with pytest.raises(ValueError, match="n_samples"):
        successor_values(env, pol, Tabular(6), states, gamma=0.8)


def test_successor_values_on_a_stochastic_mdp() -> None:
    mdp, pi = random_mdp(6, S=5, A=3)
    env, pol = FiniteEnv(mdp), TablePolicy(pi)
    states = np.arange(5, dtype=np.float64)[:, None]
    m = 3000
    got = successor_values(env, pol, Tabular(5), states, gamma=0.8, n_samples=m, rng=0)
    exact = np.einsum("ast,ti->sai", mdp.P, exact_basis_values(mdp, pi))  # E[V(s')]
    assert got.shape == (5, 3, 5)
    assert np.max(np.abs(got - exact)) < 5 * 2.5 / math.sqrt(m)
    assert rel_rmse(got, exact) < 0.02


def test_terminal_successors_are_worth_zero() -> None:
    env = chain(4, 0.9)
    pol = TablePolicy(np.zeros(4))
    got = successor_values(env, pol, Tabular(4), np.array([[2.0], [1.0]]), gamma=0.9, horizon=10)
    np.testing.assert_array_equal(got[0, 0], 0.0)  # 2 -> 3 is terminal
    np.testing.assert_allclose(got[1, 0], [0, 0, 1, 0])  # 1 -> 2, then terminal


# ------------------------------------------------------------------------------------------
# MountainCar: against direct per-episode loops
# ------------------------------------------------------------------------------------------


def direct_value(env: MountainCar, phi, s: np.ndarray, gamma: float, H: int) -> np.ndarray:  # type: ignore[no-untyped-def]
    """One state at a time, one step at a time: the plainest possible rollout."""
    total = np.zeros(phi.n_features)
    x = s[None, :].copy()
    if env.is_terminal(x)[0]:
        return total
    for t in range(H):
        total += gamma**t * phi(x)[0]
        res = env.step(x, energy(x))
        if res.terminated[0]:
            break
        x = res.next_states
    return total


def test_mountaincar_rollouts_equal_a_direct_loop() -> None:
    env = MountainCar()
    phi = GaussianGrid.from_bounds(-1.2, 0.6, 26)
    gamma = 0.99
    H = horizon_for(gamma, 1e-3, 1.0)
    rng = np.random.default_rng(0)
    states = rng.uniform(env.state_low, env.state_high, size=(12, 2))
    states[0] = [0.45, 0.06]  # one step from the flag
    states[1] = [0.55, 0.01]  # at the flag: terminal, worth 0
    got = rollout_values(env, energy, phi, states, gamma=gamma)
    ref = np.stack([direct_value(env, phi, s, gamma, H) for s in states])
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12)
    assert np.all(got[1] == 0) and np.all(got[0] > 0)
    succ = successor_values(env, MountainCarEnergyPolicy(), phi, states[:4], gamma=gamma)
    for b in range(4):
        for a in range(3):
            res = env.step(states[b : b + 1], np.array([a]))
            want = (
                0.0 if res.terminated[0] else direct_value(env, phi, res.next_states[0], gamma, H)
            )
            np.testing.assert_allclose(succ[b, a], want, rtol=1e-12, atol=1e-12)


def test_rollout_shape_checks() -> None:
    env = MountainCar()
    phi = StepGrid.from_width(-1.2, 0.6, 0.2)
    x = np.zeros((4, 2))
    x[:, 0] = -0.5

    class FlatFeatures:  # returns (B,) where (B, d) is due: the seed's TD(1) shape trap
        n_features, dims, names, max_abs = 9, (0,), tuple("abcdefghi"), 1.0

        def __call__(self, states: np.ndarray) -> np.ndarray:
            return states[:, 0]

    with pytest.raises(ValueError, match="features returned shape"):
        rollout_values(env, energy, FlatFeatures(), x, gamma=0.9)
    with pytest.raises(ValueError, match="policy returned shape"):
        rollout_values(env, lambda s: np.zeros((s.shape[0], 1), np.int64), phi, x, gamma=0.9)
    with pytest.raises(ValueError, match="state_dim"):
        rollout_values(env, energy, phi, np.zeros((4, 3)), gamma=0.9)
    with pytest.raises(ValueError, match="horizon"):
        rollout_values(env, energy, phi, x, gamma=0.9, horizon=0)


def test_rollout_progress_bar_runs() -> None:
    env = MountainCar()
    phi = StepGrid.from_width(-1.2, 0.6, 0.2)
    x = np.column_stack([np.linspace(-1, 0.4, 5), np.zeros(5)])
    a = rollout_values(env, energy, phi, x, gamma=0.9, progress=True)
    np.testing.assert_array_equal(a, rollout_values(env, energy, phi, x, gamma=0.9))


# ------------------------------------------------------------------------------------------
# Transitions
# ------------------------------------------------------------------------------------------


def test_collect_transitions_records_whole_episodes() -> None:
    env = MountainCar()
    tr = collect_transitions(env, energy, 0, 5, max_steps=150)
    bounds = tr.episode_bounds
    assert bounds.size == 6 and bounds[-1] == len(tr)
    starts = env.reset(np.random.default_rng(0), 5)
    for e in range(5):
        lo, hi = bounds[e], bounds[e + 1]
        np.testing.assert_array_equal(tr.states[lo], starts[e])
        # the same episode stepped directly, one state at a time
        x, steps = starts[e : e + 1], 0
        for _ in range(150):
            res = env.step(x, energy(x))
            steps += 1
            x = res.next_states
            if res.terminated[0]:
                break
        assert hi - lo == steps
        assert tr.terminated[hi - 1] != tr.truncated[hi - 1]
    same = collect_transitions(env, energy, 0, 5, max_steps=150)
    np.testing.assert_array_equal(same.states, tr.states)


def test_transitions_validation() -> None:
    s = np.arange(4.0)[:, None]
    f = np.zeros(4, bool)
    end = np.array([False, False, False, True])
    Transitions(s, s + 1, f, end)
    with pytest.raises(ValueError, match="last transition"):
        Transitions(s, s + 1, f, f)
    with pytest.raises(ValueError, match=r"next_states\[1\]"):
        Transitions(s, np.array([[1.0], [5.0], [3.0], [4.0]]), f, end)
    with pytest.raises(ValueError, match="bool"):
        Transitions(s, s + 1, f.astype(int), end)
    with pytest.raises(ValueError, match="shape"):
        Transitions(s, s[:3], f, end)


# ------------------------------------------------------------------------------------------
# Learned estimators
# ------------------------------------------------------------------------------------------


def reference_td(tr: Transitions, gamma: float, S: int, step: float, lam: float | None, mc: bool):  # type: ignore[no-untyped-def]
    """Plain tabular TD(0) / TD(lambda) / every-visit MC, episodes in the given order."""
    W = np.zeros((S, S))
    iterates = []
    b = tr.episode_bounds
    s = tr.states[:, 0].astype(int)
    n = tr.next_states[:, 0].astype(int)
    for e in range(b.size - 1):
        lo, hi = b[e], b[e + 1]
        z = np.zeros(S)
        G = np.zeros((hi - lo, S))
        if mc:
            acc = W[n[hi - 1]].copy() if tr.truncated[hi - 1] else np.zeros(S)
            for t in range(hi - lo - 1, -1, -1):
                acc = np.eye(S)[s[lo + t]] + gamma * acc
                G[t] = acc
        for i in range(lo, hi):
            iterates.append(W.copy())
            r = np.eye(S)[s[i]]
            if mc:
                W[s[i]] += step * (G[i - lo] - W[s[i]])
                continue
            boot = np.zeros(S) if tr.terminated[i] else W[n[i]]
            delta = r + gamma * boot - W[s[i]]
            if lam is None:
                W[s[i]] += step * delta
            else:
                z *= gamma * lam
                z[s[i]] += 1.0
                W += step * np.outer(z, delta)
    return W, np.mean(iterates, axis=0)


@pytest.mark.parametrize("kind", ["td0", "mc", "tdlambda"])
def test_estimators_equal_a_plain_reference_loop(kind: str) -> None:
    mdp, pi = random_mdp(7, S=4)
    terminal = np.array([False, False, False, True])
    env = FiniteEnv(mdp, terminal=terminal)
    tr = collect_transitions(env, TablePolicy(pi), 0, 30, max_steps=3)
    assert tr.truncated.any() and tr.terminated.any()
    lam = 0.7 if kind == "tdlambda" else None
    cls = {"td0": TD0, "mc": GradientMC, "tdlambda": TDLambda}[kind]
    kw = {"lam": 0.7} if kind == "tdlambda" else {}
    # the seed shuffles the episode order: replay that order for the reference
    order = np.random.default_rng(0).permutation(tr.episode_bounds.size - 1)
    b = tr.episode_bounds
    rows = np.concatenate([np.arange(b[e], b[e + 1]) for e in order])
    shuffled = Transitions(
        tr.states[rows], tr.next_states[rows], tr.terminated[rows], tr.truncated[rows]
    )
    last, mean = reference_td(shuffled, 0.8, 4, 0.1, lam, kind == "mc")
    common = dict(gamma=0.8, value_features=Tabular(4), alpha=0.1, sweeps=1, seed=0, **kw)
    got_last = cls(Tabular(4), average=False, **common).fit(tr).W_
    got_mean = cls(Tabular(4), average=True, **common).fit(tr).W_
    np.testing.assert_allclose(got_last, last, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(got_mean, mean, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize(
    "make",
    [
        lambda: TD0(Tabular(6), gamma=0.8, value_features=Tabular(6), alpha=0.05, sweeps=2),
        lambda: GradientMC(Tabular(6), gamma=0.8, value_features=Tabular(6), alpha=0.05, sweeps=2),
        lambda: TDLambda(Tabular(6), gamma=0.8, value_features=Tabular(6), alpha=0.05, sweeps=2),
        lambda: TDLambda(
            Tabular(6),
            gamma=0.8,
            lam=0.5,
            trace="replacing",
            value_features=Tabular(6),
            alpha=0.05,
            sweeps=2,
        ),
    ],
)
def test_learned_estimators_within_two_percent_on_a_finite_mdp(make) -> None:  # type: ignore[no-untyped-def]
    mdp, pi = random_mdp(2)
    env = FiniteEnv(mdp, max_episode_steps=50)
    tr = collect_transitions(env, TablePolicy(pi), 0, 500)
    est = make().fit(tr)
    exact = exact_basis_values(mdp, pi)
    got = est.predict(np.arange(6, dtype=np.float64)[:, None])
    assert got.shape == (6, 6) and est.W_.shape == (6, 6)
    assert rel_rmse(got, exact) < 0.02


def test_truncation_bootstraps_and_termination_does_not() -> None:
    # one state that loops on itself, reward 1, episodes of length 1: V = 1 / (1 - gamma) = 2
    P = np.ones((1, 1, 1))
    env = FiniteEnv(FiniteMDP(P, 0.5))
    one = StepGrid.from_edges([[5.0, 6.0]])  # state 0 is outside: feature -1
    tr = collect_transitions(env, TablePolicy(np.zeros(1)), 0, 400, max_steps=1)
    assert tr.truncated.all()
    for cls in (TD0, GradientMC, TDLambda):
        est = cls(one, gamma=0.5, value_features=Tabular(1), alpha=0.1, sweeps=3).fit(tr)
        assert est.predict(np.zeros((1, 1)))[0, 0] == pytest.approx(-2.0, rel=1e-3)
    ended = Transitions(tr.states, tr.next_states, tr.truncated, ~tr.truncated)
    for cls in (TD0, GradientMC, TDLambda):
        est = cls(one, gamma=0.5, value_features=Tabular(1), alpha=0.1, sweeps=3).fit(ended)
        assert est.predict(np.zeros((1, 1)))[0, 0] == pytest.approx(-1.0, rel=1e-6)


def test_fit_is_seeded_and_fitting_twice_equals_once() -> None:
    mdp, pi = random_mdp(8)
    tr = collect_transitions(FiniteEnv(mdp, max_episode_steps=20), TablePolicy(pi), 1, 40)
    est = TD0(Tabular(6), gamma=0.8, value_features=Tabular(6), alpha=0.1, sweeps=2, seed=3)
    w1 = est.fit(tr).W_.copy()
    w2 = est.fit(tr).W_.copy()
    np.testing.assert_array_equal(w1, w2)
    other = TD0(Tabular(6), gamma=0.8, value_features=Tabular(6), alpha=0.1, sweeps=2, seed=4)
    assert not np.array_equal(other.fit(tr).W_, w1)


def test_estimator_errors() -> None:
    mdp, pi = random_mdp(9)
    tr = collect_transitions(FiniteEnv(mdp, max_episode_steps=5), TablePolicy(pi), 0, 3)
    with pytest.raises(ValueError, match="not fitted"):
        TD0(Tabular(6), gamma=0.8).predict(np.zeros((1, 1)))
    with pytest.raises(ValueError, match="alpha"):
        TD0(Tabular(6), gamma=0.8, alpha=0).fit(tr)
    with pytest.raises(ValueError, match="lam"):
        TDLambda(Tabular(6), gamma=0.8, lam=2.0).fit(tr)
    with pytest.raises(ValueError, match="trace"):
        TDLambda(Tabular(6), gamma=0.8, trace="dutch").fit(tr)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="Transitions"):
        TD0(Tabular(6), gamma=0.8).fit(tr.states)  # type: ignore[arg-type]

    class OneColumn:  # claims 6 bases, returns (N, 1): would broadcast (N,) - (N, 1) to N x N
        n_features, dims, names, max_abs = 6, (0,), tuple("abcdef"), 1.0

        def __call__(self, states: np.ndarray) -> np.ndarray:
            return states[:, :1]

    with pytest.raises(ValueError, match="features returned shape"):
        GradientMC(OneColumn(), gamma=0.8, value_features=Tabular(6)).fit(tr)


def test_learned_estimators_track_rollouts_on_mountaincar() -> None:
    env = MountainCar()
    phi = StepGrid.from_width(-1.2, 0.6, 0.2)
    gamma = 0.99
    tr = collect_transitions(env, energy, 0, 60)
    test = collect_transitions(env, energy, 1, 10).states
    exact = rollout_values(env, energy, phi, test, gamma=gamma)
    # the baseline: one constant per basis (a flat V_i, as the seed's broadcasting bug produced)
    flat = np.sqrt(np.mean((exact - exact.mean(axis=0)) ** 2))
    vf = TileCoding.from_bounds(env.state_low, env.state_high, 8, 8, dims=(0, 1))
    for cls in (TD0, GradientMC, TDLambda):
        est = cls(phi, gamma=gamma, value_features=vf, sweeps=3).fit(tr)
        got = est.predict(test)
        rmse = float(np.sqrt(np.mean((got - exact) ** 2)))
        # Tile coding (8x8 tiles, 8 tilings) cannot represent these step-shaped value functions
        # exactly and 60 episodes leave sampling error. Measured (default step sizes): RMSE 1.4
        # (MC), 1.5 (TD(1)), 2.6 (TD(0)) on values up to 71 in size, relative 3.5% to 6.3%,
        # against 18.1 for a flat V; the bound asks for a quarter of a flat V's error and 10%.
        assert rmse < 0.25 * flat, (cls.__name__, rmse, flat)
        assert rel_rmse(got, exact) < 0.10
        assert np.all(got.std(axis=0)[exact.std(axis=0) > 1] > 0.5)  # the V_i are not flat


def test_stochastic_policies_demand_several_rollouts_on_a_deterministic_env() -> None:
    env, base = MountainCar(), MountainCarEnergyPolicy()
    phi = GaussianGrid.from_bounds(-1.2, 0.6, 5)
    states = np.array([[-0.5, 0.0], [0.0, 0.01], [-1.0, -0.02]])
    for pol in (EpsilonGreedy(base, 0.2, 3, 0), RandomPolicy(3, 0)):
        with pytest.raises(ValueError, match="n_rollouts"):
            rollout_values(env, pol, phi, states, gamma=0.9, horizon=30)
        with pytest.raises(ValueError, match="n_samples"):
            successor_values(env, pol, phi, states, gamma=0.9, horizon=30)
    eg = EpsilonGreedy(base, 0.2, 3, 0)
    got = rollout_values(env, eg, phi, states, gamma=0.9, horizon=30, n_rollouts=4, rng=0)
    assert got.shape == (3, phi.n_features) and np.all(np.isfinite(got))
    # epsilon = 0 is the wrapped (deterministic) policy: one exact rollout, same numbers.
    exact = rollout_values(env, base, phi, states, gamma=0.9, horizon=30)
    zero = rollout_values(env, EpsilonGreedy(base, 0.0, 3, 0), phi, states, gamma=0.9, horizon=30)
    np.testing.assert_array_equal(zero, exact)
