"""The activity timeline: one analysis group per time step, AFK removed, split into sessions.

Construction (all vectorised over events and steps):

1. Window events (``currentwindow``) are categorised by their app and title, web events
   (``web.tab.current``) by their title and URL, with ActivityWatch-style rules; categories map
   to groups (:class:`~irlkit.activity.categories.GroupMap`).
2. Time is cut into steps of ``step`` seconds (aligned to multiples of ``step`` since the epoch).
   For each step and group the overlap in seconds is computed from cumulative coverage functions.
3. Web events are placed inside the browser's window events: in each step, the time spent in
   browser windows is shared among groups in proportion to the web events' time in that step
   (when a step has no web events, the browser window's own title decides).
4. A step is active when window events cover at least half of it and AFK events ("afk") cover
   less than half. Its group is the group with the most time. Inactive steps are removed.
5. Sessions: a gap of at least ``session_gap`` seconds between active steps starts a new session;
   shorter gaps are dropped (the stretch continues across them).
6. Local time: each step's hour and day come from the person's :class:`LocalClock` (a time zone
   with daylight saving, and the hour days start, 04:00 by default as in ActivityWatch), not
   from the zones written in the timestamps (servers write UTC).

Titles and URLs are read only for categorising, once per distinct string (pair); a
:class:`Timeline` holds no text but group names.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from irlkit.activity.categories import CategoryRule, GroupMap, categorize, default_rules
from irlkit.activity.export import ActivityFormatError, Bucket
from irlkit.activity.localtime import LocalClock

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Window apps whose time is attributed to the web watcher's tabs.
BROWSER_REGEX = r"firefox|chrom|brave|edge|safari|opera|vivaldi|librewolf|zen"


@dataclass(frozen=True, eq=False)
class Timeline:
    """Active steps only. ``t`` (N,) step starts (epoch s, UTC), ``group`` (N,) group index,
    ``session`` (N,) session number (0, 1, ... in time order), ``hour`` (N,) local hour 0-23,
    ``day`` (N,) the person's day (days since 1970-01-01 on the local clock, each beginning at
    ``clock``'s day start), ``groups`` the group names, ``step`` seconds per step, ``clock`` the
    zone and day start that ``hour`` and ``day`` are in (:attr:`timezone`, :attr:`day_start`)."""

    t: FloatArray
    group: IntArray
    session: IntArray
    hour: IntArray
    day: IntArray
    groups: tuple[str, ...]
    step: float
    clock: LocalClock = field(default_factory=LocalClock)

    @property
    def timezone(self) -> str:
        """The zone of ``hour`` and ``day``: an IANA name (``Europe/Berlin``) or ``UTC+HH:MM``."""
        return self.clock.zone

    @property
    def day_start(self) -> str:
        """The local time days start at, ``HH:MM``."""
        return self.clock.day_start

    @property
    def n_days(self) -> int:
        """Distinct days (counted from the day start) with active time."""
        return int(np.unique(self.day).size)

    @property
    def n_steps(self) -> int:
        return int(self.t.shape[0])

    @property
    def n_sessions(self) -> int:
        return int(self.session.max() + 1) if self.n_steps else 0


def interval_coverage(start: FloatArray, end: FloatArray, edges: FloatArray) -> FloatArray:
    """Seconds of the intervals ``[start, end)`` inside each cell ``[edges[i], edges[i+1])``.

    ``start``, ``end`` (E,), ``edges`` (C+1,) increasing -> (C,). Overlapping intervals add up.
    ``C(x) = sum_j clip(x - s_j, 0, e_j - s_j)`` is evaluated at the edges with sorted cumulative
    sums, so the cost is ``O((E + C) log E)``.
    """
    if start.size == 0:
        return np.zeros(edges.size - 1)
    s = np.sort(start)
    e = np.sort(end)
    cs = np.concatenate([[0.0], np.cumsum(s)])
    ce = np.concatenate([[0.0], np.cumsum(e)])
    ks = np.searchsorted(s, edges, side="right")
    ke = np.searchsorted(e, edges, side="right")
    C = (ks * edges - cs[ks]) - (ke * edges - ce[ke])
    return np.maximum(np.diff(C), 0.0)


#: Combined codes of several text columns stay at most this (int64 room to spare).
_COMBINED_CODES_LIMIT = 2**62


def _event_groups(
    b: Bucket, keys: Sequence[str], rules: Sequence[CategoryRule], gmap: GroupMap
) -> IntArray:
    """``(E,)`` the group of each event of ``b``, categorised by its strings of ``keys``.

    Each distinct combination of strings is categorised once (not once per event): the key
    columns' codes are combined into one integer per event, numbered densely again whenever the
    next product could overflow.
    """
    cols = [b.data[k] for k in keys if k in b.data]
    combo = np.zeros(b.n_events, dtype=np.int64)
    for c in cols:
        if combo.size and (int(combo.max()) + 1) * len(c.values) > _COMBINED_CODES_LIMIT:
            combo = np.unique(combo, return_inverse=True)[1].reshape(-1)
        combo = combo * len(c.values) + c.codes
    _, first, inverse = np.unique(combo, return_index=True, return_inverse=True)
    # The strings of each distinct combination, read at its first event.
    picks = (
        zip(*(c.codes[first].tolist() for c in cols), strict=True) if cols else [()] * first.size
    )
    texts = [tuple(c.values[k] for c, k in zip(cols, codes, strict=True)) for codes in picks]
    return gmap.assign(categorize(rules, texts))[inverse.reshape(-1)]


def build_timeline(
    buckets: Sequence[Bucket],
    *,
    rules: Sequence[CategoryRule] | None = None,
    groups: GroupMap | None = None,
    step: float = 60.0,
    session_gap: float = 900.0,
    clock: LocalClock | None = None,
    utc_offset_hours: float | None = None,
    browser_regex: str = BROWSER_REGEX,
) -> Timeline:
    """Build the timeline of :mod:`irlkit.activity.timeline`'s docstring from loaded buckets.

    ``clock`` gives local time (zone and day start); by default the machine's zone with days
    from 04:00. ``utc_offset_hours`` is a shorthand for a fixed zone (``UTC+HH:MM``).
    """
    if step <= 0 or session_gap <= 0:
        raise ValueError(f"step and session_gap must be positive; got {step} and {session_gap}")
    if clock is None:
        clock = LocalClock.resolve(utc_offset_hours=utc_offset_hours)
    elif utc_offset_hours is not None:
        raise ValueError("give clock or utc_offset_hours, not both")
    rules = default_rules() if rules is None else rules
    gmap = GroupMap.from_mapping() if groups is None else groups
    G = len(gmap.names)
    windows = [b for b in buckets if b.type == "currentwindow" and b.n_events]
    webs = [b for b in buckets if b.type.startswith("web.tab") and b.n_events]
    afks = [b for b in buckets if b.type == "afkstatus" and b.n_events]
    if not windows:
        ids = ", ".join(b.id for b in buckets) or "none"
        raise ActivityFormatError(
            f"no window events (a bucket of type 'currentwindow'); buckets: {ids}"
        )
    for b in windows:
        if "app" not in b.data:
            raise ActivityFormatError("no event has it", bucket=b.id, field_name="app")
    browser = re.compile(browser_regex, re.IGNORECASE)

    w_start = np.concatenate([b.start for b in windows])
    w_end = np.concatenate([b.end for b in windows])
    w_group = np.concatenate(
        [_event_groups(b, ("app", "title", "package"), rules, gmap) for b in windows]
    )
    w_browser = np.concatenate(
        [
            b.data["app"].lookup(np.array([bool(browser.search(a)) for a in b.data["app"].values]))
            for b in windows
        ]
    )

    t0 = np.floor(w_start.min() / step) * step
    t1 = np.ceil(w_end.max() / step) * step
    n_cells = max(round((t1 - t0) / step), 1)
    edges = np.arange(n_cells + 1, dtype=np.float64) * step  # relative to t0
    rel = -t0

    cov = np.zeros((G, n_cells))
    browser_own = np.zeros((G, n_cells))
    for g in range(G):
        m = w_group == g
        nb = m & ~w_browser
        cov[g] = interval_coverage(w_start[nb] + rel, w_end[nb] + rel, edges)
        bm = m & w_browser
        browser_own[g] = interval_coverage(w_start[bm] + rel, w_end[bm] + rel, edges)
    browser_total = browser_own.sum(axis=0)
    window_total = cov.sum(axis=0) + browser_total

    if webs:
        web_start = np.concatenate([b.start for b in webs]) + rel
        web_end = np.concatenate([b.end for b in webs]) + rel
        web_group = np.concatenate([_event_groups(b, ("title", "url"), rules, gmap) for b in webs])
        web = np.stack(
            [
                interval_coverage(web_start[web_group == g], web_end[web_group == g], edges)
                for g in range(G)
            ]
        )
        web_total = web.sum(axis=0)
        has_web = web_total > 0
        share = np.divide(web, web_total, out=np.zeros_like(web), where=has_web)
        cov += np.where(has_web, browser_total * share, browser_own)
    else:
        cov += browser_own

    afk_cov = np.zeros(n_cells)
    for b in afks:
        if "status" not in b.data:
            raise ActivityFormatError("no event has it", bucket=b.id, field_name="status")
        status = b.data["status"]
        away = status.lookup(np.array([s == "afk" for s in status.values], dtype=bool))
        afk_cov += interval_coverage(b.start[away] + rel, b.end[away] + rel, edges)

    active = (window_total >= 0.5 * step) & (afk_cov < 0.5 * step)
    idx = np.flatnonzero(active)
    if idx.size == 0:
        raise ActivityFormatError("no active time: every step is AFK or has no window events")
    group = np.argmax(cov[:, idx], axis=0).astype(np.int64)
    t = t0 + idx * step
    gap_steps = session_gap / step
    new = np.concatenate([[True], np.diff(idx) - 1 >= gap_steps])
    session = (np.cumsum(new) - 1).astype(np.int64)

    hour, day = clock.hour_and_day(t)
    return Timeline(
        t=t,
        group=group,
        session=session,
        hour=hour,
        day=day,
        groups=gmap.names,
        step=float(step),
        clock=clock,
    )
