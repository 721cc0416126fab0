"""Tests of `irlkit demos generate`, `irlkit clone` and `irlkit evaluate`."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from irlkit.cli import app
from irlkit.data import load_demonstrations
from irlkit.envs import MountainCar, run_episodes
from irlkit.policies import MountainCarEnergyPolicy

runner = CliRunner()


def _ok(args):
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    return result.output


def test_generate_clone_evaluate_mountaincar(tmp_path):
    demos = tmp_path / "mc.npz"
    out = _ok(["demos", "generate", "mountaincar", "--episodes", "20", "--seed", "1",
               "--out", str(demos)])  # fmt: skip
    assert "20 reached the goal" in out
    data = load_demonstrations(demos)
    assert data.env_id == "MountainCar-v0"
    assert data.metadata["synthetic"] is True and data.metadata["expert"] == "planner"
    assert len(data) == 20 and all(t.terminated for t in data)

    pol = tmp_path / "pol"
    out = _ok(["clone", str(demos), "--out", str(pol), "--hidden", "32,32", "--max-iter", "300"])
    assert "held-out accuracy" in out
    assert (pol / "weights.npz").is_file() and (pol / "config.json").is_file()

    out = _ok(["evaluate", str(pol), "--env", "mountaincar", "--episodes", "500", "--seed", "2",
               "--json"])  # fmt: skip
    res = json.loads(out)
    assert set(res) >= {"success_rate", "mean_return", "mean_length"}
    assert res["success_rate"] >= 0.95
    assert res["mean_return"] == pytest.approx(-res["mean_length"])  # -1 per step
    # a second clone into the same folder needs --overwrite (--force is its hidden old name)
    result = runner.invoke(app, ["clone", str(demos), "--out", str(pol)])
    assert result.exit_code == 2 and "--overwrite" in result.output


def test_evaluate_builtin_heuristic_matches_run_episodes():
    res = json.loads(_ok(["evaluate", "heuristic", "--env", "mountaincar", "--episodes", "300",
                          "--seed", "4", "--json"]))  # fmt: skip
    env = MountainCar()
    rng = np.random.default_rng(4)
    ref = run_episodes(env, MountainCarEnergyPolicy(), env.reset(rng, 300), rng=rng)
    assert res["success_rate"] == ref.success_rate
    assert res["mean_length"] == pytest.approx(ref.mean_length)
    assert res["mean_return"] == pytest.approx(ref.mean_return)
    table = _ok(["evaluate", "heuristic", "--env", "mountaincar", "--episodes", "10"])
    assert "success rate" in table


def test_generate_with_random_actions_truncates_at_the_limit(tmp_path):
    demos = tmp_path / "rand.npz"
    _ok(["demos", "generate", "acrobot", "--expert", "heuristic", "--episodes", "4",
         "--epsilon", "1.0", "--max-steps", "15", "--out", str(demos)])  # fmt: skip
    data = load_demonstrations(demos)
    assert data.env_id == "Acrobot-v1"
    assert data.metadata["expert"] == "heuristic" and data.metadata["epsilon"] == 1.0
    for t in data:
        assert len(t) == 15 and t.truncated and not t.terminated
        assert t.observations.shape == (16, 6)


def test_bad_arguments_fail_with_a_message(tmp_path):
    result = runner.invoke(app, ["evaluate", str(tmp_path / "nothing"), "--env", "mountaincar"])
    assert result.exit_code != 0 and "neither a cloned-policy folder" in result.output
    result = runner.invoke(app, ["evaluate", "planner", "--env", "pong"])
    assert result.exit_code != 0 and "unknown environment" in result.output
    result = runner.invoke(
        app,
        [
            "demos",
            "generate",
            "continuous-grid",
            "--expert",
            "heuristic",
            "--out",
            str(tmp_path / "x.npz"),
        ],
    )
    assert result.exit_code != 0 and "no heuristic expert" in result.output
    result = runner.invoke(
        app, ["clone", str(tmp_path / "x.npz"), "--out", str(tmp_path / "p"), "--hidden", "a,b"]
    )
    assert result.exit_code != 0
    assert not (tmp_path / "x.npz").exists()


def test_evaluate_rollout_expert_is_no_slower_than_the_planner(tmp_path):
    args = ["--env", "mountaincar", "--episodes", "60", "--seed", "5", "--json"]
    planner = json.loads(_ok(["evaluate", "planner", *args]))
    rollout = json.loads(_ok(["evaluate", "rollout", *args]))
    assert rollout["success_rate"] == 1.0
    # one step of exact lookahead over the planner cannot lose on a deterministic task
    assert rollout["mean_length"] <= planner["mean_length"]
    result = runner.invoke(app, ["evaluate", "rollout", "--env", "continuous-grid"])
    assert result.exit_code != 0 and "no rollout expert" in result.output
