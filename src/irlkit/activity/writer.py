"""ActivityWatch exports written: one bucket as the Python or Rust server exports it."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from irlkit.activity.timestamps import format_timestamp

__all__ = ["events_to_json"]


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
