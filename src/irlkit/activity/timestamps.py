"""ActivityWatch timestamps and durations: ISO 8601 parsed vectorised, and the bounds on both.

**The sane window.** An event is kept only when its start lies from :data:`EARLIEST`
(1990-01-01T00:00:00Z, before any ActivityWatch or its predecessors) to one day after the moment
of reading (clocks a little ahead are tolerated); other events are dropped and counted
(:attr:`~irlkit.activity.buckets.Bucket.n_dropped`). A duration over :data:`MAX_DURATION` (one
day: ActivityWatch's own watchers never record longer events) is cut to it and counted
(:attr:`~irlkit.activity.buckets.Bucket.n_clipped`). So one event dated 1970, 0001 or 9999, or
lasting 2^31 s, cannot make the timeline span decades.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from datetime import datetime, timedelta, timezone
from typing import Any

import numpy as np
from numpy.typing import NDArray

from irlkit.activity.buckets import ActivityFormatError, FloatArray

__all__ = [
    "EARLIEST",
    "MAX_DURATION",
    "as_str",
    "check_durations",
    "format_timestamp",
    "latest",
    "parse_timestamps",
    "sane_events",
    "short_repr",
]

#: Events starting before this (1990-01-01T00:00:00Z, epoch seconds) are dropped.
EARLIEST = 631_152_000.0

#: Durations are cut to one day.
MAX_DURATION = 86_400.0


def latest() -> float:
    """The end of the sane window: now plus one day (epoch seconds)."""
    return time.time() + 86_400.0


def sane_events(
    start: FloatArray, dur: FloatArray, *, now: float | None = None
) -> tuple[NDArray[np.bool_], FloatArray, int, int]:
    """``(keep, duration, n_dropped, n_clipped)``: which events lie in the sane window (module
    docstring) and the durations cut to :data:`MAX_DURATION`."""
    end = latest() if now is None else now + 86_400.0
    keep = (start >= EARLIEST) & (start <= end)
    over = dur > MAX_DURATION
    n_clipped = int(np.count_nonzero(over & keep))
    return keep, np.minimum(dur, MAX_DURATION), int(keep.size - np.count_nonzero(keep)), n_clipped


def format_timestamp(t: float, utc_offset: float) -> str:
    """Epoch seconds -> ISO 8601 with the given offset (seconds), microsecond precision."""
    tz = timezone(timedelta(seconds=utc_offset))
    return datetime.fromtimestamp(t, tz).isoformat()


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
            o = d.utcoffset()
            stamp = d.timestamp() if o is not None else 0.0
        except (TypeError, ValueError, OverflowError):
            raise _event_error(
                f"{short_repr(v)} is not an ISO 8601 timestamp", source, bucket, offset + i
            ) from None
        if o is None:
            raise _event_error(
                f"{v!r} has no time zone (write e.g. +00:00 or Z)", source, bucket, offset + i
            )
        start[i], off[i] = stamp, o.total_seconds()
    return start, off


def check_durations(dur: FloatArray, *, source: str, bucket: str, offset: int = 0) -> None:
    bad = ~np.isfinite(dur) | (dur < 0)
    if bad.any():
        i = int(np.argmax(bad))
        raise _event_error(
            f"duration {float(dur[i])!r} is negative or not finite",
            source,
            bucket,
            offset + i,
            field_name="duration",
        )


def _event_error(
    message: str, source: str, bucket: str, index: int, *, field_name: str = "timestamp"
) -> ActivityFormatError:
    """The error for event ``index`` of ``bucket`` in ``source``: its ``field_name`` is bad."""
    return ActivityFormatError(
        message, source=source, bucket=bucket, index=index, field_name=field_name
    )


def short_repr(v: Any, limit: int = 80) -> str:
    r = repr(v)
    return r if len(r) <= limit else r[: limit - 3] + "..."


def as_str(v: Any) -> str:
    if v is None:
        return ""
    return v if isinstance(v, str) else str(v)
