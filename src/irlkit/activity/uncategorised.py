"""Which apps and web domains take the time that no category rule matches (to write rules for).

Only names that a rule would match on are reported: a window event's package name (phones) or
app name, and a web event's domain (the host of its URL, without ``www.``). Titles and full URLs
are read for categorising only and never reported. Time is counted inside the timeline's active
steps (AFK time left out); inside browser windows it is reported by the web watcher's domains
when there is a web bucket, else by the browser app.
"""

from __future__ import annotations

import re
import urllib.parse
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from irlkit._arrays import FloatArray
from irlkit.activity.buckets import Bucket
from irlkit.activity.categories import CategoryRule, GroupMap, default_rules
from irlkit.activity.localtime import LocalClock
from irlkit.activity.timeline import BROWSER_REGEX, Timeline, _event_categories, build_timeline

__all__ = ["UncategorisedEntry", "UncategorisedSummary", "domain_of", "uncategorised_time"]


@dataclass(frozen=True)
class UncategorisedEntry:
    """One app or domain: ``kind`` ``app`` or ``domain``, its ``name``, ``label`` (the app's
    own name beside a phone's package name, else "") and ``minutes`` matching no rule."""

    kind: str
    name: str
    label: str
    minutes: float


@dataclass(frozen=True)
class UncategorisedSummary:
    """``entries`` by minutes (most first); the timeline's active, uncategorised and
    rule-matched Other minutes."""

    entries: tuple[UncategorisedEntry, ...]
    active_minutes: float
    uncategorised_minutes: float
    other_rule_minutes: float


def domain_of(url: str) -> str:
    """``https://www.example.com/a?b`` -> ``example.com``; other schemes -> ``scheme:``."""
    try:
        parts = urllib.parse.urlsplit(url)
        host = parts.hostname
    except ValueError:
        return ""
    if host:
        return host[4:] if host.startswith("www.") else host
    return f"{parts.scheme}:" if parts.scheme else ""


def _active_seconds(tl: Timeline, x: FloatArray) -> FloatArray:
    """Active seconds of ``tl`` before each time ``x`` (its steps are sorted and disjoint)."""
    k = np.searchsorted(tl.t, x, side="right") - 1
    inside = np.clip(x - tl.t[np.clip(k, 0, None)], 0.0, tl.step)
    return np.where(k >= 0, np.clip(k, 0, None) * tl.step + inside, 0.0)


def uncategorised_time(
    buckets: Sequence[Bucket],
    *,
    rules: Sequence[CategoryRule] | None = None,
    groups: GroupMap | None = None,
    step: float = 60.0,
    clock: LocalClock | None = None,
    browser_regex: str = BROWSER_REGEX,
) -> UncategorisedSummary:
    """The apps and domains whose events match no rule, with their active minutes."""
    rules = default_rules() if rules is None else rules
    gmap = GroupMap.from_mapping() if groups is None else groups
    tl = build_timeline(
        buckets, rules=rules, groups=gmap, step=step, clock=clock or LocalClock("UTC")
    )
    browser = re.compile(browser_regex, re.IGNORECASE)
    webs = [b for b in buckets if b.type.startswith("web.tab") and b.n_events]
    totals: dict[tuple[str, str, str], float] = {}

    def add(kind: str, names: list[tuple[str, str]], b: Bucket, mask: np.ndarray) -> None:
        sec = _active_seconds(tl, b.end) - _active_seconds(tl, b.start)
        for i in np.flatnonzero(mask & (sec > 0)).tolist():
            name, label = names[i]
            if name:
                key = (kind, name, label)
                totals[key] = totals.get(key, 0.0) + float(sec[i])

    for b in buckets:
        if b.type == "currentwindow" and b.n_events and "app" in b.data:
            _, unmatched = _event_categories(b, ("app", "title", "package"), rules, gmap)
            apps = b.texts("app")
            packages = b.texts("package")
            is_browser = np.array([bool(browser.search(a)) for a in apps], dtype=bool)
            keep = unmatched & ~is_browser if webs else unmatched
            names = [(p, a) if p else (a, "") for a, p in zip(apps, packages, strict=True)]
            add("app", names, b, keep)
    for b in webs:
        _, unmatched = _event_categories(b, ("title", "url"), rules, gmap)
        add("domain", [(domain_of(u), "") for u in b.texts("url")], b, unmatched)
    entries = sorted(
        (UncategorisedEntry(k, n, lab, s / 60.0) for (k, n, lab), s in totals.items()),
        key=lambda e: (-e.minutes, e.kind, e.name),
    )
    return UncategorisedSummary(
        tuple(entries),
        tl.n_steps * tl.step / 60.0,
        tl.minutes_uncategorised,
        tl.minutes_other_rule,
    )
