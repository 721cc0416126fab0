"""Every run ends with a one-line verdict from its controls; goal-less tasks report return."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from irlkit.cli import app
from irlkit.cli._verdict import (
    demos_verdicts,
    gridworld_verdict,
    is_goal_task,
    run_verdict,
    task_metrics,
)


def _run(*args: str) -> tuple[int, str]:
    result = CliRunner().invoke(app, list(args))
    return result.exit_code, result.output


def _sampled(mine: float, negated: float, random: float, **extra: Any) -> dict[str, Any]:
    return {
        "experiment": "mountaincar",
        "reoptimized_success_rate": mine,
        "control_negated_reoptimized_success_rate": negated,
        "control_random_reoptimized_success_rate": random,
        "lp_objective": 12.0,
        "degenerate": False,
        **extra,
    }


def test_a_reward_that_beats_both_controls_is_said_to_work() -> None:
    line = run_verdict(_sampled(0.9, 0.0, 0.1))
    assert line.startswith("verdict: the recovered reward beats its controls on the true task")
    assert "re-optimised success rate 0.90 against 0.00 (negated) and 0.10 (random)" in line


@pytest.mark.parametrize(("negated", "random"), [(0.95, 0.0), (0.0, 0.9), (0.9, 0.9)])
def test_a_reward_no_better_than_a_control_is_flagged(negated: float, random: float) -> None:
    line = run_verdict(_sampled(0.9, negated, random))
    assert line.startswith("verdict: the recovered reward does not work: NO better than its")


def test_a_zero_lp_objective_and_a_zero_reward_are_flagged_even_when_it_beats_them() -> None:
    line = run_verdict(_sampled(0.9, 0.0, 0.1, lp_objective=-1e-12))
    assert "does not work" in line and "LP objective -1e-12: the LP found no margin" in line
    line = run_verdict(_sampled(0.9, 0.0, 0.1, degenerate=True))
    assert "the recovered reward is zero" in line


def test_the_improved_policy_stands_in_without_a_re_optimised_one() -> None:
    m = {
        "experiment": "acrobot",
        "improved_success_rate": 0.8,
        "control_negated_improved_success_rate": 0.1,
        "control_random_improved_success_rate": 0.2,
    }
    assert "improved success rate 0.80 against 0.10 (negated)" in run_verdict(m)
    assert "no controls were run" in run_verdict({"experiment": "acrobot"})


def test_goal_less_tasks_report_return_not_success() -> None:
    m = {
        "experiment": "gym",
        "env_id": "Pendulum-v1",
        "reoptimized_mean_return": -1365.0,
        "reoptimized_success_rate": 0.0,
        "control_negated_reoptimized_mean_return": -1384.0,
        "control_random_reoptimized_mean_return": -983.4,
        "control_random_reoptimized_success_rate": 0.0,
        "expert_success_rate": 0.0,
        "lp_objective": -9.8e-13,
    }
    assert not is_goal_task(m) and not is_goal_task({**m, "env_id": "CartPole-v1"})
    assert is_goal_task({**m, "env_id": "MountainCar-v0"})
    line = run_verdict(m)
    assert "mean return -1365 against -1384 (negated) and -983.4 (random)" in line
    assert "NO better than its controls" in line and "LP objective" in line
    assert not any("success" in k for k in task_metrics(m))
    assert task_metrics({**m, "env_id": "Acrobot-v1"})["expert_success_rate"] == 0.0


def test_demos_runs_get_one_verdict_per_method() -> None:
    """Against the constant reward first (irlkit.experiments.demos.verdict), then the
    controls: never a success rate alone."""
    moved = {"reward_is_constant": False, "alpha_interval_kind": None}
    metrics = {
        "lp": _sampled(0.9, 0.0, 0.1, **moved),
        "mce": _sampled(0.1, 0.5, 0.1, reward_is_constant=True),
    }
    lines = demos_verdicts(metrics)
    assert lines[0].startswith("lp: the recovered reward moved from the constant")
    assert lines[0].endswith("0.90 beats its controls' 0.00 (negated) and 0.10 (random)")
    assert lines[1].startswith("mce: the demonstrations did not move the reward from the constant")
    assert lines[1].endswith("0.10 does NOT beat its controls' 0.50 (negated) and 0.10 (random)")


def test_a_task_run_gets_one_verdict_per_bench_row_the_default_marked() -> None:
    from irlkit.cli._verdict import task_verdicts

    rows = [
        {"method": "mlirl", "default": True, "verdict": "the recovered reward beats it"},
        {"method": "mce", "default": False, "verdict": "the demonstrations did not move it"},
    ]
    assert task_verdicts(rows) == [
        "mlirl (default): the recovered reward beats it",
        "mce: the demonstrations did not move it",
    ]


def test_the_gridworld_verdict_reads_each_lambda() -> None:
    good = {"results": [{"label": "0", "evd": 0.0, "degenerate": False}]}
    assert gridworld_verdict(good).startswith("verdict: the recovered rewards make the expert's")
    bad = {"results": [*good["results"], {"label": "2", "evd": 0.5, "degenerate": True}]}
    line = gridworld_verdict(bad)
    assert line.startswith("verdict: NOT every") and "lambda 2: DEGENERATE" in line


def test_gridworld_run_ends_with_its_verdict_and_repeat_prints_the_table(tmp_path: Path) -> None:
    out = tmp_path / "gw"
    code, output = _run("gridworld", "--out", str(out))
    assert code == 0, output
    assert output.strip().splitlines()[-1].startswith("verdict: the recovered rewards make")
    code, again = _run("run", "--config", str(out), "--out", str(tmp_path / "again"))
    assert code == 0, again
    assert "NR00 grid world" in again and "lambda0" in again  # the table, as the command's
    assert again.strip().splitlines()[-1].startswith("verdict: ")


def test_pendulum_quick_says_its_reward_is_worse_than_random_and_shows_no_success(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from irlkit.experiments import gym

    calls: list[int] = []
    real = gym.centred_random_rewards

    def spy(*args: Any, **kwargs: Any) -> Any:
        calls.append(args[1])
        return real(*args, **kwargs)

    monkeypatch.setattr(gym, "centred_random_rewards", spy)
    out = tmp_path / "p"
    code, output = _run("run", "gym", "Pendulum-v1", "--quick", "--out", str(out))
    assert code == 0, output
    assert calls == [2]  # the random control is the centred null
    m = json.loads((out / "metrics.json").read_text())
    assert m["control_random_kind"] == "centred"
    last = output.strip().splitlines()[-1]
    assert last.startswith("verdict: ") and "mean return" in last
    beat = m["reoptimized_mean_return"] > max(
        m["control_negated_reoptimized_mean_return"], m["control_random_reoptimized_mean_return"]
    )
    assert ("does not work" in last) == (not beat or abs(m["lp_objective"]) <= 1e-9)
    table = output[: output.index("run folder:")]
    assert "success" not in table


def _method(success: float, negated: float) -> dict[str, Any]:
    return {
        "reoptimized_success_rate": success,
        "reoptimized_success_interval": [max(success - 0.1, 0.0), min(success + 0.1, 1.0)],
        "reoptimized_mean_length": 120.0,
        "control_negated_reoptimized_success_rate": negated,
        "control_random_reoptimized_success_rate": 0.05,
        "control_random_reoptimized_success_rate_each": [0.0, 0.1],
        "epic_true": 0.3,
        "heldout_satisfaction": None,
        "seconds": 12.0,
    }


def test_a_demos_run_prints_a_terminal_table_and_a_verdict_per_method(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from irlkit.cli.run_sampled import print_demos_summary

    metrics = {"lp": _method(0.9, 0.0), "trajectory-lp": _method(0.02, 0.5)}
    print_demos_summary("mountaincar", metrics, tmp_path / "r")
    out = capsys.readouterr().out
    assert "| --- |" not in out and "|---|" not in out  # not markdown
    assert "┃" in out or "│" in out  # a rich table
    rows = [line for line in out.splitlines() if line.startswith("│ trajectory-lp ")]
    assert len(rows) == 1, out  # the method's row, its name whole
    assert "0.020 (0.000 to 0.120)" in rows[0], out  # piped: the whole row on one line
    lines = out.strip().splitlines()
    assert lines[-2].startswith("verdict, lp: nothing says whether the recovered reward moved")
    assert lines[-2].endswith("0.90 beats its controls' 0.00 (negated) and 0.05 (random)")
    assert lines[-1].startswith("verdict, trajectory-lp: nothing says")
    assert "does NOT beat its controls'" in lines[-1]
    assert "n/a" in rows[0]  # no comparison with the constant recorded: the cells say so


def test_evaluate_and_generate_report_return_on_a_goal_less_task(tmp_path: Path) -> None:
    code, output = _run("evaluate", "planner", "--env", "CartPole-v1", "--episodes", "3")
    assert code == 0, output
    assert "mean return" in output and "success" not in output
    code, output = _run("evaluate", "heuristic", "--env", "mountaincar", "--episodes", "3")
    assert code == 0 and "success rate" in output, output
    out = tmp_path / "cp.npz"
    code, output = _run("demos", "generate", "CartPole-v1", "--episodes", "2", "--out", str(out))
    assert code == 0, output
    assert "mean return" in output and "goal" not in output and "success" not in output
