"""The fast paths of mlirl's fit (GridLikelihoodIRL) against the straightforward computations
they replace: the compiled BiCGSTAB of every basis function at once, the cross-validation's
threaded, warm-started fits, and the whole fit."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pytest

from irlkit.data import Demonstrations
from irlkit.envs import make
from irlkit.experts import human_trajectories
from irlkit.irl.likelihood import GridLikelihoodIRL, fit_logit
from irlkit.irl.likelihood.cross_validation import (
    _newton,
    _Pairs,
    cross_validate_l2,
    reference_computations,
    using_reference,
)
from irlkit.planning import evaluation
from irlkit.planning._bicgstab import GROUP, block_bicgstab
from irlkit.planning.evaluation import PolicyEvaluation


def _acrobot(n_nodes: int, episodes: int = 4, seed: int = 0) -> tuple[object, object, object]:
    from irlkit.experiments.demos import task_features, task_model

    env = make("acrobot")
    trajs, meta = human_trajectories(env, episodes, seed=seed)
    demos = Demonstrations(trajs, env_id=env.gym_id, metadata=meta)
    return task_model(env, n_nodes), demos, task_features(env, 3)


def _greedy(model: object) -> np.ndarray:
    from irlkit.planning import plan

    return np.argmax(plan(model, lambda s: -1.0 + 0.3 * np.cos(s[:, 0]), gamma=0.99).q, axis=0)


@pytest.mark.parametrize("policy", ["uniform", "greedy"])
def test_block_bicgstab_solves_each_column_as_the_lu_and_scipy_do(policy: str) -> None:
    model, _, features = _acrobot(5)
    A, N = model.n_actions, model.n_nodes
    pol = np.full((A, N), 1.0 / A) if policy == "uniform" else _greedy(model)
    rng = np.random.default_rng(3)
    # 13 columns: a short last group; one column zero; distinct columns, so that a solution
    # written to the wrong column cannot pass
    B = np.c_[model.node_features(features), rng.normal(size=(N, 13 - features.n_features))]
    B[:, 5] = 0.0
    exact = PolicyEvaluation(model, pol, 0.99, solver="lu").solve(B)
    scipy_ = PolicyEvaluation(model, pol, 0.99, solver="bicgstab", backend="numpy").solve(B)
    fast = PolicyEvaluation(model, pol, 0.99, solver="bicgstab", backend="numba")
    assert fast.backend == "numba"
    X = fast.solve(B)
    scale = np.max(np.abs(exact), axis=0) + 1e-300
    assert np.max(np.abs(X - exact) / scale) < 1e-8
    assert np.max(np.abs(X - scipy_) / scale) < 1e-8
    assert np.all(X[:, 5] == 0.0)
    residual = np.linalg.norm(fast.matrix @ X - B, axis=0)
    assert np.all(residual <= 1e-10 * np.linalg.norm(B, axis=0) + 1e-300)
    # started from a guess (the last solution perturbed), and the transposed system
    guess = exact + 1e-3 * rng.normal(size=exact.shape)
    assert np.max(np.abs(fast.solve(B, guess=guess) - exact) / scale) < 1e-8
    exact_t = PolicyEvaluation(model, pol, 0.99, solver="lu").solve(B, transpose=True)
    X_t = fast.solve(B, transpose=True)
    assert np.max(np.abs(X_t - exact_t) / (np.max(np.abs(exact_t), axis=0) + 1e-300)) < 1e-8
    one = fast.solve(B[:, 0])  # one right-hand side keeps its shape
    assert one.shape == (N,) and np.allclose(one, X[:, 0], rtol=0, atol=1e-12 * scale[0])


def test_block_bicgstab_counts_steps_and_reports_what_did_not_converge() -> None:
    model, _, features = _acrobot(5)
    A, N = model.n_actions, model.n_nodes
    system = PolicyEvaluation(model, np.full((A, N), 1.0 / A), 0.99, solver="bicgstab")
    B = model.node_features(features)
    _, info, iters = block_bicgstab(system.matrix, B, None, 1e-10, 10 * N)
    assert np.all(info == 0) and np.all(iters > 2)
    _, info2, iters2 = block_bicgstab(system.matrix, B, None, 1e-10, 2)
    assert np.all(info2 == 2) and np.all(iters2 == 2)  # SciPy's code: maxiter, not converged
    assert GROUP == 8
    with pytest.raises(RuntimeError, match="right-hand side 0"):
        PolicyEvaluation(
            model, np.full((A, N), 1.0 / A), 0.99, rtol=1e-40, solver="bicgstab"
        ).solve(B)


def _masked_choices(n: int, A: int, d: int, seed: int) -> tuple[np.ndarray, ...]:
    """Logit choices among ``A`` actions, the one held before closed (as key changes are)."""
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, A, d))
    x -= x.mean(axis=1, keepdims=True)
    held = rng.integers(-1, A, size=n)  # -1: all open (a first key)
    mask = np.ones((n, A), dtype=bool)
    mask[np.flatnonzero(held >= 0), held[held >= 0]] = False
    z = np.where(mask, x @ rng.normal(size=d), -np.inf)
    p = np.exp(z - z.max(axis=1, keepdims=True))
    p /= p.sum(axis=1, keepdims=True)
    a = np.array([rng.choice(A, p=row) for row in p])
    return x, a, mask


@pytest.mark.parametrize("A", [3, 4])
def test_newton_on_pairs_of_open_actions_is_fit_logit(A: int) -> None:
    x, a, mask = _masked_choices(200, A, 5, seed=A)
    prior = np.diag([1.0, 1.0, 1e-4, 1.0, 2.0])
    for m in (mask, None):
        pairs = _Pairs(x, a, m)
        for l2 in (0.1, 10.0):
            ref = fit_logit(x, a, l2=l2, prior=prior, mask=m, gtol=1e-13)
            assert ref.converged
            cold = _newton(pairs, l2, prior, 1e-8, 100, None)
            warm = _newton(pairs, l2, prior, 1e-8, 100, ref.alpha + 0.5)
            assert np.max(np.abs(cold - ref.alpha)) < 1e-9
            assert np.max(np.abs(warm - ref.alpha)) < 1e-9


def _decisions(n_nodes: int) -> tuple[dict[int, np.ndarray], object]:
    from irlkit.irl.likelihood.grid_steps import grid_problem, logit_features

    model, demos, features = _acrobot(n_nodes, episodes=8, seed=1)
    pb = grid_problem(GridLikelihoodIRL(), model, demos, features)
    A, N = model.n_actions, model.n_nodes
    xs, _ = logit_features(pb, np.full((A, N), 1.0 / A), 0.99, None)
    return xs, pb


@contextmanager
def _reference() -> Iterator[None]:
    """The reference computations, with BLAS on one thread (the answers do not depend on it,
    and the tests run beside each other)."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"), reference_computations():
        yield


@pytest.mark.parametrize(("rule", "lag"), [("best", 0), ("1se", 4)])
def test_fast_cross_validation_chooses_as_the_reference_loop(rule: str, lag: int) -> None:
    xs, pb = _decisions(4)
    kw = dict(prior=pb.prior, mask=pb.mask, rule=rule, lapse=pb.lapse, kinds=pb.kinds)
    assert not using_reference()
    fast = cross_validate_l2(xs[lag], pb.actions, pb.events.episode, **kw)
    with _reference():
        assert using_reference()
        ref = cross_validate_l2(xs[lag], pb.actions, pb.events.episode, **kw)
        tight = cross_validate_l2(xs[lag], pb.actions, pb.events.episode, gtol=1e-13, **kw)
    assert not using_reference()
    assert fast[0] == ref[0] == tight[0]
    # the reference stops inside gtol, the fast fits one step further: to the tightly
    # converged reference they agree closer than to the default one
    assert np.max(np.abs(np.subtract(fast[1], ref[1]))) < 1e-4
    assert np.max(np.abs(np.subtract(fast[1], tight[1]))) < 1e-6
    assert fast == cross_validate_l2(xs[lag], pb.actions, pb.events.episode, **kw)


def test_cross_validation_with_estimated_lapses_is_the_reference_loop_in_threads() -> None:
    x, a, mask = _masked_choices(240, 3, 4, seed=7)
    groups = np.repeat(np.arange(12), 20)
    grid = (0.1, 10.0, 1e3)
    fast = cross_validate_l2(x, a, groups, grid=grid, mask=mask, lapse=None)
    with _reference():
        ref = cross_validate_l2(x, a, groups, grid=grid, mask=mask, lapse=None)
    assert fast[0] == ref[0]
    assert np.allclose(fast[1], ref[1], rtol=0, atol=1e-9)


def test_fast_fit_selects_what_the_reference_fit_selects(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # BiCGSTAB on a small grid (the LU's limit lowered), so that both solvers are compared
    monkeypatch.setattr(evaluation, "LU_MAX_NODES", 100)
    model, demos, features = _acrobot(5, episodes=6, seed=2)
    assert evaluation.solver_for(model.grid) == "bicgstab"
    est = GridLikelihoodIRL(n_iterations=3, lag=2)  # the prior cross-validated, one lag
    fast = est.fit(model, demos, features)
    fast_alpha, fast_history = fast.alpha_, fast.history_
    fast_keys = (fast.selected_, fast.l2_, fast.lag_, fast.n_iter_)
    with _reference():
        ref = GridLikelihoodIRL(n_iterations=3, lag=2).fit(model, demos, features)
    assert fast_keys == (ref.selected_, ref.l2_, ref.lag_, ref.n_iter_)
    assert np.max(np.abs(fast_alpha - ref.alpha_)) <= 1e-6 * np.max(np.abs(ref.alpha_))
    for h, r in zip(fast_history, ref.history_, strict=True):
        assert (h.l2, h.lag) == (r.l2, r.lag)
        assert h.own_log_likelihood == pytest.approx(r.own_log_likelihood, abs=1e-6)


def test_the_fit_s_bar_steps_each_iteration_and_each_candidate_s_cross_validation(
    capsys: pytest.CaptureFixture[str],
) -> None:
    from irlkit.irl.likelihood import AIC_L2_GRID, LAG_GRID

    model, demos, features = _acrobot(4, episodes=3, seed=3)
    quiet = GridLikelihoodIRL(n_iterations=2, l2="cv").fit(model, demos, features)
    assert capsys.readouterr().err == ""
    shown = GridLikelihoodIRL(n_iterations=2, l2="cv").fit(model, demos, features, progress=True)
    err = capsys.readouterr().err
    assert "maximum-likelihood IRL" in err
    per = 1 + len(LAG_GRID)  # the iteration, and the cross-validation of each lag's candidate
    last = err.strip().splitlines()[-1]
    assert f"{shown.n_iter_ * per}/{2 * per}" in last
    assert np.array_equal(quiet.alpha_, shown.alpha_)
    # l2="aic" (the default): one bar over the runs at every precision of the prior grid, each
    # precision's run with the lag cross-validated and its run at lag 0 (a step per iteration)
    aic = GridLikelihoodIRL(n_iterations=2).fit(model, demos, features, progress=True)
    lines = capsys.readouterr().err.strip().splitlines()
    run = np.cumsum([h.iteration == 1 for h in aic.history_]) - 1  # the run of each iterate
    done = sum(per if r % 2 == 0 else 1 for r in run)
    assert f"{done}/{len(AIC_L2_GRID) * 2 * (per + 1)}" in lines[-1]
    assert sum("/" in ln and ln.split("/")[0].endswith(" 0") for ln in lines) <= 1
    # a fixed prior and lag: no cross-validation, one step per iteration
    GridLikelihoodIRL(n_iterations=2, l2=1.0, lag=0).fit(model, demos, features, progress=True)
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert "/2 (" in last
    # outside a fit's bar, cross-validation steps nothing
    x, a, mask = _masked_choices(60, 3, 2, seed=9)
    cross_validate_l2(x, a, np.repeat(np.arange(6), 10), mask=mask)
    assert capsys.readouterr().err == ""


def test_the_compiled_basis_backup_is_the_numpy_expression_bit_for_bit() -> None:
    from irlkit.irl.likelihood import grid_basis_q
    from irlkit.planning._basis_q import basis_backup

    model, _, features = _acrobot(5)
    V = np.random.default_rng(1).normal(size=(model.n_nodes, features.n_features))
    greedy = _greedy(model)
    fast = grid_basis_q(model, features, greedy, gamma=0.99, values=V)
    with reference_computations():
        ref = grid_basis_q(model, features, greedy, gamma=0.99, values=V)
    Phi = model.node_features(features)
    numpy_ = Phi[None] + 0.99 * (model.transitions @ V).reshape(model.n_actions, -1, V.shape[1])
    assert fast.shape == (model.n_actions, model.n_nodes, features.n_features)
    assert np.array_equal(fast, ref) and np.array_equal(fast, numpy_)
    T = model.transitions.tocsr()  # one basis function, another discount
    one = Phi[None, :, :1] + 0.5 * (T @ V[:, :1]).reshape(model.n_actions, -1, 1)
    assert np.array_equal(basis_backup(T, V[:, :1], Phi[:, :1], 0.5), one)
