"""Every task separates rewards (scripts/task_separation.py, run small), the constant null's
policy, and the left hill's reference found by its search."""

from __future__ import annotations

import importlib.util
import json
from dataclasses import replace
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from irlkit.mdp import evaluate_policy
from irlkit.tasks import ContinuousTask, FiniteTask, get_task, plan_reward
from irlkit.tasks.mountaincar import LEFT_HILL_REFERENCE, costs_reward
from irlkit.tasks.separation import (
    best_cell_costs,
    constant_policy,
    lowest_action,
    separation,
    transfer,
    true_return,
)

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "task_separation.py"


def _script() -> ModuleType:
    spec = importlib.util.spec_from_file_location("task_separation", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_script_prints_the_table_and_every_task_given_separates(capsys) -> None:  # type: ignore[no-untyped-def]
    names = ["mountaincar-pothole", "seals-mountaincar", "gridworld", "objectworld"]
    assert _script().main(["--tasks", *names, "--starts", "200", "--no-transfer"]) == 0
    table = json.loads(capsys.readouterr().out)
    assert table["target_share_lost"] == 0.1
    rows = {r["task"]: r for r in table["rows"]}
    assert list(rows) == names
    for name, row in rows.items():
        assert row["separates"] and row["share_lost"] >= 0.1, name
        lost = (row["optimum"] - row["constant"]) / abs(row["optimum"])
        assert row["share_lost"] == pytest.approx(lost)
    # the same numbers as the function it prints
    again = separation(get_task("gridworld"))
    assert rows["gridworld"]["optimum"] == again["optimum"]


def test_script_runs_the_four_dimensional_tasks_coarse(capsys) -> None:  # type: ignore[no-untyped-def]
    names = ["seals-cartpole", "acrobot-swingup"]
    args = ["--tasks", *names, "--starts", "30", "--max-nodes", "7", "--no-transfer"]
    assert _script().main(args) == 0
    rows = json.loads(capsys.readouterr().out)["rows"]
    assert [r["task"] for r in rows] == names
    assert all(r["constant"] < r["optimum"] for r in rows)
    assert all(r["constant_policy"].startswith("no episode end") for r in rows)


def test_script_checks_the_changed_dynamics_against_the_clone(capsys) -> None:  # type: ignore[no-untyped-def]
    """The changed dynamics' row: the truth re-planned there against the constant there, and
    the planner's clone run here and there (the continuous grid's current: the clone loses)."""
    args = ["--tasks", "continuous-grid", "gridworld", "--starts", "200", "--clone-seeds", "0,1"]
    assert _script().main(args) == 0
    rows = {r["task"]: r for r in json.loads(capsys.readouterr().out)["rows"]}
    assert "clone_share_lost" not in rows["gridworld"]  # a finite task: no clone measured
    row = rows["continuous-grid"]
    moved = transfer(get_task("continuous-grid"), 200, clone_seeds=(0, 1))  # type: ignore[arg-type]
    assert {k: row[k] for k in moved if k != "task"} == {
        k: v for k, v in moved.items() if k != "task"
    }
    lost = (row["changed_optimum"] - row["changed_constant"]) / abs(row["changed_optimum"])
    assert row["changed_share_lost"] == pytest.approx(lost)
    assert row["clone_there"] < row["clone_here"] and row["clone_there"] < row["changed_optimum"]
    assert row["transfer_separates"] and row["clone_falls_short"] and row["transfer_tests"]
    below = (row["changed_optimum"] - row["clone_there"]) / abs(row["changed_optimum"])
    assert row["clone_below_optimum"] == pytest.approx(below)  # two clones, one mean
    assert row["clone_share_lost"] >= 0.1 and row["clone_below_optimum"] >= 0.1
    with pytest.raises(ValueError, match="has no changed variant"):
        transfer(replace(get_task("continuous-grid"), changed_env=None))  # type: ignore[type-var]


def test_script_names_a_bad_task(capsys) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(SystemExit):
        _script().main(["--tasks", "nope"])
    assert "--tasks: unknown task 'nope'" in capsys.readouterr().err


def test_constant_null_is_the_cost_planner_where_episodes_end() -> None:
    task = get_task("mountaincar-pothole")
    assert isinstance(task, ContinuousTask)
    policy, how = constant_policy(task)
    assert how == "planner under -1 per step"
    cost = plan_reward(task, lambda x: -np.ones(len(x))).policy
    x = task.sample_starts(np.random.default_rng(5), 50)
    np.testing.assert_array_equal(policy(x), cost(x))
    seals = get_task("seals-mountaincar")
    assert isinstance(seals, ContinuousTask)
    assert constant_policy(seals)[0] is lowest_action
    # the scored returns: the optimum beats the constant on the same starts
    assert true_return(task, cost, 100) < true_return(
        task, plan_reward(task, task.true_reward).policy, 100
    )


def test_finite_separation_is_exact() -> None:
    task = get_task("gridworld")
    assert isinstance(task, FiniteTask)
    row = separation(task)
    V0 = evaluate_policy(task.mdp, np.zeros(25, np.int64), task.true_reward)
    assert row["constant"] == pytest.approx(float(task.mdp.initial @ V0))
    assert row["optimum"] > row["constant"]


def test_left_hill_reference_is_what_its_search_finds() -> None:
    """The search over a subset holding the reference: it finds the same pair, between the
    constant's return and the optimum's."""
    task = get_task("mountaincar-lefthill")
    assert isinstance(task, ContinuousTask) and task.reference_reward is not None

    def reward_of(costs: tuple[float, ...]):  # type: ignore[no-untyped-def]
        return costs_reward(np.r_[costs, np.zeros(7)])

    best, value, found = best_cell_costs(task, reward_of, [(0.0, 3.0, 8.0), (0.0, 3.0, 8.0)])
    assert best == LEFT_HILL_REFERENCE and len(found) == 9
    row = separation(task)
    assert row["constant"] < value < row["optimum"]
    assert true_return(task, plan_reward(task, task.reference_reward).policy) == value
