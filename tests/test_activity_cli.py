"""Tests of `irlkit activity`: the three spellings, the run folder, privacy, and errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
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
            ".irlkit-files.json",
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
    res = runner.invoke(app, [*args, "--overwrite"])  # not a run folder irlkit wrote: kept
    assert res.exit_code == 2 and "not a run folder irlkit wrote" in res.output
    assert calls == [] and [p.name for p in out.iterdir()] == ["keep.txt"]
    (out / "config.json").write_text('{"command": "activity"}')  # as an earlier run left it
    res = runner.invoke(app, [*args, "--overwrite"])  # a run folder, but keep.txt is the user's
    assert res.exit_code == 2 and "files irlkit did not write (keep.txt)" in res.output
    assert calls == [] and (out / "keep.txt").read_text() == "mine"
    (out / "keep.txt").unlink()
    res = runner.invoke(app, [*args, "--overwrite"])
    assert res.exit_code == 0, res.output
    assert len(calls) == 1 and (out / "metrics.json").exists()
    (out / "notes.txt").write_text("mine")  # beside a finished run: its manifest names its files
    res = runner.invoke(app, [*args, "--overwrite"])
    assert res.exit_code == 2 and "notes.txt" in res.output and len(calls) == 1


def test_group_help_shows_the_analysis_options() -> None:
    res = runner.invoke(app, ["activity", "--help"], terminal_width=200)
    assert res.exit_code == 0, res.output
    shown = " ".join(res.output.replace("│", " ").split())
    for flag in ("--timezone", "--server", "--out", "--method", "--break-edges", "--day-start"):
        assert flag in shown, flag
    for command in ("simulate", "personas", "uncategorised", "analyze"):
        assert command in shown
    assert "analyse" not in shown.replace("Analyse an export", "")  # the alias is hidden


def _simulate(out: Path, *extra: str, days: str = "2") -> tuple[int, str]:
    args = ["activity", "simulate", "--persona", "deep-worker", "--days", days, "--out", str(out)]
    res = runner.invoke(app, [*args, *extra])
    return res.exit_code, res.output


def test_analyse_is_the_same_command_and_config_stores_the_zone_used(
    tmp_path: Path, monkeypatch
) -> None:
    monkeypatch.setenv("TZ", "Asia/Tokyo")  # the machine's zone, as the default takes it
    export = tmp_path / "e.json"
    assert _simulate(export)[0] == 0
    out = tmp_path / "run"
    args = [str(export), "--bootstrap", "0", "--no-progress", "--out", str(out)]
    res = runner.invoke(app, ["activity", "analyse", *args])
    assert res.exit_code == 0, res.output
    assert json.loads((out / "config.json").read_text())["timezone"] == "Asia/Tokyo"
    metrics = json.loads((out / "metrics.json").read_text())
    assert (metrics["timezone"], metrics["day_start"]) == ("Asia/Tokyo", "04:00")
    res = runner.invoke(app, ["activity", "analyze", *args, "--overwrite", "--utc-offset", "2"])
    assert res.exit_code == 0, res.output
    config = json.loads((out / "config.json").read_text())
    assert config["timezone"] is None and config["utc_offset_hours"] == 2  # as given
    assert json.loads((out / "metrics.json").read_text())["timezone"] == "UTC+02:00"


def test_simulate_marks_its_exports_and_never_replaces_a_real_one(tmp_path: Path) -> None:
    from irlkit.activity.files import load_export
    from irlkit.cli.activity import is_simulated_export

    ours = tmp_path / "ours.json"
    assert _simulate(ours)[0] == 0
    assert ours.read_text().lstrip().startswith('{\n  "_irlkit_simulation": {')
    assert is_simulated_export(ours) and load_export([str(ours)])  # readers skip the marker
    assert _simulate(ours, "--overwrite")[0] == 0
    # a real export (even one irlkit could read) is not replaced by --overwrite
    real = tmp_path / "real-export.json"
    text = ours.read_text().replace('"_irlkit_simulation"', '"_exported_by"', 1)
    real.write_text(text)
    assert not is_simulated_export(real)
    code, output = _simulate(real, "--overwrite")
    assert code == 2 and "not an ActivityWatch export irlkit's simulator wrote" in output
    assert "--replace-export" in output and real.read_text() == text
    # a folder is never replaced, even with --replace-export
    folder = tmp_path / "folder.json"
    folder.mkdir()
    assert _simulate(folder, "--replace-export")[0] == 2 and folder.is_dir()
    # the explicit flag replaces the real export
    assert _simulate(real, "--replace-export")[0] == 0 and is_simulated_export(real)


def test_simulate_refuses_days_beyond_memory_before_allocating(tmp_path: Path, monkeypatch) -> None:
    import irlkit.activity.personas as personas

    def no_work(*args, **kwargs):  # type: ignore[no-untyped-def]
        raise AssertionError("simulated though refused")

    monkeypatch.setattr(personas, "simulate_groups", no_work)
    out = tmp_path / "e.json"
    code, output = _simulate(out, days="100000000")
    assert code == 2 and "Traceback" not in output and "MemoryError" not in output
    line = next(x for x in output.splitlines() if x.startswith("error: "))
    assert line.startswith("error: --days 100000000 of persona 'deep-worker' needs about ")
    from irlkit._memory import format_bytes

    want = personas.simulation_bytes(personas.get_persona("deep-worker"), 100_000_000)
    assert f"needs about {format_bytes(want)} of memory, more than the " in line
    assert "available" in line and "simulate at most" in line
    assert not out.exists()
    code, output = _simulate(out, days="0")
    assert code == 2 and "error: --days must be >= 1; got 0" in output


def test_simulation_bytes_bound_the_measured_peak() -> None:
    import tracemalloc

    from irlkit._io import to_json
    from irlkit.activity.personas import get_persona, simulate_export, simulation_bytes

    p = get_persona("distractible")
    tracemalloc.start()
    try:
        to_json(simulate_export(p, 3, 0))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < simulation_bytes(p, 3) < 4 * peak


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--step", "0"], "error: --step '0' must be a positive time like 1m or 30s"),
        (["--step", "1h"], "error: --step '1h' is not a step like 1m or 30s"),
        (["--hour-blocks", "5"], "error: --hour-blocks must divide 24; got 5"),
        (["--break-edges", "0,x"], "error: --break-edges '0,x': item 1 ('x') is not a number"),
        (["--break-edges", "5,1"], "error: --break-edges must be"),
        (["--bootstrap", "-1"], "error: --bootstrap and --min-visits must be >= 0"),
        (["--gamma", "1.5"], "error: --gamma"),
    ],
)
def test_errors_name_the_flag_as_typed(tmp_path: Path, args: list[str], message: str) -> None:
    export = tmp_path / "e.json"
    export.write_text('{"buckets": {}}')
    res = runner.invoke(app, ["activity", str(export), *args, "--out", str(tmp_path / "r")])
    assert res.exit_code == 2, res.output
    lines = [x for x in res.output.splitlines() if x.startswith("error: ")]
    assert len(lines) == 1 and lines[0].startswith(message), res.output
    for field in ("step_minutes", "hour_blocks", "break_edges", "min_visits"):
        assert field not in res.output
    assert not (tmp_path / "r").exists()


def test_the_analysis_shows_progress_with_counts(monkeypatch) -> None:
    import irlkit.activity.fit as fit
    from irlkit.activity.analysis import analyze_buckets
    from irlkit.activity.export import buckets_from_json
    from irlkit.activity.personas import get_persona, simulate_export

    seen: list[tuple[str, object]] = []

    class Recorder:
        def __init__(self, show: bool, description: str, total: float | None = None) -> None:
            seen.append(("start", (show, description, total)))

        def step(self, description: str | None = None) -> None:
            seen.append(("step", description))

        def close(self) -> None:
            seen.append(("close", None))

    monkeypatch.setattr(fit, "ProgressBar", Recorder)
    export = buckets_from_json(simulate_export(get_persona("deep-worker"), 3, 0))
    cfg = fit.AnalysisConfig(bootstrap=2, min_bootstrap_days=2, timezone="UTC")
    res = analyze_buckets(export, cfg, progress=True)
    n = int(res.well.sum())
    assert seen[:4] == [
        ("start", (True, "bootstrap over days 0/2", 2)),
        ("step", "bootstrap over days 1/2"),
        ("step", "bootstrap over days 2/2"),
        ("close", None),
    ]
    assert seen[4] == ("start", (True, f"profile-likelihood intervals 0/{n}", n))
    steps = [d for _, d in seen[5 : n + 5]]
    assert steps == [f"profile-likelihood intervals {i}/{n}" for i in range(1, n + 1)]
    assert seen[n + 5 :] == [("close", None)]
