"""`--overwrite` on every command that writes a run folder: the same word, the same rules.

Without it an existing --out is refused before the work; with it only a run folder irlkit wrote
is replaced (never a file, never someone else's folder), and the old folder stays whole until
the new one is complete.
"""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import pytest
from typer.testing import CliRunner

from irlkit import _io
from irlkit._run_folder import MANIFEST, foreign_files
from irlkit.cli import app

#: Every command that writes a run folder from a config dataclass (`config_command`).
RUN_COMMANDS = [
    ["gridworld"],
    ["run", "mountaincar"],
    ["run", "mountaincar-nr00"],
    ["run", "acrobot"],
    ["run", "continuous-grid"],
    ["run", "gym", "CartPole-v1"],
]


def _run(*args: str) -> tuple[int, str]:
    result = CliRunner().invoke(app, list(args))
    return result.exit_code, result.output


def _one_error(code: int, output: str, *needles: str) -> None:
    assert code == 2, output
    assert "Traceback" not in output, output
    lines = [line for line in output.splitlines() if line.startswith("error: ")]
    assert len(lines) == 1, output
    for needle in needles:
        assert needle in " ".join(lines[0].split()), output


def _irlkit_folder(path: Path) -> Path:
    path.mkdir()
    (path / "config.json").write_text(json.dumps({"experiment": "x", "irlkit_version": "0"}))
    (path / "report.md").write_text("the old run")
    return path


@pytest.mark.parametrize("command", RUN_COMMANDS, ids=lambda c: c[-1])
def test_every_run_command_offers_overwrite(command: list[str]) -> None:
    code, output = _run(*command, "--help")
    assert code == 0, output
    text = " ".join(output.replace("│", " ").split())
    assert "--overwrite" in text and "run folder written by irlkit (never a file)" in text


@pytest.mark.parametrize("command", RUN_COMMANDS, ids=lambda c: c[-1])
def test_overwrite_refuses_a_file_and_a_foreign_folder_before_the_work(
    command: list[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    mine = tmp_path / "notes.txt"
    mine.write_text("mine")
    _one_error(*_run(*command, "--out", str(mine), "--overwrite"), "notes.txt", "not a run folder")
    assert mine.read_text() == "mine"
    theirs = tmp_path / "theirs"
    theirs.mkdir()
    (theirs / "thesis.tex").write_text("mine too")
    _one_error(*_run(*command, "--out", str(theirs), "--overwrite"), "theirs", "not a run folder")
    assert [p.name for p in theirs.iterdir()] == ["thesis.tex"]
    # without --overwrite even irlkit's own folder is refused, naming the flag to pass
    own = _irlkit_folder(tmp_path / "own")
    _one_error(*_run(*command, "--out", str(own)), "--out", "exists", "--overwrite")
    assert (own / "report.md").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt", "own", "theirs"]


def test_gridworld_overwrite_replaces_its_own_run_folder(tmp_path: Path) -> None:
    out = tmp_path / "run"
    code, output = _run("gridworld", "--out", str(out))
    assert code == 0, output
    first = (out / "config.json").read_bytes()
    listed = json.loads((out / MANIFEST).read_text())["files"]
    assert "config.json" in listed and "report.md" in listed and MANIFEST not in listed
    (out / "figures" / "rewards.png").unlink()  # gone from irlkit's own files: still irlkit's
    code, output = _run("gridworld", "--out", str(out), "--overwrite")
    assert code == 0, output
    assert "run folder:" in output and ".tmp" not in output  # the user's folder, not the stage
    assert (out / "figures" / "rewards.png").is_file()  # a new folder, not a merge
    assert (out / "metrics.json").is_file() and (out / "report.md").is_file()
    assert (out / "config.json").read_bytes() == first  # --overwrite is not part of the config
    assert "overwrite" not in (out / "config.json").read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no temporaries left


def test_a_failed_overwrite_keeps_the_old_folder_whole(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from irlkit.experiments import gridworld

    out = _irlkit_folder(tmp_path / "run")

    def broken_report(*_args: object) -> str:
        assert (out / "report.md").read_text() == "the old run"
        raise RuntimeError("disk full (simulated)")

    monkeypatch.setattr(gridworld, "report_markdown", broken_report)
    _one_error(*_run("gridworld", "--out", str(out), "--overwrite"), "disk full")
    assert (out / "report.md").read_text() == "the old run"
    assert sorted(p.name for p in out.iterdir()) == ["config.json", "report.md"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_the_old_folder_stays_until_the_new_one_is_complete(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = _irlkit_folder(tmp_path / "run")
    seen: list[tuple[bool, bool]] = []
    real_rename = _io.os.rename

    def spy(src: object, dst: object) -> None:
        if Path(str(src)) == out:  # the old folder is moved aside only when the new is whole
            staged = [p for p in tmp_path.glob(".run.*.tmp/run")]
            seen.append(
                (len(staged) == 1, (staged[0] / "report.md").is_file() if staged else False)
            )
        real_rename(src, dst)  # type: ignore[arg-type]

    monkeypatch.setattr(_io.os, "rename", spy)
    code, output = _run("gridworld", "--out", str(out), "--overwrite")
    assert code == 0, output
    assert seen == [(True, True)]
    assert (out / "report.md").read_text() != "the old run" and (out / "report.md").is_file()


@pytest.mark.parametrize(
    ("command", "module"),
    [
        (["run", "mountaincar"], "mountaincar"),
        (["run", "mountaincar-nr00"], "mountaincar"),
        (["run", "acrobot"], "acrobot"),
        (["run", "gym", "CartPole-v1"], "gym"),
    ],
    ids=lambda c: c[-1] if isinstance(c, list) else c,
)
def test_run_overwrite_replaces_a_sampled_run_folder(
    command: list[str], module: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The sampled commands' --overwrite, with the experiment's run replaced by a writer that
    behaves as the real ones do (refuses an existing folder, writes through atomic_dir): the
    real runs take a minute each and the path from the option to the folder is the same."""
    import importlib

    from irlkit.runs import config_record

    exp = importlib.import_module(f"irlkit.experiments.{module}")
    calls: list[Path] = []

    def fake_run(config: object, out: Path, *, progress: bool = False) -> SimpleNamespace:
        calls.append(out)
        with _io.atomic_dir(out) as tmp:  # no overwrite: the experiments never replace
            _io.write_json(tmp / "config.json", config_record(config, experiment=command[1]))
            _io.write_json(tmp / "metrics.json", {"lp_objective": 1.0})
        return SimpleNamespace(metrics={"lp_objective": 1.0}, out=out)

    monkeypatch.setattr(exp, "run", fake_run)
    out = _irlkit_folder(tmp_path / "r")
    code, output = _run(*command, "--quick", "--out", str(out), "--overwrite")
    assert code == 0, output
    assert (
        len(calls) == 1 and calls[0] != out and calls[0].name == "r"
    )  # built beside, then swapped
    assert not (out / "report.md").exists() and (out / "metrics.json").is_file()
    record = json.loads((out / "config.json").read_text())
    assert set(record) == {
        "experiment", "config", "irlkit_version", "numpy_version", "python_version",
    }  # fmt: skip
    assert "overwrite" not in json.dumps(record)
    assert ".tmp" not in output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r"]


def test_continuous_grid_overwrite_replaces_its_run_folder(tmp_path: Path) -> None:
    out = _irlkit_folder(tmp_path / "cg")
    code, output = _run("run", "continuous-grid", "--quick", "--out", str(out), "--overwrite")
    assert code == 0, output
    assert (out / "report.md").read_text() != "the old run" and (out / "metrics.json").is_file()
    assert json.loads((out / "config.json").read_text())["experiment"] == "continuous-grid"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cg"]


def test_repeat_overwrite_follows_the_same_rules(tmp_path: Path) -> None:
    one = tmp_path / "one"
    code, output = _run("gridworld", "--out", str(one))
    assert code == 0, output
    metrics = (one / "metrics.json").read_bytes()
    _one_error(*_run("run", "--config", str(one), "--out", str(one)), "--out", "exists")
    mine = tmp_path / "mine.txt"
    mine.write_text("mine")
    _one_error(
        *_run("run", "--config", str(one), "--out", str(mine), "--overwrite"), "not a run folder"
    )
    assert mine.read_text() == "mine"
    again = _irlkit_folder(tmp_path / "again")
    code, output = _run(
        "run", "--config", str(one / "config.json"), "--out", str(again), "--overwrite"
    )
    assert code == 0, output
    assert (again / "report.md").read_text() != "the old run"
    assert (again / "metrics.json").read_bytes() == metrics
    assert sorted(p.name for p in tmp_path.iterdir()) == ["again", "mine.txt", "one"]


def test_run_with_demos_checks_out_before_reading_the_demonstrations(tmp_path: Path) -> None:
    own = _irlkit_folder(tmp_path / "own")
    missing = str(tmp_path / "none.npz")
    _one_error(*_run("run", "mountaincar", "--demos", missing, "--out", str(own)), "exists")
    mine = tmp_path / "mine.txt"
    mine.write_text("mine")
    args = ["run", "mountaincar", "--demos", missing, "--out", str(mine), "--overwrite"]
    _one_error(*_run(*args), "not a run folder")
    assert mine.read_text() == "mine" and (own / "report.md").exists()


@pytest.mark.parametrize("extra", ["my_notes.txt", "figures/my_plot.png", "analysis/fit.py"])
def test_overwrite_refuses_a_run_folder_holding_the_users_files(extra: str, tmp_path: Path) -> None:
    out = tmp_path / "run"
    code, output = _run("gridworld", "--out", str(out))
    assert code == 0, output
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    theirs = out / extra
    theirs.parent.mkdir(exist_ok=True)
    theirs.write_text("mine")
    assert foreign_files(out) == [extra]
    _one_error(
        *_run("gridworld", "--out", str(out), "--overwrite"),
        "holds files irlkit did not write",
        extra,
    )
    assert theirs.read_text() == "mine"
    assert all(p.read_bytes() == data for p, data in before.items())  # nothing touched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_a_run_folder_without_manifest_is_judged_by_irlkits_names(tmp_path: Path) -> None:
    out = _irlkit_folder(tmp_path / "old")
    (out / "figures").mkdir()
    (out / "figures" / "reward.png").write_bytes(b"png")
    assert foreign_files(out) == []
    (out / "my_notes.txt").write_text("mine")
    (out / "notes.md").write_text("mine too")
    assert foreign_files(out) == ["my_notes.txt", "notes.md"]
    _one_error(*_run("gridworld", "--out", str(out), "--overwrite"), "my_notes.txt, notes.md")
    assert (out / "my_notes.txt").read_text() == "mine"


def test_clone_overwrite_refuses_a_policy_folder_holding_the_users_files(tmp_path: Path) -> None:
    demos = tmp_path / "d.npz"
    code, output = _run(
        "demos", "generate", "mountaincar", "--expert", "heuristic", "--episodes", "2",
        "--out", str(demos),
    )  # fmt: skip
    assert code == 0, output
    out = tmp_path / "policy"
    code, output = _run("clone", str(demos), "--out", str(out), "--max-iter", "5")
    assert code == 0, output
    code, output = _run("clone", str(demos), "--out", str(out), "--max-iter", "5", "--overwrite")
    assert code == 0, output  # its own folder: replaced
    (out / "my_notes.txt").write_text("mine")
    _one_error(
        *_run("clone", str(demos), "--out", str(out), "--max-iter", "5", "--overwrite"),
        "my_notes.txt",
    )
    assert (out / "my_notes.txt").read_text() == "mine"
