"""The command line's one error path: `error: ...`, exit 2, no traceback, nothing destroyed."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from irlkit import _io
from irlkit.cli import app


def _run(*args: str) -> tuple[int, str]:
    result = CliRunner().invoke(app, list(args))
    return result.exit_code, result.output


def _one_error(code: int, output: str, *needles: str) -> None:
    assert code == 2, output
    assert "Traceback" not in output and "╭" not in output, output
    lines = [line for line in output.splitlines() if line.startswith("error: ")]
    assert len(lines) == 1, output
    for needle in needles:
        assert needle in lines[0], output


@pytest.fixture
def demos(tmp_path: Path) -> Path:
    out = tmp_path / "d.npz"
    code, output = _run(
        "demos", "generate", "mountaincar", "--expert", "heuristic", "--episodes", "2",
        "--out", str(out),
    )  # fmt: skip
    assert code == 0, output
    return out


@pytest.mark.parametrize(
    ("args", "needles"),
    [
        (["gridworld", "--gamma", "1.5"], ["--gamma must be in [0, 1); got 1.5"]),
        (["gridworld", "--rmax", "inf"], ["--rmax must be a finite number > 0; got inf"]),
        (["gridworld", "--rmax", "0"], ["--rmax"]),
        (["run", "mountaincar", "--gamma", "1.5"], ["--gamma must be in [0, 1); got 1.5"]),
        (["run", "mountaincar", "--gamma", "1"], ["--gamma", "cannot set a horizon"]),
        (["run", "mountaincar", "--penalty", "-1"], ["--penalty must be a finite number >= 1"]),
        (["run", "mountaincar-nr00", "--gamma", "1"], ["--gamma", "horizon"]),
        (["run", "acrobot", "--gamma", "-0.1"], ["--gamma must be in [0, 1)"]),
        (["clone", "nope.npz", "--out", "p"], ["nope.npz: no such npz file"]),
        (["run", "mountaincar", "--mlirl-goal", "ignore"], ["--mlirl-goal needs --demos"]),
        (["run", "acrobot", "--mlirl-first-key", "free"], ["--mlirl-first-key needs --demos"]),
        (
            ["run", "mountaincar", "--demos", "nope.npz", "--mlirl-first-key", "drop"],
            ["--mlirl-first-key must be one of bias, choice, free, lapse; got 'drop'"],
        ),
        (
            ["run", "acrobot", "--demos", "nope.npz", "--mlirl-goal", "require"],
            ["--mlirl-goal must be one of prefer, ignore; got 'require'"],
        ),
    ],
)
def test_bad_arguments_fail_up_front_with_one_line(
    args: list[str], needles: list[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    _one_error(*_run(*args), *needles)
    assert not (tmp_path / "runs").exists() and not (tmp_path / "p").exists()


@pytest.mark.parametrize("kind", ["truncated", "random", "wrong-key", "pickled"])
def test_a_damaged_npz_is_one_named_error(kind: str, demos: Path, tmp_path: Path) -> None:
    raw = demos.read_bytes()
    bad = tmp_path / f"{kind}.npz"
    if kind == "truncated":
        bad.write_bytes(raw[: len(raw) // 2])
    elif kind == "random":
        bad.write_bytes(np.random.default_rng(0).bytes(3000))
    elif kind == "wrong-key":
        np.savez(bad, observations=np.zeros((3, 2)))
    else:
        np.savez(bad, obs=np.array([{"a": 1}], dtype=object), allow_pickle=True)
    code, output = _run("clone", str(bad), "--out", str(tmp_path / "p"))
    _one_error(code, output, f"{kind}.npz")
    assert "pickle.load" not in output


def test_debug_shows_the_traceback(tmp_path: Path) -> None:
    result = CliRunner().invoke(app, ["--debug", "clone", str(tmp_path / "no.npz"), "--out", "p"])
    assert isinstance(result.exception, FileNotFoundError)


@pytest.mark.parametrize("flag", ["--overwrite", "--force"])
def test_clone_never_replaces_its_input(flag: str, demos: Path) -> None:
    before = demos.read_bytes()
    _one_error(*_run("clone", str(demos), "--out", str(demos), flag), "not a run folder")
    assert demos.read_bytes() == before


def test_activity_never_replaces_its_input(tmp_path: Path) -> None:
    export = tmp_path / "my.json"
    export.write_text('{"buckets": {}}')
    code, output = _run("activity", str(export), "--out", str(export), "--overwrite")
    _one_error(code, output, "my.json", "not a run folder")
    assert export.read_text() == '{"buckets": {}}'


def test_demos_generate_refuses_an_existing_file_unless_told(demos: Path, tmp_path: Path) -> None:
    args = ["demos", "generate", "mountaincar", "--expert", "heuristic", "--episodes", "1"]
    _one_error(*_run(*args, "--out", str(demos)), "--out", "exists")
    assert _run(*args, "--out", str(demos), "--overwrite")[0] == 0  # irlkit's own file
    theirs = tmp_path / "theirs.npz"
    np.savez(theirs, x=np.arange(3))
    _one_error(*_run(*args, "--out", str(theirs), "--overwrite"), "not a demonstrations file")
    with np.load(theirs) as z:
        assert z.files == ["x"]


def test_activity_simulate_refuses_an_existing_file_unless_told(tmp_path: Path) -> None:
    out = tmp_path / "x.json"
    args = ["activity", "simulate", "--persona", "deep-worker", "--days", "1", "--out", str(out)]
    assert _run(*args)[0] == 0
    _one_error(*_run(*args), "--out", "exists")
    assert _run(*args, "--overwrite")[0] == 0  # an export: replaced when told
    notes = tmp_path / "notes.json"
    notes.write_text('{"mine": true}')
    args[-1] = str(notes)
    _one_error(*_run(*args, "--overwrite"), "not an ActivityWatch export")
    assert json.loads(notes.read_text()) == {"mine": True}


def test_an_unwritable_out_is_refused_before_the_work_naming_the_users_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    real_access = _io.os.access
    monkeypatch.setattr(_io.os, "access", lambda p, mode: Path(p) != ro and real_access(p, mode))
    try:
        code, output = _run("gridworld", "--out", str(ro / "run"))
    finally:
        ro.chmod(0o755)
    _one_error(code, output, "--out", "ro/run", "cannot write in")
    assert ".tmp" not in output and "lambda0" not in output


def test_an_existing_out_is_refused_before_the_work(tmp_path: Path) -> None:
    (tmp_path / "run").mkdir()
    code, output = _run("gridworld", "--out", str(tmp_path / "run"))
    _one_error(code, output, "--out", "exists")
    assert "lambda0" not in output


def test_a_tampered_policy_is_one_named_error(tmp_path: Path) -> None:
    folder = tmp_path / "pol"
    folder.mkdir()
    (folder / "config.json").write_text(json.dumps({"format": "irlkit.cloned-policy/1"}))
    (folder / "weights.npz").write_bytes(b"junk")
    code, output = _run("evaluate", str(folder), "--env", "mountaincar", "--episodes", "2")
    _one_error(code, output, "config.json", "missing field")


def test_demonstrations_of_the_wrong_env_are_one_named_error(tmp_path: Path) -> None:
    acro = tmp_path / "acro.npz"
    code, output = _run(
        "demos", "generate", "acrobot", "--expert", "heuristic", "--episodes", "1",
        "--out", str(acro),
    )  # fmt: skip
    assert code == 0, output
    code, output = _run(
        "run", "mountaincar", "--quick", "--demos", str(acro), "--out", str(tmp_path / "r")
    )
    _one_error(code, output, "acro.npz: these are Acrobot-v1 demonstrations, not MountainCar-v0")
    assert not (tmp_path / "r").exists()
