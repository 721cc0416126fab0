"""The one policy-evaluation solve on a grid model: exact answers, the solver rule, the same bits as
the solves it replaces, and its errors."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.linalg import bicgstab, splu

from irlkit.envs import Acrobot, MountainCar
from irlkit.planning import Grid, GridModel, PolicyEvaluation, evaluate_policy, plan
from irlkit.planning import evaluation as ev


def _model_and_policies(env: Any, shape: tuple[int, ...], **kw: Any) -> tuple[GridModel, Any, Any]:
    model = GridModel.build(env, shape, **kw)
    greedy = np.argmax(plan(model, "task", gamma=0.95).q, axis=0)
    probs = np.random.default_rng(0).dirichlet(np.ones(model.n_actions), model.n_nodes).T
    return model, greedy, probs


def test_values_solve_the_bellman_equation_and_terminal_nodes_pay_nothing() -> None:
    model, greedy, probs = _model_and_policies(MountainCar(), (30, 25))
    N = model.n_nodes
    term = model.terminal_nodes
    assert term is not None and term.any()
    for pol in (greedy, probs):
        P = model.policy_transitions(pol).toarray()
        r = np.random.default_rng(1).normal(size=(N, 3))
        V = evaluate_policy(model, pol, r, 0.97)
        r0 = np.where(term[:, None], 0.0, r)
        np.testing.assert_allclose(V, r0 + 0.97 * P @ V, atol=1e-10)
        np.testing.assert_allclose(V, np.linalg.solve(np.eye(N) - 0.97 * P, r0), atol=1e-10)
        assert np.all(V[term] == 0.0)
        # one reward, as a function of states, gives the column of the same solve
        v1 = evaluate_policy(model, pol, lambda s: 1.0 + s[:, 0], 0.97)
        ref = np.linalg.solve(
            np.eye(N) - 0.97 * P, np.where(term, 0.0, 1.0 + model.grid.nodes()[:, 0])
        )
        np.testing.assert_allclose(v1, ref, atol=1e-10)


def test_the_greedy_policy_of_a_plan_is_worth_the_plans_values() -> None:
    model, _, _ = _model_and_policies(MountainCar(), (40, 40))
    res = plan(model, lambda s: -np.ones(s.shape[0]), gamma=0.95, tol=1e-12)
    pol = np.argmax(res.q, axis=0)
    V = evaluate_policy(model, pol, lambda s: -np.ones(s.shape[0]), 0.95)
    np.testing.assert_allclose(V, res.values, atol=1e-9)


def test_the_transposed_system_gives_the_discounted_visitation() -> None:
    model, _, probs = _model_and_policies(
        Acrobot(), (5, 5, 4, 4), low=Acrobot().planner.low, high=Acrobot().planner.high
    )
    N = model.n_nodes
    P = model.policy_transitions(probs).toarray()
    mu0 = np.random.default_rng(2).dirichlet(np.ones(N))
    for solver in ("lu", "bicgstab"):
        system = PolicyEvaluation(model, probs, 0.9, solver=solver)  # type: ignore[arg-type]
        D = system.solve(mu0, transpose=True)
        np.testing.assert_allclose(D, mu0 + 0.9 * P.T @ D, atol=1e-9)
        x = system.solve(mu0)
        np.testing.assert_allclose(x, mu0 + 0.9 * P @ x, atol=1e-9)


def test_the_solver_rule() -> None:
    def grid(shape: tuple[int, ...]) -> Grid:
        n = len(shape)
        return Grid(np.zeros(n), np.ones(n), shape, np.zeros(n, dtype=bool))

    assert ev.solver_for(grid((300, 300))) == "lu"  # 2-D: always the LU
    assert ev.solver_for(grid((10, 10, 10, 10))) == "lu"  # LU_MAX_NODES nodes
    assert ev.solver_for(grid((11, 10, 10, 10))) == "bicgstab"
    assert ev.solver_for(grid((22, 22, 22))) == "bicgstab"
    assert ev.lu_ordering(grid((300, 300))) == "COLAMD"
    assert ev.lu_ordering(grid((5, 5, 5))) == "MMD_AT_PLUS_A"
    model, greedy, _ = _model_and_policies(MountainCar(), (6, 6))
    assert PolicyEvaluation(model, greedy, 0.9).solver == "lu"


def test_the_same_bits_as_the_sparse_lu_of_a_2d_grid() -> None:
    """On 2-D grids: ``splu`` of ``I - gamma T_pi`` with COLAMD, as the grid value basis and MCE
    factored it."""
    model, greedy, probs = _model_and_policies(MountainCar(), (35, 30))
    Phi = np.random.default_rng(3).uniform(size=(model.n_nodes, 4))
    for pol in (greedy, probs):
        P = model.policy_transitions(pol)
        lu = splu((sp.identity(model.n_nodes, format="csr") - 0.99 * P).tocsc())
        system = PolicyEvaluation(model, pol, 0.99)
        assert np.array_equal(system.solve(Phi), lu.solve(Phi))
        assert np.array_equal(
            system.solve(Phi[:, 0], transpose=True), lu.solve(Phi[:, 0], trans="T")
        )


def test_the_same_bits_as_the_4d_lu_and_the_4d_krylov_solves() -> None:
    """A 4-D grid of at most LU_MAX_NODES nodes: the LU ordered by minimum degree on A^T + A (as
    MCE factored it); above: BiCGSTAB per column to rtol 1e-10 (SciPy's, bit for bit, with
    backend="numpy"; the compiled solver of every column at once to the same tolerance)."""
    env = Acrobot()
    box = {"low": env.planner.low, "high": env.planner.high}
    model, _, probs = _model_and_policies(env, (6, 6, 5, 5), **box)
    eye = sp.identity(model.n_nodes, format="csc")
    lu = splu((eye - 0.99 * model.policy_transitions(probs)).tocsc(), permc_spec="MMD_AT_PLUS_A")
    b = np.random.default_rng(4).uniform(size=model.n_nodes)
    system = PolicyEvaluation(model, probs, 0.99)
    assert system.solver == "lu"
    assert np.array_equal(system.solve(b), lu.solve(b))
    assert np.array_equal(system.solve(b, transpose=True), lu.solve(b, trans="T"))

    big, greedy, _ = _model_and_policies(env, (11, 11, 10, 10), **box)
    N = big.n_nodes
    Phi = np.random.default_rng(5).uniform(size=(N, 2))
    Phi[:, 1] = 0.0
    M = sp.identity(N, format="csr") - 0.99 * big.policy_transitions(greedy)
    guess = np.full((N, 2), 0.5)
    ref = np.zeros_like(Phi)
    ref[:, 0], info = bicgstab(M, Phi[:, 0], x0=guess[:, 0], rtol=1e-10, atol=0.0, maxiter=10 * N)
    assert info == 0
    system = PolicyEvaluation(big, greedy, 0.99, backend="numpy")  # SciPy's, column by column
    assert system.solver == "bicgstab"
    assert np.array_equal(system.solve(Phi, guess=guess), ref)
    np.testing.assert_allclose(system.solve(Phi), ref, rtol=1e-7, atol=1e-9)
    # the compiled solver (every column at once): SciPy's recurrences, summed in another order
    fast = PolicyEvaluation(big, greedy, 0.99, backend="numba")
    np.testing.assert_allclose(fast.solve(Phi, guess=guess), ref, rtol=1e-8, atol=1e-10)
    assert np.all(fast.solve(Phi)[:, 1] == 0.0)


def test_bad_input_and_failed_solves_are_named(monkeypatch: pytest.MonkeyPatch) -> None:
    model, greedy, _ = _model_and_policies(MountainCar(), (6, 6))
    N = model.n_nodes
    with pytest.raises(ValueError, match="gamma must be in"):
        PolicyEvaluation(model, greedy, 1.5)
    with pytest.raises(ValueError, match="rtol must be > 0"):
        PolicyEvaluation(model, greedy, 0.9, rtol=0.0)
    with pytest.raises(ValueError, match="solver must be"):
        PolicyEvaluation(model, greedy, 0.9, solver="qr")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="policy has shape"):
        PolicyEvaluation(model, greedy[:5], 0.9)
    system = PolicyEvaluation(model, greedy, 0.9)
    with pytest.raises(ValueError, match=rf"b has shape \(5,\); expected \({N},\)"):
        system.solve(np.ones(5))
    with pytest.raises(ValueError, match="b has NaN"):
        system.solve(np.full(N, np.nan))
    with pytest.raises(ValueError, match="guess has shape"):
        system.solve(np.ones(N), guess=np.ones(3))
    with pytest.raises(ValueError, match="reward has shape"):
        evaluate_policy(model, greedy, np.ones((N + 1, 2)), 0.9)
    # gamma = 1 where no node ever terminates: the system is singular
    stay = GridModel(
        model.env,
        model.grid,
        sp.vstack([sp.identity(N)] * 3, format="csr"),
        np.zeros((3, N)),
        np.zeros((3, N)),
    )
    with pytest.raises(RuntimeError, match="singular"):
        PolicyEvaluation(stay, greedy, 1.0).solve(np.ones(N))
    with pytest.raises(ValueError, match="backend must be one of"):
        PolicyEvaluation(model, greedy, 0.9, backend="cuda")
    with pytest.raises(RuntimeError, match="BiCGSTAB did not converge for right-hand side 0"):
        PolicyEvaluation(model, greedy, 0.9, rtol=1e-40, solver="bicgstab").solve(np.ones(N))
    monkeypatch.setattr(ev, "bicgstab", lambda *a, **k: (np.zeros(N), 7))
    with pytest.raises(RuntimeError, match="BiCGSTAB did not converge for right-hand side 1"):
        PolicyEvaluation(model, greedy, 0.9, solver="bicgstab", backend="numpy").solve(
            np.ones((N, 2)) * [0, 1]
        )
