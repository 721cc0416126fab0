"""Say only what the data supports: on three exports shaped like real data (a phone, one night
on a desktop, a month across daylight saving), every sentence of the summary is checked against
counts computed here from the events; states seen too rarely never show an estimate; too thin
data gets a verdict and no fit; the bootstrap needs enough days; the figures draw only what was
observed."""

from __future__ import annotations

import itertools
import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

from activity_fixtures import (
    BERLIN,
    GROUPS,
    LABELS,
    Counts,
    app_groups_desktop,
    app_groups_phone,
    counts_of,
    desktop_night,
    dst_month,
    median_text,
    minutes_of,
    out_of_bounds,
    phone_export,
    rules_file,
)
from irlkit.activity.analysis import analyze_buckets
from irlkit.activity.evidence import distinct_resamples
from irlkit.activity.export import buckets_from_json
from irlkit.activity.fit import AnalysisConfig, AnalysisResult
from irlkit.activity.report import (
    policy_figure,
    report_markdown,
    reward_figure,
    switch_counts,
    time_figure,
)
from irlkit.cli import app

runner = CliRunner()
DAY_START = 4.0  # the default day start, 04:00

SENTENCE = re.compile(r"(?<=\.)(?<!e\.g\.)\s+(?=[A-Z(0-9])")
RESTART = (
    "The model restarts the stretch at every switch, so it cannot tell how long a break must "
    "be; --break-edges (e.g. 0,5,15) adds the length of the previous stretch to the state."
)


def _n(count: int, word: str, plural: str | None = None) -> str:
    return f"{count} {word if count == 1 else (plural or word + 's')}"


def check_summary(res: AnalysisResult, c: Counts, bounds: tuple[int, int] = (0, 0)) -> None:
    """Every sentence of the summary matches one of the known forms, and each number in it
    equals the count computed from the events (or the result's own reward table); ``bounds``:
    the events dated outside the sane window and those lasting over a day, counted here."""
    n_min = res.config.min_visits
    names = res.space.reward_state_names()

    def reward(g: str, k: int) -> float:
        return float(res.theta[names.index(f"{g} {LABELS[k]} min")])

    seen = {k: c.bucket_minutes[("Work", k)] >= n_min for k in range(len(LABELS))}
    no_afk_said = bounds_said = False
    for s in SENTENCE.split(res.summary):
        if overview_sentence(s, c):
            pass
        elif m := re.fullmatch(
            r"Staying at Work is most rewarding (\S+) minutes into a stretch \((\d+) minutes? in "
            r"(\d+) stretch(?:es)?\)(?:; after about (\d+) minutes its value falls \(from "
            r"([+-]\d+\.\d\d) to ([+-]\d+\.\d\d) per minute at (\S+) min: (\d+) minutes? in (\d+) "
            r"stretch(?:es)?\))?(?:; not enough data for (.*) min \(each seen fewer than (\d+) "
            r"minutes\))?\.",
            s,
        ):
            peak = LABELS.index(m[1])
            assert seen[peak] and sum(seen.values()) >= 2, s
            assert (int(m[2]), int(m[3])) == (
                c.bucket_minutes[("Work", peak)],
                c.bucket_stretches[("Work", peak)],
            ), s
            best = max((k for k in seen if seen[k]), key=lambda k: reward("Work", k))
            assert peak == best, s
            if m[4] is not None:
                drop = LABELS.index(m[7])
                assert seen[drop] and drop > peak and reward("Work", drop) < reward("Work", peak)
                assert (
                    m[6] == f"{reward('Work', drop):+.2f}"
                    and m[5] == f"{reward('Work', peak):+.2f}"
                )
                assert (int(m[8]), int(m[9])) == (
                    c.bucket_minutes[("Work", drop)],
                    c.bucket_stretches[("Work", drop)],
                ), s
            rare = [LABELS[k] for k in seen if not seen[k]]
            assert (m[10] or "") == ", ".join(rare) and (not rare or int(m[11]) == n_min), s
        elif m := re.fullmatch(
            r"Only one stretch bucket of Work was seen at least (\d+) minutes \((\S+) min: (\d+) "
            r"minutes? in (\d+) stretch(?:es)?\): not enough data to tell when staying is most "
            r"rewarding\.",
            s,
        ):
            k = LABELS.index(m[2])
            assert int(m[1]) == n_min and [j for j in seen if seen[j]] == [k], s
            assert (int(m[3]), int(m[4])) == (
                c.bucket_minutes[("Work", k)],
                c.bucket_stretches[("Work", k)],
            )
        elif m := re.fullmatch(
            r"No stretch bucket of Work was seen at least (\d+) minutes: not enough data to tell "
            r"when staying is most rewarding\.",
            s,
        ):
            assert int(m[1]) == n_min and not any(seen.values()), s
        elif m := re.fullmatch(
            r"The median Work stretch lasts (\d+) minutes? \(of (\d+) stretches\)\.", s
        ):
            w = c.stretches["Work"]
            assert (m[1], int(m[2])) == (median_text(w), len(w)), s
        elif m := re.fullmatch(r"The one Work stretch lasted (\d+) minutes?\.", s):
            assert [int(m[1])] == c.stretches["Work"], s
        elif m := re.fullmatch(
            r"The (?:median|one) Entertainment break between two Work stretches (?:lasts|lasted) "
            r"(\d+) minutes?(?: \(of (\d+) breaks\))?, after which Work starts again from its "
            r"fresh state \(0-5 min, (reward ([+-]\d+\.\d\d)|not enough data for its reward)\)\.",
            s,
        ):
            assert (m[1], int(m[2] or 1)) == (median_text(c.breaks), len(c.breaks)), s
            assert (m[4] is not None) == seen[0], s
            assert m[4] is None or m[4] == f"{reward('Work', 0):+.2f}", s
        elif m := re.fullmatch(
            r"(?:(\d+) events? dated before 1990 or after tomorrow (was|were) left out)?"
            r"(?:(?<=out) and )?(?:(\d+) events? lasting over a day (was|were) cut to one day)?\.",
            s,
        ):
            dropped, clipped = int(m[1] or 0), int(m[3] or 0)
            assert (dropped, clipped) == bounds and dropped + clipped > 0, s
            for n, verb in ((dropped, m[2]), (clipped, m[4])):
                assert verb is None or verb == ("was" if n == 1 else "were"), s
            assert not bounds_said, s
            bounds_said = True
        elif s == RESTART:
            assert not res.space.has_breaks
        elif s == "The input has no AFK data, so all foreground time is counted as active.":
            assert not c.has_afk, s
            no_afk_said = True
        elif not verdict_sentence(s, res, c):
            raise AssertionError(f"a sentence no check knows: {s!r}")
    assert no_afk_said == (not c.has_afk)
    assert bounds_said == (bounds != (0, 0)), res.summary


def overview_sentence(s: str, c: Counts) -> bool:
    """Check ``s`` if it is the summary's first sentence (False: it is not)."""
    m = re.fullmatch(
        r"(\d+\.\d) hours of activity \((\d+) minutes\) over (\d+) days? and (\d+) "
        r"sessions?, with (\d+) switch(?:es)? between groups: (.*)\.",
        s,
    )
    if m is None:
        return False
    assert m[1] == f"{c.n_minutes / 60:.1f}" and int(m[2]) == c.n_minutes, s
    assert (int(m[3]), int(m[4]), int(m[5])) == (c.n_days, c.n_sessions, c.n_switches)
    want = ", ".join(
        f"{g} {100 * c.share[g]:.0f}% ({_n(len(c.stretches[g]), 'stretch', 'stretches')})"
        for g in GROUPS
    )
    assert m[6] == want, s
    return True


def verdict_sentence(s: str, res: AnalysisResult, c: Counts) -> bool:
    """Check ``s`` if it is one of the verdict's two sentences (False: it is neither)."""
    if m := re.fullmatch(r"Too little data to fit a reward: (.*)\.", s):
        assert not res.fitted, s
        reasons = []
        if sum(1 for g in GROUPS if c.share[g] > 0) < 2:
            only = max(GROUPS, key=lambda g: c.share[g])
            reasons.append(f"all {c.n_minutes} active minutes are in one group ({only})")
        if c.n_switches == 0:
            reasons.append(f"there is no switch between groups in {c.n_sessions} sessions")
        else:
            assert "switches away from it" not in m[1], s  # these exports have enough
        if c.n_days < res.config.min_days:
            reasons.append(
                f"the data span {_n(c.n_days, 'day')}, fewer than the {res.config.min_days} needed"
            )
        assert m[1] == "; ".join(reasons), s
        return True
    if m := re.fullmatch(
        r"A reward of staying and switching needs two groups with at least (\d+) minutes and "
        r"5 switches away from each, and at least (\d+) days, so no reward was fitted\.",
        s,
    ):
        assert not res.fitted and int(m[1]) == res.config.min_visits, s
        assert int(m[2]) == res.config.min_days, s
        return True
    return False


def check_no_estimate_without_data(res: AnalysisResult, report: str, metrics: dict) -> None:
    """States seen fewer than min_visits times: "not enough data" in the report's table, null
    in the metrics, not drawn in the reward figure; states never seen: not listed at all, and
    no marker in the figure."""
    names = res.space.reward_state_names()
    rare = res.visits < res.config.min_visits
    never = res.visits == 0
    assert never.any()  # the exports here leave some state unvisited
    for i, name in enumerate(names):
        rows = [r for r in report.splitlines() if r.startswith(f"| {name} |")]
        assert len(rows) == int(not never[i]), (name, rows)
        if rows:
            assert ("not enough data" in rows[0]) == bool(rare[i]), rows[0]
        key = name.replace(" ", "_").replace("+", "plus")
        for suffix in ("", "_lower", "_upper", "_bootstrap_lower", "_profile_upper"):
            assert (metrics[f"reward_{key}{suffix}"] is None) >= bool(rare[i]), (key, suffix)
    n = int(never.sum())
    assert f"the {n} state{'' if n == 1 else 's'} never visited" in report
    fig = reward_figure(res)
    ax = fig.axes[0]
    estimates = [c for c in ax.containers if c.get_label() in GROUPS]
    assert estimates
    # hollow markers: one per (group, bucket) seen but too rarely, none for one never seen
    hollow = [ln for ln in ax.get_lines() if ln.get_markerfacecolor() == "none"]
    n_hollow = sum(len(ln.get_xdata()) for ln in hollow)
    sp = res.space
    g, k, _p, _h = sp.reward_index()
    cell = g * sp.n_buckets + k
    cell_visits = np.bincount(cell, weights=res.visits, minlength=sp.n_groups * sp.n_buckets)
    cell_well = np.bincount(cell, weights=~rare, minlength=sp.n_groups * sp.n_buckets) > 0
    assert n_hollow == int(np.count_nonzero((cell_visits > 0) & ~cell_well))
    for cont in estimates:
        g = GROUPS.index(str(cont.get_label()))
        y = np.asarray(cont.lines[0].get_ydata(), dtype=float)
        for k, lab in enumerate(LABELS):
            if f"{GROUPS[g]} {lab} min" in names:
                assert np.isfinite(y[k]) != rare[names.index(f"{GROUPS[g]} {lab} min")]


def check_local_hours(res: AnalysisResult, report: str, c: Counts, zone: str) -> None:
    """The report names the zone and the day start; the time figure's bars are the minutes per
    local hour counted from the events (in ``zone``), over the days counted from them."""
    assert f"Hours and days are local time in {zone}; a day starts at 04:00 " in report
    assert f"({_n(c.n_days, 'day')} with activity)" in report
    ax = time_figure(res).axes[0]
    assert zone in ax.get_xlabel()
    per_hour = np.zeros(24)
    for bar in ax.patches:
        per_hour[round(bar.get_x() + bar.get_width() / 2)] += bar.get_height()
    want = np.bincount(c.hours, minlength=24) / c.n_days
    np.testing.assert_allclose(per_hour, want)


def _run(export: dict[str, Any], tmp_path: Path, rules: dict[str, str], **kw: Any):  # type: ignore[no-untyped-def]
    path = rules_file(tmp_path / "rules.json", rules)
    kw = {"bootstrap": 0, "timezone": "UTC", **kw}
    cfg = AnalysisConfig(rules=str(path), intervals="bootstrap", **kw)
    res = analyze_buckets(buckets_from_json(export), cfg)
    return res, report_markdown(res), _metrics_json(res)


def _metrics_json(res: AnalysisResult) -> dict:
    from irlkit._io import to_json

    return json.loads(to_json(res.metrics))


@pytest.fixture(scope="module")
def phone():  # type: ignore[no-untyped-def]
    return phone_export(seed=3)


def test_phone_export_every_sentence_and_no_estimate_without_data(
    phone: dict, tmp_path: Path
) -> None:
    assert not any(b["type"] == "afkstatus" for b in phone["buckets"].values())
    res, report, _ = _run(phone, tmp_path, app_groups_phone(), bootstrap=2)
    c = counts_of(minutes_of(phone), "UTC", DAY_START)
    assert c.n_days == 10 and res.fitted
    check_local_hours(res, report, c, "UTC")
    check_summary(res, c)
    check_no_estimate_without_data(res, report, _metrics_json(res))
    assert res.samples.shape[0] == 2 and res.bootstrap_note is None  # 10 days: bootstrap runs
    assert "2 bootstrap resamples over 10 days" in report
    no_afk = "The input has no AFK data, so all foreground time is counted as active."
    assert no_afk in report.split("## Summary")[0] and res.metrics["all_foreground_active"]
    other = round(c.share["Other"] * c.n_minutes)  # every Other minute is a rule's (Settings)
    assert f"Other holds {other} minutes: 0 that no rule matched" in report
    assert f"and {other} that a rule put there." in report


def test_desktop_night_every_sentence_and_no_bootstrap(tmp_path: Path) -> None:
    night = desktop_night(seed=1)
    types = {b["type"] for b in night["buckets"].values()}
    assert types == {"currentwindow", "afkstatus", "web.tab.current"}
    res, report, _ = _run(
        night, tmp_path, app_groups_desktop(), bootstrap=20, min_days=1, timezone=BERLIN
    )
    c = counts_of(minutes_of(night), BERLIN, DAY_START)
    assert res.fitted and c.n_sessions == 2 and c.n_days == 1  # one night: one day, not two
    check_local_hours(res, report, c, BERLIN)
    check_summary(res, c)
    check_no_estimate_without_data(res, report, _metrics_json(res))
    # too few days to resample: not run, and the report says why
    d = res.evidence.n_days if res.evidence is not None else -1
    assert res.samples.shape[0] == 0 and res.metrics["bootstrap_resamples"] == 0
    note = (
        f"Bootstrap intervals are not shown: the data span {_n(d, 'day')}, and resampling days "
        f"needs at least 10 ({d} days have only {distinct_resamples(d)} distinct resamples)."
    )
    assert res.bootstrap_note == note and note in report
    assert "No bootstrap intervals are shown." in report
    assert "no AFK data" not in report and not res.metrics["all_foreground_active"]


def test_dst_month_every_sentence(tmp_path: Path) -> None:
    month = dst_month(seed=2)
    res, report, _ = _run(month, tmp_path, app_groups_desktop(), timezone=BERLIN)
    c = counts_of(minutes_of(month), BERLIN, DAY_START)
    assert res.fitted and c.n_days == 30
    check_local_hours(res, report, c, BERLIN)
    # the sessions start at 09:00 and 13:30 local on both sides of the change to summer time
    assert (min(c.hours), max(c.hours)) == (9, 17)
    check_summary(res, c)
    check_no_estimate_without_data(res, report, _metrics_json(res))


def _hostile_night() -> tuple[dict[str, Any], dict[str, Any]]:
    """The desktop night, and a copy with two window events dated 1970 and 9999 (dropped) and
    an AFK event after the night lasting ten years (cut to a day); neither changes a minute."""
    night = desktop_night(seed=1)
    hostile = json.loads(json.dumps(night))
    for b in hostile["buckets"].values():
        if b["type"] == "currentwindow":
            for when in ("1970-01-01T00:00:00+00:00", "9999-12-31T00:00:00+00:00"):
                b["events"].append({**b["events"][0], "timestamp": when})
        elif b["type"] == "afkstatus":
            b["events"].append(
                {
                    "timestamp": "2025-01-19T12:00:00+00:00",
                    "duration": 10 * 365 * 86_400.0,
                    "data": {"status": "afk"},
                }
            )
    return night, hostile


def test_dropped_and_clipped_events_are_said_with_their_counts(tmp_path: Path) -> None:
    import time

    night, hostile = _hostile_night()
    bounds = out_of_bounds(hostile, time.time())
    assert bounds == (2, 1) and out_of_bounds(night, time.time()) == (0, 0)
    res, report, metrics = _run(
        hostile, tmp_path, app_groups_desktop(), min_days=1, timezone=BERLIN
    )
    c = counts_of(minutes_of(night), BERLIN, DAY_START)  # the minutes are the clean night's
    check_summary(res, c, bounds)
    said = "2 events dated before 1990 or after tomorrow were left out and 1 event lasting over "
    said += "a day was cut to one day."
    assert said in res.summary and said in report
    assert (metrics["n_events_dropped"], metrics["n_events_clipped"]) == bounds
    # the terminal summary and the run folder's metrics.json say the same
    export = tmp_path / "hostile.json"
    export.write_text(json.dumps(hostile))
    rules = rules_file(tmp_path / "rules.json", app_groups_desktop())
    out = tmp_path / "run"
    cli = runner.invoke(
        app,
        [
            "activity", str(export), "--rules", str(rules), "--min-days", "1", "--timezone",
            BERLIN, "--bootstrap", "0", "--intervals", "bootstrap", "--no-progress",
            "--out", str(out),
        ],
    )  # fmt: skip
    assert cli.exit_code == 0, cli.output
    assert said in " ".join(cli.output.split())
    on_disk = json.loads((out / "metrics.json").read_text())
    assert (on_disk["n_events_dropped"], on_disk["n_events_clipped"]) == bounds
    assert said in (out / "report.md").read_text()


def test_distinct_resamples_by_enumeration() -> None:
    for n in range(1, 7):
        picks = {tuple(sorted(p)) for p in itertools.product(range(n), repeat=n)}
        assert distinct_resamples(n) == len(picks)
    assert distinct_resamples(2) == 3 and distinct_resamples(10) == 92378


def test_phone_with_no_rule_matching_gives_a_verdict(phone: dict, tmp_path: Path) -> None:
    res, report, _ = _run(phone, tmp_path, {"^no app is called this$": "Work"})
    m = minutes_of(phone)
    m.group = ["Other"] * len(m.t)  # what these rules make of every minute
    c = counts_of(m, "UTC", DAY_START)
    assert not res.fitted and np.all(np.isnan(res.theta))
    check_summary(res, c)
    want = (
        f"Too little data to fit a reward: all {c.n_minutes} active minutes are in one group "
        f"(Other); there is no switch between groups in {c.n_sessions} sessions."
    )
    assert res.summary.startswith(want), res.summary
    assert report.startswith(f"# Activity IRL report\n\n**Verdict.** {want}")
    assert "reward.png" not in report and "Reward by state" not in report
    n = c.n_minutes
    assert f"Other holds {n} minutes: {n} that no rule matched" in report
    m = _metrics_json(res)
    assert m["fitted"] is False and m["verdict"] == res.verdict and m["n_switches"] == 0
    assert all(v is None for k, v in m.items() if k.startswith("reward_"))


def test_one_night_is_one_day_a_verdict_and_the_cli_exits_0(tmp_path: Path) -> None:
    night = desktop_night(seed=1)
    export = tmp_path / "night.json"
    export.write_text(json.dumps(night))
    rules = rules_file(tmp_path / "rules.json", app_groups_desktop())
    out = tmp_path / "run"
    args = ["activity", str(export), "--rules", str(rules), "--no-progress", "--out", str(out)]
    res = runner.invoke(app, [*args, "--timezone", BERLIN])
    assert res.exit_code == 0, res.output
    text = " ".join(res.output.split())
    assert "Too little data to fit a reward: the data span 1 day, fewer than the 2 needed" in text
    assert "no reward was fitted" in text
    assert {p.name for p in (out / "figures").iterdir()} == {"time.png"}
    assert "**Verdict.**" in (out / "report.md").read_text()
    assert json.loads((out / "metrics.json").read_text())["fitted"] is False


def test_policy_figure_shows_observed_rates_with_counts(phone: dict, tmp_path: Path) -> None:
    res, _, _ = _run(phone, tmp_path, app_groups_phone())
    fig = policy_figure(res)
    ax, axn = fig.axes
    labels = ax.get_legend_handles_labels()[1]
    for gi, name in enumerate(res.space.groups):
        steps, switched = switch_counts(res, gi)
        seen = steps >= res.config.min_visits
        # the observed rate is switches / steps: 0 where nobody switched, never the smoothing's
        pts = [c for c in ax.containers if c.get_label() == f"{name} (observed)"]
        assert len(pts) == int(seen.any()) and (f"{name} (observed)" in labels) == seen.any()
        if seen.any():
            x, y = (np.asarray(a, dtype=float) for a in pts[0].lines[0].get_data())
            np.testing.assert_array_equal(x, np.flatnonzero(seen) * res.space.step_minutes)
            np.testing.assert_allclose(y, switched[seen] / steps[seen])
        # per bucket: the rate over the bucket's steps, drawn only where seen min_visits times
        k = res.space.bucket_of_steps(np.arange(steps.size))
        k_steps = np.bincount(k, weights=steps, minlength=res.space.n_buckets)
        k_switch = np.bincount(k, weights=switched, minlength=res.space.n_buckets)
        segs = [ln for ln in ax.get_lines() if ln.get_color() == f"C{gi}" and ln.get_lw() == 2]
        k_seen = k_steps >= res.config.min_visits
        assert len(segs) == int(k_seen.sum())
        for ln, kk in zip(segs, np.flatnonzero(k_seen), strict=True):
            np.testing.assert_allclose(ln.get_ydata(), k_switch[kk] / k_steps[kk])
        # the model only over the minutes observed in those buckets
        models = [ln for ln in ax.get_lines() if ln.get_label() == f"{name} (model)"]
        assert len(models) == int(k_seen.any())
        for model in models:
            ym = np.asarray(model.get_ydata(), dtype=float)
            np.testing.assert_array_equal(np.isfinite(ym), k_seen[k] & (steps > 0))
    # the counts behind the rates, from the events: every Work minute but a session's last
    # has a next step; every Work stretch but a session's last ends in a switch
    c = counts_of(minutes_of(phone))
    steps0, switched0 = switch_counts(res, 0)
    assert steps0.sum() == sum(c.stretches["Work"]) - c.sessions_ending_in["Work"]
    assert switched0.sum() == len(c.stretches["Work"]) - c.sessions_ending_in["Work"]
    assert axn.get_ylabel() == "steps seen"


def test_no_empty_legend_entries(tmp_path: Path) -> None:
    # nothing is ever Other in this night: no Other entry in any figure
    night = desktop_night(seed=1)
    rules = {k: v for k, v in app_groups_desktop().items() if v != "Other"}
    rules["^Nautilus$"] = "Work"
    res, _, _ = _run(night, tmp_path, rules, min_days=1)
    assert res.evidence is not None and res.evidence.steps[2] == 0
    for make in (reward_figure, policy_figure, time_figure):
        labels = make(res).axes[0].get_legend_handles_labels()[1]
        assert not any(lab.startswith("Other") for lab in labels), (make.__name__, labels)


def test_library_errors_speak_of_arguments_and_the_cli_of_flags(tmp_path: Path) -> None:
    with pytest.raises(ValueError) as e:
        AnalysisConfig(intervals="profile", method="lp").validate()
    assert "method='mce'" in str(e.value) and "--" not in str(e.value)
    export = tmp_path / "e.json"
    export.write_text(json.dumps(desktop_night()))
    res = runner.invoke(
        app, ["activity", str(export), "--intervals", "profile", "--method", "lp", "--no-progress"]
    )
    assert res.exit_code == 2 and "use --method mce or --method maxent" in res.output
