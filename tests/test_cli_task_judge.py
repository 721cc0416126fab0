"""``irlkit run ENV --demos D --task NAME``: a demonstrations file judged against a task's true
reward, as one ``irlkit bench`` cell per method (the file as the demonstrator)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from irlkit.bench.cells import _file_demonstrations
from irlkit.bench.config import BenchConfig, Cell
from irlkit.cli import app
from irlkit.data import save_demonstrations
from irlkit.experiments.demos.verdict import gap_verdict
from irlkit.tasks import demonstrate, get_task

runner = CliRunner()


@pytest.fixture(scope="module")
def pothole_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    task = get_task("mountaincar-pothole")
    demos = demonstrate(task, "planner", 4, seed=0)
    out = tmp_path_factory.mktemp("demos") / "pothole play.npz"
    save_demonstrations(out, list(demos.trajectories), env_id="MountainCar-v0")
    return out


def test_a_file_is_a_demonstrator_whose_rewards_become_the_tasks_truth(pothole_file: Path) -> None:
    task = get_task("mountaincar-pothole")
    demos = _file_demonstrations(task, str(pothole_file), 3)
    assert len(demos) == 3
    for t in demos:
        states = task.env.obs_to_state(np.asarray(t.observations[:-1]))
        np.testing.assert_array_equal(t.rewards, task.true_reward(states))
    cfg = BenchConfig(tasks=("mountaincar-pothole",), demonstrators=(f"file:{pothole_file}",))
    key = Cell("mountaincar-pothole", cfg.demonstrators[0], 3, 0, "mlirl").key
    assert "/" not in key and key.startswith("mountaincar-pothole--file-pothole_play.npz--n3")
    with pytest.raises(ValueError, match="unknown"):
        BenchConfig(tasks=("mountaincar-pothole",), demonstrators=("file:",))
    with pytest.raises(ValueError, match="Acrobot-v1"):
        _file_demonstrations(get_task("acrobot-swingup"), str(pothole_file), 3)  # type: ignore[arg-type]


def test_run_demos_with_a_task_writes_a_bench_of_one_cell_that_repeats(
    pothole_file: Path, tmp_path: Path
) -> None:
    out = tmp_path / "judged"
    args = ["run", "mountaincar", "--demos", str(pothole_file), "--task", "mountaincar-pothole"]
    res = runner.invoke(app, [*args, "--method", "mlirl", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "gap closed" in res.output and str(out / "report.md") in res.output
    summary = json.loads((out / "metrics.json").read_text())
    (row,) = summary["rows"]
    assert row["task"] == "mountaincar-pothole" and row["method"] == "mlirl"
    # the run ends with its verdict from the gap closed and its interval, as report.md does
    (gap,) = row["gap_each"]
    mark = " (default)" if row["default"] else ""
    assert res.output.strip().splitlines()[-1] == f"verdict, mlirl{mark}: {gap_verdict(*gap)}"
    assert f"(95% interval [{gap[1]:.2f}, {gap[2]:.2f}])" in res.output
    report = (out / "report.md").read_text()
    assert f"mlirl{mark}: {gap_verdict(*gap)}." in report.split("## Verdict")[1]
    again = tmp_path / "again"
    res = runner.invoke(app, ["run", "--config", str(out), "--out", str(again)])
    assert res.exit_code == 0, res.output
    assert (again / "metrics.json").read_bytes() == (out / "metrics.json").read_bytes()


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--task", "gridworld"], "task 'gridworld' is on a finite MDP, not mountaincar"),
        (["--task", "no-such-task"], "--task"),
    ],
)
def test_a_task_of_another_env_or_unknown_is_refused(
    pothole_file: Path, tmp_path: Path, extra: list[str], message: str
) -> None:
    out = tmp_path / "x"
    res = runner.invoke(
        app, ["run", "mountaincar", "--demos", str(pothole_file), *extra, "--out", str(out)]
    )
    assert res.exit_code == 2 and message in res.output and "Traceback" not in res.output
    assert not out.exists()


def test_task_needs_demos(tmp_path: Path) -> None:
    res = runner.invoke(app, ["run", "mountaincar", "--task", "mountaincar-pothole"])
    assert res.exit_code == 2 and "--task needs --demos" in res.output


def test_quick_uses_the_quick_benchs_judging_settings(pothole_file: Path, tmp_path: Path) -> None:
    from irlkit.runs import load_run_config

    out = tmp_path / "quick"
    args = ["run", "mountaincar", "--demos", str(pothole_file), "--task", "mountaincar-pothole"]
    res = runner.invoke(app, [*args, "--method", "mlirl", "--quick", "--out", str(out)])
    assert res.exit_code == 0, res.output
    name, cfg = load_run_config(out)
    quick = BenchConfig.quick()
    assert name == "bench" and cfg.planner_grid == quick.planner_grid
    assert (cfg.n_boot, cfg.n_random) == (quick.n_boot, quick.n_random)
    assert cfg.tasks == ("mountaincar-pothole",) and cfg.methods == ("mlirl",)
