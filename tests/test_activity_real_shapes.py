"""The activity report on exports shaped like the two real ones of issue 30 (a desktop with
window, AFK and web buckets; a phone with package names and no AFK bucket; both together):
the thin-data rule, the figures' states and colours, the break sentences' intervals, and what
the report says of its method."""

from __future__ import annotations

import math
from datetime import UTC, datetime
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from matplotlib.colors import same_color

from irlkit.activity.analysis import analyze_buckets
from irlkit.activity.evidence import MIN_SWITCHES
from irlkit.activity.export import buckets_from_json
from irlkit.activity.fit import AnalysisConfig, AnalysisResult
from irlkit.activity.report import (
    figures,
    group_colour,
    policy_figure,
    report_markdown,
    reward_figure,
    time_figure,
)

DAY0 = datetime(2025, 3, 3, tzinfo=UTC).timestamp()  # a Monday
#: Phone packages the shipped rules know, by group.
PACKAGES = {
    "W": ("Docs", "com.google.android.apps.docs"),  # Work
    "E": ("YouTube", "com.google.android.youtube"),  # Entertainment
    "O": ("WhatsApp", "com.whatsapp"),  # Other (a rule: messaging)
}


def stamp(t: float) -> str:
    return datetime.fromtimestamp(t, UTC).isoformat()


def bucket(bid: str, btype: str, host: str, events: list[tuple[float, float, dict]]) -> dict:
    """A bucket as the server exports it (newest event first)."""
    return {
        "id": bid,
        "type": btype,
        "client": bid.split("_")[0],
        "hostname": host,
        "created": stamp(min((e[0] for e in events), default=DAY0)),
        "events": [
            {"timestamp": stamp(t), "duration": d, "data": data}
            for t, d, data in sorted(events, key=lambda e: -e[0])
        ],
    }


Session = tuple[int, float, list[tuple[str, int]]]  # (day, start hour UTC, [(group, minutes)])


def phone(sessions: list[Session], host: str = "Pixel 7") -> dict[str, Any]:
    """The Android app's export: one window bucket of package names, no AFK bucket."""
    win = []
    for day, hour, stretches in sessions:
        t = DAY0 + day * 86400 + hour * 3600
        for g, n in stretches:
            label, package = PACKAGES[g]
            win.append((t, 60.0 * n, {"app": label, "package": package, "classname": "Main"}))
            t += 60.0 * n
    bid = "aw-watcher-android-test"
    return {"buckets": {bid: bucket(bid, "currentwindow", host, win)}}


def alternate(first: str, second: str, pairs: int, minutes: int = 5) -> list[tuple[str, int]]:
    """``first, second`` repeated ``pairs`` times, then ``first`` once: ``pairs`` switches
    away from each."""
    return [(g, minutes) for _ in range(pairs) for g in (first, second)] + [(first, minutes)]


def run(export: dict[str, Any], **kw: Any) -> AnalysisResult:
    cfg = AnalysisConfig(**{"timezone": "UTC", "bootstrap": 0, **kw})
    return analyze_buckets(buckets_from_json(export), cfg)


# ------------------------------------------------------------------ 1. the thin-data rule


def test_a_76_minute_phone_export_with_one_switch_gets_the_verdict() -> None:
    export = phone([(0, 9.0, [("W", 40), ("E", 20)]), (1, 20.0, [("E", 16)])])
    res = run(export)
    ev = res.evidence
    assert ev is not None and ev.n_steps == 76 and ev.n_switches == 1 and ev.n_days == 2
    assert not res.fitted and np.all(np.isnan(res.theta))
    assert res.summary.startswith(
        "Too little data to fit a reward: no group has at least 20 minutes and "
        f"{MIN_SWITCHES} switches away from it (Work 40 minutes and 1 switch away, "
        "Entertainment 36 minutes and 0 switches away). A reward of staying and switching "
        f"needs two groups with at least 20 minutes and {MIN_SWITCHES} switches away from "
        "each, and at least 2 days, so no reward was fitted."
    ), res.summary
    assert [name for name, _ in figures(res)] == ["time.png"]
    assert "**Verdict.**" in report_markdown(res)


@pytest.mark.parametrize("pairs", [MIN_SWITCHES - 1, MIN_SWITCHES])
def test_the_rule_on_both_sides_of_its_switch_count(pairs: int) -> None:
    export = phone([(0, 9.0, alternate("W", "E", pairs)), (1, 9.0, [("E", 25)])])
    res = run(export, intervals="bootstrap")
    ev = res.evidence
    assert ev is not None and ev.switches_from.tolist() == [pairs, pairs, 0]
    assert ev.steps[0] >= 20 and ev.steps[1] >= 20 and ev.n_days == 2
    assert res.fitted == (pairs >= MIN_SWITCHES), res.summary
    if not res.fitted:
        assert "no group has at least 20 minutes and 5 switches away from it (Work " in res.summary
        assert f"(Work {5 * (pairs + 1)} minutes and {pairs} switches away" in res.summary


def test_the_rule_counts_minutes_too() -> None:
    # five switches away from each group, but Entertainment holds 10 minutes in all
    export = phone([(0, 9.0, alternate("W", "E", 5, minutes=2)), (1, 9.0, [("W", 30)])])
    res = run(export, intervals="bootstrap")
    assert not res.fitted and "Entertainment 10 minutes and 5 switches away" in res.summary
    assert "only one group (Work) has at least 20 minutes" in res.summary
    assert run(export, intervals="bootstrap", min_visits=10).fitted  # the rule's minutes


# ------------------------------------------------------------ 3. states and colours drawn


def _work_rare() -> dict[str, Any]:
    """A phone whose Work holds 3 minutes: the reward figure draws no Work estimate."""
    return phone([(0, 9.0, [("W", 3), *alternate("E", "O", 5)]), (1, 9.0, [("O", 10)])])


def test_every_figure_draws_a_group_in_the_same_colour() -> None:
    res = run(_work_rare(), intervals="bootstrap")
    assert res.fitted and not res.well[: res.space.n_buckets].any()  # no Work estimate
    groups = res.space.groups
    ax = reward_figure(res).axes[0]
    drawn = {str(c.get_label()): c.lines[0].get_color() for c in ax.containers}
    assert set(drawn) == {"Entertainment", "Other"}  # Work has no estimate to draw
    for name, colour in drawn.items():
        assert same_color(colour, group_colour(groups.index(name))), name
    pol = policy_figure(res).axes[0]
    for line in pol.get_lines():
        label = str(line.get_label())
        if label.endswith(("(observed, per bucket)", "(model)")):
            name = label.split(" (")[0]
            assert same_color(line.get_color(), group_colour(groups.index(name))), label
    bars = time_figure(res).axes[0]
    for patch in bars.patches:
        name = str(patch.get_label()) if not str(patch.get_label()).startswith("_") else None
        if name:
            assert same_color(patch.get_facecolor(), group_colour(groups.index(name)))
    labels = bars.get_legend_handles_labels()
    for handle, name in zip(*labels, strict=True):
        assert same_color(handle.patches[0].get_facecolor(), group_colour(groups.index(name)))


def test_never_visited_states_are_neither_listed_nor_drawn() -> None:
    res = run(_work_rare(), intervals="bootstrap")
    sp = res.space
    names = sp.reward_state_names()
    never = [n for n, v in zip(names, res.visits, strict=True) if v == 0]
    rare = [n for n, v in zip(names, res.visits, strict=True) if 0 < v < res.config.min_visits]
    assert never and rare
    report = report_markdown(res)
    for n in never:
        assert f"| {n} |" not in report
    for n in rare:
        assert f"| {n} | " in report and "not enough data" in report
    ax = reward_figure(res).axes[0]
    hollow = [ln for ln in ax.get_lines() if ln.get_markerfacecolor() == "none"]
    # one hollow marker per (group, stretch bucket) seen but too rarely (Work 0-5, Other
    # 5-15), in its group's colour; none for the buckets never seen
    g, k, _p, _h = sp.reward_index()
    cells = {(int(g[i]), int(k[i])) for i, n in enumerate(names) if n in rare}
    cells -= {(int(g[i]), int(k[i])) for i in np.flatnonzero(res.well)}
    assert cells == {(0, 0), (2, 1)}
    assert sum(len(ln.get_xdata()) for ln in hollow) == len(cells)
    assert sorted(
        next(gi for gi in range(sp.n_groups) if same_color(ln.get_color(), group_colour(gi)))
        for ln in hollow
    ) == [0, 2]


# ------------------------------------------------------- 6. what the report says it shows


@pytest.mark.parametrize("method", ["mce", "maxent", "lp"])
def test_the_report_names_its_own_method_and_where_its_intervals_are(method: str) -> None:
    from irlkit.activity.report import METHOD_NOTES

    export = phone([(0, 9.0, alternate("W", "E", 6)), (1, 9.0, alternate("E", "W", 6))])
    res = run(export, method=method, bootstrap=3, min_bootstrap_days=2)
    assert res.fitted
    report = report_markdown(res)
    assert report.rstrip().endswith(METHOD_NOTES[method])
    for other in set(METHOD_NOTES) - {method}:
        assert METHOD_NOTES[other] not in report
    kind = "bootstrap" if method == "lp" else "profile-likelihood"
    assert f"The figures and the table below show the {kind} intervals (90%)." in report
    assert "summary" not in report.split("## Summary")[0]  # the summary shows no interval
    assert "[" not in res.summary
    assert ("Profile-likelihood intervals are computed" in report) == (method != "lp")


def test_the_report_says_the_summary_shows_intervals_when_it_does() -> None:
    day = [("W", 5), ("E", 3), ("W", 5), ("E", 8)] * 4 + [("W", 5)]  # short and long breaks
    export = phone([(0, 9.0, day), (1, 9.0, day)])
    res = run(export, break_edges=(0.0, 5.0), min_visits=5, intervals="profile")
    assert res.fitted and "[" in res.summary  # a break length with its interval
    assert "as the summary does for the break lengths." in report_markdown(res)


# ------------------------------------------------ 2. uncategorised time, in front only


def desktop(
    windows: list[tuple[float, float, str, str]],
    web: dict[str, list[tuple[float, float, str]]],
    afk: list[tuple[float, float, str]],
    host: str = "desk",
) -> dict[str, Any]:
    """A desktop export: a window bucket (``(minute, minutes, app, title)`` from 09:00 of day
    0), web buckets named by their browser (``aw-watcher-web-firefox``, hostname ``unknown``
    as the web watcher writes it) and an AFK bucket."""
    t0 = DAY0 + 9 * 3600

    def rows(items: list[tuple], data: Any) -> list[tuple[float, float, dict]]:
        return [(t0 + 60.0 * a, 60.0 * n, data(*rest)) for a, n, *rest in items]

    out = {
        f"aw-watcher-window_{host}": bucket(
            f"aw-watcher-window_{host}",
            "currentwindow",
            host,
            rows(windows, lambda app, title: {"app": app, "title": title}),
        ),
        f"aw-watcher-afk_{host}": bucket(
            f"aw-watcher-afk_{host}", "afkstatus", host, rows(afk, lambda s: {"status": s})
        ),
    }
    for browser, events in web.items():
        bid = f"aw-watcher-web-{browser}_unknown"
        out[bid] = bucket(
            bid,
            "web.tab.current",
            "unknown",
            rows(events, lambda url: {"url": url, "title": "a tab", "audible": False}),
        )
    return {"buckets": out}


def _chat_desktop() -> dict[str, Any]:
    """Firefox in front 30 minutes on chat.openai.com, whose tab the web watcher reports for
    98 minutes while an unknown app and then Chrome are in front."""
    return desktop(
        [
            (0, 30, "Firefox", "ChatGPT — Mozilla Firefox"),
            (30, 58, "Frobnicator", "a private title"),
            (88, 10, "Google-chrome", "Docs - Google Chrome"),
        ],
        {
            "firefox": [(0, 98, "https://chat.openai.com/c/123")],
            "chrome": [(88, 10, "https://docs.unknown-site.example/d/1")],
        },
        [(0, 98, "not-afk")],
    )


def test_uncategorised_counts_a_domain_only_while_its_browser_is_in_front() -> None:
    from irlkit.activity.uncategorised import uncategorised_time

    res = uncategorised_time(buckets_from_json(_chat_desktop()))
    got = {(e.kind, e.name): e.minutes for e in res.entries}
    assert got == pytest.approx(
        {
            ("domain", "chat.openai.com"): 30.0,  # not the 98 minutes its tab was reported
            ("app", "Frobnicator"): 58.0,
            ("domain", "docs.unknown-site.example"): 10.0,  # Chrome's own watcher
        }
    )
    assert res.uncategorised_minutes == 98.0
    assert sum(got.values()) == pytest.approx(res.uncategorised_minutes)


def test_uncategorised_entries_add_up_on_shared_and_away_steps() -> None:
    from irlkit.activity.uncategorised import uncategorised_time

    # half-minute windows share steps; the device is away for the last 20 minutes, where
    # the tab is still reported and nothing may count
    export = desktop(
        [(0.5 * i, 0.5, ("Frobnicator", "Firefox", "Zork")[i % 3], "t") for i in range(120)],
        {"firefox": [(0, 80, "https://chat.openai.com/")]},
        [(0, 40, "not-afk"), (40, 40, "afk")],
    )
    res = uncategorised_time(buckets_from_json(export))
    assert res.uncategorised_minutes == res.active_minutes == 40.0
    got = {e.name: e.minutes for e in res.entries}
    assert set(got) == {"Frobnicator", "Zork", "chat.openai.com"}
    assert sum(got.values()) == pytest.approx(40.0)
    # Firefox is in front in 27 of the 80 half minutes before the AFK time
    assert got == pytest.approx({"Frobnicator": 13.5, "chat.openai.com": 13.5, "Zork": 13.0})


def test_uncategorised_cli_shares_are_of_the_uncategorised_total(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import json

    from typer.testing import CliRunner

    from irlkit.cli import app

    path = tmp_path / "desk.json"
    path.write_text(json.dumps(_chat_desktop()))
    res = CliRunner().invoke(app, ["activity", "uncategorised", str(path)], terminal_width=200)
    assert res.exit_code == 0, res.output
    assert "98 active minutes; 98 (100%) match no rule" in res.output
    rows = {ln.split("│")[2].strip(): ln for ln in res.output.splitlines() if ln.count("│") >= 5}
    assert "30.0" in rows["chat.openai.com"] and "31%" in rows["chat.openai.com"]
    assert "58.0" in rows["Frobnicator"] and "59%" in rows["Frobnicator"]
    assert "a private title" not in res.output and "/c/123" not in res.output


# ------------------------------------------------- 4. a desktop and a phone together


def _desk_and_phone() -> dict[str, Any]:
    """A desktop used 09:00-10:00 of days 0 and 1 and AFK after; a phone used 12:00-14:00,
    while the desktop's AFK watcher says it is away."""
    work_play = [(0, 20, "Code", "a.py"), (20, 10, "Spotify", "x"), (30, 30, "Code", "b.py")]
    desk = desktop(work_play, {}, [(0, 60, "not-afk"), (60, 360, "afk")])
    for b in desk["buckets"].values():  # the same hour on day 1
        b["events"] += [
            {**e, "timestamp": stamp(datetime.fromisoformat(e["timestamp"]).timestamp() + 86400)}
            for e in b["events"]
        ]
    pocket = phone([(d, 12.0, alternate("W", "E", 6, minutes=5)) for d in (0, 1)])
    return {"buckets": {**desk["buckets"], **pocket["buckets"]}}


def test_desktop_and_phone_are_named_with_their_minutes_and_the_phone_has_no_afk() -> None:
    res = run(_desk_and_phone(), intervals="bootstrap")
    tl = res.timeline
    assert [d.name for d in tl.devices] == ["desk", "Pixel 7"]
    assert [d.source for d in tl.devices] == ["afk", "foreground"]
    # the phone's minutes count though the desktop is AFK then
    assert tl.minutes_by_device.tolist() == [120.0, 130.0]
    assert tl.minutes_without_afk == 130.0 and not tl.all_foreground_active
    merged = (
        "The input merges 2 devices (each step is counted once, for the device in front): desk "
        "(120 minutes; buckets aw-watcher-window_desk, aw-watcher-afk_desk) and Pixel 7 (130 "
        "minutes; bucket aw-watcher-android-test)."
    )
    no_afk = "Pixel 7 has no AFK data, so its 130 of the 250 active minutes are all counted as "
    no_afk += "active."
    report = report_markdown(res)
    for text in (res.summary, report.split("## Summary")[0]):
        assert merged in text and no_afk in text
    assert "The input has no AFK data, so all foreground time" not in report
    devices = res.metrics["devices"]
    assert [(d["name"], d["minutes"], d["idle"]) for d in devices] == [
        ("desk", 120.0, "afk"),
        ("Pixel 7", 130.0, "foreground"),
    ]
    assert res.metrics["minutes_without_afk"] == 130.0


def test_one_device_says_nothing_of_merging_and_a_phone_alone_keeps_the_note() -> None:
    export = _desk_and_phone()
    alone = {"buckets": {k: v for k, v in export["buckets"].items() if "android" in k}}
    res = run(alone, intervals="bootstrap")
    assert "merges" not in res.summary
    assert "The input has no AFK data, so all foreground time is counted as active." in (
        res.summary
    )
    desk = {"buckets": {k: v for k, v in export["buckets"].items() if "android" not in k}}
    res = run(desk, intervals="bootstrap", min_visits=5)
    assert "merges" not in res.summary and "no AFK data" not in res.summary


def test_web_watcher_of_unknown_host_goes_to_the_device_showing_its_browser() -> None:
    from irlkit.activity.devices import StepLayout
    from irlkit.activity.timeline import BROWSER_REGEX

    export = _chat_desktop()
    export["buckets"].update(phone([(0, 12.0, [("W", 10)])])["buckets"])
    buckets = buckets_from_json(export)
    layout = StepLayout(buckets, np.array([DAY0]), 60.0, BROWSER_REGEX)
    by_name = {d.name: d.buckets for d in layout.devices}
    assert {"aw-watcher-web-firefox_unknown", "aw-watcher-web-chrome_unknown"} <= set(
        by_name["desk"]
    )
    assert by_name["Pixel 7"] == ("aw-watcher-android-test",)


_APPS = ("Firefox", "Google-chrome", "Frobnicator", "Code", "Zork")
_URLS = ("https://chat.openai.com/", "https://www.youtube.com/", "https://a.example/")


@settings(max_examples=40, deadline=None)
@given(
    st.lists(
        st.tuples(st.integers(0, 1), st.floats(0, 120), st.floats(0.1, 15), st.integers(0, 4)),
        min_size=1,
        max_size=25,
    ),
    st.lists(
        st.tuples(st.integers(0, 1), st.floats(0, 120), st.floats(0.1, 40), st.integers(0, 2)),
        max_size=12,
    ),
    st.lists(st.tuples(st.floats(0, 120), st.floats(0.1, 30)), max_size=4),
)
def test_uncategorised_entries_always_add_up_and_domains_stay_inside_their_browser(
    windows: list[tuple[int, float, float, int]],
    webs: list[tuple[int, float, float, int]],
    away: list[tuple[float, float]],
) -> None:
    from irlkit.activity.uncategorised import uncategorised_time

    def minute(x: float) -> float:
        return DAY0 + 60.0 * x

    browsers = ("firefox", "chrome")
    export: dict[str, Any] = {"buckets": {}}
    win = [(minute(a), 60.0 * n, {"app": _APPS[i], "title": "t"}) for _, a, n, i in windows]
    export["buckets"]["w"] = bucket("aw-watcher-window_desk", "currentwindow", "desk", win)
    for k, name in enumerate(browsers):
        rows = [(minute(a), 60.0 * n, {"url": _URLS[u]}) for b, a, n, u in webs if b == k]
        bid = f"aw-watcher-web-{name}_unknown"
        export["buckets"][bid] = bucket(bid, "web.tab.current", "unknown", rows)
    afk = [(minute(a), 60.0 * n, {"status": "afk"}) for a, n in away]
    export["buckets"]["a"] = bucket("aw-watcher-afk_desk", "afkstatus", "desk", afk)
    try:
        buckets = buckets_from_json(export)
        res = uncategorised_time(buckets, step=60.0)
    except ValueError as e:  # every step AFK or too thin: the documented refusal
        assert "no active time" in str(e) or "no window events" in str(e), e
        return
    total = sum(e.minutes for e in res.entries)
    assert total == pytest.approx(res.uncategorised_minutes, abs=1e-6)
    assert all(e.minutes > 0 for e in res.entries)
    # Firefox's watcher's domains count only in the steps (whole minutes) that a Firefox
    # window reaches, however long its tabs were reported
    front = {
        m
        for _, a, n, i in windows
        if _APPS[i] == "Firefox"
        for m in range(math.floor(a), math.ceil(a + n))
    }
    firefox_domains = {"chat.openai.com", "a.example"}  # youtube.com matches a rule
    # (Chrome's watcher names the same domains; a device with no Firefox window at all pairs
    # Firefox's watcher with every browser window, as irlkit.activity.devices documents)
    if front and not any(b == 1 for b, *_ in webs):
        got = sum(e.minutes for e in res.entries if e.name in firefox_domains)
        assert got <= len(front) + 1e-9
