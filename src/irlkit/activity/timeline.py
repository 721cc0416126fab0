"""The activity timeline: one analysis group per time step, AFK removed, split into sessions.

Construction (all vectorised over events and steps):

1. Window events (``currentwindow``) are categorised by their app and title, web events
   (``web.tab.current``) by their title and URL, with ActivityWatch-style rules; categories map
   to groups (:class:`~irlkit.activity.categories.GroupMap`).
2. Time is cut into steps of ``step`` seconds (aligned to multiples of ``step`` since the epoch).
   For each step and group the overlap in seconds is added up over the (event, step) pairs,
   device by device (:mod:`irlkit.activity.devices`: buckets belong to the device of their
   hostname).
3. Web events are placed inside the windows of the browser that reports them: in each step,
   that browser's window time is shared among groups in proportion to the web events' time in
   that step (when a step has no web events, the browser window's own title decides); a web
   page is never counted while another window is in front.
4. A device's window time counts where its AFK events ("afk") or screen state ("off",
   "locked") cover less than half the step; a step is active when the counted window time
   covers at least half of it. Its group is the group with the most time, its device the one
   with the most window time. Inactive steps are removed.
5. Sessions: a gap of at least ``session_gap`` seconds between active steps starts a new session;
   shorter gaps are dropped (the stretch continues across them).
6. Local time: each step's hour and day come from the person's :class:`LocalClock` (a time zone
   with daylight saving, and the hour days start, 04:00 by default as in ActivityWatch), not
   from the zones written in the timestamps (servers write UTC).

Titles and URLs are read only for categorising, once per distinct string (pair); a
:class:`Timeline` holds no text but group names.
"""

from __future__ import annotations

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
from irlkit.activity.devices import SCREEN_TYPE, UNLOCK_TYPE, Device, StepLayout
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
    #: ``(N,)`` the device in front at each step (the one with the most window time there),
    #: an index into ``devices`` (None: not known, a timeline made by hand).
    device: IntArray | None = None
    devices: tuple[Device, ...] = ()

    @property
    def minutes_by_device(self) -> FloatArray:
        """``(D,)`` active minutes with each device in front."""
        if self.device is None:
            return np.zeros(len(self.devices))
        counts = np.bincount(self.device, minlength=len(self.devices))
        return counts.astype(np.float64) * self.step / 60.0

    @property
    def minutes_without_afk(self) -> float:
        """Active minutes on devices with neither AFK nor screen-state data (all their
        foreground time counted as active)."""
        if self.device is None or not self.devices:
            return self.n_steps * self.step / 60.0 if self.all_foreground_active else 0.0
        none = np.array([d.source == "foreground" for d in self.devices])
        return float(self.minutes_by_device[none].sum())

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
        """True when no device of the input has AFK or screen-state data (phones): all
        foreground time is then counted as active (:attr:`minutes_without_afk` counts the
        minutes of the devices without when only some have none)."""
        if self.devices:
            return all(d.source == "foreground" for d in self.devices)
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
    windows = _checked_windows(buckets)
    w_start = np.concatenate([b.start for b in windows])
    w_end = np.concatenate([b.end for b in windows])
    t0 = float(np.floor(w_start.min() / step) * step)
    cells = _touched_cells(w_start - t0, w_end - t0, step)  # (C,) step numbers from t0
    layout = StepLayout(buckets, t0 + cells.astype(np.float64) * float(step), step, browser_regex)
    # lanes 0..G-1: the groups' rule-matched time; lane G: time matching no rule (group Other)
    lanes = {id(b): _lanes(b, rules, gmap) for b in buckets if _has_lanes(b)}
    cov, device_time = layout.cover(lambda b: lanes[id(b)], G + 1)

    active = cov.sum(axis=0) >= 0.5 * step
    pos = np.flatnonzero(active)
    if pos.size == 0:
        raise ActivityFormatError("no active time: every step is AFK or has no window events")
    group_cov = cov[:G].copy()
    group_cov[G - 1] += cov[G]  # time matching no rule belongs to Other
    group = np.argmax(group_cov[:, pos], axis=0).astype(np.int64)
    uncategorised = (group == G - 1) & (cov[G, pos] >= cov[G - 1, pos])
    idx = cells[pos]
    t: FloatArray = t0 + idx.astype(np.float64) * float(step)
    unlocks = [b for b in buckets if b.type == UNLOCK_TYPE]
    end = t0 + (cells[-1] + 1) * step
    session, n_unlocks = _sessions(idx, unlocks, t0, end, step, session_gap)
    types = {b.type for b in buckets if b.n_events}
    source = "afk" if "afkstatus" in types else "screen" if SCREEN_TYPE in types else "foreground"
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
        device=np.argmax(device_time[:, pos], axis=0).astype(np.int64),
        devices=layout.devices,
    )


def _checked_windows(buckets: Sequence[Bucket]) -> list[Bucket]:
    """The window buckets with events, after checking that the buckets can be read: some
    window events, each with its app, and a status for every AFK bucket."""
    windows = [b for b in buckets if b.type == "currentwindow" and b.n_events]
    if not windows:
        ids = ", ".join(b.id for b in buckets) or "none"
        raise ActivityFormatError(
            f"no window events (a bucket of type 'currentwindow'); buckets: {ids}"
        )
    for b in windows:
        if "app" not in b.data:
            raise ActivityFormatError("no event has it", bucket=b.id, field_name="app")
    for b in buckets:
        if b.type == "afkstatus" and b.n_events and "status" not in b.data:
            raise ActivityFormatError("no event has it", bucket=b.id, field_name="status")
    return windows


def _has_lanes(b: Bucket) -> bool:
    return b.n_events > 0 and (b.type == "currentwindow" or b.type.startswith("web.tab"))


#: The strings a window event and a web event are categorised by.
WINDOW_KEYS = ("app", "title", "package")
WEB_KEYS = ("title", "url")


def _lanes(b: Bucket, rules: Sequence[CategoryRule], gmap: GroupMap) -> IntArray:
    """``(E,)`` each event's lane: its group, or ``G`` when no rule matched it."""
    keys = WINDOW_KEYS if b.type == "currentwindow" else WEB_KEYS
    group, unmatched = _event_categories(b, keys, rules, gmap)
    return np.where(unmatched, len(gmap.names), group).astype(np.int64)


def _sessions(
    idx: IntArray,
    unlocks: Sequence[Bucket],
    t0: float,
    end: float,
    step: float,
    session_gap: float,
) -> tuple[IntArray, int]:
    """``(N,)`` the session of each active step (step numbers ``idx`` from ``t0``) and the
    unlocks from ``t0`` to ``end`` counted: a gap of ``session_gap`` seconds, or an unlock
    after an inactive step, starts a session."""
    new = np.concatenate([[True], np.diff(idx) - 1 >= session_gap / step])
    n_unlocks = 0
    if unlocks:
        u = np.concatenate([b.start for b in unlocks])
        u = u[(u >= t0) & (u <= end)]
        n_unlocks = int(u.size)
        # an unlock after an inactive step starts a session (the phone was locked)
        k = np.searchsorted(idx, np.ceil((u - t0) / step - 1e-9).astype(np.int64))
        k = k[k < idx.size]
        after_gap = np.concatenate([[True], np.diff(idx) > 1])
        new[k[after_gap[k]]] = True
    return (np.cumsum(new) - 1).astype(np.int64), n_unlocks
