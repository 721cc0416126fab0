"""The previous-stretch component of the activity MDP (``break_edges``): dynamics, counts, the
``needs-real-breaks`` persona, the summary on both paths and bad options."""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from irlkit.activity.analysis import analyze_buckets
from irlkit.activity.export import buckets_from_json
from irlkit.activity.fit import AnalysisConfig
from irlkit.activity.model import (
    MAX_STATES,
    ActivitySpace,
    build_mdp,
    observe,
    previous_lengths,
    stretch_lengths,
)
from irlkit.activity.personas import (
    BREAK_PERSONA_EDGES,
    GROUPS,
    PERSONAS,
    Persona,
    get_persona,
    simulate_export,
    simulate_groups,
)
from irlkit.activity.summary import RESTORE_FRACTION, _first_restoring, break_effect, summarize
from irlkit.activity.timeline import Timeline
from irlkit.cli import app

runner = CliRunner()
BREAKS = "needs-real-breaks"


def hand_timeline() -> Timeline:
    """W W W E W E E E W W W W W W W E | E E W (two sessions, one-minute steps)."""
    group = np.array([0, 0, 0, 1, 0, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 0])
    session = np.array([0] * 16 + [1] * 3)
    n = group.size
    t = 1_740_996_000.0 + 60.0 * np.arange(n) + 3600.0 * session
    return Timeline(
        t=t,
        group=group,
        session=session,
        hour=np.full(n, 10),
        day=np.zeros(n, dtype=np.int64),
        groups=("W", "E"),
        step=60.0,
    )


# edges 0, 2, 4: the cap is 4 steps (stretches 0-2, 2-4, 4+); break buckets 0-2, 2+ (minutes)
SMALL = ActivitySpace(("W", "E"), edges=(0.0, 2.0, 4.0), break_edges=(0.0, 2.0))


def test_previous_lengths_on_a_hand_made_timeline() -> None:
    tl = hand_timeline()
    prev = previous_lengths(tl.group, tl.session)
    # stretches: W3 E1 W1 E3 W7 E1 | E2 W1; a session's first stretch has no previous one (0)
    expect = [0, 0, 0, 3, 1, 1, 1, 1, 3, 3, 3, 3, 3, 3, 3, 7, 0, 0, 2]
    assert prev.tolist() == expect
    # a session start counts as the last (long-break) bucket; 1 step -> 0-2, >= 2 steps -> 2+
    assert SMALL.previous_bucket(prev).tolist() == [
        1, 1, 1, 1, 0, 0, 0, 0, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1,
    ]  # fmt: skip


def test_observed_states_follow_the_known_dynamics() -> None:
    tl = hand_timeline()
    data = observe(tl, SMALL)
    g, m, p, _h = SMALL.decode_all()
    st = data.states
    # carried only in the first stretch bucket (m = 0, 1); dropped after
    assert SMALL.n_carry == 2
    assert np.all((p[st] >= 0) == (m[st] < 2))
    steps_m = np.minimum(stretch_lengths(tl.group, tl.session), SMALL.cap)
    cont = tl.session[1:] == tl.session[:-1]
    np.testing.assert_array_equal(m[st], steps_m[:-1][cont])
    np.testing.assert_array_equal(g[st], tl.group[:-1][cont])
    # W after the 1-minute E break (index 4) has p = 0-2; W after the 3-minute E (8) has 2+;
    # E after the 7-minute W stretch (15), capped at 4 steps, still gets the 2+ bucket
    s_at = np.concatenate([data.states, data.next_states[-1:]])
    assert p[data.states[4]] == 0 and m[data.states[4]] == 0
    assert p[data.states[8]] == 1
    assert p[s_at[15]] == 1 and m[data.states[14]] == SMALL.cap
    # every observed transition has probability 1 under the space's dynamics
    P = SMALL.transitions()
    np.testing.assert_array_equal(P[data.actions, data.states, data.next_states], 1.0)
    # sessions start in (g, 0, last bucket); the start distribution is smoothed over those only
    assert np.all(p[data.starts] == SMALL.session_start_previous) and np.all(m[data.starts] == 0)
    mdp = build_mdp(data, 0.9)
    assert mdp.initial is not None
    fresh = (m == 0) & (p == 1)
    assert np.all(mdp.initial[fresh] > 0) and np.all(mdp.initial[~fresh] == 0)


def test_transitions_keep_set_and_drop_the_previous_bucket() -> None:
    sp = SMALL
    P = sp.transitions()
    np.testing.assert_array_equal(P.sum(axis=2), 1.0)
    assert np.all(np.isin(P, [0.0, 1.0]))  # deterministic
    s = lambda g, m, p: int(sp.state_index(np.array(g), np.array(m), np.array(0), np.array(p)))  # noqa: E731
    assert P[0, s(0, 0, 0), s(0, 1, 0)] == 1.0  # staying keeps p
    assert P[0, s(0, 0, 1), s(0, 1, 1)] == 1.0
    assert P[0, s(0, 1, 0), s(0, 2, -1)] == 1.0  # leaving the first bucket drops it
    assert P[1, s(0, 0, 1), s(1, 0, 0)] == 1.0  # a 1-step stretch ends: bucket 0-2
    assert P[1, s(0, 1, 0), s(1, 0, 1)] == 1.0  # a 2-step one: 2+
    assert P[1, s(0, 4, -1), s(1, 0, 1)] == 1.0  # capped: 2+
    assert P[0, s(0, 4, -1), s(0, 4, -1)] == 1.0


def test_state_and_feature_counts() -> None:
    off = ActivitySpace(GROUPS)
    on = ActivitySpace(GROUPS, break_edges=(0, 5, 15))
    assert (off.n_states, off.n_reward_states) == (183, 15)
    # 5 one-minute lengths of 0-5 carry one of 3 previous buckets: 3 * (61 + 5 * 2)
    assert (on.n_states, on.n_reward_states) == (213, 21)
    wide = ActivitySpace(GROUPS, break_edges=(0, 5, 15), break_span=2, hour_blocks=2)
    assert (wide.n_states, wide.n_reward_states) == (3 * (61 + 15 * 2) * 2, 3 * (5 + 2 * 2) * 2)
    for sp in (on, wide, SMALL):
        F = sp.features()
        assert F.shape == (sp.n_states, sp.n_reward_states)
        np.testing.assert_array_equal(F.sum(axis=1), 1.0)
        assert np.all(F.sum(axis=0) >= 1)  # every reward state has a state
        names = sp.reward_state_names()
        assert len(set(names)) == sp.n_reward_states
        g, m, p, h = sp.decode_all()
        np.testing.assert_array_equal(
            sp.state_index(g, m, h, np.maximum(p, 0)), np.arange(sp.n_states)
        )
    assert on.reward_state_names()[:4] == [
        "Work 0-5 min prev 0-5 min",
        "Work 0-5 min prev 5-15 min",
        "Work 0-5 min prev 15+ min",
        "Work 5-15 min",
    ]
    with pytest.raises(ValueError, match="needs p"):
        on.state_index(np.array(0), np.array(0), np.array(0))
    # MAX_STATES counts the previous buckets: fine off, refused on
    kw = {"hour_blocks": 12, "break_edges": (0, 5, 15, 30, 60)}
    assert ActivitySpace(GROUPS, hour_blocks=12).n_states <= MAX_STATES
    assert ActivitySpace(GROUPS, **kw).n_states <= MAX_STATES  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"states \(> 3000\).*fewer break edges"):
        ActivitySpace(GROUPS, break_span=3, **kw)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"break_edges": (5, 10)}, "starting at 0"),
        ({"break_edges": (0,)}, "at least two"),
        ({"break_edges": (0, 10, 5)}, "increasing"),
        ({"break_edges": (0, float("nan"))}, "increasing"),
        ({"break_edges": (0, 90)}, r"90 min\) is beyond the longest stretch .*61 min"),
        ({"break_edges": (0, 5), "break_span": 0}, "break_span must be between 1 and the 5"),
        ({"break_edges": (0, 5), "break_span": 6}, "break_span must be between 1 and the 5"),
        ({"break_span": 2}, "break_span 2 needs break_edges"),
    ],
)
def test_bad_break_options(kw: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        ActivitySpace(GROUPS, **kw)
    with pytest.raises(ValueError, match=match):
        AnalysisConfig(**kw).validate()


def test_existing_personas_simulate_exactly_as_before() -> None:
    # sha256 of the simulated minute groups and session starts (3 days, seed 11), recorded
    # before the previous-stretch component was added: the three personas must not change.
    recorded = {
        "deep-worker": "44a1fe5b316feaa1",
        "distractible": "12bc41408c137b8a",
        "fading-focus": "24f5c118424c5196",
    }
    got = {}
    for name in recorded:
        items = simulate_groups(get_persona(name), 3, np.random.default_rng(11))
        h = hashlib.sha256()
        for d, start, groups in items:
            h.update(f"{d} {start!r} ".encode() + groups.astype(np.int64).tobytes())
        got[name] = h.hexdigest()[:16]
    assert got == recorded


def test_new_persona_lives_in_the_break_space() -> None:
    p = get_persona(BREAKS)
    assert p.space.break_edges == BREAK_PERSONA_EDGES
    assert all(q.space.break_edges is None for n, q in PERSONAS.items() if n != BREAKS)
    assert p.theta().shape == (p.space.n_reward_states,)
    np.testing.assert_allclose(p.policy().sum(axis=1), 1.0)
    # the simulation's minutes are exactly the analysis' states: observed transitions are
    # possible under the persona's own dynamics
    items = simulate_groups(p, 2, np.random.default_rng(0))
    group = np.concatenate([g for _, _, g in items])
    session = np.concatenate([np.full(g.size, i) for i, (_, _, g) in enumerate(items)])
    tl = Timeline(
        t=np.arange(group.size) * 60.0,
        group=group,
        session=session,
        hour=np.zeros(group.size, dtype=np.int64),
        day=np.zeros(group.size, dtype=np.int64),
        groups=GROUPS,
        step=60.0,
    )
    data = observe(tl, p.space)
    P = p.space.transitions()
    np.testing.assert_array_equal(P[data.actions, data.states, data.next_states], 1.0)
    with pytest.raises(ValueError, match="Work has 5 rewards; its space has 8"):
        Persona("x", "x", {g: (0.0,) * 5 for g in GROUPS}, space=p.space)


@pytest.fixture(scope="module")
def breaks_result():  # type: ignore[no-untyped-def]
    p = get_persona(BREAKS)
    buckets = buckets_from_json(simulate_export(p, 10, 0))
    # bootstrap intervals: the profile ones would take four times as long and are checked on
    # the break space by test_recovery_with_bootstrap_every_persona[needs-real-breaks]
    config = AnalysisConfig(
        bootstrap=2, persona=BREAKS, break_edges=BREAK_PERSONA_EDGES, intervals="bootstrap"
    )
    return analyze_buckets(buckets, config)


def test_break_persona_recovery_small(breaks_result) -> None:  # type: ignore[no-untyped-def]
    res = breaks_result
    eff = break_effect(res)
    assert eff is not None and eff.truth is not None
    # the break effect's sign: starting work after a < 5 minute break is worth less than after
    # 10-20 minutes, in the estimate as in the truth
    assert eff.seen[0] and eff.seen[2]
    assert eff.truth[0] < eff.truth[2] and eff.value[0] < eff.value[2]
    assert np.all(eff.lower[eff.seen] <= eff.upper[eff.seen])
    m = res.metrics
    assert m["spearman_true"] >= 0.85, m
    assert m["break_restores_minutes"] == m["break_restores_minutes_true"]
    assert res.samples.shape == (2, res.space.n_reward_states)
    minutes = f"{m['break_restores_minutes']:g}"
    assert f"Starting Work after a break of at least {minutes} minutes" in res.summary
    assert f"The persona's true reward: at least {minutes} minutes." in res.summary
    assert "a session start counts as 20+ min" in res.summary
    assert "cannot tell how long a break" not in res.summary


def test_summary_follows_the_reward_not_a_constant(breaks_result) -> None:  # type: ignore[no-untyped-def]
    res = breaks_result
    sp = res.space
    g, k, p, _h = sp.reward_index()
    first = (g == 0) & (k == 0)
    well = res.visits >= res.config.min_visits
    assert np.all(well[first])  # every break bucket is seen: the cases below are all decidable
    lo, hi = float(res.theta[well].min()), float(res.theta[well].max())
    span = hi - lo

    def with_first(values: list[float], samples: np.ndarray | None = None) -> str:
        """The summary with these first-bucket rewards; by default with bootstrap samples all
        at the estimate (intervals of zero width: every difference is told apart)."""
        theta = res.theta.copy()
        theta[first] = np.asarray(values)[p[first]]  # inside the reward's range: span unchanged
        if samples is None:
            samples = np.tile(theta, (20, 1))
        return summarize(dataclasses.replace(res, theta=theta, samples=samples))

    mid = (lo + hi) / 2
    # only the 20+ bucket is best: "at least 20"
    assert "after a break of at least 20 minutes" in with_first([lo, lo, lo, hi])
    # 5-10 within the stated fraction of the best: "at least 5"
    near = hi - 0.5 * RESTORE_FRACTION * span
    text = with_first([lo, near, hi, hi])
    assert "after a break of at least 5 minutes" in text
    assert f"{lo:+.2f} [{lo:+.2f}, {lo:+.2f}] after 0-5 min" in text
    assert "within 10% of the reward's range" in text
    # all equal: the break length does not matter
    text = with_first([mid, mid, mid, mid])
    assert "How long the break was does not change the value of starting Work" in text
    # longer breaks worse again: named as a range, not "at least"
    text = with_first([lo, hi, lo, lo])
    assert "after a break of 5-10 minutes" in text and "after longer ones less again" in text
    # the bootstrap rule: 5-10 is far below the best, but its resamples spread over the best
    # -> its interval of the difference reaches 0 and it counts as about the best
    values = [lo, mid, hi, hi]
    assert "after a break of at least 10 minutes" in with_first(values)
    theta = res.theta.copy()
    theta[first] = np.asarray(values)[p[first]]
    samples = np.tile(theta, (20, 1))
    samples[:, first & (p == 1)] += np.linspace(-span, span, 20)[:, None]
    text = with_first(values, samples)
    assert "after a break of at least 5 minutes" in text
    assert "or within the 90% bootstrap interval of the difference" in text


def test_worth_less_is_said_only_when_the_intervals_do_not_overlap(breaks_result) -> None:  # type: ignore[no-untyped-def]
    res = breaks_result
    sp = res.space
    g, k, p, _h = sp.reward_index()
    first = (g == 0) & (k == 0)
    well = res.visits >= res.config.min_visits
    lo, hi = float(res.theta[well].min()), float(res.theta[well].max())
    span = hi - lo
    theta = res.theta.copy()
    theta[first] = np.asarray([lo, lo, hi, hi])[p[first]]

    def summary(samples: np.ndarray) -> str:
        return summarize(dataclasses.replace(res, theta=theta, samples=samples))

    # intervals apart: "worth less", with both intervals
    tight = np.tile(theta, (20, 1)) + np.linspace(-0.01, 0.01, 20)[:, None] * span
    text = summary(tight)
    assert "after a break of at least 10 minutes is worth about its best" in text
    assert "after shorter breaks it is worth less: " in text
    assert "do not tell" not in text
    # every first-bucket reward moved together: the paired differences stay (so 10 minutes is
    # still the first about the best), but the 90% intervals overlap: not "worth less"
    shifted = np.tile(theta, (20, 1))
    shifted[:, first] += np.linspace(-span, span, 20)[:, None]
    eff = break_effect(dataclasses.replace(res, theta=theta, samples=shifted))
    assert eff is not None and eff.first == 2 and eff.upper[0] > eff.lower[2]
    text = summary(shifted)
    assert "after a break of at least 10 minutes is worth about its best" in text
    assert "worth less" not in text
    assert (
        "the data do not tell these apart from it, their 90% intervals overlapping its best's: "
        f"{lo:+.2f} [{eff.lower[0]:+.2f}, {eff.upper[0]:+.2f}] after 0-5 min"
    ) in text
    # no intervals at all: nothing is said to be worth less either
    text = summary(np.zeros((0, sp.n_reward_states)))
    assert "worth less" not in text
    assert "without 90% intervals of these values the data do not tell them apart" in text


def test_first_restoring() -> None:
    t, f = True, False
    assert _first_restoring(np.array([t, t, t, t]), np.array([f, f, t, t])) == 2
    assert _first_restoring(np.array([f, t, t, t]), np.array([f, f, t, t])) == 2
    assert _first_restoring(np.array([f, f, t, t]), np.array([f, f, t, t])) == 2
    assert _first_restoring(np.array([t, f, f, f]), np.array([t, f, f, f])) is None  # one seen


def test_summary_without_breaks_says_why_not() -> None:
    p = get_persona("fading-focus")
    res = analyze_buckets(
        buckets_from_json(simulate_export(p, 4, 1)),
        AnalysisConfig(bootstrap=0, persona=p.name, intervals="bootstrap"),  # no intervals needed
    )
    assert "restarts the stretch at every switch, so it cannot tell how long a break" in (
        res.summary
    )
    assert "--break-edges" in res.summary
    assert "break_restores_minutes" not in res.metrics
    assert break_effect(res) is None


def test_maxent_and_lp_run_with_breaks() -> None:
    p = get_persona(BREAKS)
    buckets = buckets_from_json(simulate_export(p, 12, 3))
    cfg = AnalysisConfig(
        bootstrap=0, persona=BREAKS, break_edges=BREAK_PERSONA_EDGES, intervals="bootstrap"
    )  # the fits are the point here, not the intervals
    me = analyze_buckets(buckets, dataclasses.replace(cfg, method="maxent"))
    assert me.metrics["spearman_true"] >= 0.85
    pytest.importorskip("irlkit.irl.lp_finite")
    lp = analyze_buckets(buckets, dataclasses.replace(cfg, method="lp"))
    assert lp.theta.shape == (p.space.n_reward_states,) and np.all(np.isfinite(lp.theta))


def test_persona_needs_its_break_edges() -> None:
    p = get_persona(BREAKS)
    buckets = buckets_from_json(simulate_export(p, 2, 0))
    with pytest.raises(
        ValueError, match=r"with break_edges=\(0, 5, 10, 20\); this analysis has break_edges=None"
    ):
        analyze_buckets(buckets, AnalysisConfig(bootstrap=0, persona=BREAKS))
    with pytest.raises(
        ValueError, match=r"with break_edges=None; this analysis has break_edges=\(0, 5\)"
    ):
        analyze_buckets(
            buckets_from_json(simulate_export(get_persona("deep-worker"), 2, 0)),
            AnalysisConfig(bootstrap=0, persona="deep-worker", break_edges=(0, 5)),
        )


def test_cli_break_edges(tmp_path: Path) -> None:
    export = tmp_path / "e.json"
    res = runner.invoke(
        app,
        ["activity", "simulate", "--persona", BREAKS, "--days", "4", "--out", str(export)],
    )
    assert res.exit_code == 0, res.output
    out = tmp_path / "run"
    # bootstrap intervals: the CLI's profile path is test_activity_cli's, the break space's
    # profile intervals test_recovery_with_bootstrap_every_persona's
    args = ["activity", str(export), "--bootstrap", "2", "--no-progress", "--persona", BREAKS]
    args += ["--intervals", "bootstrap"]
    res = runner.invoke(app, [*args, "--break-edges", "0,5,10,20", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert {p.name for p in (out / "figures").iterdir()} == {
        "reward.png",
        "policy.png",
        "time.png",
        "break.png",
    }
    config = json.loads((out / "config.json").read_text())
    assert config["break_edges"] == [0, 5, 10, 20] and config["break_span"] == 1
    metrics = json.loads((out / "metrics.json").read_text())
    assert "break_restores_minutes" in metrics and metrics["n_reward_states"] == 24
    assert "![break](figures/break.png)" in (out / "report.md").read_text()
    assert "Work 0-5 min prev 5-10 min" in (out / "report.md").read_text()
    # bad values: clear errors, nothing written
    for bad, msg in (
        ("0,x", "--break-edges '0,x': item 1 ('x') is not a number of minutes"),
        ("0,90", "beyond the longest stretch"),
        ("5,10", "starting at 0"),
    ):
        target = tmp_path / f"bad{len(msg)}"
        res = runner.invoke(app, [*args, "--break-edges", bad, "--out", str(target)])
        assert res.exit_code == 2, res.output
        assert msg in " ".join(res.output.split()), res.output
        assert not target.exists()
    res = runner.invoke(app, [*args, "--out", str(tmp_path / "nobreaks")])
    assert res.exit_code == 2, res.output
    assert "with --break-edges 0,5,10,20; this analysis has no --break-edges" in res.output
