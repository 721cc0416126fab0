"""The columns an ActivityWatch bucket is read into, and the error every reader raises."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from irlkit._arrays import FloatArray

__all__ = ["DATA_KEYS", "ActivityFormatError", "Bucket", "CodeArray", "FloatArray", "TextColumn"]

CodeArray = NDArray[np.int32]

#: The data keys kept from events. Titles and URLs are used for categorising only; ``package``
#: is the Android app's package name, ``screen`` and ``keyguard`` its screen-state watcher's.
DATA_KEYS = ("app", "title", "url", "status", "package", "screen", "keyguard")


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
        n_dropped: events left out on reading because their timestamp lies outside
            :data:`~irlkit.activity.timestamps.EARLIEST` to now + one day.
        n_clipped: events whose duration was cut to
            :data:`~irlkit.activity.timestamps.MAX_DURATION`.
    """

    id: str
    type: str
    hostname: str
    start: FloatArray
    duration: FloatArray
    utc_offset: FloatArray
    data: dict[str, TextColumn] = field(default_factory=dict)
    n_dropped: int = 0
    n_clipped: int = 0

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
