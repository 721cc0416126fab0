"""The results page and the README's table are what scripts/results_page.py makes from the
committed records, and benchmarks/record.py keeps a command's own JSON output with its context."""

from __future__ import annotations

import importlib.util
import json
import shlex
import sys
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _load(path: str, name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, ROOT / path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


page = _load("scripts/results_page.py", "results_page")
recorder = _load("benchmarks/record.py", "record")


def test_the_committed_page_is_the_generated_one() -> None:
    records = page.load_records()
    names = {r["name"] for r in records}
    assert {"gridworld", "mountaincar", "mountaincar-nr00", "acrobot", "mountaincar-demos"} <= names
    assert (ROOT / "docs" / "results.md").read_text() == page.results_page(records)


def test_the_readme_block_is_the_generated_table() -> None:
    readme = (ROOT / "README.md").read_text()
    table = page.headline_table(page.load_records())
    assert page.readme_with_block(readme, table) == readme
    assert table in readme


def test_every_committed_record_has_its_context() -> None:
    for path in sorted((ROOT / "benchmarks" / "results").glob("*.json")):
        rec = json.loads(path.read_text())
        assert rec["name"] == path.stem, path
        for field in ("date", "commit", "command", "wall_seconds", "load_before", "load_after"):
            assert rec[field] is not None, (path, field)
        assert {"cpu", "cores", "memory_gb"} <= set(rec["machine"]), path
        assert rec["result"], path


def test_every_spec_reads_its_own_record() -> None:
    """Each shown value of a committed record resolves (a renamed metric fails here)."""
    for rec in page.load_records():
        spec = page.SPECS.get(rec["name"])
        if spec is None:
            continue
        assert page.fill(spec.headline, rec["result"], rec["name"])
        for _, template in spec.keys:
            assert page.fill(template, rec["result"], rec["name"])
        if spec.table is not None:
            lines = page.rows_table(spec.table, rec["result"], rec["name"])
            assert len(lines) > 2


def test_lookup_paths() -> None:
    obj = {"a": {"b": [1.5, 2.5]}, "r": [{"label": "0", "x": 1}, {"label": "auto", "x": 2}]}
    assert page.lookup(obj, "a.b[1]") == 2.5
    assert page.lookup(obj, "r[label=auto].x") == 2
    with pytest.raises(KeyError, match="no key 'c'"):
        page.lookup(obj, "a.c")
    with pytest.raises(KeyError, match="no item with label = 7"):
        page.lookup(obj, "r[label=7].x")
    with pytest.raises(KeyError, match=r"benchmarks/results/x\.json: .*no key 'zz'"):
        page.fill("{zz:.1f}", obj, "x")


def test_lookup_every_item_and_the_functions() -> None:
    obj = {"rows": [{"n": 2, "g": [[0.5, 0.1, 0.9]]}, {"n": 3, "g": [[1.0, 0.2, 1.5], [2, 1, 3]]}]}
    assert page.lookup(obj, "rows[*].n") == [2, 3]
    assert page.lookup(obj, "rows[*].g[*][2]") == [0.9, 1.5, 3]
    assert page.lookup(obj, "rows[1].g[*]") == [[1.0, 0.2, 1.5], [2, 1, 3]]
    with pytest.raises(KeyError, match="not a list"):
        page.lookup({"a": {"b": 1}}, "a[*].b")
    assert page.fill("{sum(rows[*].n)} of {len(rows)}", obj, "x") == "5 of 2"
    assert page.fill("{min(rows[*].g[*][1]):.1f}..{max(rows[*].g[*][2])}", obj, "x") == "0.1..3"
    assert page.fill("[{min(e[*]):.2f}, {v:.2f}]", {"e": [], "v": None}, "x") == "[n/a, n/a]"


def test_rows_table() -> None:
    table = page.Table(
        "rows", (("task", "{task}"), ("gap | mean", "{gap:.2f}"), ("seeds", "{len(s)}")), "Rows."
    )
    result = {
        "rows": [{"task": "a", "gap": 0.25, "s": [0, 1]}, {"task": "b", "gap": None, "s": []}]
    }
    assert page.rows_table(table, result, "x") == [
        "Rows.",
        "",
        "| task | gap \\| mean | seeds |",
        "|---|---|---|",
        "| a | 0.25 | 2 |",
        "| b | n/a | 0 |",
    ]
    with pytest.raises(KeyError, match=r"benchmarks/results/x\.json: .*no key 'task'.*rows\[1\]"):
        page.rows_table(table, {"rows": [result["rows"][0], {"gap": 1.0, "s": []}]}, "x")
    with pytest.raises(KeyError, match="rows is not a list"):
        page.rows_table(table, {"rows": {"task": "a"}}, "x")


def test_readme_block_needs_its_markers() -> None:
    with pytest.raises(ValueError, match="results:start"):
        page.readme_with_block("no markers here", "table")
    text = f"head\n{page.START}\nold\n{page.END}\ntail\n"
    assert page.readme_with_block(text, "new") == f"head\n{page.START}\nnew\n{page.END}\ntail\n"


def _python(code: str) -> list[str]:
    return [sys.executable, "-c", code]


def test_recorder_keeps_a_benchmarks_json_line(tmp_path: Path) -> None:
    argv = _python("print('progress'); print('{\"ratio\": 2.5}')")
    out = recorder.record(
        "tiny",
        argv,
        setup=(_python("pass"),),
        cwd=tmp_path,
        results=tmp_path / "results",
    )
    rec = json.loads(out.read_text())
    assert out == tmp_path / "results" / "tiny.json"
    assert rec["result"] == {"ratio": 2.5} and rec["source"] == "stdout"
    assert rec["timings"] is None
    assert rec["command"] == shlex.join(argv)
    assert len(rec["setup"]) == 1 and rec["setup"][0]["wall_seconds"] >= 0
    assert rec["wall_seconds"] >= 0 and rec["cpu_seconds"] >= 0
    assert rec["load_before"] >= 0 and rec["load_after"] >= 0
    assert rec["machine"]["cores"] >= 1 and rec["machine"]["cpu"]
    assert len(rec["date"]) == 20 and rec["date"].endswith("Z")


def test_recorder_reads_a_new_run_folder(tmp_path: Path) -> None:
    (tmp_path / "runs" / "old").mkdir(parents=True)
    (tmp_path / "runs" / "old" / "metrics.json").write_text('{"x": 0}')
    code = (
        "import json, pathlib; d = pathlib.Path('runs/new-1'); d.mkdir(); "
        "(d / 'metrics.json').write_text(json.dumps({'x': 1})); "
        "(d / 'timings.json').write_text(json.dumps({'seconds': 3.0}))"
    )
    rec = json.loads(
        recorder.record("run", _python(code), cwd=tmp_path, results=tmp_path).read_text()
    )
    assert rec["source"] == "runs/new-1"
    assert rec["result"] == {"x": 1} and rec["timings"] == {"seconds": 3.0}


def test_recorder_reads_a_methods_folder_named_by_out(tmp_path: Path) -> None:
    code = (
        "import json, pathlib, sys; d = pathlib.Path(sys.argv[2]); "
        "(d / 'mlirl').mkdir(parents=True); "
        "(d / 'mlirl' / 'metrics.json').write_text(json.dumps({'epic_true': 0.5}))"
    )
    argv = [sys.executable, "-c", code, "--out", "somewhere/run"]
    rec = json.loads(recorder.record("demos", argv, cwd=tmp_path, results=tmp_path).read_text())
    assert rec["source"] == "somewhere/run"
    assert rec["result"] == {"mlirl": {"epic_true": 0.5}}


def test_recorder_writes_nothing_for_a_failing_or_silent_command(tmp_path: Path) -> None:
    with pytest.raises(recorder.RecordError, match="exited with status 3"):
        recorder.record("bad", _python("raise SystemExit(3)"), cwd=tmp_path, results=tmp_path)
    with pytest.raises(recorder.RecordError, match="no output found"):
        recorder.record("quiet", _python("print('hello')"), cwd=tmp_path, results=tmp_path)
    with pytest.raises(recorder.RecordError, match="could not be started"):
        recorder.record("none", ["/nonexistent/command"], cwd=tmp_path, results=tmp_path)
    with pytest.raises(recorder.RecordError, match="plain file name"):
        recorder.record("../x", _python("pass"), cwd=tmp_path, results=tmp_path)
    assert sorted(tmp_path.iterdir()) == []


def test_recorder_command_line_needs_the_separator(capsys: pytest.CaptureFixture[str]) -> None:
    assert recorder.main(["name", "python", "-V"]) == 2
    assert "usage" in capsys.readouterr().err


def test_the_site_builds_with_warnings_as_errors(tmp_path: Path) -> None:
    """mkdocs.yml and docs/ build with --strict (--quiet would hide the warnings strict counts)."""
    pytest.importorskip("mkdocs")
    pytest.importorskip("mkdocstrings")
    import os
    import subprocess

    makefile = (ROOT / "Makefile").read_text()
    build = [line for line in makefile.splitlines() if "mkdocs build" in line]
    assert len(build) == 1 and "--strict" in build[0] and "--quiet" not in build[0]
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert (tmp_path / "site" / "api" / "index.html").is_file()
    assert (tmp_path / "site" / "results" / "index.html").is_file()
