"""Tests of irlkit.activity.export: the export forms people have, and errors that say where."""

from __future__ import annotations

import json
from datetime import datetime, timedelta, timezone
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from irlkit.activity import export, reader, timestamps
from irlkit.activity.export import (
    DATA_KEYS,
    ActivityFormatError,
    Bucket,
    TextColumn,
    buckets_from_json,
    load_export,
)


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
    assert b.data["app"].tolist() == ["Firefox", "Code"]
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
    (b,) = load_export(write(tmp_path, text, "aw-watcher-web-firefox.csv"), require_windows=False)
    assert b.type == "web.tab.current" and b.id == "aw-watcher-web-firefox"
    assert b.data["title"].tolist() == ["GitHub", "cats, more cats"]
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


# --- streaming: errors found mid-file name where they are -------------------------------------


def big_export(n_events: int = 3000, buckets: tuple[str, ...] = ("a", "b")) -> dict[str, object]:
    """A multi-line export well past ijson's 64 KiB read size."""
    out: dict[str, object] = {}
    for bid in buckets:
        events = [
            ev(f"2025-01-01T{(i // 60) % 24:02d}:{i % 60:02d}:00+00:00", 1.0, app=f"a{i % 7}")
            for i in range(n_events)
        ]
        out[bid] = window_bucket(events, bid)
    return {"buckets": out}


def json_position(text: str) -> tuple[int, int]:
    """Where the standard library's parser reports the (single) syntax error of ``text``."""
    with pytest.raises(json.JSONDecodeError) as info:
        json.loads(text)
    return info.value.lineno, info.value.colno


@pytest.mark.parametrize("where", ["mid", "chunk_end", "chunk_start"])
def test_malformed_json_mid_file_gives_line_and_column(tmp_path: Path, where: str) -> None:
    text = json.dumps(big_export(), indent=1)
    assert len(text) > 3 * 65536
    # A stray character on an indentation space (where a key or value goes): in the third
    # 64 KiB read, or exactly on the last or first byte of a read (leading spaces move it there).
    if where == "mid":
        pos = text.index(" ", 2 * 65536 + 100)
    else:
        target = 65535 if where == "chunk_end" else 65536
        pos = text.rindex(" ", 0, target + 1)
        text = " " * (target - pos) + text
        pos = target
    assert text[pos] == " "
    bad = text[:pos] + "x" + text[pos + 1 :]
    line, col = json_position(bad)
    assert line > 1000 if where == "mid" else line > 1
    with pytest.raises(ActivityFormatError, match=rf"malformed JSON at line {line}, column {col}:"):
        load_export(write(tmp_path, bad))


def test_truncated_and_trailing_garbage_give_positions(tmp_path: Path) -> None:
    text = json.dumps(big_export(), indent=1)
    cut = text[: text.index(",", 100_000) + 1]  # ends after a comma: json reports the end
    line, col = json_position(cut)
    with pytest.raises(ActivityFormatError, match=rf"line {line}, column {col}: .*premature EOF"):
        load_export(write(tmp_path, cut))
    extra = text + "\n]"
    line, col = json_position(extra)
    with pytest.raises(ActivityFormatError, match=rf"line {line}, column {col}: .*trailing"):
        load_export(write(tmp_path, extra))


def test_invalid_utf8_mid_file(tmp_path: Path) -> None:
    raw = json.dumps(big_export(), indent=1).encode()
    pos = raw.index(b'"a3"', 150_000) + 2
    p = tmp_path / "export.json"
    p.write_bytes(raw[:pos] + b"\xff" + raw[pos + 1 :])
    line = raw[:pos].count(b"\n") + 1
    with pytest.raises(ActivityFormatError, match=rf"not UTF-8 text at line {line}, column"):
        load_export(p)


def test_utf8_byte_order_mark_is_skipped(tmp_path: Path) -> None:
    p = tmp_path / "bom.json"
    p.write_bytes(b"\xef\xbb\xbf" + json.dumps(big_export(5)).encode())
    assert [b.n_events for b in load_export(p)] == [5, 5]


@pytest.mark.parametrize(
    ("k", "bad", "match"),
    [
        (
            3,
            {"timestamp": "2025-01-01T00:00:00Z", "data": {}},
            r"event 3, field 'duration': missing",
        ),
        (5, {"duration": 1, "data": {}}, r"event 5, field 'timestamp': missing"),
        (2, [1, 2], r"event 2: event is not an object"),
        (7, ev("2025-01-01T00:00:00Z", 1) | {"data": "x"}, r"event 7, field 'data': must be"),
        (9, ev("2025-01-01T00:00:00Z", True), r"event 9, field 'duration': True is not a number"),
        (11, ev("2025-01-01T00:00:00Z", {"s": 1}), r"event 11, field 'duration': \{'s': 1\}"),
        # Found when the chunk holding it is converted: the index counts from the bucket start.
        (10, ev("2025-01-01T00:00:00", 1), r"event 10, field 'timestamp': .* no time zone"),
        (13, ev("2025-13-01T00:00:00Z", 1), r"event 13, field 'timestamp': .* not an ISO 8601"),
        (6, ev("2025-01-01T00:00:00Z", -5), r"event 6, field 'duration': duration -5.0 is neg"),
    ],
)
def test_bad_event_in_second_bucket_across_chunks(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, k: int, bad: object, match: str
) -> None:
    monkeypatch.setattr(reader, "CHUNK_EVENTS", 4)
    obj = big_export(16, ("first", "second"))
    buckets = obj["buckets"]
    assert isinstance(buckets, dict)
    buckets["second"]["events"][k] = bad
    with pytest.raises(ActivityFormatError, match=rf"export.json, bucket 'second', {match}"):
        load_export(write(tmp_path, obj))
    with pytest.raises(ActivityFormatError, match=rf"bucket 'second', {match}"):
        buckets_from_json(obj)


def test_durations_out_of_range(tmp_path: Path) -> None:
    events = [ev("2025-01-01T00:00:00Z", 1), ev("2025-01-01T00:00:01Z", float("inf"))]
    with pytest.raises(ActivityFormatError, match=r"event 1, field 'duration': .* not finite"):
        buckets_from_json({"buckets": {"w": window_bucket(events, "w")}})
    # json.load would read 1e400 as inf; yajl calls it an overflow. Either way: an error, placed.
    text = json.dumps({"buckets": {"w": window_bucket(events, "w")}}).replace("Infinity", "1e400")
    with pytest.raises(ActivityFormatError, match=r"line 1, column \d+: .*overflow"):
        load_export(write(tmp_path, text))


@pytest.mark.parametrize(
    ("obj", "match"),
    [
        (
            {"buckets": [window_bucket([ev("2025-01-01T09:00:00Z", 1)]), 5]},
            r"bucket '1': bucket is",
        ),
        ({"buckets": {"w": window_bucket({"a": 1}, "w")}}, r"'w', field 'events': events must be"),
        ({"buckets": None}, r"field 'buckets': 'buckets' must be an object"),
        ({"events": [ev("2025-01-01T09:00:00Z", 1)]}, r"bucket 'export', field 'type'"),
        ({"buckets": {"w": {"events": [], "type": 3}}}, r"bucket 'w', field 'type'"),
        ({"id": 1, "type": "x"}, r"not an ActivityWatch export"),
    ],
)
def test_bad_structure(tmp_path: Path, obj: object, match: str) -> None:
    with pytest.raises(ActivityFormatError, match=match):
        load_export(write(tmp_path, obj))


def test_nothing_is_returned_when_a_later_file_fails(tmp_path: Path) -> None:
    good = write(tmp_path, big_export(3), "good.json")
    bad = write(tmp_path, '{"buckets": {"w": ', "bad.json")
    with pytest.raises(ActivityFormatError, match=r"bad\.json: malformed JSON"):
        load_export([good, bad])


# --- streaming: the columns equal a reference built from json.load ----------------------------


def reference_columns(bucket: dict[str, Any]) -> dict[str, Any]:
    """Sorted columns of one bucket object, computed the plain way (all events in memory)."""
    events = bucket["events"]
    stamps = [datetime.fromisoformat(e["timestamp"]) for e in events]
    start = np.array([d.timestamp() for d in stamps])
    order = np.argsort(start, kind="stable")
    keys = [k for k in DATA_KEYS if any(k in e["data"] for e in events)]

    def text(v: Any) -> str:
        return "" if v is None else v if isinstance(v, str) else str(v)

    return {
        "start": start[order],
        "offset": np.array([d.utcoffset().total_seconds() for d in stamps])[order],
        "duration": np.array([float(e["duration"]) for e in events])[order],
        "data": {k: [text(events[i]["data"].get(k)) for i in order] for k in keys},
    }


STRINGS = st.sampled_from(["Code", "Firefox", "", "Spotify — ♫", 'a "quoted" \\ title'])
DATA_VALUES = st.one_of(STRINGS, st.none(), st.integers(-5, 5), st.booleans(), st.just(1.5))


@st.composite
def stamps(draw: st.DrawFn) -> str:
    t = draw(st.datetimes(datetime(1999, 1, 1), datetime(2025, 12, 31)))
    off = timedelta(minutes=draw(st.integers(-23 * 60 - 59, 23 * 60 + 59)))
    s = t.replace(tzinfo=timezone(off)).isoformat(sep=draw(st.sampled_from("T ")))
    if draw(st.booleans()) and off == timedelta(0):
        s = s.replace("+00:00", "Z")
    return s


@st.composite
def exports(draw: st.DrawFn) -> dict[str, Any]:
    buckets = {}
    for b in range(draw(st.integers(1, 3))):
        events = []
        for _ in range(draw(st.integers(0, 12))):
            data = draw(st.dictionaries(st.sampled_from([*DATA_KEYS, "audible"]), DATA_VALUES))
            if draw(st.booleans()):
                data["nested"] = {"x": [1, {"y": None}]}
            e: dict[str, Any] = {"data": data, "duration": draw(st.sampled_from([0, 2.5, 60]))}
            e["timestamp"] = draw(stamps())
            if draw(st.booleans()):
                e = {"id": 1, **dict(reversed(list(e.items())))}
            events.append(e)
        bucket = {"events": events, "type": "currentwindow", "id": f"b{b}", "hostname": "h"}
        if draw(st.booleans()):  # the Rust server's extra members, events first or last
            bucket = {"id": f"b{b}", "data": {}, "metadata": {"start": None}, **bucket}
        buckets[f"b{b}"] = bucket
    if draw(st.booleans()):
        return {"buckets": list(buckets.values())}
    return {"buckets": buckets}


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(exports())
def test_stream_equals_reference(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, obj: Any) -> None:
    monkeypatch.setattr(reader, "CHUNK_EVENTS", 5)  # keys that appear late, across chunks
    raw = obj["buckets"]
    bucket_objs = list(raw.values()) if isinstance(raw, dict) else raw
    if not any(b["events"] for b in bucket_objs):
        with pytest.raises(ActivityFormatError, match="no events"):
            load_export(write(tmp_path, obj))
        return
    for got in (load_export(write(tmp_path, obj)), buckets_from_json(obj)):
        assert [b.id for b in got] == [b["id"] for b in bucket_objs]
        for b, want in zip(got, map(reference_columns, bucket_objs), strict=True):
            np.testing.assert_array_equal(b.start, want["start"])
            np.testing.assert_array_equal(b.utc_offset, want["offset"])
            np.testing.assert_array_equal(b.duration, want["duration"])
            assert {k: c.tolist() for k, c in b.data.items()} == want["data"]
            for c in b.data.values():  # each distinct string stored once
                assert len(set(c.values)) == len(c.values) and c.values[0] == ""


@settings(max_examples=200, deadline=None)
@given(st.lists(stamps(), min_size=1, max_size=30))
def test_vectorised_timestamps_equal_fromisoformat(values: list[str]) -> None:
    start, off, ok = timestamps._fast_iso(values)
    assert ok.all()  # these forms take the fast path...
    parsed = [datetime.fromisoformat(v) for v in values]  # ...and agree exactly
    np.testing.assert_array_equal(start, [d.timestamp() for d in parsed])
    np.testing.assert_array_equal(off, [d.utcoffset().total_seconds() for d in parsed])


@settings(max_examples=300, deadline=None)
@given(stamps(), st.integers(0, 40), st.sampled_from(list("0123456789+-:.TZz x\x00é")))
def test_mangled_timestamps_parse_as_fromisoformat_or_fail(s: str, at: int, c: str) -> None:
    v = s[:at] + c + s[at + 1 :]
    try:
        d = datetime.fromisoformat(v)
        want = None if d.utcoffset() is None else (d.timestamp(), d.utcoffset().total_seconds())
    except ValueError:
        want = None
    if want is None:
        with pytest.raises(ActivityFormatError, match="event 7, field 'timestamp'"):
            export.parse_timestamps(["2025-01-01T00:00:00Z", v], source="", bucket="b", offset=6)
    else:
        start, off = export.parse_timestamps([v], source="", bucket="b")
        assert (start[0], off[0]) == want


def test_text_columns_and_bucket_checks() -> None:
    col = TextColumn.from_strings(["b", "a", "b", ""])
    assert col.values == ("", "b", "a") and col.codes.tolist() == [1, 2, 1, 0]
    assert col.tolist() == ["b", "a", "b", ""] and len(col) == 4
    assert col.take(np.array([3, 1])).tolist() == ["", "a"]
    assert col.lookup(np.array([False, True, False])).tolist() == [True, False, True, False]
    with pytest.raises(ValueError, match="one per value"):
        col.lookup(np.array([1, 2]))
    z = np.zeros(2)
    b = Bucket("x", "currentwindow", "", z, z, z, {"app": ["p", "q"]})  # lists are converted
    assert isinstance(b.data["app"], TextColumn) and b.texts("app") == ["p", "q"]
    assert b.texts("url") == ["", ""]
    with pytest.raises(ValueError, match="data 'app' has 3 entries, not 2"):
        Bucket("x", "currentwindow", "", z, z, z, {"app": ["p", "q", "r"]})
    with pytest.raises(ValueError, match="one entry per event"):
        Bucket("x", "currentwindow", "", z, np.zeros(3), z)
