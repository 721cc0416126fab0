"""ActivityWatch exports read into validated event columns, and written (one import for both).

The work is split along the data flow: :mod:`irlkit.activity.buckets` (the columns and the
error), :mod:`irlkit.activity.timestamps` (ISO 8601 parsing, the sane window),
:mod:`irlkit.activity.reader` (the token-stream reader), :mod:`irlkit.activity.files` (JSON and
CSV files) and :mod:`irlkit.activity.writer` (exports written). This module re-exports their
public names.
"""

from __future__ import annotations

from irlkit.activity.buckets import DATA_KEYS, ActivityFormatError, Bucket, TextColumn
from irlkit.activity.files import (
    CSV_FIELD_LIMIT,
    check_window_events,
    load_export,
    read_csv_bucket,
    read_json_export,
)
from irlkit.activity.reader import CHUNK_EVENTS, bucket_from_events, buckets_from_json
from irlkit.activity.timestamps import (
    EARLIEST,
    MAX_DURATION,
    format_timestamp,
    parse_timestamps,
)
from irlkit.activity.writer import events_to_json

__all__ = [
    "CHUNK_EVENTS",
    "CSV_FIELD_LIMIT",
    "DATA_KEYS",
    "EARLIEST",
    "MAX_DURATION",
    "ActivityFormatError",
    "Bucket",
    "TextColumn",
    "bucket_from_events",
    "buckets_from_json",
    "check_window_events",
    "events_to_json",
    "format_timestamp",
    "load_export",
    "parse_timestamps",
    "read_csv_bucket",
    "read_json_export",
]
