"""Tests of the readers' bounds and file errors: the sane window, CSV formats, named failures."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import numpy as np
import pytest

from irlkit.activity.buckets import ActivityFormatError
from irlkit.activity.files import CSV_FIELD_LIMIT, load_export, read_csv_bucket
from irlkit.activity.reader import buckets_from_json
from irlkit.activity.timeline import build_timeline
from irlkit.activity.timestamps import EARLIEST, MAX_DURATION


def window(events: list[tuple[str, float]]) -> dict[str, object]:
    return {
        "buckets": {
            "w": {
                "id": "w",
                "type": "currentwindow",
                "events": [
                    {"timestamp": t, "duration": d, "data": {"app": "Code", "title": "x"}}
                    for t, d in events
                ],
            }
        }
    }


@pytest.mark.parametrize(
    "stamp", ["1970-01-01T00:00:00Z", "0001-01-01T00:00:00+00:00", "9999-12-31T23:59:59Z"]
)
def test_events_outside_the_sane_window_are_dropped_and_counted(stamp: str) -> None:
    (b,) = buckets_from_json(window([("2025-03-03T10:00:00Z", 60.0), (stamp, 60.0)]))
    assert b.n_events == 1 and b.n_dropped == 1 and b.n_clipped == 0
    assert b.start[0] >= EARLIEST
    tl = build_timeline([b])
    assert tl.n_steps == 1  # one minute, not decades of steps


@pytest.mark.parametrize(
    "stamp",
    ["0001-01-01T00:00:00+23:59", "9999-12-31 23:59:59.5-23:59:30", "1989-12-31T23:59:59Z"],
)
def test_extreme_timestamps_in_other_forms_are_dropped(stamp: str) -> None:
    (b,) = buckets_from_json(window([("2025-03-03T10:00:00Z", 60.0), (stamp, 1.0)]))
    assert b.n_events == 1 and b.n_dropped == 1


def test_long_durations_are_cut_to_a_day_and_counted() -> None:
    (b,) = buckets_from_json(
        window([("2025-03-03T10:00:00Z", 2.0**31), ("2025-03-05T10:00:00Z", 60.0)])
    )
    assert b.n_clipped == 1 and b.n_dropped == 0
    np.testing.assert_array_equal(b.duration, [MAX_DURATION, 60.0])
    tl = build_timeline([b])
    assert tl.n_steps == 1441


def test_csv_with_byte_order_mark_and_the_web_ui_report_columns(tmp_path: Path) -> None:
    p = tmp_path / "events.csv"
    p.write_text(
        "\ufefftimestamp,duration,category,app,title\n"
        '2025-03-03T10:00:00+00:00,60.5,"Work,Programming",Code,a.py\n'
        "2025-03-03T10:01:00+00:00,30,Uncategorized,Calc,'=1+1\n",
        encoding="utf-8",
    )
    b = read_csv_bucket(p)
    assert b.type == "currentwindow" and b.n_events == 2
    assert b.data["app"].tolist() == ["Code", "Calc"]
    assert b.data["title"].tolist() == ["a.py", "=1+1"]  # the formula escape undone


def test_headerless_report_csv_is_named(tmp_path: Path) -> None:
    p = tmp_path / "events.csv"
    p.write_text('2025-03-03T10:00:00+00:00,60.5,"Work,Programming"\n', encoding="utf-8")
    with pytest.raises(ActivityFormatError, match=r"events.csv: a CSV without a header row"):
        read_csv_bucket(p)


def test_csv_field_over_the_limit_is_named(tmp_path: Path) -> None:
    p = tmp_path / "big.csv"
    p.write_text(
        "timestamp,duration,app,title\n"
        f"2025-03-03T10:00:00+00:00,1,Code,{'x' * (CSV_FIELD_LIMIT + 1)}\n",
        encoding="utf-8",
    )
    with pytest.raises(ActivityFormatError, match=rf"big.csv: line 2: .*{CSV_FIELD_LIMIT}"):
        read_csv_bucket(p)


def test_non_utf8_csv_and_json_are_named(tmp_path: Path) -> None:
    p = tmp_path / "latin.csv"
    p.write_bytes("timestamp,duration,app\n2025-03-03T10:00:00Z,1,Caf\xe9\n".encode("latin-1"))
    with pytest.raises(ActivityFormatError, match=r"latin.csv: not UTF-8 text"):
        read_csv_bucket(p)
    j = tmp_path / "latin.json"
    j.write_bytes(
        json.dumps(window([("2025-03-03T10:00:00Z", 1.0)]))
        .replace("Code", "Caf\xe9")
        .encode("latin-1")
    )
    with pytest.raises(ActivityFormatError, match=r"latin.json: not UTF-8 text"):
        load_export(j)


def test_directory_unreadable_file_and_no_window_events_each_named(tmp_path: Path) -> None:
    with pytest.raises(ActivityFormatError, match=re.escape(tmp_path.name) + ": is a directory"):
        load_export(tmp_path)
    with pytest.raises(ActivityFormatError, match=r"nope\.json: no such file"):
        load_export(tmp_path / "nope.json")
    p = tmp_path / "locked.json"
    p.write_text(json.dumps(window([("2025-03-03T10:00:00Z", 1.0)])))
    p.chmod(0)
    try:
        if os.geteuid() != 0:  # root reads anything
            with pytest.raises(ActivityFormatError, match=r"locked\.json: cannot be read"):
                load_export(p)
    finally:
        p.chmod(0o600)
    afk = tmp_path / "afk.json"
    afk.write_text(
        json.dumps(
            {
                "buckets": {
                    "a": {
                        "id": "a",
                        "type": "afkstatus",
                        "events": [
                            {
                                "timestamp": "2025-03-03T10:00:00Z",
                                "duration": 5,
                                "data": {"status": "afk"},
                            }
                        ],
                    }
                }
            }
        )
    )
    with pytest.raises(
        ActivityFormatError, match=r"afk.json: no window events.*a \(afkstatus, 1 events\)"
    ):
        load_export(afk)


def test_unreadable_file_as_a_user_without_root(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The message for a file that cannot be opened, forced through a permission error."""
    import builtins

    p = tmp_path / "x.json"
    p.write_text("{}")
    real = builtins.open

    def deny(file: object, *a: object, **k: object) -> object:
        if str(file) == str(p):
            raise PermissionError(13, "Permission denied")
        return real(file, *a, **k)  # type: ignore[call-overload]

    monkeypatch.setattr(builtins, "open", deny)
    with pytest.raises(ActivityFormatError, match=r"x\.json: cannot be read: permission denied"):
        load_export(p)
