"""End-to-end test of the grid-world experiment and its CLI."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from irlkit.cli import app
from irlkit.experiments.gridworld import GridworldConfig, run


def test_run_folder_and_metrics(tmp_path) -> None:
    out = tmp_path / "run"
    result = run(GridworldConfig(sweep_points=6), out)
    assert result.out == out
    for name in (
        "config.json",
        "metrics.json",
        "report.md",
        "figures/rewards.png",
        "figures/lambda_sweep.png",
    ):
        assert (out / name).is_file(), name
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["lambda0"] > 0
    labels = [r["label"] for r in metrics["results"]]
    assert labels == ["0", "auto"]
    for r in metrics["results"]:
        assert set(r) >= {
            "lam",
            "policy_agreement",
            "evd",
            "pearson_true",
            "max_violation",
            "objective",
        }
        assert r["policy_agreement"] == 1.0
        assert r["evd"] <= 1e-6
        assert r["max_violation"] <= 1e-7
    assert metrics["results"][1]["pearson_true"] >= 0.9
    # Agreement and EVD with ties broken toward the expert would also pass for R = 0: the auto
    # reward must be nonzero and leave no tie the expert could lose by.
    auto = metrics["results"][1]
    assert auto["l1_norm"] > 1e-3
    assert auto["evd_worst_tie"] <= 1e-6
    config = json.loads((out / "config.json").read_text())
    assert config["config"]["gamma"] == 0.9 and config["experiment"] == "gridworld"
    # no temporary leftovers
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_same_seed_byte_identical_metrics(tmp_path) -> None:
    run(GridworldConfig(sweep_points=3, seed=7), tmp_path / "a")
    run(GridworldConfig(sweep_points=3, seed=7), tmp_path / "b")
    assert (tmp_path / "a/metrics.json").read_bytes() == (tmp_path / "b/metrics.json").read_bytes()


def test_existing_out_is_refused(tmp_path) -> None:
    (tmp_path / "run").mkdir()
    with pytest.raises(FileExistsError):
        run(GridworldConfig(sweep_points=3), tmp_path / "run")


def test_cli(tmp_path) -> None:
    runner = CliRunner()
    res = runner.invoke(app, ["gridworld", "--lam", "0.5", "--out", str(tmp_path / "r")])
    assert res.exit_code == 0, res.output
    assert "lambda0" in res.output
    metrics = json.loads((tmp_path / "r/metrics.json").read_text())
    assert [r["lam"] for r in metrics["results"]] == [0.5]
    bad = runner.invoke(app, ["gridworld", "--lam", "-1", "--out", str(tmp_path / "s")])
    assert bad.exit_code != 0
    assert not (tmp_path / "s").exists()


def test_a_degenerate_reward_is_recorded_and_shown(tmp_path) -> None:
    """Above lambda0 the LP returns R = 0: ``degenerate`` in metrics.json, the report and the
    terminal summary say so; below it, they do not."""
    out = tmp_path / "r"
    res = CliRunner().invoke(app, ["gridworld", "--lam", "0", "--lam", "20", "--out", str(out)])
    assert res.exit_code == 0, res.output
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["lambda0"] < 20
    flags = {r["label"]: r["degenerate"] for r in metrics["results"]}
    assert flags == {"0": False, "20": True}
    assert metrics["results"][1]["l1_norm"] <= 1e-8  # it is R = 0
    report = (out / "report.md").read_text()
    assert "| 20 (degenerate) |" in report and "| 0 (degenerate) |" not in report
    said = " ".join(res.output.split())
    assert "lambda 20: DEGENERATE: no state prefers the expert's action strictly" in said
    assert "lambda 0: DEGENERATE" not in said


def test_summary_flags_show_only_when_true() -> None:
    from irlkit.experiments.report import metrics_table

    rows = dict(metrics_table({"degenerate": True, "lp_trivial": True}))
    assert rows["DEGENERATE: the reward is zero, every policy is optimal under it"] == "True"
    assert next(iter(rows)).startswith("DEGENERATE")  # first: it makes the rest vacuous
    assert not any(k.startswith("DEGENERATE") for k, _ in metrics_table({"degenerate": False}))
