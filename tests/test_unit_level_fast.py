"""The fast path of the unit-level logit (irlkit.irl.likelihood._unit_fast: Cholesky steps, the
cheaper objective, warm starts, the folds in threads) against the straightforward reference it
replaces (irlkit.irl.likelihood.unit_level within reference_computations)."""

from __future__ import annotations

import importlib
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import pytest

from irlkit.features import StepGrid
from irlkit.irl.likelihood import _unit_fast, cross_validation
from irlkit.irl.likelihood._unit_fast import UnitProblem, newton_step, penalty
from irlkit.irl.likelihood.cross_validation import reference_computations
from irlkit.irl.likelihood.unit_level import (
    UnitLevel,
    _objective,
    cross_validate_unit,
    fit_unit_level,
)

#: The module (the package's name ``unit_level`` is its function of that name).
unit_level = importlib.import_module("irlkit.irl.likelihood.unit_level")
GRID = (0.1, 1.0, 10.0, 100.0, 1e3)


def _unit() -> UnitLevel:
    feats = StepGrid.from_bounds((-1.2,), (0.6,), 9, dims=(0,))
    states = np.c_[np.linspace(-1.19, 0.59, 400), np.zeros(400)]
    unit = unit_level.unit_level(feats, states)
    assert unit is not None
    return unit


def _choices(
    unit: UnitLevel, n: int, seed: int, *, A: int = 3, masked: bool = False, keys: int = 3
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """``n`` Boltzmann choices among ``A`` actions of centred logit features ``(n, A, 9 +
    keys)``: with ``masked``, each choice's held action closed (as key changes are), most
    choices then among two; ``keys`` key-bias columns set on every tenth choice (a first key)."""
    rng = np.random.default_rng(seed)
    x = np.zeros((n, A, 9 + keys))
    x[..., :9] = rng.normal(size=(n, A, 9))
    first = np.arange(n) % 10 == 0
    if keys:
        x[first, :, 9:] = np.eye(A, keys)
    x -= x.mean(axis=1, keepdims=True)
    mask = None
    if masked:
        held = rng.integers(-1, A, size=n)
        held[first] = -1
        mask = np.ones((n, A), dtype=bool)
        mask[np.flatnonzero(held >= 0), held[held >= 0]] = False
    coef = np.r_[unit.alpha(1.5, rng.normal(scale=0.4, size=8)), rng.normal(size=keys)]
    z = x @ coef
    if mask is not None:
        z = np.where(mask, z, -np.inf)
    p = np.exp(z - z.max(axis=1, keepdims=True))
    p /= p.sum(axis=1, keepdims=True)
    a = np.array([rng.choice(A, p=row) for row in p], dtype=np.int64)
    return x, a, mask


@contextmanager
def _reference() -> Iterator[None]:
    """The reference computations, BLAS on one thread (the tests run beside each other)."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"), reference_computations():
        yield


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


@pytest.mark.parametrize(("A", "masked", "keys"), [(3, False, 3), (3, True, 3), (4, True, 0)])
def test_the_cheaper_objective_is_the_reference_objective(A: int, masked: bool, keys: int) -> None:
    unit = _unit()
    x, a, mask = _choices(unit, 200, 1, A=A, masked=masked, keys=keys)
    xa, xb, kx = x[..., :9] @ unit.a1, x[..., :9] @ unit.B, x[..., 9:]
    problem = UnitProblem(x, a, unit, mask)
    assert problem.use_pairs  # at most A(A-1)/2 <= A pairs per choice
    flat = UnitProblem(x, a, unit, mask)
    flat.use_pairs = False  # the entries' form of the Fisher matrix
    rng = np.random.default_rng(2)
    for l2 in (0.3, 50.0):
        theta = np.r_[rng.uniform(0.5, 2.0), rng.normal(size=8 + keys)]
        f, g, hessians = _objective(theta, xa, xb, kx, a, l2, mask, True)
        assert hessians is not None
        pen = penalty(l2, 8, keys)
        for pb in (problem, flat):
            f2, g2, exact, fisher = pb.full(theta, pen)
            assert f2 == pytest.approx(f, rel=1e-12) and pb.value(theta, pen) == pytest.approx(f)
            assert np.allclose(g2, g, rtol=0, atol=1e-10 * np.abs(g).max())
            assert np.allclose(exact, hessians[0], rtol=0, atol=1e-10 * np.abs(exact).max())
            assert np.allclose(fisher, hessians[1], rtol=0, atol=1e-10 * np.abs(fisher).max())


def test_the_newton_step_is_the_solve_of_the_positive_definite_matrix() -> None:
    rng = np.random.default_rng(3)
    m = rng.normal(size=(6, 6))
    fisher = m @ m.T + 0.1 * np.eye(6)
    g = rng.normal(size=6)
    exact = fisher + 0.05 * np.outer(m[0], m[0])  # positive definite: taken
    assert np.allclose(newton_step(exact, fisher, g), -np.linalg.solve(exact, g))
    indefinite = fisher - 10.0 * np.eye(6)  # not positive definite: the Fisher matrix instead
    assert np.allclose(newton_step(indefinite, fisher, g), -np.linalg.solve(fisher, g))
    singular = np.zeros((6, 6))  # neither factorizes: least squares (the minimum-norm step)
    singular[:3, :3] = fisher[:3, :3]
    step = newton_step(-singular, singular, g)
    assert np.allclose(step, -np.linalg.lstsq(singular, g, rcond=None)[0])
    assert np.all(step[3:] == 0.0)


def _counting_lstsq(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    calls: list[int] = []
    real = np.linalg.lstsq

    def spy(*args: Any, **kwargs: Any) -> Any:
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(np.linalg, "lstsq", spy)
    return calls


@pytest.mark.parametrize(("masked", "keys"), [(False, 3), (True, 3), (True, 0)])
def test_the_fast_fit_is_the_reference_fit(
    masked: bool, keys: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    unit = _unit()
    x, a, mask = _choices(unit, 400, 4, masked=masked, keys=keys)
    lstsq = _counting_lstsq(monkeypatch)
    for l2 in (0.1, 10.0, 1e3):
        fast = fit_unit_level(x, a, l2=l2, unit=unit, mask=mask)
        assert fast.converged and not lstsq  # Cholesky steps only
        with _reference():
            ref = fit_unit_level(x, a, l2=l2, unit=unit, mask=mask)
            tight = fit_unit_level(x, a, l2=l2, unit=unit, mask=mask, gtol=1e-13, max_iter=300)
        assert lstsq and ref.converged and tight.converged  # the reference's lstsq steps
        lstsq.clear()
        assert _rel(fast.alpha, ref.alpha) < 1e-6
        assert _rel(fast.alpha, tight.alpha) < 1e-9  # the step more lands on the optimum
        assert fast.nll == pytest.approx(ref.nll, rel=1e-10)
        assert fast.n_iter <= ref.n_iter + 1


def test_a_warm_started_fit_is_the_cold_fit() -> None:
    unit = _unit()
    x, a, mask = _choices(unit, 400, 5, masked=True)
    cold = fit_unit_level(x, a, l2=1.0, unit=unit, mask=mask)
    for l2 in (1e3, 10.0, 0.01):
        start = fit_unit_level(x, a, l2=l2, unit=unit, mask=mask).alpha
        warm = fit_unit_level(x, a, l2=1.0, unit=unit, mask=mask, start=start)
        assert warm.converged and _rel(warm.alpha, cold.alpha) < 1e-9
    # a start at the optimum stays there in a step or two
    again = fit_unit_level(x, a, l2=1.0, unit=unit, mask=mask, start=cold.alpha)
    assert again.n_iter <= 1 and _rel(again.alpha, cold.alpha) < 1e-12
    # the start is honoured: no iterations leave it where it is (mapped through theta)
    stay = fit_unit_level(x, a, l2=1.0, unit=unit, mask=mask, start=start, max_iter=0)
    assert np.allclose(stay.alpha, start, rtol=0, atol=1e-12)
    with _reference():
        ref = fit_unit_level(x, a, l2=1.0, unit=unit, mask=mask, start=start, max_iter=0)
    assert np.allclose(ref.alpha, start, rtol=0, atol=1e-12)


def test_a_start_must_be_finite_coefficients_whose_level_is_a_cost() -> None:
    unit = _unit()
    x, a, _ = _choices(unit, 50, 6)
    gain = np.r_[unit.alpha(-1.0, np.zeros(8)), 0.0, 0.0, 0.0]  # s = -1: a gain per step
    with pytest.raises(ValueError, match=r"start: .*s > 0"):
        fit_unit_level(x, a, l2=1.0, unit=unit, start=gain)
    with pytest.raises(ValueError, match=r"start: expected 12"):
        fit_unit_level(x, a, l2=1.0, unit=unit, start=np.ones(9))
    bad = np.r_[unit.alpha(1.0, np.zeros(8)), np.nan, 0.0, 0.0]
    with pytest.raises(ValueError, match=r"start: expected 12 finite"):
        fit_unit_level(x, a, l2=1.0, unit=unit, start=bad)


def _spy_fits(monkeypatch: pytest.MonkeyPatch) -> list[tuple[str, float, bool, Any]]:
    """Record each fast fit: its thread's name, its ``l2``, whether it was warm-started, and
    its problem (one per fold; kept, so that no two folds share an ``id``)."""
    calls: list[tuple[str, float, bool, Any]] = []
    real = _unit_fast.fit_theta

    def spy(problem: Any, l2: float, theta0: Any, *args: Any) -> Any:
        calls.append((threading.current_thread().name, l2, theta0 is not None, problem))
        return real(problem, l2, theta0, *args)

    monkeypatch.setattr(_unit_fast, "fit_theta", spy)
    return calls


def _spy_reference(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    calls: list[str] = []
    real = unit_level._reference_newton

    def spy(*args: Any) -> Any:
        calls.append(threading.current_thread().name)
        return real(*args)

    monkeypatch.setattr(unit_level, "_reference_newton", spy)
    return calls


@pytest.mark.parametrize(
    ("case", "rule"), [("plain", "best"), ("masked", "1se"), ("two episodes", "best")]
)
def test_fast_cross_validation_is_the_reference_in_threads_from_warm_starts(
    case: str, rule: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("IRLKIT_THREADS", "2")
    unit = _unit()
    n = 360
    x, a, mask = _choices(unit, n, 7, masked=case != "plain")
    episodes = 2 if case == "two episodes" else 12  # two: one fold of one episode each
    groups = np.repeat(np.arange(episodes), n // episodes)
    fits = _spy_fits(monkeypatch)
    refs = _spy_reference(monkeypatch)
    steps: list[int] = []
    monkeypatch.setattr(cross_validation, "step_fit_progress", lambda: steps.append(1))
    kw: dict[str, Any] = dict(grid=GRID, unit=unit, mask=mask, rule=rule)
    fast = cross_validate_unit(x, a, groups, **kw)
    k = min(5, episodes)
    assert len(fits) == k * len(GRID) and not refs and steps == [1]
    assert all(name.startswith("irlkit-cv") for name, *_ in fits)
    # each fold down the grid, the largest l2 cold, every other from the one before
    per_fold: dict[int, list[tuple[float, bool]]] = {}
    for _, l2, warm, problem in fits:
        per_fold.setdefault(id(problem), []).append((l2, warm))
    down = sorted(GRID, reverse=True)
    assert list(per_fold.values()) == [[(l2, l2 != down[0]) for l2 in down]] * k
    fits.clear()
    with _reference():
        ref = cross_validate_unit(x, a, groups, **kw)
        tight = cross_validate_unit(x, a, groups, gtol=1e-13, max_iter=300, **kw)
    assert not fits and len(refs) == 2 * k * len(GRID) and steps == [1, 1, 1]
    assert set(refs) == {threading.current_thread().name}
    assert fast[0] == ref[0] == tight[0]
    assert np.max(np.abs(np.subtract(fast[1], ref[1]))) < 1e-6
    assert np.max(np.abs(np.subtract(fast[1], tight[1]))) < 1e-9


def test_on_one_thread_the_folds_run_in_the_caller(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("IRLKIT_THREADS", "1")
    unit = _unit()
    x, a, _ = _choices(unit, 200, 8)
    groups = np.repeat(np.arange(10), 20)
    fits = _spy_fits(monkeypatch)
    one = cross_validate_unit(x, a, groups, grid=GRID, unit=unit)
    assert {name for name, *_ in fits} == {threading.current_thread().name}
    monkeypatch.setenv("IRLKIT_THREADS", "2")
    assert cross_validate_unit(x, a, groups, grid=GRID, unit=unit) == one


def test_on_acrobot_decisions_the_fast_path_chooses_as_the_reference() -> None:
    """The logit features of an Acrobot grid fit (4^4 nodes, the uniform policy): the key
    biases of the first keys, the held key closed, the reward's basis of the run."""
    from irlkit.data import Demonstrations
    from irlkit.envs import make
    from irlkit.experiments.demos import task_features, task_model
    from irlkit.experts import human_trajectories
    from irlkit.irl.likelihood import GridLikelihoodIRL
    from irlkit.irl.likelihood.grid_steps import grid_problem, logit_features

    env = make("acrobot")
    trajs, meta = human_trajectories(env, 8, seed=1)
    demos = Demonstrations(trajs, env_id=env.gym_id, metadata=meta)
    model = task_model(env, 4)
    pb = grid_problem(GridLikelihoodIRL(prior="unit-level"), model, demos, task_features(env, 3))
    assert pb.unit is not None
    A, N = model.n_actions, model.n_nodes
    xs, _ = logit_features(pb, np.full((A, N), 1.0 / A), 0.99, None)
    kw: dict[str, Any] = dict(grid=GRID, unit=pb.unit, mask=pb.mask)
    x = xs[0]
    fast = cross_validate_unit(x, pb.actions, pb.events.episode, **kw)
    with _reference():
        ref = cross_validate_unit(x, pb.actions, pb.events.episode, **kw)
    # on two folds the fits at l2 >= 10 stall at s near 0 (the choices prefer a gain): the
    # fits below them must start cold, as the reference's, to reach its optimum
    assert fast[0] == ref[0]
    assert np.max(np.abs(np.subtract(fast[1], ref[1]))) < 1e-6
    f = fit_unit_level(x, pb.actions, l2=0.1, unit=pb.unit, mask=pb.mask)
    with _reference():
        r = fit_unit_level(x, pb.actions, l2=0.1, unit=pb.unit, mask=pb.mask)
        tight = fit_unit_level(x, pb.actions, l2=0.1, unit=pb.unit, mask=pb.mask, gtol=1e-13)
    # the reference stops at a scaled gradient of 1.5e-9, its key biases (held back by 1e-5
    # only) 1e-3 from the optimum; the fast fit's step more lands a thousand times closer
    assert _rel(f.alpha, tight.alpha) < 1e-8
    assert _rel(f.alpha, r.alpha) < 1e-5


def test_a_fold_restarts_cold_after_a_stalled_fit(monkeypatch: pytest.MonkeyPatch) -> None:
    """A fit that does not converge is no start: the next grid value starts cold; and a
    warm-started fit that does not converge is run again cold."""
    unit = _unit()
    x, a, _ = _choices(unit, 200, 9)
    fold = np.arange(200) % 2
    calls: list[tuple[float, bool]] = []
    real = _unit_fast.fit_theta

    def stalling(problem: Any, l2: float, theta0: Any, gtol: float, max_iter: int) -> Any:
        calls.append((l2, theta0 is not None))
        theta, f, gn, it = real(problem, l2, theta0, gtol, max_iter)
        if l2 == 1e3 or (l2 == 1.0 and theta0 is not None):  # as if stalled
            gn = 10 * gtol
        return theta, f, gn, it

    monkeypatch.setattr(_unit_fast, "fit_theta", stalling)
    held = _unit_fast.fold_scores(0, x, a, fold, GRID, unit, 1e-8, 100, None)
    # 1e3 stalls: 100 cold; 10 warm; 1.0 warm stalls, again cold (converged): 0.1 warm
    assert calls == [
        (1e3, False), (100.0, False), (10.0, True), (1.0, True), (1.0, False), (0.1, True)
    ]  # fmt: skip
    monkeypatch.setattr(_unit_fast, "fit_theta", real)
    assert np.allclose(held, _unit_fast.fold_scores(0, x, a, fold, GRID, unit, 1e-8, 100, None))
