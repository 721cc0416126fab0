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
from typing import Any

import numpy as np
from numpy.typing import NDArray

from irlkit._arrays import FloatArray, IntArray
from irlkit.activity.categories import (
    UNCATEGORIZED,
    CategoryRule,
    GroupMap,
    categorize,
    default_rules,
)
from irlkit.activity.export import ActivityFormatError, Bucket
from irlkit.activity.localtime import LocalClock

__all__ = [
    "BROWSER_REGEX",
    "SCREEN_TYPE",
    "UNLOCK_TYPE",
    "FloatArray",
    "IntArray",
    "Timeline",
    "build_timeline",
    "cell_coverage",
    "interval_coverage",
]

#: The Android app's screen-state bucket type (``screen``, ``keyguard``) and its unlocks.
SCREEN_TYPE = "os.screen.state"
UNLOCK_TYPE = "os.lockscreen.unlocks"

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
    uncategorised: NDArray[np.bool_] | None = None
    activity_source: str = "afk"
    n_unlocks: int = 0
    n_dropped: int = 0
    n_clipped: int = 0

    @property
    def minutes_uncategorised(self) -> float:
        """Minutes in the last group (Other) only because no rule matched their apps or sites."""
        if self.uncategorised is None:
            return 0.0
        return float(np.count_nonzero(self.uncategorised)) * self.step / 60.0

    @property
    def minutes_other_rule(self) -> float:
        """Minutes in the last group (Other) that a rule put there (a real "Other" match)."""
        other = np.count_nonzero(self.group == len(self.groups) - 1) * self.step / 60.0
        return float(other) - self.minutes_uncategorised

    @property
    def all_foreground_active(self) -> bool:
        """True when the export has no AFK and no screen-state data (phones): all foreground
        time is then counted as active."""
        return self.activity_source == "foreground"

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


def _coverage_at(
    s: FloatArray, e: FloatArray, cs: FloatArray, ce: FloatArray, x: FloatArray
) -> Any:
    """``C(x) = sum_j clip(x - s_j, 0, e_j - s_j)`` for sorted starts ``s`` and ends ``e``."""
    ks = np.searchsorted(s, x, side="right")
    ke = np.searchsorted(e, x, side="right")
    return (ks * x - cs[ks]) - (ke * x - ce[ke])


def cell_coverage(start: FloatArray, end: FloatArray, left: FloatArray, right: FloatArray) -> Any:
    """Seconds of the intervals ``[start, end)`` inside each cell ``[left[i], right[i])``.

    The cells need not touch (the timeline's cells are the steps that window events reach).
    Overlapping intervals add up. The cost is ``O((E + C) log E)``.
    """
    if start.size == 0:
        return np.zeros(left.size)
    s = np.sort(start)
    e = np.sort(end)
    cs = np.concatenate([[0.0], np.cumsum(s)])
    ce = np.concatenate([[0.0], np.cumsum(e)])
    return np.maximum(_coverage_at(s, e, cs, ce, right) - _coverage_at(s, e, cs, ce, left), 0.0)


def interval_coverage(start: FloatArray, end: FloatArray, edges: FloatArray) -> FloatArray:
    """Seconds of the intervals ``[start, end)`` inside each cell ``[edges[i], edges[i+1])``.

    ``start``, ``end`` (E,), ``edges`` (C+1,) increasing -> (C,). Overlapping intervals add up.
    """
    if start.size == 0:
        return np.zeros(edges.size - 1)
    return np.asarray(cell_coverage(start, end, edges[:-1], edges[1:]))


def _touched_cells(start: FloatArray, end: FloatArray, step: float) -> IntArray:
    """Sorted distinct indices ``k`` of the cells ``[k step, (k + 1) step)`` that some interval
    ``[start, end)`` reaches: the timeline's size follows the time covered, not the span."""
    first = np.floor(start / step).astype(np.int64)
    last = np.maximum(np.ceil(end / step).astype(np.int64), first)  # exclusive
    order = np.argsort(first, kind="stable")
    f, reach = first[order], np.maximum.accumulate(last[order])
    new = np.concatenate([[True], f[1:] > reach[:-1]])
    heads = np.flatnonzero(new)
    seg_start = f[heads]
    seg_end = reach[np.concatenate([heads[1:] - 1, [f.size - 1]])]
    lengths = seg_end - seg_start
    total = int(lengths.sum())
    offsets = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    return np.repeat(seg_start - offsets, lengths) + np.arange(total, dtype=np.int64)


#: Combined codes of several text columns stay at most this (int64 room to spare).
_COMBINED_CODES_LIMIT = 2**62


def _event_groups(
    b: Bucket, keys: Sequence[str], rules: Sequence[CategoryRule], gmap: GroupMap
) -> IntArray:
    """``(E,)`` the group of each event of ``b``, categorised by its strings of ``keys``."""
    return _event_categories(b, keys, rules, gmap)[0]


def _event_categories(
    b: Bucket, keys: Sequence[str], rules: Sequence[CategoryRule], gmap: GroupMap
) -> tuple[IntArray, NDArray[np.bool_]]:
    """``(E,)`` the group of each event of ``b`` and ``(E,)`` whether no rule matched it.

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
    cats = categorize(rules, texts)
    inverse = inverse.reshape(-1)
    unmatched = np.array([c == UNCATEGORIZED for c in cats], dtype=bool)
    return gmap.assign(cats)[inverse], unmatched[inverse]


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

    screens = [b for b in buckets if b.type == SCREEN_TYPE and b.n_events]
    unlocks = [b for b in buckets if b.type == UNLOCK_TYPE]

    w_start = np.concatenate([b.start for b in windows])
    w_end = np.concatenate([b.end for b in windows])
    w_cat = [_event_categories(b, ("app", "title", "package"), rules, gmap) for b in windows]
    w_group = np.concatenate([g for g, _ in w_cat])
    w_unm = np.concatenate([u for _, u in w_cat])
    w_browser = np.concatenate(
        [
            b.data["app"].lookup(np.array([bool(browser.search(a)) for a in b.data["app"].values]))
            for b in windows
        ]
    )

    t0 = float(np.floor(w_start.min() / step) * step)
    rel = -t0
    cells = _touched_cells(w_start + rel, w_end + rel, step)  # (C,) step numbers from t0
    left: FloatArray = cells.astype(np.float64) * float(step)
    right: FloatArray = left + float(step)
    n_cells = cells.size

    def cover(start: FloatArray, end: FloatArray) -> FloatArray:
        return np.asarray(cell_coverage(start + rel, end + rel, left, right))

    # lanes 0..G-1: the groups' rule-matched time; lane G: time matching no rule (group Other)
    lane = np.where(w_unm, G, w_group)
    cov = np.zeros((G + 1, n_cells))
    browser_own = np.zeros((G + 1, n_cells))
    for g in range(G + 1):
        m = lane == g
        nb = m & ~w_browser
        if nb.any():
            cov[g] = cover(w_start[nb], w_end[nb])
        bm = m & w_browser
        if bm.any():
            browser_own[g] = cover(w_start[bm], w_end[bm])
    browser_total = browser_own.sum(axis=0)
    window_total = cov.sum(axis=0) + browser_total

    if webs:
        web_start = np.concatenate([b.start for b in webs])
        web_end = np.concatenate([b.end for b in webs])
        web_cat = [_event_categories(b, ("title", "url"), rules, gmap) for b in webs]
        web_lane = np.where(
            np.concatenate([u for _, u in web_cat]), G, np.concatenate([g for g, _ in web_cat])
        )
        web = np.stack(
            [cover(web_start[web_lane == g], web_end[web_lane == g]) for g in range(G + 1)]
        )
        web_total = web.sum(axis=0)
        has_web = web_total > 0
        share = np.divide(web, web_total, out=np.zeros_like(web), where=has_web)
        cov += np.where(has_web, browser_total * share, browser_own)
    else:
        cov += browser_own

    away_cov = np.zeros(n_cells)
    for b in afks:
        if "status" not in b.data:
            raise ActivityFormatError("no event has it", bucket=b.id, field_name="status")
        status = b.data["status"]
        away = status.lookup(np.array([s == "afk" for s in status.values], dtype=bool))
        away_cov += cover(b.start[away], b.end[away])
    for b in screens:
        screen, keyguard = b.data.get("screen"), b.data.get("keyguard")
        away = np.zeros(b.n_events, dtype=bool)
        if screen is not None:
            away |= screen.lookup(np.array([v == "non-interactive" for v in screen.values]))
        if keyguard is not None:
            away |= keyguard.lookup(np.array([v == "shown" for v in keyguard.values]))
        away_cov += cover(b.start[away], b.end[away])
    source = "afk" if afks else "screen" if screens else "foreground"

    active = (window_total >= 0.5 * step) & (away_cov < 0.5 * step)
    pos = np.flatnonzero(active)
    if pos.size == 0:
        raise ActivityFormatError("no active time: every step is AFK or has no window events")
    group_cov = cov[:G].copy()
    group_cov[G - 1] += cov[G]  # time matching no rule belongs to Other
    group = np.argmax(group_cov[:, pos], axis=0).astype(np.int64)
    uncategorised = (group == G - 1) & (cov[G, pos] >= cov[G - 1, pos])
    idx = cells[pos]
    t: FloatArray = t0 + idx.astype(np.float64) * float(step)
    gap_steps = session_gap / step
    new = np.concatenate([[True], np.diff(idx) - 1 >= gap_steps])
    n_unlocks = 0
    if unlocks:
        u = np.concatenate([b.start for b in unlocks])
        u = u[(u >= t0) & (u <= t0 + (cells[-1] + 1) * step)]
        n_unlocks = int(u.size)
        # an unlock after an inactive step starts a session (the phone was locked)
        k = np.searchsorted(idx, np.ceil((u + rel) / step - 1e-9).astype(np.int64))
        k = k[k < idx.size]
        after_gap = np.concatenate([[True], np.diff(idx) > 1])
        new[k[after_gap[k]]] = True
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
        uncategorised=uncategorised,
        activity_source=source,
        n_unlocks=n_unlocks,
        n_dropped=int(sum(b.n_dropped for b in buckets)),
        n_clipped=int(sum(b.n_clipped for b in buckets)),
    )
