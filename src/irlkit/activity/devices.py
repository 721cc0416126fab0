"""Which device each bucket belongs to, and the seconds its events give each step, device by
device.

A window bucket (``currentwindow``) names a device by its ``hostname``. Every other bucket (web,
AFK, screen state) belongs to the device of its hostname or, when no window bucket has that
hostname (the web watcher writes ``unknown``; CSV files have none), to every device (a web
bucket: to the devices showing its browser). On each device:

- its AFK and screen-state buckets say when it is away: in a step where it is away for at least
  half the step, its window time does not count (another device may still be in use);
- web events count only inside the windows of the browser that reports them: a web bucket whose
  id names a browser (``aw-watcher-web-firefox``) is paired with that browser's windows (with
  all browser windows when the device has none of that browser), one naming none with all
  browser windows. In each step a browser's window time is shared among the web events' lanes
  in proportion to their time in the step; where it has none, the window's own title decides.
  So a web page is never counted while another window is in front, or while the device is away.

Events are given *lanes* by the caller (a group, or an app or domain name); :class:`StepLayout`
adds each event's overlap with each step (vectorised over the (event, step) pairs) to its lane.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from irlkit._arrays import FloatArray, IntArray
from irlkit.activity.buckets import Bucket

__all__ = ["SCREEN_TYPE", "UNLOCK_TYPE", "Device", "StepLayout", "away_events"]

#: The Android app's screen-state bucket type (``screen``, ``keyguard``) and its unlocks.
SCREEN_TYPE = "os.screen.state"
UNLOCK_TYPE = "os.lockscreen.unlocks"


@dataclass(frozen=True)
class Device:
    """One device of the input: its ``name`` (the buckets' hostname, "" when they name none),
    the ``buckets`` read as its own (ids, sorted; window buckets first), and ``source``, what tells
    its idle time: ``afk`` (an AFK bucket), ``screen`` (the phone's screen state) or
    ``foreground`` (nothing: all its foreground time counts as active)."""

    name: str
    buckets: tuple[str, ...]
    source: str

    @property
    def label(self) -> str:
        """The name as said in reports."""
        return self.name or "(no hostname)"


def away_events(b: Bucket) -> np.ndarray:
    """``(E,)`` which events of an AFK or screen-state bucket say the device is away."""
    away = np.zeros(b.n_events, dtype=bool)
    if b.type == "afkstatus":
        status = b.data["status"]
        return np.asarray(status.lookup(np.array([s == "afk" for s in status.values])))
    screen, keyguard = b.data.get("screen"), b.data.get("keyguard")
    if screen is not None:
        away |= screen.lookup(np.array([v == "non-interactive" for v in screen.values]))
    if keyguard is not None:
        away |= keyguard.lookup(np.array([v == "shown" for v in keyguard.values]))
    return away


def _pairs(
    start: FloatArray, end: FloatArray, left: FloatArray, step: float
) -> tuple[IntArray, IntArray, FloatArray]:
    """Every (event, cell) pair that overlaps, with its overlap in seconds: events
    ``[start, end)``, cells ``[left, left + step)`` (sorted, disjoint)."""
    lo = np.searchsorted(left, start - step, side="right")
    hi = np.searchsorted(left, end, side="left")
    n = np.maximum(hi - lo, 0)
    event = np.repeat(np.arange(start.size), n)
    first = np.cumsum(n) - n
    cell = lo[event] + (np.arange(event.size) - first[event])
    c_left = left[cell]
    overlap = np.minimum(end[event], c_left + step) - np.maximum(start[event], c_left)
    return event, cell.astype(np.int64), np.maximum(overlap, 0.0)


@dataclass
class _Part:
    """One device's window events and what weighs each (event, cell) pair of them."""

    windows: list[Bucket]
    webs: list[tuple[Bucket, list[int]]]  # each web bucket with the browser keys it fills
    ok: FloatArray  # (C,) 1 where the device is not away
    web_factor: dict[int, FloatArray]  # key -> (C,) browser time / web time (0: no web)
    own: dict[int, FloatArray]  # key -> (C,) 1 where the browser's windows have no web events
    keys: list[IntArray]  # per window bucket: (E,) browser key, -1 for other apps


def _browsers(browser: re.Pattern[str], windows: list[Bucket]) -> set[str]:
    """The browsers (matched names, lower case) among the apps of ``windows``."""
    return {
        hit[0].lower() for b in windows for a in b.data["app"].values if (hit := browser.search(a))
    }


def _owners(
    b: Bucket, names: list[str], browsers: dict[str, set[str]], browser: re.Pattern[str]
) -> list[str]:
    """The devices a web, AFK or screen bucket belongs to: the one of its hostname; else (the
    web watcher's ``unknown``, none in CSV) every device, or for a web bucket the devices that
    show its browser (any browser when its id names none or no device shows it)."""
    if b.hostname in names:
        return [b.hostname]
    if not b.type.startswith("web.tab"):
        return names
    hit = browser.search(b.id.split("_")[0])
    named = [n for n in names if hit is not None and hit[0].lower() in browsers[n]]
    return named or [n for n in names if browsers[n]] or names


class StepLayout:
    """The devices of ``buckets`` and their weights on the cells ``[left, left + step)``
    (sorted, disjoint; epoch seconds): what :meth:`cover` needs, computed once."""

    def __init__(
        self, buckets: Sequence[Bucket], left: FloatArray, step: float, browser_regex: str
    ) -> None:
        self.left = np.asarray(left, dtype=np.float64)
        self.step = float(step)
        browser = re.compile(browser_regex, re.IGNORECASE)
        windows = [b for b in buckets if b.type == "currentwindow" and b.n_events]
        # sorted, as the buckets' ids: the same devices whatever order a file or server lists
        names = sorted({b.hostname for b in windows}, key=lambda n: (n.lower(), n))
        browsers = {n: _browsers(browser, [b for b in windows if b.hostname == n]) for n in names}
        own: dict[str, list[Bucket]] = {n: [] for n in names}
        for b in buckets:
            if not b.n_events or not (
                b.type.startswith("web.tab") or b.type in ("afkstatus", SCREEN_TYPE)
            ):
                continue
            for n in _owners(b, names, browsers, browser):
                own[n].append(b)
        devices: list[Device] = []
        self._parts: list[_Part] = []
        for name in names:
            own_w = [b for b in windows if b.hostname == name]
            types = {b.type for b in own[name]}
            source = "afk" if "afkstatus" in types else "screen" if SCREEN_TYPE in types else None
            ids = tuple(sorted(b.id for b in own_w) + sorted(b.id for b in own[name]))
            devices.append(Device(name, ids, source or "foreground"))
            self._parts.append(self._part(own_w, own[name], browser))
        self.devices = tuple(devices)

    def _part(self, windows: list[Bucket], own: list[Bucket], browser: re.Pattern[str]) -> _Part:
        C, step = self.left.size, self.step
        away = np.zeros(C)
        for b in (b for b in own if not b.type.startswith("web.tab")):
            m = away_events(b)
            away += self._sum(b.start[m], b.end[m])
        found: dict[str, int] = {}

        def key(text: str) -> int:
            hit = browser.search(text)
            return -1 if hit is None else found.setdefault(hit[0].lower(), len(found))

        keys = [
            b.data["app"].lookup(np.array([key(a) for a in b.data["app"].values])) for b in windows
        ]
        present = sorted({int(k) for ks in keys for k in np.unique(ks) if k >= 0})
        webs = []
        for b in (b for b in own if b.type.startswith("web.tab")):
            hit = browser.search(b.id.split("_")[0])
            named = None if hit is None else found.get(hit[0].lower())
            webs.append((b, [named] if named in present else present))
        factor, no_web = {}, {}
        for k in present:
            own_time = sum(
                (
                    self._sum(w.start[ks == k], w.end[ks == k])
                    for w, ks in zip(windows, keys, strict=True)
                ),
                np.zeros(C),
            )
            web_time = sum((self._sum(b.start, b.end) for b, ks in webs if k in ks), np.zeros(C))
            factor[k] = np.divide(own_time, web_time, out=np.zeros(C), where=web_time > 0)
            no_web[k] = (web_time <= 0).astype(np.float64)
        ok = (away < 0.5 * step).astype(np.float64)
        return _Part(windows, webs, ok, factor, no_web, keys)

    def _sum(self, start: FloatArray, end: FloatArray) -> FloatArray:
        """``(C,)`` seconds of the events ``[start, end)`` in each cell."""
        _, cell, overlap = _pairs(start, end, self.left, self.step)
        return np.bincount(cell, weights=overlap, minlength=self.left.size).astype(np.float64)

    def _weighted(
        self, lane_of: Callable[[Bucket], IntArray]
    ) -> tuple[IntArray, IntArray, FloatArray, IntArray]:
        """``(lane, cell, seconds, device)`` of every (event, cell) pair with a lane >= 0."""
        out: list[tuple[IntArray, IntArray, FloatArray, int]] = []
        for d, part in enumerate(self._parts):
            for b, ks in zip(part.windows, part.keys, strict=True):
                lane = lane_of(b)
                ev, cell, sec = _pairs(b.start, b.end, self.left, self.step)
                k = ks[ev]
                own = np.ones(cell.size)  # other apps' windows count as they are
                for key, flag in part.own.items():
                    at = k == key
                    own[at] = flag[cell[at]]
                out.append((lane[ev], cell, sec * part.ok[cell] * own, d))
            for b, targets in part.webs:
                lane = lane_of(b)
                ev, cell, sec = _pairs(b.start, b.end, self.left, self.step)
                f = sum((part.web_factor[k][cell] for k in targets), np.zeros(cell.size))
                out.append((lane[ev], cell, sec * part.ok[cell] * f, d))
        if not out:
            e = np.zeros(0, dtype=np.int64)
            return e, e, np.zeros(0), e
        lane = np.concatenate([o[0] for o in out]).astype(np.int64)
        cell = np.concatenate([o[1] for o in out])
        sec = np.concatenate([o[2] for o in out])
        dev = np.concatenate([np.full(o[1].size, o[3], dtype=np.int64) for o in out])
        keep = lane >= 0
        return lane[keep], cell[keep], sec[keep], dev[keep]

    def cover(
        self, lane_of: Callable[[Bucket], IntArray], n_lanes: int
    ) -> tuple[FloatArray, FloatArray]:
        """``(n_lanes, C)`` seconds of each lane in each cell, and ``(D, C)`` of each device
        (its window time where it is not away), from ``lane_of(bucket)``: an ``(E,)`` lane per
        event of a window or web bucket (-1: left out)."""
        lane, cell, sec, dev = self._weighted(lane_of)
        C, D = self.left.size, len(self._parts)
        by_lane = np.bincount(lane * C + cell, weights=sec, minlength=n_lanes * C)
        by_dev = np.bincount(dev * C + cell, weights=sec, minlength=D * C)
        return (
            by_lane.astype(np.float64).reshape(n_lanes, C),
            by_dev.astype(np.float64).reshape(D, C),
        )

    def totals(
        self, lane_of: Callable[[Bucket], IntArray], n_lanes: int, cell_weight: FloatArray
    ) -> FloatArray:
        """``(n_lanes,)`` the sum over cells of each lane's seconds times ``cell_weight``
        (memory by the events, not lanes times cells)."""
        lane, cell, sec, _ = self._weighted(lane_of)
        out = np.bincount(lane, weights=sec * cell_weight[cell], minlength=n_lanes)
        return out.astype(np.float64)
