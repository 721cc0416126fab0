"""ActivityWatch exports: full, single-bucket and CSV exports read into validated event columns."""

from __future__ import annotations

import csv
import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: The data keys kept from events. Titles and URLs are used for categorising only.
DATA_KEYS = ("app", "title", "url", "status")


class ActivityFormatError(ValueError):
    """An export that cannot be read; names the file, bucket, event index and field at fault."""

    def __init__(
        self,
        message: str,
        *,
        source: str = "",
        bucket: str | None = None,
        index: int | None = None,
        field_name: str | None = None,
    ) -> None:
        where = []
        if source:
            where.append(f"file {source}")
        if bucket is not None:
            where.append(f"bucket {bucket!r}")
        if index is not None:
            where.append(f"event {index}")
        if field_name is not None:
            where.append(f"field {field_name!r}")
        prefix = ", ".join(where)
        super().__init__(f"{prefix}: {message}" if prefix else message)
        self.source = source
        self.bucket = bucket
        self.index = index
        self.field_name = field_name


@dataclass(frozen=True, eq=False)
class Bucket:
    """One watcher's events as columns, sorted by start time.

    Attributes:
        id: the bucket id (e.g. ``aw-watcher-window_host``).
        type: ``currentwindow``, ``web.tab.current``, ``afkstatus`` or another watcher's type.
        hostname: the host the watcher ran on ("" when unknown).
        start: ``(E,)`` event starts, seconds since the Unix epoch (UTC).
        duration: ``(E,)`` durations in seconds (>= 0).
        utc_offset: ``(E,)`` the offset of each timestamp's zone from UTC, seconds.
        data: for each key of :data:`DATA_KEYS` the event has, an ``(E,)`` list of strings ("" when
            an event lacks it).
    """

    id: str
    type: str
    hostname: str
    start: FloatArray
    duration: FloatArray
    utc_offset: FloatArray
    data: dict[str, list[str]] = field(default_factory=dict)

    @property
    def n_events(self) -> int:
        return int(self.start.shape[0])

    @property
    def end(self) -> FloatArray:
        return self.start + self.duration


def parse_timestamps(
    values: Sequence[Any], *, source: str, bucket: str, offset: int = 0
) -> tuple[FloatArray, FloatArray]:
    """ISO 8601 timestamps with a zone -> ``(E,)`` epoch seconds and ``(E,)`` UTC offsets (s)."""
    try:
        parsed = [datetime.fromisoformat(v) for v in values]
    except (TypeError, ValueError):
        parsed = []
        for i, v in enumerate(values):
            try:
                parsed.append(datetime.fromisoformat(v))
            except (TypeError, ValueError):
                raise ActivityFormatError(
                    f"{v!r} is not an ISO 8601 timestamp",
                    source=source,
                    bucket=bucket,
                    index=offset + i,
                    field_name="timestamp",
                ) from None
    offsets = [d.utcoffset() for d in parsed]
    if any(o is None for o in offsets):
        i = next(i for i, o in enumerate(offsets) if o is None)
        raise ActivityFormatError(
            f"{values[i]!r} has no time zone (write e.g. +00:00 or Z)",
            source=source,
            bucket=bucket,
            index=offset + i,
            field_name="timestamp",
        )
    start = np.fromiter((d.timestamp() for d in parsed), dtype=np.float64, count=len(parsed))
    off = np.fromiter(
        (o.total_seconds() for o in offsets if o is not None), dtype=np.float64, count=len(parsed)
    )
    return start, off


def _durations(values: Sequence[Any], *, source: str, bucket: str) -> FloatArray:
    try:
        dur = np.array(values, dtype=np.float64)
    except (TypeError, ValueError):
        dur = np.full(len(values), np.nan)
        for i, v in enumerate(values):
            if isinstance(v, int | float) and not isinstance(v, bool):
                dur[i] = float(v)
            else:
                raise ActivityFormatError(
                    f"{v!r} is not a number of seconds",
                    source=source,
                    bucket=bucket,
                    index=i,
                    field_name="duration",
                ) from None
    bad = ~np.isfinite(dur) | (dur < 0)
    if bad.any():
        i = int(np.argmax(bad))
        raise ActivityFormatError(
            f"duration {values[i]!r} is negative or not finite",
            source=source,
            bucket=bucket,
            index=i,
            field_name="duration",
        )
    return dur


def bucket_from_events(
    bucket_id: str,
    btype: str,
    events: Sequence[Any],
    *,
    hostname: str = "",
    source: str = "",
) -> Bucket:
    """Validate a list of ActivityWatch event objects and store them as sorted columns."""
    if not isinstance(events, list):
        raise ActivityFormatError(
            "events must be a list", source=source, bucket=bucket_id, field_name="events"
        )
    try:  # fast path; on any failure the slow check below names the event and field
        stamps = [ev["timestamp"] for ev in events]
        raw_dur = [ev["duration"] for ev in events]
        datas = [ev["data"] for ev in events]
        keys = set().union(*datas) if datas else set()
    except (KeyError, TypeError):
        _find_bad_event(events, bucket_id, source)
        raise  # pragma: no cover - _find_bad_event always raises here
    if not all(type(d) is dict for d in datas):
        _find_bad_event(events, bucket_id, source)
    start, off = parse_timestamps(stamps, source=source, bucket=bucket_id)
    dur = _durations(raw_dur, source=source, bucket=bucket_id)
    data: dict[str, list[str]] = {}
    for key in DATA_KEYS:
        if key in keys:
            col = [d.get(key, "") for d in datas]
            if not all(type(v) is str for v in col):
                col = [_as_str(v) for v in col]
            data[key] = col
    return _sorted_bucket(bucket_id, btype, hostname, start, dur, off, data)


def _find_bad_event(events: Sequence[Any], bucket_id: str, source: str) -> None:
    for i, ev in enumerate(events):
        if not isinstance(ev, dict):
            raise ActivityFormatError(
                "event is not an object", source=source, bucket=bucket_id, index=i
            )
        for key in ("timestamp", "duration", "data"):
            if key not in ev:
                raise ActivityFormatError(
                    "missing", source=source, bucket=bucket_id, index=i, field_name=key
                )
        if not isinstance(ev["data"], dict):
            raise ActivityFormatError(
                "must be an object", source=source, bucket=bucket_id, index=i, field_name="data"
            )
    raise ActivityFormatError("malformed events", source=source, bucket=bucket_id)


def _as_str(v: Any) -> str:
    if v is None:
        return ""
    return v if isinstance(v, str) else str(v)


def _sorted_bucket(
    bucket_id: str,
    btype: str,
    hostname: str,
    start: FloatArray,
    dur: FloatArray,
    off: FloatArray,
    data: dict[str, list[str]],
) -> Bucket:
    order = np.argsort(start, kind="stable")
    if np.any(order[1:] != order[:-1] + 1):
        idx = order.tolist()
        data = {k: [v[i] for i in idx] for k, v in data.items()}
        start, dur, off = start[order], dur[order], off[order]
    return Bucket(bucket_id, btype, hostname, start, dur, off, data)


def buckets_from_json(obj: Any, *, source: str = "") -> list[Bucket]:
    """Buckets of a parsed export: ``{"buckets": {id: bucket}}`` (Python or Rust server) or one
    bucket object ``{"id": ..., "type": ..., "events": [...]}``."""
    if isinstance(obj, dict) and "buckets" in obj:
        raw = obj["buckets"]
        if isinstance(raw, list):  # some tools write a list of bucket objects
            items = [
                (str(b.get("id", i)) if isinstance(b, dict) else str(i), b)
                for i, b in enumerate(raw)
            ]
        elif isinstance(raw, dict):
            items = [(str(k), v) for k, v in raw.items()]
        else:
            raise ActivityFormatError(
                "'buckets' must be an object", source=source, field_name="buckets"
            )
    elif isinstance(obj, dict) and "events" in obj:
        items = [(str(obj.get("id", Path(source).stem if source else "bucket")), obj)]
    else:
        raise ActivityFormatError(
            "not an ActivityWatch export (expected {'buckets': {...}} or a bucket with 'events')",
            source=source,
        )
    out = []
    for bid, b in items:
        if not isinstance(b, dict):
            raise ActivityFormatError("bucket is not an object", source=source, bucket=bid)
        if "events" not in b:
            raise ActivityFormatError("missing", source=source, bucket=bid, field_name="events")
        btype = b.get("type")
        if not isinstance(btype, str):
            raise ActivityFormatError(
                "missing or not a string", source=source, bucket=bid, field_name="type"
            )
        out.append(
            bucket_from_events(
                str(b.get("id", bid)),
                btype,
                b["events"],
                hostname=_as_str(b.get("hostname")),
                source=source,
            )
        )
    if not out or all(b.n_events == 0 for b in out):
        raise ActivityFormatError("the export has no events", source=source)
    return out


def read_csv_bucket(path: str | os.PathLike[str]) -> Bucket:
    """One bucket from the web UI's CSV export (``timestamp, duration, <data keys>``).

    The bucket id is the file name's stem; its type is inferred from the columns (``app`` ->
    ``currentwindow``, ``url`` -> ``web.tab.current``, ``status`` -> ``afkstatus``).
    """
    path = Path(path)
    source = str(path)
    with open(path, newline="", encoding="utf-8") as fh:
        reader = csv.reader(fh)
        try:
            header = next(reader)
        except StopIteration:
            raise ActivityFormatError("the CSV file is empty", source=source) from None
        header = [h.strip() for h in header]
        rows = list(reader)
    bid = path.stem
    for key in ("timestamp", "duration"):
        if key not in header:
            raise ActivityFormatError("missing column", source=source, bucket=bid, field_name=key)
    if not rows:
        raise ActivityFormatError("the export has no events", source=source, bucket=bid)
    cols = {h: j for j, h in enumerate(header)}
    width = len(header)
    for i, r in enumerate(rows):
        if len(r) != width:
            raise ActivityFormatError(
                f"row has {len(r)} fields; the header has {width}",
                source=source,
                bucket=bid,
                index=i,
            )
    start, off = parse_timestamps([r[cols["timestamp"]] for r in rows], source=source, bucket=bid)
    raw_dur = []
    for i, r in enumerate(rows):
        try:
            raw_dur.append(float(r[cols["duration"]]))
        except ValueError:
            raise ActivityFormatError(
                f"{r[cols['duration']]!r} is not a number",
                source=source,
                bucket=bid,
                index=i,
                field_name="duration",
            ) from None
    dur = _durations(raw_dur, source=source, bucket=bid)
    data = {k: [r[cols[k]] for r in rows] for k in DATA_KEYS if k in cols}
    if "app" in cols:
        btype = "currentwindow"
    elif "url" in cols:
        btype = "web.tab.current"
    elif "status" in cols:
        btype = "afkstatus"
    else:
        btype = "unknown"
    return _sorted_bucket(bid, btype, "", start, dur, off, data)


def load_export(paths: str | os.PathLike[str] | Sequence[str | os.PathLike[str]]) -> list[Bucket]:
    """Read one or more export files (JSON full or single-bucket exports, or CSV bucket exports)."""
    if isinstance(paths, str | os.PathLike):
        paths = [paths]
    buckets: list[Bucket] = []
    for p in paths:
        path = Path(p)
        if not path.is_file():
            raise ActivityFormatError("no such file", source=str(path))
        if path.suffix.lower() == ".csv":
            buckets.append(read_csv_bucket(path))
            continue
        try:
            with open(path, encoding="utf-8") as fh:
                obj = json.load(fh)
        except json.JSONDecodeError as e:
            raise ActivityFormatError(
                f"malformed JSON at line {e.lineno}, column {e.colno}: {e.msg}", source=str(path)
            ) from None
        except UnicodeDecodeError as e:
            raise ActivityFormatError(f"not UTF-8 text: {e}", source=str(path)) from None
        buckets.extend(buckets_from_json(obj, source=str(path)))
        del obj
    if not buckets or all(b.n_events == 0 for b in buckets):
        raise ActivityFormatError("the export has no events", source=", ".join(map(str, paths)))
    return buckets


def format_timestamp(t: float, utc_offset: float) -> str:
    """Epoch seconds -> ISO 8601 with the given offset (seconds), microsecond precision."""
    from datetime import timedelta, timezone

    tz = timezone(timedelta(seconds=utc_offset))
    return datetime.fromtimestamp(t, tz).isoformat()


def events_to_json(
    bucket_id: str,
    btype: str,
    start: Sequence[float],
    duration: Sequence[float],
    data: Sequence[Mapping[str, Any]],
    *,
    hostname: str,
    utc_offset: float,
    client: str,
    rust: bool = False,
) -> dict[str, Any]:
    """One bucket object as the ActivityWatch server exports it (newest event first)."""
    n = len(start)
    events: list[dict[str, Any]] = []
    for j in range(n - 1, -1, -1):
        ev: dict[str, Any] = {
            "timestamp": format_timestamp(float(start[j]), utc_offset),
            "duration": round(float(duration[j]), 3),
            "data": dict(data[j]),
        }
        if rust:
            ev = {"id": j + 1, **ev}
        events.append(ev)
    created = format_timestamp(float(start[0]) if n else 0.0, utc_offset)
    b: dict[str, Any] = {
        "id": bucket_id,
        "type": btype,
        "client": client,
        "hostname": hostname,
        "created": created,
        "events": events,
    }
    if rust:
        b.update({"name": None, "data": {}, "metadata": {"start": None, "end": None}})
    else:
        b["name"] = None
    if not math.isfinite(utc_offset):
        raise ValueError("utc_offset must be finite")
    return b
