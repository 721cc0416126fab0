"""The token-stream reader of ActivityWatch JSON: events validated into columns a chunk at a time.

One reader serves files (ijson's ``basic_parse`` tokens, :mod:`irlkit.activity.files`), parsed
objects (:func:`buckets_from_json`, via :func:`tokens_of`) and the server's responses
(:mod:`irlkit.activity.server`). Events are read :data:`CHUNK_EVENTS` at a time, their
timestamps parsed per chunk (vectorised), and each data key kept as ``int32`` codes into a table
of its distinct strings (:class:`~irlkit.activity.buckets.TextColumn`).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import ijson
import numpy as np

from irlkit.activity.buckets import (
    DATA_KEYS,
    ActivityFormatError,
    Bucket,
    CodeArray,
    FloatArray,
    TextColumn,
)
from irlkit.activity.timestamps import (
    as_str,
    check_durations,
    parse_timestamps,
    sane_events,
    short_repr,
)

__all__ = [
    "CHUNK_EVENTS",
    "Token",
    "bucket_from_events",
    "buckets_from_json",
    "make_bucket",
    "read_document",
    "read_events",
    "tokens_of",
]

#: Events converted to arrays at a time (timestamps, durations and string codes).
CHUNK_EVENTS = 65_536

_DATA_KEYSET = frozenset(DATA_KEYS)
_STARTS = frozenset(("start_map", "start_array"))
_ENDS = frozenset(("end_map", "end_array"))
_MISSING: Any = object()

#: A parser token as ijson's ``basic_parse`` yields it: ``(event, value)``.
Token = tuple[str, Any]


class _EventColumns:
    """One bucket's events, validated and converted to arrays a chunk at a time.

    The current chunk is ``stamps`` and ``durations`` (raw values) and, per data key,
    ``current[key] = (codes, table)``: a list of :data:`CHUNK_EVENTS` codes (0 = "") and the
    key's string -> code table, shared by all chunks.
    """

    def __init__(self, label: str, source: str) -> None:
        self.label = label
        self.source = source
        self.n_done = 0
        self.sizes: list[int] = []
        self.starts: list[FloatArray] = []
        self.offsets: list[FloatArray] = []
        self.durs: list[FloatArray] = []
        self.codes: dict[str, list[CodeArray]] = {}
        self.tables: dict[str, dict[str, int]] = {}
        self.stamps: list[Any] = []
        self.durations: list[float] = []
        self.current: dict[str, tuple[list[int], dict[str, int]]] = {}

    def new_key(self, key: str) -> tuple[list[int], dict[str, int]]:
        table: dict[str, int] = {"": 0}
        self.tables[key] = table
        self.codes[key] = [np.zeros(s, dtype=np.int32) for s in self.sizes]
        entry = ([0] * CHUNK_EVENTS, table)
        self.current[key] = entry
        return entry

    def flush(self) -> None:
        n = len(self.stamps)
        if n == 0:
            return
        start, off = parse_timestamps(
            self.stamps, source=self.source, bucket=self.label, offset=self.n_done
        )
        dur = np.array(self.durations, dtype=np.float64)
        check_durations(dur, source=self.source, bucket=self.label, offset=self.n_done)
        self.starts.append(start)
        self.offsets.append(off)
        self.durs.append(dur)
        for key, (codes, table) in self.current.items():
            self.codes[key].append(np.array(codes[:n], dtype=np.int32))
            self.current[key] = ([0] * CHUNK_EVENTS, table)
        self.sizes.append(n)
        self.n_done += n
        self.stamps.clear()
        self.durations.clear()

    def finish(self) -> tuple[FloatArray, FloatArray, FloatArray, dict[str, TextColumn]]:
        self.flush()

        def cat(parts: list[Any], dtype: type) -> Any:
            out = np.concatenate(parts) if parts else np.zeros(0, dtype=dtype)
            parts.clear()
            return out

        start = cat(self.starts, np.float64)
        off = cat(self.offsets, np.float64)
        dur = cat(self.durs, np.float64)
        data = {
            k: TextColumn(cat(self.codes[k], np.int32), tuple(self.tables[k]))
            for k in DATA_KEYS
            if k in self.tables
        }
        return start, dur, off, data


def make_bucket(
    bucket_id: str,
    btype: str,
    hostname: str,
    start: FloatArray,
    dur: FloatArray,
    off: FloatArray,
    data: dict[str, TextColumn],
) -> Bucket:
    """A :class:`Bucket` of validated columns: events outside the sane window dropped, long
    durations cut (:mod:`irlkit.activity.timestamps`), sorted by start."""
    keep, dur, n_dropped, n_clipped = sane_events(start, dur)
    if n_dropped:
        idx = np.flatnonzero(keep)
        data = {k: v.take(idx) for k, v in data.items()}
        start, dur, off = start[idx], dur[idx], off[idx]
    order = np.argsort(start, kind="stable")
    if np.any(order[1:] != order[:-1] + 1):
        data = {k: v.take(order) for k, v in data.items()}
        start, dur, off = start[order], dur[order], off[order]
    return Bucket(bucket_id, btype, hostname, start, dur, off, data, n_dropped, n_clipped)


# --- the token-stream reader (files via ijson, parsed objects via _tokens) --------------------


def _skip(it: Iterator[Token], event: str) -> None:
    """Consume the rest of a value whose first token was ``event``."""
    if event not in _STARTS:
        return
    depth = 1
    for ev, _ in it:
        if ev in _STARTS:
            depth += 1
        elif ev in _ENDS:
            depth -= 1
            if not depth:
                return


def _build(it: Iterator[Token], event: str, value: Any) -> Any:
    """The value whose first token was ``(event, value)`` (for small values only)."""
    if event not in _STARTS:
        return value
    builder = ijson.ObjectBuilder()
    builder.event(event, value)
    depth = 1
    for ev, val in it:
        builder.event(ev, val)
        if ev in _STARTS:
            depth += 1
        elif ev in _ENDS:
            depth -= 1
            if not depth:
                break
    return builder.value


def read_events(it: Iterator[Token], label: str, source: str) -> _EventColumns:
    """The events array after its ``start_array`` token, up to and including ``end_array``.

    The hot loop of loading: one pass over the tokens, strings interned as they come. (The
    ``for`` loops share the iterator; each ends at its container's end token.)
    """
    acc = _EventColumns(label, source)
    stamps, durations, current = acc.stamps, acc.durations, acc.current
    nxt = it.__next__
    i = j = 0  # event index in the bucket and in the chunk

    def fail(message: str, index: int, field_name: str | None = None) -> ActivityFormatError:
        return ActivityFormatError(
            message, source=source, bucket=label, index=index, field_name=field_name
        )

    for ev, val in it:
        if ev == "end_array":
            break
        if ev != "start_map":
            raise fail("event is not an object", i)
        ts = dur = _MISSING
        seen_data = False
        for ev, key in it:
            if ev == "end_map":
                break
            ev, val = nxt()
            if key == "timestamp":
                ts = val if ev == "string" else _build(it, ev, val)
            elif key == "duration":
                if ev != "number":
                    raise fail(
                        f"{short_repr(_build(it, ev, val))} is not a number of seconds",
                        i,
                        "duration",
                    )
                dur = val
            elif key == "data":
                if ev != "start_map":
                    _build(it, ev, val)
                    raise fail("must be an object", i, "data")
                if seen_data:  # a repeated "data": the last one counts, as with json.load
                    for codes, _ in current.values():
                        codes[j] = 0
                seen_data = True
                for ev, k in it:
                    if ev == "end_map":
                        break
                    ev, v = nxt()
                    entry = current.get(k)
                    if entry is None:
                        if k not in _DATA_KEYSET:
                            _skip(it, ev)
                            continue
                        entry = acc.new_key(k)
                    if ev != "string":
                        v = as_str(_build(it, ev, v))
                    codes, table = entry
                    c = table.get(v)
                    if c is None:
                        c = table[v] = len(table)
                    codes[j] = c
            else:
                _skip(it, ev)
        if ts is _MISSING:
            raise fail("missing", i, "timestamp")
        if dur is _MISSING:
            raise fail("missing", i, "duration")
        if not seen_data:
            raise fail("missing", i, "data")
        stamps.append(ts)
        durations.append(dur)
        i += 1
        j += 1
        if j == CHUNK_EVENTS:
            acc.flush()
            j = 0
    return acc


def _read_object(
    it: Iterator[Token], label: str, source: str, *, root: bool = False
) -> tuple[dict[str, Any], _EventColumns | None, list[Bucket] | None]:
    """A bucket object (or the root object) after its ``start_map`` token.

    Returns its ``id``/``type``/``hostname`` values, its events and (root only) the buckets of
    a ``"buckets"`` member. Other members are skipped.
    """
    meta: dict[str, Any] = {}
    events: _EventColumns | None = None
    buckets: list[Bucket] | None = None
    for ev, key in it:
        if ev == "end_map":
            break
        ev, val = next(it)
        if root and key == "buckets":
            buckets = _read_buckets(it, ev, source)
        elif key == "events" and buckets is None:
            where = str(meta["id"]) if "id" in meta else label
            if ev != "start_array":
                _build(it, ev, val)
                raise ActivityFormatError(
                    "events must be a list", source=source, bucket=where, field_name="events"
                )
            events = read_events(it, where, source)
        elif key in ("id", "type", "hostname"):
            meta[key] = _build(it, ev, val)
        else:
            _skip(it, ev)
    return meta, events, buckets


def _finish_bucket(
    meta: dict[str, Any], events: _EventColumns | None, label: str, source: str
) -> Bucket:
    where = str(meta["id"]) if "id" in meta else label
    if events is None:
        raise ActivityFormatError("missing", source=source, bucket=where, field_name="events")
    btype = meta.get("type")
    if not isinstance(btype, str):
        raise ActivityFormatError(
            "missing or not a string", source=source, bucket=where, field_name="type"
        )
    start, dur, off, data = events.finish()
    return make_bucket(where, btype, as_str(meta.get("hostname")), start, dur, off, data)


def _read_buckets(it: Iterator[Token], event: str, source: str) -> list[Bucket]:
    """The value of ``"buckets"``: ``{id: bucket}`` or ``[bucket, ...]``."""
    out: list[Bucket] = []
    if event == "start_map":
        for ev, key in it:
            if ev == "end_map":
                break
            out.append(_read_bucket(it, next(it)[0], str(key), source))
        return out
    if event == "start_array":
        for ev, _ in it:
            if ev == "end_array":
                break
            out.append(_read_bucket(it, ev, str(len(out)), source))
        return out
    raise ActivityFormatError("'buckets' must be an object", source=source, field_name="buckets")


def _read_bucket(it: Iterator[Token], event: str, label: str, source: str) -> Bucket:
    """A bucket whose first token was ``event``."""
    if event != "start_map":
        raise ActivityFormatError("bucket is not an object", source=source, bucket=label)
    meta, events, _ = _read_object(it, label, source)
    return _finish_bucket(meta, events, label, source)


def read_document(it: Iterator[Token], source: str) -> list[Bucket]:
    not_export = ActivityFormatError(
        "not an ActivityWatch export (expected {'buckets': {...}} or a bucket with 'events')",
        source=source,
    )
    if next(it)[0] != "start_map":
        raise not_export
    label = Path(source).stem if source else "bucket"
    meta, events, buckets = _read_object(it, label, source, root=True)
    if buckets is None:
        if events is None:
            raise not_export
        buckets = [_finish_bucket(meta, events, label, source)]
    if not buckets or all(b.n_events == 0 for b in buckets):
        raise ActivityFormatError("the export has no events", source=source)
    return buckets


def tokens_of(obj: Any) -> Iterator[Token]:
    """The ``basic_parse`` tokens of a parsed JSON object."""
    if isinstance(obj, dict):
        yield ("start_map", None)
        for k, v in obj.items():
            yield ("map_key", str(k))
            yield from tokens_of(v)
        yield ("end_map", None)
    elif isinstance(obj, list | tuple):
        yield ("start_array", None)
        for v in obj:
            yield from tokens_of(v)
        yield ("end_array", None)
    elif isinstance(obj, str):
        yield ("string", obj)
    elif obj is None:
        yield ("null", None)
    elif isinstance(obj, bool):
        yield ("boolean", obj)
    elif isinstance(obj, int | float):
        yield ("number", obj)
    else:  # not a JSON value; validation names it where it matters
        yield ("value", obj)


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
    it = tokens_of(events)
    next(it)  # start_array
    start, dur, off, data = read_events(it, bucket_id, source).finish()
    return make_bucket(bucket_id, btype, hostname, start, dur, off, data)


def buckets_from_json(obj: Any, *, source: str = "") -> list[Bucket]:
    """Buckets of a parsed export: ``{"buckets": {id: bucket}}`` (Python or Rust server; a list
    of buckets works too) or one bucket object ``{"id": ..., "type": ..., "events": [...]}``."""
    return read_document(tokens_of(obj), source)
