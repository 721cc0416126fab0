"""Profile-likelihood intervals: known answers on quadratics, flat sides flagged open, errors."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2

from irlkit.irl.profile import profile_intervals


def quadratic(mu: np.ndarray, H: np.ndarray, f_min: float = 3.0):
    def f(th: np.ndarray) -> tuple[float, np.ndarray]:
        d = th - mu
        return f_min + 0.5 * float(d @ H @ d), H @ d

    return f


def test_quadratic_intervals_match_the_closed_form() -> None:
    rng = np.random.default_rng(0)
    d = 5
    M = rng.normal(size=(d, d))
    H = M @ M.T + 0.5 * np.eye(d)
    mu = rng.normal(size=d)
    C = np.vstack([np.eye(d)[:3], rng.normal(size=(2, d))])
    # start away from the minimum: the polish must find it
    res = profile_intervals(quadratic(mu, H), mu + 0.3, C, level=0.9)
    q = chi2.ppf(0.9, 1) / 2.0
    half = np.sqrt(2.0 * q * np.einsum("kd,de,ke->k", C, np.linalg.inv(H), C))
    np.testing.assert_allclose(res.estimate, C @ mu, atol=1e-6)
    np.testing.assert_allclose(res.lower, C @ mu - half, atol=1e-5)
    np.testing.assert_allclose(res.upper, C @ mu + half, atol=1e-5)
    assert res.threshold == pytest.approx(q)
    assert res.f0 == pytest.approx(3.0, abs=1e-10)
    assert not res.open_lower.any() and not res.open_upper.any()


def test_level_widens_the_interval() -> None:
    H = np.diag([4.0, 1.0])
    f = quadratic(np.zeros(2), H)
    narrow = profile_intervals(f, np.zeros(2), np.eye(2), level=0.5)
    wide = profile_intervals(f, np.zeros(2), np.eye(2), level=0.99)
    assert np.all(wide.upper - wide.lower > narrow.upper - narrow.lower + 0.5)


def test_one_sided_likelihood_is_open_on_the_flat_side() -> None:
    # theta_0 is pinned below (a softplus wall) and free above: "large enough" only
    def f(th: np.ndarray) -> tuple[float, np.ndarray]:
        z = -5.0 * th[0]
        sp = np.logaddexp(0.0, z)
        g0 = -5.0 / (1.0 + np.exp(-z))
        return float(sp + 0.5 * th[1] ** 2), np.array([g0, th[1]])

    res = profile_intervals(f, np.array([3.0, 0.0]), np.eye(2), box=10.0)
    assert res.open_upper[0] and not res.open_lower[0]
    assert res.upper[0] == pytest.approx(res.theta_hat[0] + 10.0, rel=1e-6)
    assert res.lower[0] < res.theta_hat[0]
    assert not res.open_lower[1] and not res.open_upper[1]


def test_bad_arguments_are_named() -> None:
    f = quadratic(np.zeros(2), np.eye(2))
    with pytest.raises(ValueError, match="level"):
        profile_intervals(f, np.zeros(2), np.eye(2), level=1.0)
    with pytest.raises(ValueError, match="box"):
        profile_intervals(f, np.zeros(2), np.eye(2), box=0.0)
    with pytest.raises(ValueError, match="columns"):
        profile_intervals(f, np.zeros(2), np.eye(3))


def test_an_end_where_slsqp_stalls_feasibly_is_kept_and_flagged(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """SLSQP stopping at a feasible point without its convergence test (as "Positive directional
    derivative for linesearch" does at an optimum) gives that end, flagged stalled; an answer
    outside the region is still an error."""
    import irlkit.irl.profile as profile

    real = profile.minimize
    H, mu = np.diag([4.0, 1.0]), np.array([0.5, -1.0])

    def unconverged(*args, **kwargs):  # type: ignore[no-untyped-def]
        res = real(*args, **kwargs)
        if kwargs.get("method") == "SLSQP":
            res.success = False
            res.message = "Positive directional derivative for linesearch"
        return res

    exact = profile_intervals(quadratic(mu, H), mu, np.eye(2))
    assert not exact.stalled_lower.any() and not exact.stalled_upper.any()
    monkeypatch.setattr(profile, "minimize", unconverged)
    res = profile_intervals(quadratic(mu, H), mu, np.eye(2))
    assert res.stalled_lower.all() and res.stalled_upper.all()
    np.testing.assert_allclose(res.lower, exact.lower, atol=1e-5)
    np.testing.assert_allclose(res.upper, exact.upper, atol=1e-5)

    def outside(*args, **kwargs):  # type: ignore[no-untyped-def]
        res = real(*args, **kwargs)
        if kwargs.get("method") == "SLSQP":
            res.success, res.x = False, res.x + 10.0  # far outside the region
        return res

    monkeypatch.setattr(profile, "minimize", outside)
    with pytest.raises(RuntimeError, match=r"contrast 0 \(lower end\): SLSQP did not converge"):
        profile_intervals(quadratic(mu, H), mu, np.eye(2))
