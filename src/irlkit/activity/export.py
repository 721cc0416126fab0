"""ActivityWatch exports: full, single-bucket and CSV exports read into validated event columns.

JSON exports are streamed with ijson (its C ``yajl2_c`` backend when installed), so a year of
events (about a million) is never held as one document: events are read :data:`CHUNK_EVENTS` at
a time, their timestamps parsed per chunk (vectorised), and each data key kept as ``int32`` codes
into a table of its distinct strings (:class:`TextColumn`). Peak memory is the numeric columns
plus one chunk. Parsed objects (:func:`buckets_from_json`) go through the same validation.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any, BinaryIO

import ijson
import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
CodeArray = NDArray[np.int32]

#: The data keys kept from events. Titles and URLs are used for categorising only.
DATA_KEYS = ("app", "title", "url", "status")

#: Events converted to arrays at a time (timestamps, durations and string codes).
CHUNK_EVENTS = 65_536

_DATA_KEYSET = frozenset(DATA_KEYS)
_STARTS = frozenset(("start_map", "start_array"))
_ENDS = frozenset(("end_map", "end_array"))
_MISSING: Any = object()

#: A parser token as ijson's ``basic_parse`` yields it: ``(event, value)``.
Token = tuple[str, Any]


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
class TextColumn:
    """One data key of a bucket's events: ``values[codes[i]]`` is event ``i``'s string.

    ``values`` holds each distinct string once (``values[0]`` is ``""``, the value of events
    without the key), so work per string (regexes, comparisons) is done once per distinct string
    and mapped to events through ``codes``.
    """

    codes: CodeArray
    values: tuple[str, ...]

    @staticmethod
    def from_strings(strings: Iterable[str]) -> TextColumn:
        table: dict[str, int] = {"": 0}
        codes = [table.setdefault(s, len(table)) for s in strings]
        return TextColumn(np.array(codes, dtype=np.int32), tuple(table))

    def __len__(self) -> int:
        return int(self.codes.shape[0])

    def tolist(self) -> list[str]:
        """The decoded ``(E,)`` strings (for inspection; hot paths use ``codes``)."""
        vals = self.values
        return [vals[c] for c in self.codes.tolist()]

    def take(self, index: NDArray[np.intp]) -> TextColumn:
        return TextColumn(self.codes[index], self.values)

    def lookup(self, per_value: NDArray[Any]) -> NDArray[Any]:
        """Map an array over ``values`` (e.g. a flag per distinct string) to the ``(E,)`` events."""
        if len(per_value) != len(self.values):
            raise ValueError(
                f"need {len(self.values)} entries (one per value); got {len(per_value)}"
            )
        return np.asarray(per_value)[self.codes]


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
        data: for each key of :data:`DATA_KEYS` some event has, a :class:`TextColumn` ("" for
            events without it). Lists of strings given here are converted.
    """

    id: str
    type: str
    hostname: str
    start: FloatArray
    duration: FloatArray
    utc_offset: FloatArray
    data: dict[str, TextColumn] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = self.n_events
        if self.duration.shape != (n,) or self.utc_offset.shape != (n,):
            raise ValueError(
                f"bucket {self.id!r}: start, duration and utc_offset must have one entry per event"
            )
        data = {
            k: v if isinstance(v, TextColumn) else TextColumn.from_strings(v)
            for k, v in self.data.items()
        }
        for k, v in data.items():
            if len(v) != n:
                raise ValueError(f"bucket {self.id!r}: data {k!r} has {len(v)} entries, not {n}")
        object.__setattr__(self, "data", data)

    @property
    def n_events(self) -> int:
        return int(self.start.shape[0])

    @property
    def end(self) -> FloatArray:
        return self.start + self.duration

    def texts(self, key: str) -> list[str]:
        """The decoded strings of data key ``key`` (all "" when no event has it)."""
        col = self.data.get(key)
        return col.tolist() if col is not None else [""] * self.n_events


# --- timestamps ------------------------------------------------------------------------------

_DAYS_IN_MONTH = np.array([0, 31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31], dtype=np.int64)


def _days_from_civil(y: NDArray[np.int64], m: NDArray[np.int64], d: NDArray[np.int64]) -> Any:
    """Days since 1970-01-01 of proleptic Gregorian dates (H. Hinnant's algorithm)."""
    y = y - (m <= 2)
    era = np.floor_divide(y, 400)
    yoe = y - era * 400
    doy = (153 * ((m + 9) % 12) + 2) // 5 + d - 1
    doe = yoe * 365 + yoe // 4 - yoe // 100 + doy
    return era * 146097 + doe - 719468


#: Positions of the digits of ``YYYY-MM-DDTHH:MM:SS``, in pairs (YY, YY, MM, DD, HH, MM, SS).
_DIGIT_POS = np.array([0, 1, 2, 3, 5, 6, 8, 9, 11, 12, 14, 15, 17, 18])
_SEP_POS = np.array([4, 7, 13, 16])
_SEP_CHARS = np.array([ord("-"), ord("-"), ord(":"), ord(":")], dtype=np.uint8)


def _fast_iso(values: Sequence[str]) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """Vectorised ``YYYY-MM-DD[T ]HH:MM:SS[.f+](Z|+HH:MM|-HH:MM)`` -> (start, offset, ok).

    Rows not exactly of this form, or out of range, get ``ok`` False and are left to
    :meth:`datetime.fromisoformat`; rows accepted here parse to what it gives.
    """
    n = len(values)
    none = np.zeros(n), np.zeros(n), np.zeros(n, dtype=bool)
    try:
        arr = np.array(values, dtype=np.bytes_)
    except UnicodeEncodeError:  # not ASCII: not this form
        return none
    width = arr.dtype.itemsize
    if n == 0 or not 20 <= width <= 64:
        return none
    ch = np.zeros((n, max(width, 26)), dtype=np.uint8)  # padded: fixed positions below exist
    ch[:, :width] = arr.view(np.uint8).reshape(n, width)
    length = np.fromiter(map(len, values), dtype=np.intp, count=n)
    rows = np.arange(n)

    def digit_at(pos: NDArray[np.intp]) -> NDArray[np.int64]:
        """Each row's digit value at its position ``pos`` (0..9 for digits)."""
        return ch[rows, pos].astype(np.int64) - 48

    fixed = ch[:, _DIGIT_POS].astype(np.int64) - 48
    # (numpy drops trailing NULs: such strings are left to fromisoformat, which rejects them)
    ok = (length >= 20) & (np.char.str_len(arr) == length)
    ok &= np.all((fixed >= 0) & (fixed <= 9), axis=1)
    ok &= np.all(ch[:, _SEP_POS] == _SEP_CHARS, axis=1)
    ok &= (ch[:, 10] == ord("T")) | (ch[:, 10] == ord(" "))
    pairs = fixed[:, 0::2] * 10 + fixed[:, 1::2]
    year = pairs[:, 0] * 100 + pairs[:, 1]
    month, day, hour, minute, sec = pairs[:, 2:].T
    # The zone at the end: "Z", or "+HH:MM" / "-HH:MM".
    zulu = ch[rows, length - 1] == ord("Z")
    zs = np.where(zulu, 0, length - 6)
    sign = ch[rows, zs]
    zd = np.stack([digit_at(zs + k) for k in (1, 2, 4, 5)], axis=1)
    zh, zm = zd[:, 0] * 10 + zd[:, 1], zd[:, 2] * 10 + zd[:, 3]
    zone_ok = ((sign == ord("+")) | (sign == ord("-"))) & (ch[rows, zs + 3] == ord(":"))
    zone_ok &= np.all((zd >= 0) & (zd <= 9), axis=1) & (zh <= 23) & (zm <= 59)
    ok &= zulu | zone_ok
    off = np.where(zulu, 0, np.where(sign == ord("-"), -1, 1) * (zh * 3600 + zm * 60))
    # Seconds fraction: none, or "." and at least one digit (digits past 6 are truncated).
    frac_end = length - np.where(zulu, 1, 6)
    has_frac = frac_end > 19
    ok &= ~has_frac | ((ch[:, 19] == ord(".")) & (frac_end >= 21))
    micro = np.zeros(n, dtype=np.int64)
    if has_frac.any():
        tail = ch[:, 20:].astype(np.int64) - 48
        in_frac = has_frac[:, None] & (np.arange(20, ch.shape[1]) < frac_end[:, None])
        ok &= ~np.any(in_frac & ((tail < 0) | (tail > 9)), axis=1)
        micro = (np.where(in_frac[:, :6], tail[:, :6], 0) * 10 ** np.arange(5, -1, -1)).sum(axis=1)

    leap = (year % 4 == 0) & ((year % 100 != 0) | (year % 400 == 0))
    dim = _DAYS_IN_MONTH[np.clip(month, 0, 12)] + ((month == 2) & leap)
    ok &= (year >= 1) & (month >= 1) & (month <= 12) & (day >= 1) & (day <= dim)
    ok &= (hour <= 23) & (minute <= 59) & (sec <= 59)
    secs = _days_from_civil(year, month, day) * 86400 + hour * 3600 + minute * 60 + sec - off
    us = secs * 1_000_000 + micro
    ok &= np.abs(us) < 2**53  # exact in float64, so us / 1e6 rounds as datetime.timestamp() does
    return us / 1e6, off.astype(np.float64), ok


def parse_timestamps(
    values: Sequence[Any], *, source: str, bucket: str, offset: int = 0
) -> tuple[FloatArray, FloatArray]:
    """ISO 8601 timestamps with a zone -> ``(E,)`` epoch seconds and ``(E,)`` UTC offsets (s).

    The usual forms are parsed vectorised; others go through :meth:`datetime.fromisoformat`.
    ``offset`` is the index of ``values[0]`` in its bucket (for error messages).
    """
    n = len(values)
    if set(map(type, values)) == {str}:
        start, off, ok = _fast_iso(values)
        todo = np.flatnonzero(~ok).tolist()
    else:
        start, off, todo = np.zeros(n), np.zeros(n), list(range(n))
    for i in todo:
        v = values[i]
        try:
            d = datetime.fromisoformat(v)
        except (TypeError, ValueError):
            raise ActivityFormatError(
                f"{_short_repr(v)} is not an ISO 8601 timestamp",
                source=source,
                bucket=bucket,
                index=offset + i,
                field_name="timestamp",
            ) from None
        o = d.utcoffset()
        if o is None:
            raise ActivityFormatError(
                f"{v!r} has no time zone (write e.g. +00:00 or Z)",
                source=source,
                bucket=bucket,
                index=offset + i,
                field_name="timestamp",
            )
        start[i], off[i] = d.timestamp(), o.total_seconds()
    return start, off


def _check_durations(dur: FloatArray, *, source: str, bucket: str, offset: int = 0) -> None:
    bad = ~np.isfinite(dur) | (dur < 0)
    if bad.any():
        i = int(np.argmax(bad))
        raise ActivityFormatError(
            f"duration {float(dur[i])!r} is negative or not finite",
            source=source,
            bucket=bucket,
            index=offset + i,
            field_name="duration",
        )


def _short_repr(v: Any, limit: int = 80) -> str:
    r = repr(v)
    return r if len(r) <= limit else r[: limit - 3] + "..."


def _as_str(v: Any) -> str:
    if v is None:
        return ""
    return v if isinstance(v, str) else str(v)


# --- columns ---------------------------------------------------------------------------------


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
        _check_durations(dur, source=self.source, bucket=self.label, offset=self.n_done)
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


def _sorted_bucket(
    bucket_id: str,
    btype: str,
    hostname: str,
    start: FloatArray,
    dur: FloatArray,
    off: FloatArray,
    data: dict[str, TextColumn],
) -> Bucket:
    order = np.argsort(start, kind="stable")
    if np.any(order[1:] != order[:-1] + 1):
        data = {k: v.take(order) for k, v in data.items()}
        start, dur, off = start[order], dur[order], off[order]
    return Bucket(bucket_id, btype, hostname, start, dur, off, data)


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


def _read_events(it: Iterator[Token], label: str, source: str) -> _EventColumns:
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
                        f"{_short_repr(_build(it, ev, val))} is not a number of seconds",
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
                        v = _as_str(_build(it, ev, v))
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
            events = _read_events(it, where, source)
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
    return _sorted_bucket(where, btype, _as_str(meta.get("hostname")), start, dur, off, data)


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


def _read_document(it: Iterator[Token], source: str) -> list[Bucket]:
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


def _tokens(obj: Any) -> Iterator[Token]:
    """The ``basic_parse`` tokens of a parsed JSON object."""
    if isinstance(obj, dict):
        yield ("start_map", None)
        for k, v in obj.items():
            yield ("map_key", str(k))
            yield from _tokens(v)
        yield ("end_map", None)
    elif isinstance(obj, list | tuple):
        yield ("start_array", None)
        for v in obj:
            yield from _tokens(v)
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
    it = _tokens(events)
    next(it)  # start_array
    start, dur, off, data = _read_events(it, bucket_id, source).finish()
    return _sorted_bucket(bucket_id, btype, hostname, start, dur, off, data)


def buckets_from_json(obj: Any, *, source: str = "") -> list[Bucket]:
    """Buckets of a parsed export: ``{"buckets": {id: bucket}}`` (Python or Rust server; a list
    of buckets works too) or one bucket object ``{"id": ..., "type": ..., "events": [...]}``."""
    return _read_document(_tokens(obj), source)


# --- JSON files --------------------------------------------------------------------------------


class _TrackingReader:
    """A binary file that remembers the last chunk read and where it began (lines, columns),
    to turn yajl's error context into a line and column. A UTF-8 byte order mark is skipped."""

    def __init__(self, fh: BinaryIO) -> None:
        self._fh = fh
        self.offset = 3 if fh.read(3) == b"\xef\xbb\xbf" else 0  # where self.last begins
        fh.seek(self.offset)
        self.last = b""
        self.lines = 0  # newlines before self.last
        self.column = 0  # bytes since the last newline before self.last

    def read(self, n: int = -1) -> bytes:
        data = self._fh.read(n)
        if n != 0:
            prev = self.last
            nl = prev.rfind(b"\n")
            self.offset += len(prev)
            self.lines += prev.count(b"\n")
            self.column = len(prev) - nl - 1 if nl >= 0 else self.column + len(prev)
            self.last = data
        return data

    def locate(self, message: bytes) -> tuple[int, int] | None:
        """``(line, column)`` (1-based) of yajl's verbose error ``message`` in the last chunk.

        yajl prints 40 characters before and 30 after the error in the chunk it was given
        (newlines shown as spaces), the error at character 40; find where that context occurs.
        """
        lines = message.split(b"\n")
        if len(lines) < 3 or lines[2].find(b"^") != 40:
            return None
        context = lines[1]
        if len(context) < 40:  # an error past the end of the text (premature EOF)
            if context.strip() or self.last:
                return None
            k = 0
        else:
            chunk = self.last.translate(_NEWLINES_AS_SPACES)
            after = context[40:]
            hits = []
            k = chunk.find(after) if len(after) >= 30 else len(chunk) - len(after)
            while 0 <= k <= len(chunk) - len(after):
                before = chunk[max(k - 30, 0) : k]
                if context[:40] == b" " * (40 - len(before)) + before and chunk[k:].startswith(
                    after
                ):
                    hits.append(k)
                if len(after) < 30:
                    break
                k = chunk.find(after, k + 1)
            if len(hits) != 1:
                return None
            k = max(hits[0] - 1, 0)  # yajl stops just past the offending character
        raw = self.last
        nl = raw.rfind(b"\n", 0, k)
        if nl >= 0:
            return self.lines + raw.count(b"\n", 0, k) + 1, k - nl
        return self.lines + 1, self.column + k + 1


_NEWLINES_AS_SPACES = bytes.maketrans(b"\n\r", b"  ")


def _json_error(reader: _TrackingReader, err: Exception, source: str) -> ActivityFormatError:
    raw = err.args[0] if err.args else ""
    message = raw if isinstance(raw, bytes) else str(raw).encode("utf-8", "surrogateescape")
    reason = message.split(b"\n", 1)[0].decode("utf-8", "replace").rstrip(".") or "invalid JSON"
    pos = reader.locate(message)
    kind = "not UTF-8 text" if "UTF8" in reason else "malformed JSON"
    where = f" at line {pos[0]}, column {pos[1]}" if pos else f" near byte {reader.offset}"
    return ActivityFormatError(f"{kind}{where}: {reason}", source=source)


def read_json_export(path: str | os.PathLike[str]) -> list[Bucket]:
    """The buckets of one JSON export file, streamed (see the module docstring)."""
    source = str(path)
    with open(path, "rb") as fh:
        reader = _TrackingReader(fh)
        tokens = ijson.basic_parse(reader, use_float=True)
        try:
            buckets = _read_document(tokens, source)
            next(tokens, None)  # the end: yajl reports trailing garbage here
        except ijson.JSONError as e:
            raise _json_error(reader, e, source) from None
    return buckets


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
    dur = np.array(raw_dur, dtype=np.float64)
    _check_durations(dur, source=source, bucket=bid)
    data = {k: TextColumn.from_strings(r[cols[k]] for r in rows) for k in DATA_KEYS if k in cols}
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
        else:
            buckets.extend(read_json_export(path))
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
