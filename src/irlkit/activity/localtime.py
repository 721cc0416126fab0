"""The person's own time: a time zone (IANA name, with daylight saving) and the hour days start.

ActivityWatch counts a day from its ``startOfDay`` setting (04:00 by default), so that one night
at the desk is one day and not two cut at midnight; :class:`LocalClock` does the same. The zone
is an IANA name (``Europe/Berlin``) read through :mod:`zoneinfo`, a fixed offset
(``UTC+05:30``), or, by default, the machine's own zone (:func:`local_zone_name`).

Conversion is vectorised: a zone's offset is looked up once per distinct UTC hour of the input
(and per step only inside an hour that holds a transition), never once per step.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta, timezone, tzinfo
from functools import lru_cache
from pathlib import Path
from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

import numpy as np

from irlkit._arrays import FloatArray, IntArray

__all__ = [
    "DEFAULT_DAY_START",
    "LocalClock",
    "TimeZoneError",
    "format_day_start",
    "local_zone_name",
    "parse_day_start",
    "zone_info",
]


#: ActivityWatch's default ``startOfDay``: a day runs from 04:00 to 04:00 local time.
DEFAULT_DAY_START = "04:00"

_FIXED = re.compile(r"^UTC(?:([+-])(\d{2}):(\d{2}))?$")
_DAY_START = re.compile(r"^(\d{1,2}):(\d{2})$")


class TimeZoneError(ValueError):
    """A time zone or day start that cannot be used (names the value at fault)."""


def parse_day_start(value: str | float) -> float:
    """``"04:00"`` (or a number of hours, e.g. ``4`` or ``4.5``) -> hours after local midnight.

    The day start must lie in [00:00, 24:00).
    """
    if isinstance(value, str):
        m = _DAY_START.match(value.strip())
        if m is None or int(m.group(2)) > 59:
            raise TimeZoneError(f"day start {value!r} is not a time like 04:00")
        hours = int(m.group(1)) + int(m.group(2)) / 60.0
    else:
        hours = float(value)
    if not (math.isfinite(hours) and 0.0 <= hours < 24.0):
        raise TimeZoneError(f"day start {value!r} must be from 00:00 up to (not including) 24:00")
    return hours


def format_day_start(hours: float) -> str:
    """4.0 -> ``"04:00"``."""
    minutes = round(hours * 60.0)
    return f"{minutes // 60:02d}:{minutes % 60:02d}"


def _fixed_name(seconds: float) -> str:
    if seconds == 0:
        return "UTC"
    sign = "+" if seconds > 0 else "-"
    m = round(abs(seconds) / 60.0)
    return f"UTC{sign}{m // 60:02d}:{m % 60:02d}"


@lru_cache(maxsize=64)
def zone_info(name: str) -> tzinfo:
    """The zone of an IANA name (``Europe/Berlin``) or a fixed offset (``UTC``, ``UTC+05:30``)."""
    m = _FIXED.match(name)
    if m is not None:
        if m.group(1) is None:
            return UTC
        h, mi = int(m.group(2)), int(m.group(3))
        if h > 23 or mi > 59:
            raise TimeZoneError(f"time zone {name!r}: offset out of range")
        sign = -1 if m.group(1) == "-" else 1
        return timezone(sign * timedelta(hours=h, minutes=mi))
    if not name or name != name.strip() or "\x00" in name:
        raise TimeZoneError(f"time zone {name!r} is not an IANA name like Europe/Berlin")
    try:
        return ZoneInfo(name)
    except (ZoneInfoNotFoundError, ValueError, OSError):
        raise TimeZoneError(
            f"time zone {name!r} is unknown (write an IANA name like Europe/Berlin, or UTC+05:30)"
        ) from None


def local_zone_name() -> str:
    """The machine's own zone: ``$TZ`` when it names a zone, else the IANA name behind
    ``/etc/localtime`` (or ``/etc/timezone``), else the current fixed offset (``UTC+01:00``)."""
    tz = os.environ.get("TZ", "").lstrip(":")
    if tz:
        try:
            zone_info(tz)
            return tz
        except TimeZoneError:
            pass
    link = Path("/etc/localtime")
    try:
        target = str(link.resolve())
        if "zoneinfo/" in target:
            name = target.split("zoneinfo/", 1)[1]
            zone_info(name)
            return name
    except (OSError, TimeZoneError):
        pass
    try:
        name = Path("/etc/timezone").read_text(encoding="utf-8").strip()
        zone_info(name)
        return name
    except (OSError, UnicodeDecodeError, TimeZoneError):
        pass
    off = datetime.now().astimezone().utcoffset()
    return _fixed_name(off.total_seconds() if off is not None else 0.0)


@dataclass(frozen=True)
class LocalClock:
    """Local time of one person: ``zone`` (an IANA name or ``UTC+HH:MM``) and ``day_start_hours``
    (hours after local midnight at which a day begins; 4.0 is ActivityWatch's 04:00).

    Build one with :meth:`resolve` (the defaults filled in) or directly with a zone name.
    """

    zone: str = "UTC"
    day_start_hours: float = 4.0

    def __post_init__(self) -> None:
        zone_info(self.zone)  # a bad name fails here, naming it
        parse_day_start(self.day_start_hours)

    @staticmethod
    def resolve(
        zone: str | None = None,
        day_start: str | float = DEFAULT_DAY_START,
        *,
        utc_offset_hours: float | None = None,
    ) -> LocalClock:
        """``zone`` (IANA name), or a fixed ``utc_offset_hours``, or the machine's zone."""
        if zone is not None and utc_offset_hours is not None:
            raise TimeZoneError("give a time zone or a fixed UTC offset, not both")
        if utc_offset_hours is not None:
            h = float(utc_offset_hours)
            if not (math.isfinite(h) and -24.0 < h < 24.0):
                raise TimeZoneError(f"UTC offset {utc_offset_hours!r} h must be within +-24 h")
            name = _fixed_name(round(h * 3600.0))
        else:
            name = local_zone_name() if zone is None else zone
        return LocalClock(name, parse_day_start(day_start))

    @property
    def day_start(self) -> str:
        """The day start as ``HH:MM``."""
        return format_day_start(self.day_start_hours)

    def describe(self) -> str:
        """``"Europe/Berlin, days from 04:00"``: for reports."""
        return f"{self.zone}, days from {self.day_start}"

    def offsets(self, t: FloatArray) -> FloatArray:
        """``(N,)`` the zone's UTC offset (seconds) at each epoch second ``t`` (DST included)."""
        t = np.asarray(t, dtype=np.float64)
        tz = zone_info(self.zone)
        if t.size == 0:
            return np.zeros(0)
        if not isinstance(tz, ZoneInfo):  # a fixed offset
            fixed = tz.utcoffset(None)
            return np.full(t.shape, fixed.total_seconds() if fixed is not None else 0.0)
        hours = np.floor(t / 3600.0)
        uh, inverse = np.unique(hours, return_inverse=True)
        inverse = inverse.reshape(t.shape)

        def at(x: float) -> float:
            o = datetime.fromtimestamp(x, tz).utcoffset()
            return o.total_seconds() if o is not None else 0.0

        start = np.array([at(h * 3600.0) for h in uh.tolist()])
        end = np.array([at(h * 3600.0 + 3599.999) for h in uh.tolist()])
        off = start[inverse]
        mixed = np.flatnonzero((start != end)[inverse])  # a transition inside the hour
        for i in mixed.tolist():
            off[i] = at(float(t[i]))
        return off

    def local_seconds(self, t: FloatArray) -> FloatArray:
        """Seconds since 1970-01-01 00:00 on the local wall clock."""
        return np.asarray(t, dtype=np.float64) + self.offsets(t)

    def hour(self, t: FloatArray) -> IntArray:
        """``(N,)`` local hour of day 0-23."""
        return self.hour_and_day(t)[0]

    def day(self, t: FloatArray) -> IntArray:
        """``(N,)`` the person's day: days since 1970-01-01, each starting at the day start."""
        return self.hour_and_day(t)[1]

    def hour_and_day(self, t: FloatArray) -> tuple[IntArray, IntArray]:
        """:meth:`hour` and :meth:`day` with one offset look-up."""
        local = self.local_seconds(t)
        hour = ((local // 3600.0) % 24).astype(np.int64)
        day = ((local - self.day_start_hours * 3600.0) // 86400.0).astype(np.int64)
        return hour, day
