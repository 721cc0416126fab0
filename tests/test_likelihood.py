"""The likelihood version of eq. 13 (irlkit.irl.likelihood)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import check_grad

from irlkit.features import StepGrid
from irlkit.irl.likelihood import LikelihoodIRL, fit_logit, logit_objective


def _synthetic(
    n: int = 400, d: int = 3, seed: int = 0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, 3, d))
    alpha = np.array([1.5, -1.0, 0.5])[:d]
    z = x @ alpha
    p = np.exp(z - z.max(1, keepdims=True))
    p /= p.sum(1, keepdims=True)
    a = np.array([rng.choice(3, p=row) for row in p])
    return x, a, alpha


def test_gradient_and_hessian_are_exact() -> None:
    x, a, _ = _synthetic(50)
    th = np.array([0.3, -0.2, 0.1])
    err = check_grad(
        lambda t: logit_objective(x, a, t, 0.1)[0], lambda t: logit_objective(x, a, t, 0.1)[1], th
    )
    assert err < 1e-5
    h = 1e-6
    H = logit_objective(x, a, th, 0.1)[2]
    assert H is not None
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        num = (logit_objective(x, a, th + e, 0.1)[1] - logit_objective(x, a, th - e, 0.1)[1]) / (
            2 * h
        )
        assert np.allclose(H[:, i], num, atol=1e-4)


def test_recovers_the_choice_model() -> None:
    x, a, alpha = _synthetic(3000)
    fit = fit_logit(x, a, l2=0.1)
    assert fit.converged and fit.grad_norm <= 1e-8
    assert np.allclose(fit.alpha, alpha, atol=0.15)


def test_profile_intervals_cover_at_about_their_level() -> None:
    feats = StepGrid.from_bounds((0.0,), (1.0,), 3)
    hits = []
    for seed in range(30):
        x, a, alpha = _synthetic(300, seed=seed)
        est = LikelihoodIRL(gamma=1.0, l2=0.1, level=0.9).fit_values(x, a, feats)
        assert est.converged_
        iv = est.intervals_
        assert iv is not None
        assert np.all(iv.lower < est.alpha_) and np.all(est.alpha_ < iv.upper)
        hits.append((iv.lower <= alpha) & (alpha <= iv.upper))
    coverage = np.mean(hits)
    assert 0.8 <= coverage <= 0.98, coverage


def test_converged_is_false_when_newton_is_stopped_early() -> None:
    x, a, _ = _synthetic(500)
    fit = fit_logit(x * 5, a, l2=1e-3, max_iter=1)
    assert not fit.converged
    assert fit.grad_norm > 1e-8


def test_separable_choices_stay_finite() -> None:
    x, _, alpha = _synthetic(300)
    a = np.argmax(x @ alpha, axis=1)  # a perfect demonstrator
    fit = fit_logit(x, a, l2=0.1)
    assert fit.converged and np.all(np.isfinite(fit.alpha))
    assert np.corrcoef(fit.alpha, alpha)[0, 1] > 0.9


def test_cross_validation_prefers_a_strong_prior_when_choices_are_noise() -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(size=(600, 3, 3))
    noise = rng.integers(0, 3, 600)  # choices unrelated to x
    groups = np.repeat(np.arange(20), 30)
    feats = StepGrid.from_bounds((0.0,), (1.0,), 3)
    est = LikelihoodIRL(gamma=1.0, intervals=False).fit_values(x, noise, feats, groups=groups)
    assert est.cv_scores_ is not None and est.l2_ >= 100.0
    x2, a2, alpha = _synthetic(600)
    est2 = LikelihoodIRL(gamma=1.0, intervals=False).fit_values(x2, a2, feats, groups=groups)
    assert est2.l2_ <= 10.0  # real signal: a weak prior predicts held-out episodes best
    assert np.corrcoef(est2.alpha_, alpha)[0, 1] > 0.95
    with pytest.raises(ValueError, match="groups"):
        LikelihoodIRL(gamma=1.0).fit_values(x2, a2, feats)


def test_bad_input_is_named() -> None:
    feats = StepGrid.from_bounds((0.0,), (1.0,), 3)
    x, a, _ = _synthetic(10)
    with pytest.raises(ValueError, match="actions\\[0\\]"):
        LikelihoodIRL(l2=0.1).fit_values(x, np.full(10, 7), feats)
    with pytest.raises(ValueError, match="l2"):
        LikelihoodIRL(l2=0.0).fit_values(x, a, feats)
    with pytest.raises(ValueError, match="successor_values"):
        LikelihoodIRL(l2=0.1).fit_values(x[:, :, :2], a, feats)
    with pytest.raises(ValueError, match="Demonstrations"):
        from irlkit.envs import make

        LikelihoodIRL().fit(make("mountaincar"), [1, 2], feats)


def test_smooth_prior_is_the_cell_grid_laplacian() -> None:
    from irlkit.irl.likelihood import SMOOTH_RIDGE, prior_matrix

    feats = StepGrid.from_bounds((0.0, 0.0), (1.0, 1.0), 3, dims=(0, 1))
    P = prior_matrix(feats, "smooth")
    L = P - SMOOTH_RIDGE * np.eye(9)
    assert np.allclose(L @ np.ones(9), 0.0)  # a constant reward costs only the small ridge
    assert np.allclose([L[4, 4], L[0, 0], L[0, 1], L[0, 4]], [4, 2, -1, 0])
    assert np.allclose(prior_matrix(feats, "ridge"), np.eye(9))
    with pytest.raises(ValueError, match="prior"):
        LikelihoodIRL(prior="lasso").fit_values(*_synthetic(10)[:2], feats)
