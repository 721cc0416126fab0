"""Which apps and web domains take the time that no category rule matches (to write rules for).

Only names that a rule would match on are reported: a window event's package name (phones) or
app name, and a web event's domain (the host of its URL, without ``www.``). Titles and full URLs
are read for categorising only and never reported. The minutes are the timeline's uncategorised
steps (active, AFK time left out), each shared among the apps and domains it holds, so they add
up to the uncategorised total; a domain counts only while the browser that reports it is the
window in front (where that browser has no web events in a step, the browser app does).
"""

from __future__ import annotations

import urllib.parse
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from irlkit._arrays import IntArray
from irlkit.activity.buckets import Bucket
from irlkit.activity.categories import CategoryRule, GroupMap, default_rules
from irlkit.activity.devices import StepLayout
from irlkit.activity.localtime import LocalClock
from irlkit.activity.timeline import (
    BROWSER_REGEX,
    WEB_KEYS,
    WINDOW_KEYS,
    _event_categories,
    build_timeline,
)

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


def uncategorised_time(
    buckets: Sequence[Bucket],
    *,
    rules: Sequence[CategoryRule] | None = None,
    groups: GroupMap | None = None,
    step: float = 60.0,
    clock: LocalClock | None = None,
    browser_regex: str = BROWSER_REGEX,
) -> UncategorisedSummary:
    """The apps and domains whose events match no rule, with their minutes.

    The minutes are the timeline's uncategorised steps (active, in the last group only because
    no rule matched), each shared among the unmatched apps and domains by the time the
    timeline gives them there (:mod:`irlkit.activity.devices`: a domain only while its browser
    is the window in front on a device not away), so the entries add up to
    ``uncategorised_minutes``.
    """
    rules = default_rules() if rules is None else rules
    gmap = GroupMap.from_mapping() if groups is None else groups
    tl = build_timeline(
        buckets,
        rules=rules,
        groups=gmap,
        step=step,
        clock=clock or LocalClock("UTC"),
        browser_regex=browser_regex,
    )
    mask = tl.uncategorised if tl.uncategorised is not None else np.zeros(tl.n_steps, bool)
    layout = StepLayout(buckets, tl.t[mask], tl.step, browser_regex)
    names: dict[tuple[str, str, str], int] = {}
    lanes: dict[int, IntArray] = {}
    for b in buckets:
        if b.n_events and (b.type == "currentwindow" or b.type.startswith("web.tab")):
            lanes[id(b)] = _name_lanes(b, rules, gmap, names)
    # each uncategorised step's unmatched seconds, then each name's share of its minutes
    total, _ = layout.cover(lambda b: np.minimum(lanes[id(b)], 0) + (lanes[id(b)] >= 0), 2)
    unmatched = total[1]
    weight = np.divide(tl.step / 60.0, unmatched, out=np.zeros_like(unmatched), where=unmatched > 0)
    minutes = layout.totals(lambda b: lanes[id(b)], len(names), weight)
    entries = sorted(
        (
            UncategorisedEntry(kind, name or "(none)", label, float(minutes[i]))
            for (kind, name, label), i in names.items()
            if minutes[i] > 0
        ),
        key=lambda e: (-e.minutes, e.kind, e.name),
    )
    return UncategorisedSummary(
        tuple(entries),
        tl.n_steps * tl.step / 60.0,
        tl.minutes_uncategorised,
        tl.minutes_other_rule,
    )


def _name_lanes(
    b: Bucket,
    rules: Sequence[CategoryRule],
    gmap: GroupMap,
    names: dict[tuple[str, str, str], int],
) -> IntArray:
    """``(E,)`` the lane of each event of ``b`` that no rule matches (the index of its app or
    domain in ``names``, added there when new), -1 for the others. A phone's app is named by
    its package, its label beside it."""
    if b.type == "currentwindow":
        _, unmatched = _event_categories(b, WINDOW_KEYS, rules, gmap)
        apps, packages = b.data["app"], b.data.get("package")
        pk = packages.codes if packages is not None else np.zeros(b.n_events, dtype=np.int32)
        pv = packages.values if packages is not None else ("",)
        combo = apps.codes.astype(np.int64) * len(pv) + pk
        uniq, inverse = np.unique(np.where(unmatched, combo, -1), return_inverse=True)
        table = np.full(uniq.size, -1, dtype=np.int64)
        for j, c in enumerate(uniq.tolist()):  # once per distinct (app, package) pair
            if c >= 0:
                app, package = apps.values[c // len(pv)], pv[c % len(pv)]
                key = ("app", package, app) if package else ("app", app, "")
                table[j] = names.setdefault(key, len(names))
        return table[inverse.reshape(-1)]
    _, unmatched = _event_categories(b, WEB_KEYS, rules, gmap)
    urls = b.data.get("url")
    if urls is None:
        return np.where(unmatched, names.setdefault(("domain", "", ""), len(names)), -1)
    per_value = np.array(
        [names.setdefault(("domain", domain_of(u), ""), len(names)) for u in urls.values]
    )
    return np.where(unmatched, urls.lookup(per_value), -1).astype(np.int64)
