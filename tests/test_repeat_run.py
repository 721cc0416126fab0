"""`irlkit run --config runs/X/config.json` repeats a run: the same metrics.json, byte for byte."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from irlkit.cli import app
from irlkit.runs import load_run_config

runner = CliRunner()


def _ok(args: list[str]) -> str:
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output + repr(result.exception)
    return result.output


#: A MountainCar run smaller than ``--quick`` (which tests/test_experiments_sampled.py runs):
#: repeating it checks the same path in a fraction of the time. Every stage runs but the
#: controls' improved policies (``n_control`` 0: their episodes run to the time limit, most of
#: the time; the controls are still re-optimised, and the recovered reward's improved policy
#: still runs).
TINY_MOUNTAINCAR = {
    "n_states": 150,
    "n_heldout": 50,
    "n_eval": 20,
    "n_improved": 10,
    "n_control": 0,
    "n_random": 1,
    "planner_grid": 40,
    "n_demo_episodes": 5,
}


@pytest.mark.parametrize(
    "first", [["gridworld"], ["mountaincar"]], ids=["gridworld", "mountaincar"]
)
def test_repeat_gives_byte_identical_metrics(tmp_path: Path, first: list[str]) -> None:
    one, two = tmp_path / "one", tmp_path / "two"
    if first == ["mountaincar"]:
        tiny = tmp_path / "tiny.json"
        tiny.write_text(json.dumps({"experiment": "mountaincar", "config": TINY_MOUNTAINCAR}))
        first = ["run", "--config", str(tiny)]
    _ok([*first, "--out", str(one)])
    _ok(["run", "--config", str(one / "config.json"), "--out", str(two)])
    assert (one / "metrics.json").read_bytes() == (two / "metrics.json").read_bytes()
    assert (
        json.loads((one / "config.json").read_text())["config"]
        == json.loads((two / "config.json").read_text())["config"]
    )
    metrics = json.loads((one / "metrics.json").read_text())
    assert "seconds" not in metrics  # wall-clock time lives in timings.json
    if first[0] == "run":
        assert json.loads((one / "timings.json").read_text())["seconds"] > 0


def test_a_bad_config_is_named(tmp_path: Path) -> None:
    path = tmp_path / "config.json"
    path.write_text(json.dumps({"experiment": "mountaincar", "config": {"n_statez": 5}}))
    result = runner.invoke(app, ["run", "--config", str(path)])
    assert result.exit_code != 0 and "no field(s) ['n_statez']" in result.output
    path.write_text(json.dumps({"experiment": "pong", "config": {}}))
    with pytest.raises(ValueError, match="unknown experiment 'pong'"):
        load_run_config(path)
    path.write_text(json.dumps({"experiment": "gym", "config": {"n_cells": 0}}))
    with pytest.raises(ValueError, match="n_cells must be >= 1"):
        load_run_config(path)


def test_tuple_fields_come_back_as_tuples(tmp_path: Path) -> None:
    path = tmp_path / "config.json"
    path.write_text(json.dumps({"experiment": "gym", "config": {"planner_grid": [3, 3, 3, 3]}}))
    name, config = load_run_config(tmp_path)  # the folder works too
    assert name == "gym" and config.planner_grid == (3, 3, 3, 3)
