"""`irlkit demos generate ENV --expert human --task NAME`: demonstrations under a task's truth."""

from __future__ import annotations

import numpy as np
import pytest
from typer.testing import CliRunner

from irlkit.cli import app
from irlkit.data import load_demonstrations
from irlkit.tasks import demonstrate, get_task

runner = CliRunner()


def _run(args: list[str]):  # type: ignore[no-untyped-def]
    return runner.invoke(app, ["demos", "generate", *args])


@pytest.mark.parametrize("expert", ["human", "planner"])
def test_generate_under_a_tasks_true_reward(tmp_path, expert: str) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "d.npz"
    args = ["mountaincar", "--expert", expert, "--task", "mountaincar-pothole"]
    result = _run([*args, "--episodes", "3", "--seed", "4", "--out", str(out)])
    assert result.exit_code == 0, result.output
    demos = load_demonstrations(str(out))
    assert demos.metadata["task"] == "mountaincar-pothole"
    assert demos.metadata["expert"] == expert and demos.metadata["max_steps"] == 200
    same = demonstrate(get_task("mountaincar-pothole"), expert, 3, seed=4)
    for saved, made in zip(demos, same, strict=True):
        np.testing.assert_array_equal(saved.actions, made.actions)
        assert saved.rewards is not None and made.rewards is not None
        np.testing.assert_array_equal(saved.rewards, made.rewards)
    assert any(np.any(t.rewards == -5.0) for t in demos)  # the pothole, not the env's -1
    if expert == "human":
        assert demos.metadata["strategy"] == "planner of the true reward of mountaincar-pothole"


@pytest.mark.parametrize(
    ("args", "hint", "words"),
    [
        (["mountaincar", "--task", "nope"], "--task", "unknown task 'nope'"),
        (["acrobot", "--task", "mountaincar-pothole"], "--task", "is on mountaincar, not acrobot"),
        (["mountaincar", "--task", "gridworld"], "--task", "is on a finite MDP"),
        (
            ["mountaincar", "--task", "mountaincar-pothole", "--expert", "rollout"],
            "--expert",
            "planner or human",
        ),
        (
            ["mountaincar", "--task", "mountaincar-pothole", "--max-steps", "50"],
            "--max-steps",
            "runs 200 steps",
        ),
    ],
)
def test_bad_task_options_are_named_and_nothing_is_written(tmp_path, args, hint, words) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "d.npz"
    result = _run([*args, "--episodes", "2", "--out", str(out)])
    assert result.exit_code == 2
    text = " ".join(result.output.replace("│", " ").split())  # the error box's lines joined
    assert hint in text and words in text
    assert not out.exists()
