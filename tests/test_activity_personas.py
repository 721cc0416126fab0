"""Tests of irlkit.activity.personas and the analysis pipeline against the personas' true reward."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Literal

import numpy as np
import pytest

from irlkit.activity.analysis import analyze, analyze_buckets
from irlkit.activity.export import buckets_from_json
from irlkit.activity.fit import AnalysisConfig
from irlkit.activity.localtime import LocalClock
from irlkit.activity.personas import (
    PERSONAS,
    SESSION_GAP_MINUTES,
    get_persona,
    simulate_export,
    simulate_groups,
)
from irlkit.activity.timeline import build_timeline


def test_same_seed_same_export_and_different_seed_differs() -> None:
    p = get_persona("fading-focus")
    a, b = simulate_export(p, 2, 5), simulate_export(p, 2, 5)
    assert json.dumps(a) == json.dumps(b)
    assert json.dumps(a) != json.dumps(simulate_export(p, 2, 6))


@pytest.mark.parametrize("rust", [False, True])
def test_timeline_recovers_the_personas_minutes_exactly(rust: bool) -> None:
    p = get_persona("distractible")
    export = simulate_export(p, 3, np.random.default_rng(11), rust=rust)
    groups = np.concatenate([g for _, _, g in simulate_groups(p, 3, np.random.default_rng(11))])
    tl = build_timeline(
        buckets_from_json(json.loads(json.dumps(export))), clock=LocalClock("UTC-05:00")
    )
    assert tl.groups == ("Work", "Entertainment", "Other")
    np.testing.assert_array_equal(tl.group, groups)
    assert set(np.unique(tl.hour)) <= set(range(9, 23))  # local hours of a -05:00 persona
    if rust:
        ev = next(iter(export["buckets"].values()))["events"][0]
        assert "id" in ev


def test_unknown_persona() -> None:
    with pytest.raises(ValueError, match="unknown persona 'nobody'; choose one of fading-focus"):
        get_persona("nobody")


def test_persona_policies_are_distributions() -> None:
    for p in PERSONAS.values():
        pi = p.policy()
        np.testing.assert_allclose(pi.sum(axis=1), 1.0)
        assert p.theta().shape == (p.space.n_reward_states,)


def test_recovery_on_fading_focus_30_days(tmp_path: Path) -> None:
    p = get_persona("fading-focus")
    path = tmp_path / "ff.json"
    path.write_text(json.dumps(simulate_export(p, 30, 3)))
    res = analyze(path, AnalysisConfig(bootstrap=0, persona="fading-focus"))
    assert res.metrics["spearman_true"] >= 0.9
    assert res.metrics["n_states_compared"] >= 7
    # no resamples: no bootstrap intervals; the profile-likelihood ones need none
    assert "bootstrap_interval_coverage_true" not in res.metrics
    assert res.metrics["interval_method"] == "profile"
    assert res.metrics["interval_coverage_true"] == res.metrics["profile_interval_coverage_true"]
    assert res.metrics["interval_coverage_true"] > 0.5  # most states
    assert "after about" in res.summary
    assert "of the profile intervals cover the truth" in res.summary


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(PERSONAS))
def test_recovery_with_bootstrap_every_persona(name: str) -> None:
    p = get_persona(name)
    # the break persona's space has 228 states (not 183), so each fit costs more: 15 days are
    # enough for its checks (Spearman 0.994, every profile interval covering the truth)
    days = 15 if p.space.break_edges is not None else 30
    buckets = buckets_from_json(simulate_export(p, days, 21))
    config = AnalysisConfig(
        bootstrap=3, persona=name, seed=1, break_edges=p.space.break_edges
    )  # the persona's own space (needs-real-breaks carries the previous stretch)
    res = analyze_buckets(buckets, config)
    m = res.metrics
    assert m["spearman_true"] >= 0.9, m
    assert 0.0 <= m["bootstrap_interval_coverage_true"] <= 1.0
    assert m["profile_interval_coverage_true"] > 0.5, m  # most states
    well = res.visits >= config.min_visits
    assert np.all(res.lower[well] <= res.upper[well] + 1e-12)
    assert np.all(res.bootstrap_lower <= res.bootstrap_upper + 1e-12)


def test_bootstrap_same_seed_same_intervals() -> None:
    buckets = buckets_from_json(simulate_export(get_persona("deep-worker"), 6, 2))
    # 6 days: below the default min_bootstrap_days, lowered here to test the resampling itself
    cfg = AnalysisConfig(bootstrap=2, seed=1, intervals="bootstrap", min_bootstrap_days=2)
    a = analyze_buckets(buckets, cfg)
    assert np.isfinite(a.lower).any()
    b = analyze_buckets(buckets, cfg)
    c = analyze_buckets(buckets, dataclasses.replace(cfg, seed=2))
    assert np.all(np.isnan(a.profile_lower))  # not shown, not computed
    np.testing.assert_array_equal(a.lower, b.lower)
    np.testing.assert_array_equal(a.upper, b.upper)
    assert not np.array_equal(a.upper, c.upper)


def test_maxent_and_lp_methods_run() -> None:
    p = get_persona("fading-focus")
    buckets = buckets_from_json(simulate_export(p, 8, 4))
    me = analyze_buckets(
        buckets, AnalysisConfig(method="maxent", bootstrap=0, persona=p.name, intervals="bootstrap")
    )
    assert me.metrics["spearman_true"] >= 0.8
    pytest.importorskip("irlkit.irl.lp_finite")
    lp = analyze_buckets(buckets, AnalysisConfig(method="lp", bootstrap=0, persona=p.name))
    assert lp.theta.shape == (15,) and np.all(np.isfinite(lp.theta))


@pytest.mark.parametrize("name", sorted(PERSONAS))
def test_timeline_keeps_the_simulated_sessions_apart(name: str) -> None:
    # deep-worker, 30 days, seed 7 once ended a morning session 9 minutes before the afternoon
    # one: the timeline (15-minute session gap) joined them and read the afternoon's fresh Work
    # start as minute 24 of the morning's last Work stretch, a departure the persona cannot make.
    p = get_persona(name)
    items = simulate_groups(p, 30, np.random.default_rng(7))
    tl = build_timeline(buckets_from_json(simulate_export(p, 30, 7)))
    assert tl.n_sessions == len(items)
    np.testing.assert_array_equal(np.bincount(tl.session), [g.size for _, _, g in items])
    np.testing.assert_array_equal(tl.group, np.concatenate([g for _, _, g in items]))


def test_close_sessions_end_early_and_too_close_ones_are_refused() -> None:
    base = get_persona("deep-worker")
    # the first session would end at 12:30, 6 minutes before the second starts
    close = dataclasses.replace(base, sessions=((9.0, 3.5), (12.6, 1.0)), jitter_minutes=0.0)
    items = simulate_groups(close, 2, np.random.default_rng(0))
    first = [g.size for _, h, g in items if h == 9.0]
    gap = 12.6 * 60 - 9.0 * 60 - np.array(first)
    assert np.all(gap >= SESSION_GAP_MINUTES) and max(first) < 210
    assert [g.size for _, h, g in items if h == 12.6] == [60, 60]
    tl = build_timeline(buckets_from_json(simulate_export(close, 2, 0)))
    assert tl.n_sessions == 4
    assert SESSION_GAP_MINUTES == AnalysisConfig().session_gap_minutes
    tight = dataclasses.replace(base, sessions=((9.0, 1.0), (9.2, 1.0)), jitter_minutes=0.0)
    with pytest.raises(ValueError, match=r"'deep-worker': on day 0 .* less than 15 minutes apart"):
        simulate_groups(tight, 1, np.random.default_rng(0))


@pytest.mark.parametrize("method", ["mce", "maxent"])
def test_profile_interval_ends_are_where_the_profile_likelihood_meets_the_threshold(
    tmp_path: Path, method: Literal["mce", "maxent"]
) -> None:
    """An independent check of the profile intervals of either likelihood: refit with one
    centred reward held at an interval end (the others free, L-BFGS-B); the best
    log-likelihood there is exactly the threshold below the maximum, and holding it beyond the
    end costs more. The MaxEnt variant runs on 5-minute steps (39 states, not 183) and checks
    the first state's two ends: its likelihood is the slow one, and the check is the same on
    any MDP the analysis builds. The MCE variant checks three states of the default space."""
    from scipy.optimize import minimize
    from scipy.stats import chi2

    from irlkit.activity.model import transition_counts_of
    from irlkit.irl.maxent import discounted_objective, state_action_features

    path = tmp_path / "ff.json"
    path.write_text(json.dumps(simulate_export(get_persona("fading-focus"), 8, 5)))
    cfg = AnalysisConfig(
        bootstrap=0, method=method, step_minutes=5.0 if method == "maxent" else 1.0
    )
    res = analyze(path, cfg)
    assert res.mdp.n_states == (39 if method == "maxent" else 183)
    assert res.config.interval_method == "profile"
    well = res.visits >= cfg.min_visits
    idx = np.flatnonzero(well)
    counts = transition_counts_of(res.data)
    n = counts.sum()
    phi = state_action_features(res.space.features(), res.mdp.n_states, res.mdp.n_actions)

    def nll(th: np.ndarray) -> tuple[float, np.ndarray]:
        loss, g = discounted_objective(th, res.mdp.P, res.mdp.gamma, phi, counts, method)
        return n * loss + 0.5 * cfg.l2 * th @ th, n * g + cfg.l2 * th

    w = well / well.sum()

    def held(j: int, value: float) -> float:
        # theta_j is set so that theta_j - w @ theta == value; the rest are free
        k = np.ones(res.space.n_reward_states, dtype=bool)
        k[j] = False

        def full(z: np.ndarray) -> np.ndarray:
            th = np.zeros(res.space.n_reward_states)
            th[k] = z
            th[j] = (value + w[k] @ z) / (1.0 - w[j])
            return th

        def f(z: np.ndarray) -> tuple[float, np.ndarray]:
            v, g = nll(full(z))
            return v, g[k] + g[j] * w[k] / (1.0 - w[j])

        # convex: any start reaches the same minimum; the unconstrained optimum is a near one
        r = minimize(f, theta_hat[k], jac=True, method="L-BFGS-B", options={"gtol": 1e-9})
        return float(r.fun)

    best = minimize(nll, np.zeros(res.space.n_reward_states), jac=True, method="L-BFGS-B")
    f0, theta_hat = best.fun, best.x
    q = chi2.ppf(cfg.level, 1) / 2.0
    for j in idx[: 3 if method == "mce" else 1]:  # MaxEnt: each refit costs 80 slow solves
        for end, out in ((res.profile_lower[j], -0.05), (res.profile_upper[j], 0.05)):
            assert held(j, end) - f0 == pytest.approx(q, abs=0.02)
            assert held(j, end + out) - f0 > q + 0.01
    assert np.all(res.lower[idx] == res.profile_lower[idx])
    assert np.all(np.isnan(res.profile_lower[~well]))


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"intervals": "wald"}, "intervals must be one of auto, profile, bootstrap"),
        ({"intervals": "profile", "method": "lp"}, "profile intervals need a likelihood"),
        ({"l2": -1.0}, "l2 must be >= 0"),
    ],
)
def test_bad_interval_options(kw: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        AnalysisConfig(**kw).validate()


def test_auto_intervals_follow_the_method() -> None:
    assert AnalysisConfig().interval_method == "profile"
    assert AnalysisConfig(method="maxent").interval_method == "profile"
    assert AnalysisConfig(method="lp").interval_method == "bootstrap"
    assert AnalysisConfig(intervals="bootstrap").interval_method == "bootstrap"


def test_the_prior_does_not_grow_with_the_data() -> None:
    from irlkit.activity.fit import per_step_l2

    counts = np.ones((4, 3, 4))
    assert per_step_l2(0.1, counts) * counts.sum() == pytest.approx(0.1)
    assert per_step_l2(0.1, 2 * counts) == pytest.approx(per_step_l2(0.1, counts) / 2)


def test_progress_bars_change_nothing() -> None:
    buckets = buckets_from_json(simulate_export(get_persona("fading-focus"), 4, 1))
    # 4 days: resample anyway; 5-minute steps (39 states): the bars are the same on any space
    cfg = AnalysisConfig(bootstrap=2, min_bootstrap_days=2, step_minutes=5.0)
    quiet = analyze_buckets(buckets, cfg)
    shown = analyze_buckets(buckets, cfg, progress=True)
    for name in ("theta", "profile_lower", "profile_upper", "bootstrap_lower", "bootstrap_upper"):
        np.testing.assert_array_equal(getattr(quiet, name), getattr(shown, name))
    assert np.isfinite(shown.profile_lower).any() and np.isfinite(shown.bootstrap_lower).any()
