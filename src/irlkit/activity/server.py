"""Buckets read from a running ActivityWatch server over its REST API, streamed by time range.

Plain HTTP (the standard library's :mod:`urllib`) rather than ``aw-client``: reading needs three
GET endpoints (``/api/0/buckets/``, ``.../events/count`` and ``.../events?start=&end=``), and
``aw-client`` would bring ``requests``, ``aw-core`` and its database and schema libraries into
the runtime dependencies for them. (The tests fill a real ``aw-server`` through ``aw-client``.)

Each bucket is read backwards in windows of :data:`WINDOW_DAYS` days, every response parsed as
it streams (:mod:`irlkit.activity.reader`), so memory holds the columns plus one window. The
server trims events to a window's bounds; so that no event is cut in two, a window keeps only
events that start after its lower bound, and the next window reaches up to the latest end of
the events it left for it (events longer than 0.9 windows, 6.3 days by default, are cut). Reading
stops when the bucket's event count is reached or the window passes the reader's earliest
timestamp (:data:`~irlkit.activity.timestamps.EARLIEST`).
"""

from __future__ import annotations

import json
import urllib.error
import urllib.parse
import urllib.request
from datetime import UTC, datetime
from typing import Any

import ijson
import numpy as np

from irlkit.activity.buckets import ActivityFormatError, Bucket, FloatArray, TextColumn
from irlkit.activity.files import check_window_events
from irlkit.activity.reader import make_bucket, read_events
from irlkit.activity.timestamps import EARLIEST

__all__ = ["WINDOW_DAYS", "ActivityServerError", "read_server"]

#: Days of events asked for per request.
WINDOW_DAYS = 7.0


class ActivityServerError(ValueError):
    """An ActivityWatch server that cannot be read (names the URL and what failed)."""


def _stamp(t: float) -> str:
    """Epoch seconds (whole milliseconds) as the ISO 8601 UTC timestamp the API takes."""
    ms = round(t * 1000.0)
    return (
        datetime.fromtimestamp(ms // 1000, UTC).replace(microsecond=(ms % 1000) * 1000).isoformat()
    )


class _Client:
    def __init__(self, url: str, timeout: float) -> None:
        parts = urllib.parse.urlsplit(url)
        if parts.scheme not in ("http", "https") or not parts.netloc:
            raise ActivityServerError(
                f"{url!r} is not an http:// or https:// URL (e.g. http://localhost:5600)"
            )
        self.url = url.rstrip("/")
        self.timeout = timeout

    def open(self, path: str, **params: str) -> Any:
        query = urllib.parse.urlencode(params)
        full = f"{self.url}/api/0/{path}" + (f"?{query}" if query else "")
        try:
            return urllib.request.urlopen(full, timeout=self.timeout)
        except urllib.error.HTTPError as e:
            raise ActivityServerError(
                f"{self.url}: GET /api/0/{path} answered {e.code} {e.reason}"
            ) from None
        except (urllib.error.URLError, OSError) as e:
            reason = getattr(e, "reason", e)
            raise ActivityServerError(
                f"{self.url}: no ActivityWatch server answers ({reason}); is it running?"
            ) from None

    def json(self, path: str, **params: str) -> Any:
        with self.open(path, **params) as resp:
            try:
                return json.load(resp)
            except (ValueError, UnicodeDecodeError) as e:
                raise ActivityServerError(f"{self.url}: /api/0/{path} is not JSON ({e})") from None


def _window(
    client: _Client, bid: str, lo: float, hi: float | None
) -> tuple[FloatArray, FloatArray, FloatArray, dict[str, TextColumn]]:
    params = {"start": _stamp(lo)}
    if hi is not None:
        params["end"] = _stamp(hi)
    path = f"buckets/{urllib.parse.quote(bid, safe='')}/events"
    source = f"{client.url}/api/0/{path}"
    with client.open(path, **params) as resp:
        tokens = ijson.basic_parse(resp, use_float=True)
        try:
            if next(tokens)[0] != "start_array":
                raise ActivityFormatError("expected a list of events", source=source, bucket=bid)
            start, dur, off, data = read_events(tokens, bid, source).finish()
        except ijson.JSONError as e:
            raise ActivityServerError(f"{source}: malformed JSON ({e})") from None
    return start, dur, off, data


def _concat(parts: list[dict[str, TextColumn]], sizes: list[int]) -> dict[str, TextColumn]:
    """Join windows' text columns, each with its own table, into one table per key."""
    keys = sorted({k for p in parts for k in p})
    out: dict[str, TextColumn] = {}
    for k in keys:
        table: dict[str, int] = {"": 0}
        codes = []
        for p, n in zip(parts, sizes, strict=True):
            col = p.get(k)
            if col is None:
                codes.append(np.zeros(n, dtype=np.int32))
                continue
            remap = np.array([table.setdefault(v, len(table)) for v in col.values], dtype=np.int32)
            codes.append(remap[col.codes])
        out[k] = TextColumn(np.concatenate(codes) if codes else np.zeros(0, np.int32), tuple(table))
    return out


def _read_bucket(client: _Client, bid: str, meta: dict[str, Any], window: float) -> Bucket:
    path = f"buckets/{urllib.parse.quote(bid, safe='')}/events/count"
    total = int(client.json(path))
    starts: list[FloatArray] = []
    durs: list[FloatArray] = []
    offs: list[FloatArray] = []
    datas: list[dict[str, TextColumn]] = []
    sizes: list[int] = []
    got = 0
    hi: float | None = None  # the window's upper bound (None: open)
    lo_keep: float | None = None  # keep events starting at or before this (the last lower bound)
    top = 0.0
    if total:
        newest = client.json(f"buckets/{urllib.parse.quote(bid, safe='')}/events", limit="1")
        try:
            ev = newest[0]
            top = datetime.fromisoformat(ev["timestamp"]).timestamp() + float(ev["duration"]) + 1.0
        except (LookupError, TypeError, ValueError, OverflowError):
            raise ActivityServerError(
                f"{client.url}: bucket {bid!r}: the newest event is not readable"
            ) from None
    while got < total:
        if hi is not None:
            top = hi
        lo = round((top - window) * 1000.0) / 1000.0
        s, d, o, data = _window(client, bid, lo, hi)
        keep = s > lo if lo_keep is None else (s > lo) & (s <= lo_keep)
        if lo <= EARLIEST:
            keep = np.ones(s.shape, dtype=bool) if lo_keep is None else s <= lo_keep
        left = ~keep & (s <= lo + 1e-3)  # cut at lo: their true ends bound the next window
        idx = np.flatnonzero(keep)
        starts.append(s[idx])
        durs.append(d[idx])
        offs.append(o[idx])
        datas.append({k: v.take(idx) for k, v in data.items()})
        sizes.append(idx.size)
        got += idx.size
        if lo <= EARLIEST:
            break
        ends = s[left] + d[left]
        # (events longer than 0.9 windows are cut, so that every window moves on)
        hi = min(max(lo, float(ends.max())), lo + 0.9 * window) if ends.size else lo
        lo_keep = lo
    start = np.concatenate(starts) if starts else np.zeros(0)
    dur = np.concatenate(durs) if durs else np.zeros(0)
    off = np.concatenate(offs) if offs else np.zeros(0)
    btype = meta.get("type")
    if not isinstance(btype, str):
        raise ActivityServerError(f"{client.url}: bucket {bid!r} has no type")
    host = meta.get("hostname")
    return make_bucket(
        bid, btype, host if isinstance(host, str) else "", start, dur, off, _concat(datas, sizes)
    )


def read_server(
    url: str,
    *,
    window_days: float = WINDOW_DAYS,
    timeout: float = 30.0,
) -> list[Bucket]:
    """All buckets of the ActivityWatch server at ``url`` (e.g. ``http://localhost:5600``)."""
    if not window_days > 0:
        raise ValueError(f"window_days must be positive; got {window_days}")
    client = _Client(url, timeout)
    meta = client.json("buckets/")
    if not isinstance(meta, dict):
        raise ActivityServerError(f"{client.url}: /api/0/buckets/ is not an object of buckets")
    buckets = [
        _read_bucket(client, str(bid), m if isinstance(m, dict) else {}, window_days * 86_400.0)
        for bid, m in sorted(meta.items())
    ]
    if not buckets or all(b.n_events == 0 for b in buckets):
        raise ActivityServerError(f"{client.url}: the server has no events")
    check_window_events(buckets, client.url)
    return buckets
