"""Tests of irlkit.activity.personas and the analysis pipeline against the personas' true reward."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from irlkit.activity.analysis import AnalysisConfig, analyze, analyze_buckets
from irlkit.activity.export import buckets_from_json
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
    tl = build_timeline(buckets_from_json(json.loads(json.dumps(export))))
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
    assert "interval_coverage_true" not in res.metrics
    assert "after about" in res.summary


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(PERSONAS))
def test_recovery_with_bootstrap_every_persona(name: str) -> None:
    p = get_persona(name)
    buckets = buckets_from_json(simulate_export(p, 30, 21))
    config = AnalysisConfig(
        bootstrap=3, persona=name, seed=1, break_edges=p.space.break_edges
    )  # the persona's own space (needs-real-breaks carries the previous stretch)
    res = analyze_buckets(buckets, config)
    m = res.metrics
    assert m["spearman_true"] >= 0.9, m
    assert 0.0 <= m["interval_coverage_true"] <= 1.0
    assert np.all(res.lower <= res.upper + 1e-12)


def test_bootstrap_same_seed_same_intervals() -> None:
    buckets = buckets_from_json(simulate_export(get_persona("deep-worker"), 6, 2))
    a = analyze_buckets(buckets, AnalysisConfig(bootstrap=2, seed=1))
    b = analyze_buckets(buckets, AnalysisConfig(bootstrap=2, seed=1))
    c = analyze_buckets(buckets, AnalysisConfig(bootstrap=2, seed=2))
    np.testing.assert_array_equal(a.lower, b.lower)
    np.testing.assert_array_equal(a.upper, b.upper)
    assert not np.array_equal(a.upper, c.upper)


def test_maxent_and_lp_methods_run() -> None:
    p = get_persona("fading-focus")
    buckets = buckets_from_json(simulate_export(p, 8, 4))
    me = analyze_buckets(buckets, AnalysisConfig(method="maxent", bootstrap=0, persona=p.name))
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
