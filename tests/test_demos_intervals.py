"""A --demos run's intervals on alpha and its verdict against the constant reward, end to end
(irlkit.experiments.demos.pipeline with .intervals and .verdict)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

from irlkit.cli import app
from irlkit.data import save_demonstrations
from irlkit.envs import make
from irlkit.experiments.demos import METHODS, DemoRunConfig, Fitted, run_demos
from irlkit.experiments.demos.intervals import resampled_inputs
from irlkit.experiments.demos.verdict import UNMOVED
from irlkit.experts import human_trajectories


@pytest.fixture(scope="module")
def demos(tmp_path_factory: pytest.TempPathFactory) -> str:
    env = make("mountaincar")
    trajs, meta = human_trajectories(env, 10, seed=2)
    path = tmp_path_factory.mktemp("demos") / "mc.npz"
    save_demonstrations(path, trajs, env_id=env.gym_id, metadata=meta)
    return str(path)


def test_the_clone_s_pairs_are_resampled_by_episode() -> None:
    from irlkit.experiments.demos import CloneBasis, FitInputs
    from irlkit.irl.demo_methods import DemoPairs

    episode = np.array([0, 0, 1, 2, 2, 2])
    pairs = DemoPairs(np.arange(6.0)[:, None], np.zeros(6, np.int64), episode, np.arange(6))
    basis = CloneBasis(lambda s: s, pairs, np.arange(6.0)[:, None, None], 0.9)
    inputs = FitInputs(make("mountaincar"), None, None, None, basis=basis)
    out = resampled_inputs(inputs, "lp", np.array([2, 0, 2]))
    b = out.basis
    np.testing.assert_array_equal(b.pairs.states[:, 0], [3, 4, 5, 0, 1, 3, 4, 5])
    np.testing.assert_array_equal(b.pairs.episode, [0, 0, 0, 1, 1, 2, 2, 2])  # each copy its own
    np.testing.assert_array_equal(b.successor_values[:, 0, 0], b.pairs.states[:, 0])
    assert b.clone is basis.clone and out.demos is None


def test_a_half_sampling_run_records_its_intervals_and_its_verdict(
    demos: str, tmp_path: Path
) -> None:
    cfg = DemoRunConfig.quick(env="mountaincar", demos=demos, method="lp", alpha_resamples=3)
    m = run_demos(cfg, tmp_path / "run").metrics["lp"]
    assert m["alpha_interval_kind"] == "half-sampling" and m["alpha_resamples"] == 3
    n = len(m["alpha"])
    assert len(m["alpha_interval_lower"]) == len(m["alpha_varying_upper"]) == n
    lower, upper = np.array(m["alpha_interval_lower"]), np.array(m["alpha_interval_upper"])
    assert np.all(lower <= np.array(m["alpha"])) and np.all(np.array(m["alpha"]) <= upper)
    assert m["alpha_cells_moved"] in range(n + 1)
    np.testing.assert_allclose(m["alpha_varying"], np.array(m["alpha"]) - np.mean(m["alpha"]))
    lo, hi = m["constant_return_difference_interval"]
    assert lo <= m["constant_return_difference"] <= hi
    assert m["control_constant_reoptimized_success_rate"] == pytest.approx(1.0, abs=0.05)
    saved = json.loads((tmp_path / "run" / "metrics.json").read_text())["methods"]["lp"]
    assert (
        saved["verdict"] == m["verdict"]
        and saved["alpha_interval_lower"] == m["alpha_interval_lower"]
    )
    report = (tmp_path / "run" / "report.md").read_text()
    assert f"- lp: {m['verdict']}." in report.split("## Verdict")[1]
    assert "lp's weights with their 95% half-sampling intervals, 3 refits (0 failed)" in report
    again = run_demos(cfg).metrics["lp"]  # seeded: the same refits
    assert again["alpha_interval_lower"] == m["alpha_interval_lower"]


def test_the_likelihood_keeps_its_profile_intervals(demos: str) -> None:
    cfg = DemoRunConfig.quick(env="mountaincar", demos=demos, method="likelihood")
    m = run_demos(cfg).metrics["likelihood"]
    assert m["alpha_interval_kind"] == "profile" and "alpha_resamples" not in m
    assert m["alpha_cells_moved"] is None
    assert isinstance(m["alpha_varying_zero_within_interval"], bool)


def test_a_reward_that_is_the_constant_reads_did_not_move(
    demos: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A method whose fit returns the constant (equal weights in every cell: the level-free
    prior's default) is read as the default, in metrics.json, report.md and on the console."""
    from irlkit.rewards import LinearReward

    def constant(inputs: Any) -> Fitted:
        n = inputs.features.n_features
        return Fitted(LinearReward(inputs.features, np.full(n, 0.5)), {})

    monkeypatch.setitem(METHODS, "mce", constant)
    out = tmp_path / "run"
    res = CliRunner().invoke(app, ["run", "mountaincar", "--demos", demos, "--quick",
                                   "--method", "mce", "--alpha-resamples", "2",
                                   "--out", str(out)])  # fmt: skip
    assert res.exit_code == 0, res.output
    m = json.loads((out / "mce" / "metrics.json").read_text())
    assert m["reward_is_constant"] is True and m["reward_level"] == pytest.approx(-0.5 * (9 - 1))
    assert m["alpha_varying_zero_within_interval"] is True and m["alpha_cells_moved"] == 0
    assert m["verdict"].startswith(UNMOVED + ": its weights are equal in every cell")
    last = res.output.strip().splitlines()[-1]
    assert last.startswith(f"verdict, mce: {UNMOVED}")
    assert "constant" in (out / "report.md").read_text().split("## Verdict")[0]


def test_no_resamples_no_refits(demos: str) -> None:
    cfg = DemoRunConfig.quick(env="mountaincar", demos=demos, method="lp", alpha_resamples=0)
    m = run_demos(cfg).metrics["lp"]
    assert "alpha_interval_kind" not in m and "alpha_interval_lower" not in m
    assert m["verdict"]
    with pytest.raises(ValueError, match="alpha_resamples must be >= 0"):
        run_demos(DemoRunConfig.quick(env="mountaincar", demos=demos, alpha_resamples=-1))


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--alpha-resamples", "-1"], "--alpha-resamples must be >= 0"),
        (["--alpha-resamples", "2", "--task", "mountaincar-pothole"],
         "--alpha-resamples does not apply with --task"),
    ],
)  # fmt: skip
def test_alpha_resamples_flag_errors_are_named(
    demos: str, tmp_path: Path, extra: list[str], message: str
) -> None:
    out = tmp_path / "x"
    res = CliRunner().invoke(
        app, ["run", "mountaincar", "--demos", demos, *extra, "--out", str(out)]
    )
    assert res.exit_code == 2 and message in res.output and "Traceback" not in res.output
    assert not out.exists()
