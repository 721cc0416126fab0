"""Tests of the person's own time: zones with daylight saving, the day start, local hours."""

from __future__ import annotations

import json
from datetime import datetime, timedelta
from pathlib import Path
from zoneinfo import ZoneInfo

import numpy as np
import pytest
from typer.testing import CliRunner

from irlkit.activity.categories import parse_rules
from irlkit.activity.export import Bucket
from irlkit.activity.localtime import (
    LocalClock,
    TimeZoneError,
    format_day_start,
    local_zone_name,
    parse_day_start,
    zone_info,
)
from irlkit.activity.timeline import build_timeline
from irlkit.cli import app

RULES = parse_rules(
    {"categories": [{"name": ["Work"], "rule": {"type": "regex", "regex": "Code"}}]}
)


def window(rows: list[tuple[float, float]], app_name: str = "Code") -> Bucket:
    """A window bucket of ``(start, duration)`` events, timestamps written in UTC."""
    n = len(rows)
    return Bucket(
        "w",
        "currentwindow",
        "host",
        np.array([r[0] for r in rows], dtype=np.float64),
        np.array([r[1] for r in rows], dtype=np.float64),
        np.zeros(n),
        {"app": [app_name] * n, "title": ["t"] * n},
    )


def epoch(text: str) -> float:
    return datetime.fromisoformat(text).timestamp()


def test_day_start_parsing() -> None:
    assert parse_day_start("04:00") == 4.0
    assert parse_day_start("4:30") == 4.5
    assert parse_day_start(0) == 0.0
    assert format_day_start(4.5) == "04:30"
    for bad in ("24:00", "4h", "04:60", "", "-1:00"):
        with pytest.raises(TimeZoneError, match="day start"):
            parse_day_start(bad)
    with pytest.raises(TimeZoneError, match="day start"):
        parse_day_start(float("nan"))


def test_zone_names() -> None:
    assert zone_info("Europe/Berlin") == ZoneInfo("Europe/Berlin")
    assert zone_info("UTC+05:30").utcoffset(None) == timedelta(hours=5, minutes=30)
    assert zone_info("UTC-03:00").utcoffset(None) == timedelta(hours=-3)
    for bad in ("Nowhere/City", "../../etc/passwd", "", " UTC", "UTC+25:00"):
        with pytest.raises(TimeZoneError, match="time zone"):
            zone_info(bad)
    with pytest.raises(TimeZoneError, match="not both"):
        LocalClock.resolve("Europe/Berlin", utc_offset_hours=1.0)
    assert LocalClock.resolve(utc_offset_hours=-5).zone == "UTC-05:00"
    assert LocalClock.resolve(utc_offset_hours=0).zone == "UTC"


def test_machine_zone_follows_tz(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("TZ", "America/Sao_Paulo")
    assert local_zone_name() == "America/Sao_Paulo"
    assert LocalClock.resolve().zone == "America/Sao_Paulo"
    monkeypatch.setenv("TZ", "Not/AZone")  # unusable: the system's zone instead
    assert local_zone_name() != "Not/AZone"


@pytest.mark.parametrize("zone", ["Europe/Berlin", "Australia/Lord_Howe", "America/St_Johns"])
def test_offsets_match_zoneinfo_across_both_changes_of_a_year(zone: str) -> None:
    """Every minute around each daylight-saving change of 2025 (Lord Howe shifts by 30 min)."""
    tz = ZoneInfo(zone)
    clock = LocalClock(zone)
    t = np.arange(epoch("2025-01-01T00:00:00+00:00"), epoch("2026-01-01T00:00:00+00:00"), 60.0)
    off = np.array([tz.utcoffset(datetime.fromtimestamp(x, tz)).total_seconds() for x in t[::97]])
    np.testing.assert_array_equal(clock.offsets(t[::97]), off)
    # the minutes either side of each change, all of them
    changes = np.flatnonzero(np.diff(clock.offsets(t[::60])))
    assert changes.size == 2
    for c in changes:
        near = t[c * 60 - 120 : c * 60 + 180]
        want = [tz.utcoffset(datetime.fromtimestamp(x, tz)).total_seconds() for x in near]
        np.testing.assert_array_equal(clock.offsets(near), want)
        hour, _ = clock.hour_and_day(near)
        assert hour.tolist() == [datetime.fromtimestamp(x, tz).hour for x in near]


def test_one_night_at_the_desk_is_one_day() -> None:
    """22:00 to 02:30 in Berlin (winter: 21:00 to 01:30 UTC) crosses UTC midnight."""
    start = epoch("2025-01-10T21:00:00+00:00")
    win = window([(start + 600.0 * k, 600.0) for k in range(27)])
    tl = build_timeline([win], rules=RULES, clock=LocalClock("Europe/Berlin"))
    assert tl.n_days == 1
    assert tl.timezone == "Europe/Berlin" and tl.day_start == "04:00"
    assert tl.hour[0] == 22 and tl.hour[-1] == 2
    utc = build_timeline([win], rules=RULES, clock=LocalClock("UTC", day_start_hours=0.0))
    assert utc.n_days == 2  # cut at midnight UTC, as before
    # a day start of 01:00 cuts this night at 01:00 Berlin time
    early = build_timeline([win], rules=RULES, clock=LocalClock("Europe/Berlin", 1.0))
    assert early.n_days == 2
    assert int(np.sum(early.day == early.day[0])) == 180  # 22:00 to 01:00


def test_a_month_across_the_change_to_daylight_saving_keeps_local_hours() -> None:
    """Work at 09:00-10:00 Berlin time every day from 15 March to 14 April 2025."""
    tz = ZoneInfo("Europe/Berlin")
    first = datetime(2025, 3, 15, 9, 0, tzinfo=tz)
    starts = [(first + timedelta(days=d)).timestamp() for d in range(31)]
    win = window([(s, 3600.0) for s in starts])
    tl = build_timeline([win], rules=RULES, clock=LocalClock("Europe/Berlin"))
    assert tl.n_days == 31
    assert set(tl.hour.tolist()) == {9}
    # the UTC hour moved from 08 to 07 on 30 March: a fixed offset would see 9 and then 8
    fixed = build_timeline([win], rules=RULES, utc_offset_hours=1.0)
    assert fixed.timezone == "UTC+01:00"
    assert set(fixed.hour.tolist()) == {8, 9}
    assert np.unique(tl.day).size == 31 and np.all(np.diff(np.unique(tl.day)) == 1)


def test_timeline_defaults_to_the_machine_zone(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("TZ", "Asia/Tokyo")
    win = window([(epoch("2025-01-10T00:00:00+00:00"), 600.0)])
    tl = build_timeline([win], rules=RULES)
    assert tl.timezone == "Asia/Tokyo" and tl.hour[0] == 9
    with pytest.raises(ValueError, match="not both"):
        build_timeline([win], rules=RULES, clock=LocalClock("UTC"), utc_offset_hours=1.0)


def _export(path: Path) -> Path:
    evs = [
        {
            "timestamp": f"2025-01-10T{21 + k // 6:02d}:{10 * (k % 6):02d}:00+00:00",
            "duration": 600.0,
            "data": {"app": "Code" if k % 4 else "Spotify", "title": "t"},
        }
        for k in range(18)
    ]
    path.write_text(
        json.dumps({"buckets": {"w": {"id": "w", "type": "currentwindow", "events": evs}}})
    )
    return path


def test_cli_timezone_and_day_start(tmp_path: Path) -> None:
    runner = CliRunner()
    export = _export(tmp_path / "night.json")
    common = ["activity", str(export), "--bootstrap", "0", "--intervals", "bootstrap"]
    res = runner.invoke(app, [*common, "--timezone", "Nowhere/City", "--out", str(tmp_path / "a")])
    assert res.exit_code == 2
    assert "Nowhere/City" in res.output and not (tmp_path / "a").exists()
    res = runner.invoke(app, [*common, "--day-start", "25:00", "--out", str(tmp_path / "b")])
    assert res.exit_code == 2 and "25:00" in res.output
    out = tmp_path / "c"
    res = runner.invoke(
        app,
        [
            *common,
            "--timezone",
            "Europe/Berlin",
            "--day-start",
            "05:30",
            "--no-progress",
            "--out",
            str(out),
        ],
    )
    assert res.exit_code == 0, res.output
    config = json.loads((out / "config.json").read_text())
    assert config["timezone"] == "Europe/Berlin" and config["day_start"] == "05:30"
