"""Tests of the continuous-grid experiment (NR00 section 5): model, metric, run folder, CLI."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from typer.testing import CliRunner

from irlkit.cli import app
from irlkit.envs.continuous_grid import NOISE, continuous_grid_step
from irlkit.experiments.continuous_grid import (
    ContinuousGridConfig,
    disagreement,
    expected_model,
    mean_regret,
    noise_quadrature,
    run,
    step_with_noise,
)


def test_noise_quadrature_is_the_midpoint_grid() -> None:
    off = noise_quadrature(2)
    h = NOISE / 2
    np.testing.assert_allclose(sorted(map(tuple, off)), [(-h, -h), (-h, h), (h, -h), (h, h)])
    big = noise_quadrature(8)
    assert big.shape == (64, 2)
    np.testing.assert_allclose(big.mean(axis=0), 0.0, atol=1e-15)
    # the midpoint rule integrates x^2 over U[-N, N] as N^2/3 (1 - 1/k^2)
    np.testing.assert_allclose(np.mean(big[:, 0] ** 2), NOISE**2 / 3 * (1 - 1 / 64))
    with pytest.raises(ValueError, match="quadrature"):
        noise_quadrature(0)


def test_step_with_noise_is_the_envs_step() -> None:
    rng = np.random.default_rng(4)
    states = rng.uniform(0, 1, (200, 2))
    actions = rng.integers(0, 4, 200)
    noise = np.random.default_rng(9).uniform(-NOISE, NOISE, size=(200, 2))
    expected = continuous_grid_step(states, actions, np.random.default_rng(9))
    np.testing.assert_array_equal(step_with_noise(states, actions, noise), expected)


def test_expected_model_is_the_mean_over_noise() -> None:
    model = expected_model(11, 8)
    T = model.transitions
    np.testing.assert_allclose(np.asarray(T.sum(axis=1)).ravel(), 1.0)
    # Interpolation of a linear function is exact, so T @ x(nodes) is the mean successor x.
    nodes = model.grid.nodes()
    N = nodes.shape[0]
    mean_x = (T @ nodes[:, 0]).reshape(4, N)
    rng = np.random.default_rng(0)
    pick = rng.choice(N, 6, replace=False)
    for a in range(4):
        reps = np.repeat(nodes[pick], 20000, axis=0)
        succ = continuous_grid_step(reps, np.full(reps.shape[0], a), rng)
        mc = succ[:, 0].reshape(6, 20000).mean(axis=1)
        np.testing.assert_allclose(mean_x[a, pick], mc, atol=3e-3)
    again = expected_model(11, 8)
    assert (again.transitions != T).nnz == 0


def test_disagreement_counts_ties_as_agreement() -> None:
    q = np.array([[1.0, 1.0, 0.0], [2.0, 1.9995, 0.0], [0.0, 0.0, 3.0]])
    a = np.array([1, 1, 0])
    assert disagreement(q, a, 1e-3) == pytest.approx(1 / 3)
    assert disagreement(q, a, 1e-9) == pytest.approx(2 / 3)
    assert disagreement(q, np.array([0, 0, 2]), 0.0) == 0.0
    with pytest.raises(ValueError, match="actions"):
        disagreement(q, np.array([0, 1]), 0.0)


def test_mean_regret_by_hand() -> None:
    q = np.array([[1.0, 0.5], [2.0, 2.0], [0.0, 3.0]])
    assert mean_regret(q, np.array([1, 0, 0])) == pytest.approx((0.5 + 0.0 + 3.0) / 3)
    assert mean_regret(q, q.argmax(axis=1)) == 0.0


def test_sign_flips_by_hand() -> None:
    from irlkit.experiments.continuous_grid import _sign_flips

    alphas = np.array([[1.0, -1.0, 0.5], [1.0, 1.0, -0.5], [1.0, 1.0, 0.0]])
    assert _sign_flips(alphas) == [0, 2, 1]


def test_config_validation() -> None:
    with pytest.raises(ValueError, match="iterations"):
        ContinuousGridConfig(iterations=0)
    with pytest.raises(ValueError, match="sigma"):
        ContinuousGridConfig(sigma=0.0)
    with pytest.raises(ValueError, match="gamma"):
        ContinuousGridConfig(gamma=1.0)
    assert ContinuousGridConfig.quick(seed=3).seed == 3


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("cg") / "run"
    return run(ContinuousGridConfig.quick(), out), out


def test_quick_run_writes_the_run_folder(quick_run) -> None:
    _, out = quick_run
    cfg = ContinuousGridConfig.quick()
    assert sorted(p.name for p in out.iterdir()) == [
        "config.json",
        "figures",
        "metrics.json",
        "report.md",
        "timings.json",
    ]
    assert sorted(p.name for p in (out / "figures").iterdir()) == ["disagreement.png", "reward.png"]
    record = json.loads((out / "config.json").read_text())
    assert record["experiment"] == "continuous-grid"
    assert record["config"] == dataclasses.asdict(cfg)
    m = json.loads((out / "metrics.json").read_text())
    for key in ("lp_objective", "n_states", "disagreement", "final_disagreement"):
        assert key in m
    assert json.loads((out / "timings.json").read_text())["seconds"] > 0
    assert m["n_states"] == cfg.held_out
    assert len(m["disagreement"]) == cfg.iterations and len(m["runs"]) == cfg.runs
    d = np.array([r["disagreement"] for r in m["runs"]])
    np.testing.assert_allclose(m["disagreement"], d.mean(axis=0))
    assert m["final_disagreement"] == pytest.approx(d[:, -1].mean())
    strict = np.array(m["disagreement_strict"])
    assert np.all(strict >= np.array(m["disagreement"]) - 1e-12)  # strict counts fewer ties
    assert m["max_violation"] <= 1e-7
    assert len(m["regret"]) == cfg.iterations and min(m["regret"]) >= 0.0
    assert all(len(r["alpha_sign_flips"]) == cfg.iterations for r in m["runs"])
    # the learned rewards steer far better than a random policy (which disagrees on ~half)
    assert m["final_disagreement"] < 0.25
    assert "![disagreement](figures/disagreement.png)" in (out / "report.md").read_text()


def test_quick_run_is_deterministic(quick_run) -> None:
    result, _ = quick_run
    again = run(ContinuousGridConfig.quick())
    assert again.out is None
    for key in ("disagreement", "disagreement_strict", "lp_objective", "runs"):
        assert again.metrics[key] == result.metrics[key]
    np.testing.assert_array_equal(again.alpha, result.alpha)


def test_cli_quick(tmp_path) -> None:
    out = tmp_path / "cli-run"
    args = ["run", "continuous-grid", "--quick", "--runs", "1", "--noise-samples", "4"]
    res = CliRunner().invoke(app, [*args, "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "run folder" in res.output
    m = json.loads((out / "metrics.json").read_text())
    assert len(m["runs"]) == 1 and len(m["disagreement"]) == 3
    assert json.loads((out / "config.json").read_text())["config"]["noise_samples"] == 4
    assert "averaged over 4 sampled draws" in (out / "report.md").read_text()
    bad = CliRunner().invoke(app, ["run", "continuous-grid", "--quick", "--iterations", "0"])
    assert bad.exit_code != 0
    assert "iterations" in bad.output


@pytest.mark.slow
def test_one_run_meets_the_target_by_iteration_15() -> None:
    """NR00's claim at reduced m: disagreement <= 0.10 at iteration 15, improving on iteration 1."""
    cfg = ContinuousGridConfig(runs=1, iterations=15, trajectories=2000, held_out=2000)
    d = run(cfg).metrics["disagreement"]
    assert d[14] <= 0.10
    assert np.mean(d[10:15]) < d[0]
