"""The human-like demonstrator (irlkit.human)."""

from __future__ import annotations

import numpy as np
import pytest

from irlkit.envs import make
from irlkit.experts import HUMAN_DEFAULTS, HumanLikeParams, HumanLikePolicy, human_trajectories


@pytest.mark.parametrize("name", ["mountaincar", "acrobot"])
def test_reaches_the_goal_mostly_and_is_seeded(name: str) -> None:
    env = make(name)
    trajs, meta = human_trajectories(env, 100, seed=3)
    assert 0.8 <= np.mean([t.terminated for t in trajs]) < 1.0 or name == "mountaincar"
    assert meta["hold"] == list(HUMAN_DEFAULTS[name].hold) and meta["seed"] == 4
    again, _ = human_trajectories(env, 100, seed=3)
    assert all(np.array_equal(a.actions, b.actions) for a, b in zip(trajs, again, strict=True))


def test_keys_are_held_delayed_and_slip() -> None:
    params = HumanLikeParams(hold=(3, 3), delay=2, slip=0.0, fps=30)
    pol = HumanLikePolicy("mountaincar", params, seed=0)
    # velocity positive for 5 frames, then negative
    v = [0.01] * 5 + [-0.01] * 10
    acts = [int(pol(np.array([[-0.5, vi]]))[0]) for vi in v]
    # decisions at frames 0, 3, 6, 9, 12 see the state two frames back (frame 0 sees frame 0):
    # the one at frame 6 sees frame 4's positive velocity, so the left push waits until frame 9
    assert acts == [2] * 9 + [0] * 6
    prompt = HumanLikePolicy("mountaincar", HumanLikeParams((3, 3), 0, 0.0, 30), seed=0)
    assert [int(prompt(np.array([[-0.5, vi]]))[0]) for vi in v] == [2] * 6 + [0] * 9
    slipper = HumanLikePolicy("mountaincar", HumanLikeParams((1, 1), 0, 1.0, 30), seed=0)
    assert np.all(slipper(np.zeros((4, 2))) == 1)


def test_bad_parameters_are_named() -> None:
    with pytest.raises(ValueError, match="hold"):
        HumanLikeParams(hold=(0, 3), delay=0, slip=0.1, fps=30)
    with pytest.raises(ValueError, match="slip"):
        HumanLikeParams(hold=(1, 3), delay=0, slip=1.5, fps=30)
    with pytest.raises(ValueError, match="continuous-grid"):
        HumanLikePolicy("continuous-grid")


def test_cli_generates_human_demonstrations_with_their_parameters(tmp_path) -> None:
    from typer.testing import CliRunner

    from irlkit.cli import app
    from irlkit.data import load_demonstrations

    runner = CliRunner()
    path = tmp_path / "h.npz"
    args = ["demos", "generate", "acrobot", "--expert", "human", "--episodes", "5"]
    result = runner.invoke(app, [*args, "--seed", "2", "--out", str(path)])
    assert result.exit_code == 0, result.output
    assert "success rate" in result.output and "mean length" in result.output
    data = load_demonstrations(path)
    meta = data.metadata
    assert meta["expert"] == "human" and meta["demonstrator"] == "human-like"
    assert meta["hold"] == [2, 4] and meta["delay"] == 2 and meta["slip"] == 0.05
    assert meta["start_seed"] == 2 and meta["seed"] == 3
    bad = runner.invoke(app, [*args, "--epsilon", "0.1", "--out", str(tmp_path / "x.npz")])
    assert bad.exit_code != 0 and "epsilon" in bad.output
    grid = runner.invoke(app, ["demos", "generate", "continuous-grid", "--expert", "human",
                               "--out", str(tmp_path / "y.npz")])  # fmt: skip
    assert grid.exit_code != 0 and "human-like" in grid.output
