"""`irlkit run gym` and demonstrations on the Gymnasium adapter, end to end."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from irlkit.cli import app
from irlkit.data import load_demonstrations
from irlkit.envs import from_gymnasium
from irlkit.envs.gymnasium_adapter import with_action_indices

runner = CliRunner()


def _ok(args: list[str]) -> str:
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output + repr(result.exception)
    return result.output


def test_quick_cartpole_run_recovers_a_reward_that_beats_its_negation(tmp_path: Path) -> None:
    out = tmp_path / "run"
    _ok(["run", "gym", "CartPole-v1", "--quick", "--out", str(out)])
    m = json.loads((out / "metrics.json").read_text())
    assert m["env_id"] == "CartPole-v1" and m["expert"] == "planner"
    assert not m["lp_trivial"] and m["degenerate"] is False
    # The planner under the recovered reward balances the pole; under its negation it drops it.
    assert m["reoptimized_mean_return"] > 5 * m["control_negated_reoptimized_mean_return"]
    assert len(m["control_random_reoptimized_mean_return_each"]) == 2
    assert (out / "figures" / "landscapes.png").is_file() and (out / "report.md").is_file()
    config = json.loads((out / "config.json").read_text())
    assert config["experiment"] == "gym" and config["config"]["env_id"] == "CartPole-v1"


def test_pendulum_demonstrations_hold_torques_and_clone_back_to_indices(tmp_path: Path) -> None:
    path = tmp_path / "pendulum.npz"
    _ok(
        [
            "demos", "generate", "Pendulum-v1", "--out", str(path), "--episodes", "2",
            "--max-steps", "15", "--epsilon", "0.5",
        ]
    )  # fmt: skip
    demos = load_demonstrations(path)
    assert demos.env_id == "Pendulum-v1"
    env = from_gymnasium("Pendulum-v1")
    levels = np.linspace(-2.0, 2.0, 5).astype(np.float32)
    for traj in demos:
        assert traj.actions.shape == (15, 1)  # the env's own Box actions
        assert set(traj.actions[:, 0].tolist()) <= set(levels.tolist())
    back = with_action_indices(env, demos.trajectories)
    for traj, idx in zip(demos, back, strict=True):
        np.testing.assert_array_equal(levels[idx.actions], traj.actions[:, 0])


def test_cartpole_run_clones_user_demonstrations(tmp_path: Path) -> None:
    demos = tmp_path / "cartpole.npz"
    _ok(["demos", "generate", "CartPole-v1", "--out", str(demos), "--episodes", "3"])
    out = tmp_path / "run"
    _ok(
        [
            "run", "gym", "CartPole-v1", "--demos", str(demos), "--quick", "--out", str(out),
        ]
    )  # fmt: skip
    m = json.loads((out / "metrics.json").read_text())
    assert m["expert"] == "cloned" and m["expert_source"] == f"demonstrations from {demos}"


def test_unknown_env_needs_a_planner_grid() -> None:
    from irlkit.experiments.gym import GymConfig, run

    with pytest.raises(ValueError, match="planner_grid needs 4 entries"):
        run(GymConfig.quick(env_id="CartPole-v1", planner_grid=(5, 5)))
    with pytest.raises(ValueError, match="n_cells must be >= 1"):
        GymConfig(n_cells=0)
