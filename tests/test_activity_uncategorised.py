"""`irlkit activity uncategorised`: apps and domains matching no rule, never titles or URLs."""

from __future__ import annotations

import json
from pathlib import Path

from typer.testing import CliRunner

from irlkit.activity.reader import buckets_from_json
from irlkit.activity.uncategorised import domain_of, uncategorised_time
from irlkit.cli import app


def ev(t: str, d: float, **data: str) -> dict[str, object]:
    return {"timestamp": f"2025-03-03T{t}:00+00:00", "duration": d, "data": data}


def export() -> dict[str, object]:
    win = [
        ev("10:00", 600, app="Code", title="secret-project.py"),
        ev("10:10", 900, app="Frobnicator", title="Private diary entry"),
        ev("10:25", 300, app="Firefox", title="Some page"),
        ev("10:30", 300, app="Étiquette", title="", package="com.example.unknownapp"),
    ]
    web = [
        ev("10:25", 300, url="https://www.unknown-site.example/private/path?q=1", title="Private")
    ]
    afk = [ev("10:00", 2100, status="not-afk")]
    return {
        "buckets": {
            "w": {"id": "w", "type": "currentwindow", "events": win},
            "b": {"id": "b", "type": "web.tab.current", "events": web},
            "a": {"id": "a", "type": "afkstatus", "events": afk},
        }
    }


def test_domain_of() -> None:
    assert domain_of("https://www.example.com/a?b=1") == "example.com"
    assert domain_of("file:///home/me/notes.pdf") == "file:"
    assert domain_of("http://[::1") == ""


def test_uncategorised_apps_and_domains() -> None:
    res = uncategorised_time(buckets_from_json(export()))
    got = {(e.kind, e.name): e.minutes for e in res.entries}
    assert got == {
        ("app", "Frobnicator"): 15.0,
        ("domain", "unknown-site.example"): 5.0,
        ("app", "com.example.unknownapp"): 5.0,
    }
    assert res.entries[0].name == "Frobnicator"
    assert res.active_minutes == 35.0 and res.uncategorised_minutes == 25.0


def test_cli_prints_names_only(tmp_path: Path) -> None:
    p = tmp_path / "e.json"
    p.write_text(json.dumps(export()))
    before = set(tmp_path.iterdir())
    res = CliRunner().invoke(app, ["activity", "uncategorised", str(p)])
    assert res.exit_code == 0, res.output
    assert "Frobnicator" in res.output and "unknown-site.example" in res.output
    assert "com.example.unknownapp" in res.output
    for private in ("secret-project", "diary", "private/path", "Some page", "q=1"):
        assert private not in res.output
    assert set(tmp_path.iterdir()) == before  # nothing written
    assert "25 (71%) match no rule" in res.output
    res = CliRunner().invoke(app, ["activity", "uncategorised"])
    assert res.exit_code == 2


def test_cli_top_says_what_it_leaves_out(tmp_path: Path) -> None:
    p = tmp_path / "e.json"
    p.write_text(json.dumps(export()))
    res = CliRunner().invoke(app, ["activity", "uncategorised", str(p), "--top", "1"])
    assert res.exit_code == 0, res.output
    assert "Frobnicator" in res.output and "60%" in res.output  # 15 of the 25 minutes
    assert "unknown-site.example" not in res.output
    assert "2 more (--top) hold 10.0 minutes." in res.output
