"""Tests of irlkit.activity.export: the export forms people have, and errors that say where."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from irlkit.activity.export import ActivityFormatError, buckets_from_json, load_export


def ev(ts: str, dur: float, **data: object) -> dict[str, object]:
    return {"timestamp": ts, "duration": dur, "data": data}


def window_bucket(
    events: list[dict[str, object]], bid: str = "aw-watcher-window_h"
) -> dict[str, object]:
    return {
        "id": bid,
        "type": "currentwindow",
        "client": "aw-watcher-window",
        "hostname": "h",
        "created": "2025-01-01T00:00:00+00:00",
        "events": events,
    }


def write(tmp_path: Path, obj: object, name: str = "export.json") -> Path:
    p = tmp_path / name
    p.write_text(json.dumps(obj) if not isinstance(obj, str) else obj, encoding="utf-8")
    return p


def test_full_export_python_form_sorted_and_zoned(tmp_path: Path) -> None:
    events = [
        ev("2025-01-01T10:02:00.500000+01:00", 30.0, app="Code", title="a.py"),
        ev("2025-01-01T09:00:00Z", 60, app="Firefox", title="t"),
    ]
    p = write(tmp_path, {"buckets": {"w": window_bucket(events, "w")}})
    (b,) = load_export(p)
    assert b.id == "w" and b.type == "currentwindow" and b.n_events == 2
    # Newest-first input is sorted; 10:02:00.5+01:00 is 09:02:00.5 UTC.
    assert b.start[1] - b.start[0] == pytest.approx(120.5)
    assert b.data["app"] == ["Firefox", "Code"]
    np.testing.assert_array_equal(b.utc_offset, [0.0, 3600.0])
    np.testing.assert_array_equal(b.duration, [60.0, 30.0])


def test_rust_form_with_ids_and_single_bucket(tmp_path: Path) -> None:
    bucket = window_bucket([{"id": 7, **ev("2025-01-01T09:00:00.123Z", 5.5, app="x", title="y")}])
    bucket.update({"data": {}, "metadata": {"start": None, "end": None}})
    (b,) = buckets_from_json({"buckets": {"aw-watcher-window_h": bucket}})
    assert b.n_events == 1 and b.duration[0] == 5.5
    (c,) = load_export(write(tmp_path, bucket, "single.json"))
    assert c.id == "aw-watcher-window_h" and c.start[0] == b.start[0]


def test_csv_bucket(tmp_path: Path) -> None:
    text = (
        "timestamp,duration,url,title\n"
        '2025-01-01T09:00:05+00:00,10.5,https://www.youtube.com/watch?v=1,"cats, more cats"\n'
        "2025-01-01T09:00:00+00:00,5,https://github.com,GitHub\n"
    )
    (b,) = load_export(write(tmp_path, text, "aw-watcher-web-firefox.csv"))
    assert b.type == "web.tab.current" and b.id == "aw-watcher-web-firefox"
    assert b.data["title"] == ["GitHub", "cats, more cats"]
    np.testing.assert_array_equal(b.duration, [5.0, 10.5])


@pytest.mark.parametrize(
    ("obj", "match"),
    [
        (
            {"buckets": {"w": window_bucket([ev("2025-01-01T09:00:00+00:00", -1, app="a")], "w")}},
            r"bucket 'w', event 0, field 'duration'",
        ),
        (
            {
                "buckets": {
                    "w": window_bucket(
                        [
                            ev("2025-01-01T09:00:00+00:00", 1, app="a"),
                            ev("2025-01-01T09:00:00", 1, app="a"),
                        ],
                        "w",
                    )
                }
            },
            r"bucket 'w', event 1, field 'timestamp': .* no time zone",
        ),
        (
            {"buckets": {"w": window_bucket([ev("yesterday", 1, app="a")], "w")}},
            r"event 0, field 'timestamp'",
        ),
        (
            {
                "buckets": {
                    "w": window_bucket([{"timestamp": "2025-01-01T09:00:00Z", "data": {}}], "w")
                }
            },
            r"event 0, field 'duration': missing",
        ),
        (
            {"buckets": {"w": window_bucket([ev("2025-01-01T09:00:00Z", "ten", app="a")], "w")}},
            r"field 'duration'",
        ),
        ({"buckets": {"w": {"type": "currentwindow"}}}, r"bucket 'w', field 'events'"),
        ({"buckets": {"w": {"events": []}}}, r"bucket 'w', field 'type'"),
        ({"buckets": {}}, r"no events"),
        ({"buckets": {"w": window_bucket([], "w")}}, r"no events"),
        ([1, 2], r"not an ActivityWatch export"),
    ],
)
def test_bad_input_names_bucket_event_field(tmp_path: Path, obj: object, match: str) -> None:
    with pytest.raises(ActivityFormatError, match=match):
        load_export(write(tmp_path, obj))


def test_malformed_json_and_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ActivityFormatError, match=r"export.json: malformed JSON at line 1"):
        load_export(write(tmp_path, '{"buckets": {'))
    with pytest.raises(ActivityFormatError, match="no such file"):
        load_export(tmp_path / "nope.json")
    with pytest.raises(ActivityFormatError, match="missing column"):
        load_export(write(tmp_path, "time,duration\n1,2\n", "b.csv"))
