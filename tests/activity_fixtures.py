"""Seeded ActivityWatch exports shaped like real data, and plain-Python counts of their events.

Three fixtures (each ``(export dict, app groups)``; the app groups map each window app, or each
web URL, to the group the test's rules give it):

- :func:`phone_export`: the Android app's shape: one ``currentwindow`` bucket whose events carry
  app and package names (no title), an unlock bucket, no AFK bucket, UTC timestamps, 10 days.
- :func:`desktop_night`: one night on a desktop in Europe/Berlin: window, AFK and web buckets,
  UTC timestamps, two sessions around midnight (UTC and local).
- :func:`dst_month`: 30 days in Europe/Berlin across the switch to daylight saving (30 March
  2025), sessions at fixed local hours, UTC timestamps.

Every event starts on a whole minute and lasts whole minutes, so the minute-by-minute timeline
can be read off the events with no overlap rule; :func:`minutes_of` does that in plain Python,
independently of :mod:`irlkit.activity`, and :func:`counts_of` counts what the summary states.
"""

from __future__ import annotations

import json
import statistics
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any
from zoneinfo import ZoneInfo

import numpy as np

BERLIN = "Europe/Berlin"
EDGES = (0, 5, 15, 30, 60)  # the analysis' default stretch buckets (minutes)
LABELS = ("0-5", "5-15", "15-30", "30-60", "60+")

#: (app, package) of the phone fixture per group.
PHONE_APPS = {
    "Work": (("Gmail", "com.google.android.gm"), ("Slack", "com.Slack")),
    "Entertainment": (
        ("YouTube", "com.google.android.youtube"),
        ("Instagram", "com.instagram.android"),
    ),
    "Other": (("Settings", "com.android.settings"),),
}
#: window apps and web pages of the desktop fixtures per group ("" url: a native app).
DESKTOP_APPS = {
    "Work": (("Code", "", "model.py - Code"), ("Firefox", "https://github.com/x/y", "PR")),
    "Entertainment": (
        ("Firefox", "https://www.youtube.com/watch?v=z", "video"),
        ("Spotify", "", "Spotify"),
    ),
    "Other": (("Nautilus", "", "Files"),),
}
GROUPS = ("Work", "Entertainment", "Other")


def rules_file(path: Path, keys: dict[str, str]) -> Path:
    """An ActivityWatch rules file giving each regex of ``keys`` (regex -> group) its group."""
    cats: list[dict[str, Any]] = [{"name": [g], "rule": {"type": None}} for g in GROUPS]
    for i, (regex, g) in enumerate(keys.items()):
        cats.append({"name": [g, f"r{i}"], "rule": {"type": "regex", "regex": regex}})
    path.write_text(json.dumps({"categories": cats}))
    return path


def _stamp(t: float) -> str:
    return datetime.fromtimestamp(t, UTC).isoformat()


def _bucket(bid: str, btype: str, events: list[tuple[float, float, dict[str, Any]]]) -> dict:
    return {
        "id": bid,
        "type": btype,
        "client": bid.split("_")[0],
        "hostname": "host",
        "created": _stamp(events[0][0] if events else 0.0),
        "events": [
            {"timestamp": _stamp(t), "duration": d, "data": data}
            for t, d, data in sorted(events, key=lambda e: -e[0])
        ],
    }


def _stretches(
    rng: np.random.Generator, minutes: int, mean: dict[str, float], start: str
) -> list[tuple[str, int]]:
    """``(group, minutes)`` stretches filling ``minutes``: alternate Work and a break group
    (Entertainment mostly, sometimes Other), lengths geometric with the group's mean."""
    out: list[tuple[str, int]] = []
    g, left = start, minutes
    while left > 0:
        n = min(int(rng.geometric(1.0 / mean[g])), left)
        out.append((g, n))
        left -= n
        g = "Work" if g != "Work" else ("Other" if rng.random() < 0.2 else "Entertainment")
    return out


def phone_export(seed: int = 0, days: int = 10) -> dict[str, Any]:
    """The Android app's export: 10 days from 2025-02-03 (UTC), 5 sessions a day."""
    rng = np.random.default_rng(seed)
    day0 = datetime(2025, 2, 3, tzinfo=UTC).timestamp()
    win: list[tuple[float, float, dict[str, Any]]] = []
    unlock: list[tuple[float, float, dict[str, Any]]] = []
    mean = {"Work": 9.0, "Entertainment": 6.0, "Other": 2.0}
    for d in range(days):
        for h in (7.5, 10.0, 13.0, 17.0, 21.0):
            t = day0 + d * 86400 + 60.0 * (round(h * 60) + int(rng.integers(-20, 20)))
            unlock.append((t, 0.0, {}))
            start = "Work" if rng.random() < 0.5 else "Entertainment"
            for g, n in _stretches(rng, int(rng.integers(15, 50)), mean, start):
                apps = PHONE_APPS[g]
                app, package = apps[int(rng.integers(len(apps)))]
                win.append((t, 60.0 * n, {"app": app, "package": package, "classname": "M"}))
                t += 60.0 * n
    return {
        "buckets": {
            "aw-watcher-android-test": _bucket("aw-watcher-android-test", "currentwindow", win),
            "aw-watcher-android-unlock": _bucket(
                "aw-watcher-android-unlock", "os.lockscreen.unlocks", unlock
            ),
        }
    }


def _desktop(
    rng: np.random.Generator, sessions: list[tuple[float, int]], mean: dict[str, float]
) -> dict[str, Any]:
    """Window, web and AFK buckets of sessions ``(UTC start, minutes)``."""
    win: list[tuple[float, float, dict[str, Any]]] = []
    web: list[tuple[float, float, dict[str, Any]]] = []
    afk: list[tuple[float, float, dict[str, Any]]] = []
    prev_end: float | None = None
    for t0, length in sessions:
        t = t0
        start = "Work" if rng.random() < 0.7 else "Entertainment"
        for g, n in _stretches(rng, length, mean, start):
            apps = DESKTOP_APPS[g]
            app, url, title = apps[int(rng.integers(len(apps)))]
            win.append((t, 60.0 * n, {"app": app, "title": title}))
            if url:
                web.append((t, 60.0 * n, {"url": url, "title": title, "audible": False}))
            t += 60.0 * n
        if prev_end is not None:
            afk.append((prev_end, t0 - prev_end, {"status": "afk"}))
        afk.append((t0, t - t0, {"status": "not-afk"}))
        prev_end = t
    return {
        "buckets": {
            "aw-watcher-window_host": _bucket("aw-watcher-window_host", "currentwindow", win),
            "aw-watcher-afk_host": _bucket("aw-watcher-afk_host", "afkstatus", afk),
            "aw-watcher-web-firefox_host": _bucket(
                "aw-watcher-web-firefox_host", "web.tab.current", web
            ),
        }
    }


def desktop_night(seed: int = 0) -> dict[str, Any]:
    """One night in Berlin (UTC+1): 21:10-23:40 and 00:05-02:20 local, 2025-01-17/18."""
    rng = np.random.default_rng(seed)
    z = ZoneInfo(BERLIN)
    s1 = datetime(2025, 1, 17, 21, 10, tzinfo=z).timestamp()
    s2 = datetime(2025, 1, 18, 0, 5, tzinfo=z).timestamp()
    mean = {"Work": 14.0, "Entertainment": 5.0, "Other": 2.0}
    return _desktop(rng, [(s1, 150), (s2, 135)], mean)


def dst_month(seed: int = 0) -> dict[str, Any]:
    """30 days in Berlin from 2025-03-14 (DST starts 2025-03-30): sessions 09:00 (3 h) and
    13:30 (3.5 h) local, each start jittered by up to 10 minutes."""
    rng = np.random.default_rng(seed)
    z = ZoneInfo(BERLIN)
    sessions = []
    for d in range(30):
        day = datetime(2025, 3, 14, tzinfo=z) + timedelta(days=d)
        for h, m, length in ((9, 0, 180), (13, 30, 210)):
            local = datetime(day.year, day.month, day.day, h, m, tzinfo=z)
            sessions.append((local.timestamp() + 60.0 * int(rng.integers(0, 10)), length))
    mean = {"Work": 20.0, "Entertainment": 7.0, "Other": 3.0}
    return _desktop(rng, sessions, mean)


def app_groups_phone() -> dict[str, str]:
    """Rules (regex -> group) matching the phone fixture's app names exactly."""
    return {f"^{a}$": g for g, apps in PHONE_APPS.items() for a, _ in apps}


def app_groups_desktop() -> dict[str, str]:
    """Rules (regex -> group) for the desktop fixtures' native apps and web pages."""
    out = {f"^{a}$": g for g, apps in DESKTOP_APPS.items() for a, u, _ in apps if not u}
    out.update({u.replace(".", r"\.").replace("?", r"\?"): g for g, apps in DESKTOP_APPS.items()
                for _, u, _t in apps if u})  # fmt: skip
    return out


@dataclass
class Minutes:
    """The active minutes of an export: UTC start ``t`` (s) and group name, in time order."""

    t: list[float]
    group: list[str]
    has_afk: bool


def minutes_of(export: dict[str, Any]) -> Minutes:
    """Read the minute-by-minute groups off the events (plain Python): a window minute is
    active unless an AFK event says ``afk``; a browser minute takes its web page's group."""
    win: dict[float, str] = {}
    web: dict[float, str] = {}
    away: set[float] = set()
    page_group = {u: g for g, apps in DESKTOP_APPS.items() for _, u, _t in apps if u}
    app_group = {a: g for g, apps in PHONE_APPS.items() for a, _ in apps}
    app_group.update({a: g for g, apps in DESKTOP_APPS.items() for a, u, _t in apps if not u})
    for b in export["buckets"].values():
        for e in b["events"]:
            t0 = datetime.fromisoformat(e["timestamp"]).timestamp()
            for i in range(round(e["duration"] / 60)):
                t = t0 + 60.0 * i
                if b["type"] == "currentwindow":
                    win[t] = app_group.get(e["data"]["app"], "browser")
                elif b["type"] == "web.tab.current":
                    web[t] = page_group[e["data"]["url"]]
                elif b["type"] == "afkstatus" and e["data"]["status"] == "afk":
                    away.add(t)
    ts = sorted(t for t in win if t not in away)
    afk = any(b["type"] == "afkstatus" and b["events"] for b in export["buckets"].values())
    return Minutes(ts, [web[t] if win[t] == "browser" else win[t] for t in ts], afk)


@dataclass
class Counts:
    """What the summary states, counted from :class:`Minutes` in plain Python."""

    n_minutes: int
    n_days: int
    n_sessions: int
    n_switches: int
    share: dict[str, float]
    stretches: dict[str, list[int]]  # lengths per group
    breaks: list[int]  # lengths of Entertainment stretches between two Work ones
    bucket_minutes: dict[tuple[str, int], int]
    bucket_stretches: dict[tuple[str, int], int]
    sessions_ending_in: dict[str, int]  # sessions whose last minute is in each group
    has_afk: bool  # whether the export has AFK events
    hours: list[int]  # the local hour of every active minute
    days: list[Any]


def counts_of(
    m: Minutes, zone: str = "UTC", day_start_hours: float = 0.0, gap_minutes: int = 15
) -> Counts:
    """Sessions (a gap of ``gap_minutes`` or more starts one), stretches, switches, breaks and
    the minutes and stretches of each stretch bucket; local days start at ``day_start_hours``."""
    z = ZoneInfo(zone)
    local = [datetime.fromtimestamp(t, z) for t in m.t]
    hours = [x.hour for x in local]
    days = sorted({(x - timedelta(hours=day_start_hours)).date() for x in local})
    runs: list[list[tuple[str, int]]] = []  # per session, (group, length) stretches
    for i, (t, g) in enumerate(zip(m.t, m.group, strict=True)):
        if i == 0 or (t - m.t[i - 1]) / 60 - 1 >= gap_minutes:
            runs.append([])
        s = runs[-1]
        if s and s[-1][0] == g:
            s[-1] = (g, s[-1][1] + 1)
        else:
            s.append((g, 1))
    stretches: dict[str, list[int]] = {g: [] for g in GROUPS}
    breaks: list[int] = []
    bm = {(g, k): 0 for g in GROUPS for k in range(len(EDGES))}
    bs = dict(bm)
    for s in runs:
        for j, (g, n) in enumerate(s):
            stretches[g].append(n)
            if 0 < j < len(s) - 1 and g == "Entertainment" and s[j - 1][0] == s[j + 1][0] == "Work":
                breaks.append(n)
            for k, lo in enumerate(EDGES):
                hi = EDGES[k + 1] if k + 1 < len(EDGES) else 10**9
                inside = max(0, min(n, hi) - lo)
                bm[(g, k)] += inside
                bs[(g, k)] += int(inside > 0)
    n = len(m.t)
    return Counts(
        n_minutes=n,
        n_days=len(days),
        n_sessions=len(runs),
        n_switches=sum(len(s) - 1 for s in runs),
        share={g: m.group.count(g) / n for g in GROUPS},
        stretches=stretches,
        breaks=breaks,
        bucket_minutes=bm,
        bucket_stretches=bs,
        sessions_ending_in={g: sum(1 for s in runs if s[-1][0] == g) for g in GROUPS},
        has_afk=m.has_afk,
        hours=hours,
        days=days,
    )


def median_text(values: list[int]) -> str:
    return f"{statistics.median(values):.0f}"


def out_of_bounds(export: dict[str, Any], now: float) -> tuple[int, int]:
    """``(dropped, clipped)`` counted here in plain Python: events dated before 1990-01-01 UTC or
    more than a day after ``now``, and of the others those lasting over a day."""
    earliest = datetime(1990, 1, 1, tzinfo=UTC).timestamp()
    dropped = clipped = 0
    for b in export["buckets"].values():
        for e in b["events"]:
            t = datetime.fromisoformat(e["timestamp"]).timestamp()
            if not earliest <= t <= now + 86_400:
                dropped += 1
            elif e["duration"] > 86_400:
                clipped += 1
    return dropped, clipped
