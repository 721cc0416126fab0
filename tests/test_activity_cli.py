"""Tests of `irlkit activity`: the three spellings, the run folder, privacy, and errors."""

from __future__ import annotations

import json
from pathlib import Path

from typer.testing import CliRunner

from irlkit.activity.personas import CATALOG
from irlkit.cli import app

runner = CliRunner()


def test_personas_lists_names() -> None:
    res = runner.invoke(app, ["activity", "personas"])
    assert res.exit_code == 0, res.output
    for name in ("fading-focus", "deep-worker", "distractible"):
        assert name in res.output


def test_simulate_then_analyze_both_spellings(tmp_path: Path) -> None:
    export = tmp_path / "export.json"
    res = runner.invoke(
        app,
        [
            "activity",
            "simulate",
            "--persona",
            "fading-focus",
            "--days",
            "4",
            "--seed",
            "1",
            "--out",
            str(export),
        ],
    )
    assert res.exit_code == 0, res.output
    assert "buckets" in json.loads(export.read_text())
    for spelling in (["activity", str(export)], ["activity", "analyze", str(export)]):
        out = tmp_path / f"run{len(spelling)}"
        res = runner.invoke(
            app,
            [
                *spelling,
                "--bootstrap",
                "2",
                "--no-progress",
                "--out",
                str(out),
                "--persona",
                "fading-focus",
            ],
        )
        assert res.exit_code == 0, res.output
        assert "hours of activity" in res.output
        assert {p.name for p in out.iterdir()} == {
            "config.json",
            "metrics.json",
            "figures",
            "report.md",
        }
        assert {p.name for p in (out / "figures").iterdir()} == {
            "reward.png",
            "policy.png",
            "time.png",
        }
        metrics = json.loads((out / "metrics.json").read_text())
        assert "spearman_true" in metrics and "interval_coverage_true" in metrics
        config = json.loads((out / "config.json").read_text())
        assert config["method"] == "mce" and config["bootstrap"] == 2
        # Privacy: no window title or URL of the export appears in any output.
        text = "".join(p.read_text() for p in out.iterdir() if p.is_file())
        for items in CATALOG.values():
            for _, title, url in items:
                assert title not in text
                assert not url or url not in text


def test_bad_export_writes_nothing(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text(
        '{"buckets": {"w": {"type": "currentwindow", "events": '
        '[{"timestamp": "2025-01-01T09:00:00", "duration": 1, "data": {}}]}}}'
    )
    out = tmp_path / "run"
    res = runner.invoke(app, ["activity", str(bad), "--out", str(out), "--no-progress"])
    assert res.exit_code == 2
    assert "bucket 'w', event 0, field 'timestamp'" in res.output
    assert not out.exists()


def test_bad_method_and_persona(tmp_path: Path) -> None:
    res = runner.invoke(
        app, ["activity", "simulate", "--persona", "x", "--out", str(tmp_path / "e.json")]
    )
    assert res.exit_code == 2 and "unknown persona" in res.output
    export = tmp_path / "e.json"
    runner.invoke(
        app,
        ["activity", "simulate", "--persona", "deep-worker", "--days", "2", "--out", str(export)],
    )
    res = runner.invoke(
        app,
        ["activity", str(export), "--method", "svm", "--no-progress", "--out", str(tmp_path / "r")],
    )
    assert res.exit_code == 2 and "method must be one of" in res.output


def test_rules_groups_and_hour_blocks(tmp_path: Path) -> None:
    from irlkit.activity.categories import default_rules_text

    export = tmp_path / "e.json"
    runner.invoke(
        app,
        ["activity", "simulate", "--persona", "distractible", "--days", "3", "--out", str(export)],
    )
    rules = tmp_path / "rules.json"
    rules.write_text(default_rules_text())
    out = tmp_path / "run"
    res = runner.invoke(
        app,
        [
            "activity",
            str(export),
            "--rules",
            str(rules),
            "--groups",
            "Job=Work",
            "--groups",
            "Fun=Entertainment",
            "--hour-blocks",
            "2",
            "--step",
            "60s",
            "--utc-offset",
            "2",
            "--bootstrap",
            "0",
            "--intervals",
            "bootstrap",
            "--no-progress",
            "--out",
            str(out),
        ],
    )
    assert res.exit_code == 0, res.output
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["n_reward_states"] == 3 * 5 * 2
    assert {"minutes_Job", "minutes_Fun", "minutes_Other"} <= set(metrics)
    assert json.loads((out / "config.json").read_text())["utc_offset_hours"] == 2
    bad = tmp_path / "bad_rules.json"
    bad.write_text('{"categories": [{"name": ["W"], "rule": {"type": "regex", "regex": "("}}]}')
    res = runner.invoke(
        app,
        [
            "activity",
            str(export),
            "--rules",
            str(bad),
            "--no-progress",
            "--out",
            str(tmp_path / "r2"),
        ],
    )
    assert res.exit_code == 2 and "field 'regex'" in res.output
    assert not (tmp_path / "r2").exists()


def test_existing_out_is_refused_before_the_analysis(tmp_path: Path, monkeypatch) -> None:
    import irlkit.activity.analysis as analysis

    export = tmp_path / "e.json"
    res = runner.invoke(
        app,
        ["activity", "simulate", "--persona", "deep-worker", "--days", "2", "--out", str(export)],
    )
    assert res.exit_code == 0, res.output
    out = tmp_path / "run"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    real_analyze = analysis.analyze_buckets
    calls: list[object] = []

    def spy(*args, **kwargs):  # type: ignore[no-untyped-def]
        calls.append(args)
        return real_analyze(*args, **kwargs)

    monkeypatch.setattr(analysis, "analyze_buckets", spy)
    args = ["activity", str(export), "--bootstrap", "0", "--no-progress", "--out", str(out)]
    res = runner.invoke(app, args)
    assert res.exit_code == 2
    assert "exists" in res.output and "--overwrite" in res.output
    assert calls == []  # refused before any analysis
    assert [p.name for p in out.iterdir()] == ["keep.txt"]
    res = runner.invoke(app, [*args, "--overwrite"])
    assert res.exit_code == 0, res.output
    assert len(calls) == 1
    assert not (out / "keep.txt").exists() and (out / "metrics.json").exists()
