"""Fuzz targets of the activity readers, shared by tests/test_activity_fuzz.py (a fixed budget)
and scripts/fuzz_activity_readers.py (a longer run). Each target takes one drawn input and
raises nothing or only the readers' documented errors, :data:`DOCUMENTED`."""

from __future__ import annotations

import json
import tempfile
from collections.abc import Callable
from datetime import UTC, datetime, timedelta, timezone
from pathlib import Path
from typing import Any

from hypothesis import strategies as st

from irlkit.activity.buckets import ActivityFormatError
from irlkit.activity.categories import RulesError, load_rules, parse_rules
from irlkit.activity.files import load_export, read_csv_bucket
from irlkit.activity.localtime import LocalClock
from irlkit.activity.reader import buckets_from_json
from irlkit.activity.timeline import build_timeline

#: The errors the readers document (both are ValueErrors that name the file and field).
DOCUMENTED = (ActivityFormatError, RulesError)

KEYS = [
    "buckets",
    "events",
    "type",
    "id",
    "hostname",
    "timestamp",
    "duration",
    "data",
    "app",
    "title",
    "url",
    "status",
    "package",
    "categories",
    "name",
    "rule",
    "regex",
    "ignore_case",
]
TYPES = ["currentwindow", "web.tab.current", "afkstatus", "os.screen.state", "x"]

STAMPS = st.one_of(
    st.datetimes(timezones=st.timezones()).map(lambda d: d.isoformat()),
    st.sampled_from(
        [
            "1970-01-01T00:00:00Z",
            "0001-01-01T00:00:00+23:59",
            "9999-12-31T23:59:59.999999-23:59",
            "2025-03-03T10:00:00Z",
            "2025-03-03 10:00:00.5+01:00",
            "2025-02-30T10:00:00Z",
            "",
        ]
    ),
    st.text(max_size=30),
)
#: Well-formed values (most inputs, so the valid path is fuzzed too), extremes included.
GOOD_STAMPS = st.datetimes(
    datetime(1985, 1, 1),
    datetime(2030, 1, 1),
    timezones=st.sampled_from([UTC, timezone(timedelta(hours=1)), timezone(timedelta(hours=-5))]),
).map(lambda d: d.isoformat())
GOOD_DURATIONS = st.one_of(st.floats(0, 4000), st.sampled_from([0, 60, 2.0**31, 1e9]))
GOOD_DATA = st.fixed_dictionaries(
    {"app": st.sampled_from(["Code", "Firefox", "Spotify", "x"])},
    optional={
        "title": st.text(max_size=10),
        "url": st.sampled_from(["https://github.com/a", "https://youtube.com", "x"]),
        "status": st.sampled_from(["afk", "not-afk"]),
        "package": st.sampled_from(["com.android.chrome", "com.whatsapp", ""]),
        "screen": st.sampled_from(["interactive", "non-interactive"]),
    },
)

DURATIONS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, 1, 59.5, 60, 2.0**31, 1e308, -1]),
    st.integers(-(2**70), 2**70),
    st.text(max_size=5),
)
JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.floats() | st.integers() | st.text(max_size=20),
    lambda c: (
        st.lists(c, max_size=4)
        | st.dictionaries(st.sampled_from(KEYS) | st.text(max_size=5), c, max_size=5)
    ),
    max_leaves=20,
)


@st.composite
def exports(draw: st.DrawFn) -> Any:
    """Export-shaped objects, often valid, with hostile timestamps, durations and members."""
    if draw(st.integers(0, 9)) == 0:
        return draw(JSON_VALUES)
    buckets = {}
    for i in range(draw(st.integers(0, 3))):
        events = []
        hostile = draw(st.integers(0, 3)) == 0
        for _ in range(draw(st.integers(0, 6))):
            if not hostile:
                events.append(
                    {
                        "timestamp": draw(GOOD_STAMPS),
                        "duration": draw(GOOD_DURATIONS),
                        "data": draw(GOOD_DATA),
                    }
                )
                continue
            data = draw(
                st.dictionaries(
                    st.sampled_from(["app", "title", "url", "status", "package", "screen"]),
                    st.one_of(
                        st.text(max_size=12),
                        st.sampled_from(["Code", "afk", "not-afk"]),
                        JSON_VALUES,
                    ),
                    max_size=4,
                )
            )
            ev: dict[str, Any] = {
                "timestamp": draw(STAMPS),
                "duration": draw(DURATIONS),
                "data": data,
            }
            if draw(st.integers(0, 19)) == 0:
                del ev[draw(st.sampled_from(sorted(ev)))]
            events.append(ev)
        btype = draw(st.sampled_from(TYPES)) if i else "currentwindow"
        buckets[f"b{i}"] = {"id": f"b{i}", "type": btype, "events": events}
    return {"buckets": buckets}


CSV_TEXT = st.one_of(
    st.builds(
        lambda header, rows: header + "\n" + "\n".join(",".join(r) for r in rows),
        st.sampled_from(
            [
                "timestamp,duration,app",
                "timestamp,duration,app,title",
                "\ufefftimestamp,duration,url,title",
                "timestamp,duration,status",
                "timestamp,duration,category,app,title",
                "time,duration",
                "",
            ]
        ),
        st.lists(
            st.one_of(
                st.tuples(GOOD_STAMPS, GOOD_DURATIONS.map(str), st.text("abc ,", max_size=6)).map(
                    list
                ),
                st.lists(
                    st.one_of(STAMPS, DURATIONS.map(str), st.text(max_size=8), st.just('"a,"b')),
                    min_size=1,
                    max_size=5,
                ),
            ),
            max_size=5,
        ),
    ),
    st.text(max_size=200),
)

REGEXES = st.one_of(
    st.text(alphabet="ab(){}[]*+?|\\^$.,0123456789", max_size=30),
    st.sampled_from(
        ["a{4294967296}", "a{1,99999999999999999999}", "(?P<x>a)(?P=x)", "[", "(" * 200]
    ),
)


@st.composite
def rules_objects(draw: st.DrawFn) -> Any:
    if draw(st.integers(0, 4)) == 0:
        return draw(JSON_VALUES)
    cats = []
    for _ in range(draw(st.integers(0, 4))):
        rule: Any = {
            "type": draw(st.sampled_from(["regex", None, "none", "other"])),
            "regex": draw(REGEXES),
        }
        if draw(st.booleans()):
            rule["ignore_case"] = draw(JSON_VALUES)
        cats.append(
            {
                "name": draw(st.one_of(st.lists(st.text(max_size=5), max_size=3), JSON_VALUES)),
                "rule": rule,
            }
        )
    return {"categories": cats}


def _write(data: bytes, suffix: str) -> Path:
    fh = tempfile.NamedTemporaryFile(suffix=suffix, delete=False)
    with fh:
        fh.write(data)
    return Path(fh.name)


#: Byte sequences that are not UTF-8 but pass yajl's own check (overlong forms, surrogates,
#: beyond U+10FFFF): they reach Python's decoder.
NOT_UTF8 = [b"", b"\xc0\x80", b"\xc1\xbf", b"\xe0\x80\x80", b"\xed\xa0\x80", b"\xf4\x90\x80\x80"]


def json_file_target(obj: Any, garble: int, inside: bytes) -> None:
    """``garble``: one byte replaced; or, when ``inside`` is given, that sequence (not UTF-8)
    put inside the first string after that place."""
    raw = json.dumps(obj).encode()
    if inside and raw:
        quote = raw.find(b'"', garble % len(raw))
        if quote >= 0:
            raw = raw[: quote + 1] + inside + raw[quote + 1 :]
    elif garble and raw:
        pos = garble % len(raw)
        raw = raw[:pos] + bytes([garble % 256]) + raw[pos + 1 :]
    path = _write(raw, ".json")
    try:
        load_export(path)
    except DOCUMENTED as exc:  # a file's error names the file
        assert path.name in str(exc), str(exc)
        raise
    finally:
        path.unlink()


def json_object_target(obj: Any) -> None:
    buckets_from_json(obj)


def csv_target(text: str, encoding: str) -> None:
    path = _write(text.encode(encoding, "replace"), ".csv")
    try:
        read_csv_bucket(path)
    except DOCUMENTED as exc:
        assert path.name in str(exc), str(exc)
        raise
    finally:
        path.unlink()


def rules_target(obj: Any, as_file: bool, depth: int) -> None:
    if as_file:
        text = json.dumps(obj) if depth == 0 else "[" * depth + "]" * depth
        path = _write(text.encode(), ".json")
        try:
            load_rules(path)
        except DOCUMENTED as exc:
            assert path.name in str(exc), str(exc)
            raise
        finally:
            path.unlink()
    else:
        parse_rules(obj)


def timeline_target(obj: Any) -> None:
    buckets = buckets_from_json(obj)
    tl = build_timeline(buckets, clock=LocalClock("Europe/Berlin"))
    # bounded: each window event reaches at most a day and two cells
    n_events = sum(b.n_events for b in buckets if b.type == "currentwindow")
    assert tl.n_steps <= n_events * (1440 + 2)


#: name -> (target, the strategies of its arguments)
TARGETS: dict[str, tuple[Callable[..., None], tuple[st.SearchStrategy[Any], ...]]] = {
    "json-file": (
        json_file_target,
        (exports(), st.integers(0, 10_000), st.sampled_from(NOT_UTF8)),
    ),
    "json-object": (json_object_target, (exports(),)),
    "csv": (csv_target, (CSV_TEXT, st.sampled_from(["utf-8", "latin-1", "utf-16"]))),
    "rules": (rules_target, (rules_objects(), st.booleans(), st.sampled_from([0, 0, 0, 100_000]))),
    "timeline": (timeline_target, (exports(),)),
}
