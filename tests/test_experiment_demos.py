"""IRL from demonstrations (irlkit.experiments.demos): every method beats its controls."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from irlkit.data import Demonstrations, save_demonstrations
from irlkit.envs import make
from irlkit.experiments.demos import (
    METHODS,
    DemoRunConfig,
    consistency_warnings,
    demonstration_warnings,
    explains_demonstrated_success,
    run_demos,
)
from irlkit.experts import human_trajectories


@pytest.fixture(scope="module")
def mountaincar_demos(tmp_path_factory: pytest.TempPathFactory) -> str:
    env = make("mountaincar")
    trajs, meta = human_trajectories(env, 20, seed=0)
    path = tmp_path_factory.mktemp("demos") / "mc.npz"
    save_demonstrations(path, trajs, env_id=env.gym_id, metadata=meta)
    return str(path)


@pytest.fixture(scope="module")
def run_all(mountaincar_demos: str, tmp_path_factory: pytest.TempPathFactory) -> tuple[Any, Path]:
    out = tmp_path_factory.mktemp("runs") / "run"
    cfg = DemoRunConfig.quick(env="mountaincar", demos=mountaincar_demos, method="all")
    return run_demos(cfg, out), out


def test_every_method_beats_its_controls_on_mountaincar(run_all: tuple[Any, Path]) -> None:
    res, tmp_path = run_all
    tmp_path = tmp_path.parent
    assert list(res.metrics) == list(METHODS)
    for method, m in res.metrics.items():
        negated = m["control_negated_reoptimized_success_rate"]
        random = m["control_random_reoptimized_success_rate"]
        assert m["reoptimized_success_rate"] >= 0.8, method
        assert m["reoptimized_success_rate"] >= max(negated, random) + 0.5, method
        assert (tmp_path / "run" / method / "metrics.json").exists()
        saved = json.loads((tmp_path / "run" / method / "metrics.json").read_text())
        assert saved["method"] == method
        # every reward explains that the demonstrations reach the goal: no warning
        assert m["planned_success_rate_from_demonstrated_starts"] > 0.5, method
        assert saved["explains_demonstrated_success"] is True, method
    assert consistency_warnings(res.metrics) == []
    report = (tmp_path / "run" / "report.md").read_text()
    assert "does not explain" not in report and "Consistency with the demonstrations" in report
    assert all(f"| {m} |" in report for m in METHODS)
    assert f"{res.shared['plans_run']} rewards planned" in report
    # the random controls are centred draws: nulls here
    assert res.shared["control_random_kind"] == "centred"


def test_a_method_alone_is_judged_as_in_all(
    run_all: tuple[Any, Path], mountaincar_demos: str
) -> None:
    """The trajectory LP fitted in the background of `all` and the lp baseline (whose clone and
    EPIC draw the run's generator first in both) give what each gives alone; the plans of a run
    are shared: the trajectory LP's selected reward is not planned again."""
    res, _ = run_all
    for method, same_epic in (("trajectory-lp", False), ("lp", True)):
        cfg = DemoRunConfig.quick(env="mountaincar", demos=mountaincar_demos, method=method)
        alone = run_demos(cfg).metrics[method]
        both = res.metrics[method]
        keys = [k for k in alone if "seconds" not in k and k not in ("plans_run", "plans_reused")]
        if not same_epic:  # EPIC draws from the run's generator after the methods before it
            keys.remove("epic_true")
        assert {k: both[k] for k in keys} == {k: alone[k] for k in keys}, method
    # 2 random, 4 methods x (reward, negation), 4 trajectory-LP iterations: each planned or reused
    n = 2 + 2 * len(METHODS) + 4
    assert res.shared["plans_run"] + res.shared["plans_reused"] == n
    assert res.shared["plans_reused"] >= 1


def test_the_run_says_when_a_reward_does_not_explain_the_demonstrations(
    mountaincar_demos: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A method forced to return the negation of its reward (whose planned policy does not
    reach the goal: the negated control of the test above) is flagged in metrics.json, in
    report.md and by consistency_warnings (the console's summary), from the demonstrations and
    the env's termination alone."""
    from irlkit.experiments import demos as exp

    real = exp._fit
    monkeypatch.setattr(exp, "_fit", lambda *a, **k: -real(*a, **k))
    cfg = DemoRunConfig.quick(env="mountaincar", demos=mountaincar_demos, method="trajectory-lp")
    m = run_demos(cfg, tmp_path / "run").metrics["trajectory-lp"]
    assert m["demonstrator_success_rate"] == 1.0
    assert m["planned_success_rate_from_demonstrated_starts"] <= 0.5
    assert m["explains_demonstrated_success"] is False
    saved = json.loads((tmp_path / "run" / "trajectory-lp" / "metrics.json").read_text())
    assert saved["explains_demonstrated_success"] is False
    (warning,) = consistency_warnings({"trajectory-lp": m})
    assert warning.startswith("trajectory-lp: the demonstrations reach the goal in 100%")
    assert f"**Warning:** {warning}." in (tmp_path / "run" / "report.md").read_text()


def test_explains_demonstrated_success_rule() -> None:
    assert explains_demonstrated_success(1.0, 0.0) is False
    assert explains_demonstrated_success(0.9, 0.5) is False
    assert explains_demonstrated_success(0.9, 0.55) is True
    assert explains_demonstrated_success(0.5, 0.0) is None  # no success to explain
    with pytest.raises(ValueError, match="planned"):
        explains_demonstrated_success(1.0, 1.5)


def test_warnings_name_useless_demonstrations() -> None:
    env = make("mountaincar")
    trajs, _ = human_trajectories(env, 3, seed=0, max_steps=20)  # too short to reach the goal
    demos = Demonstrations(tuple(trajs), env_id=env.gym_id)
    assert any("reaches the goal" in w for w in demonstration_warnings(demos, 3))
    from irlkit.data import Trajectory

    noop = Trajectory(
        observations=np.zeros((6, 2), dtype=np.float32) - 0.5,
        actions=np.ones(5, dtype=np.int64),
        action_space=3,
    )
    warned = demonstration_warnings(Demonstrations((noop,)), 3)
    assert any("single action (1)" in w for w in warned)


def test_config_errors_are_named() -> None:
    with pytest.raises(ValueError, match="method"):
        DemoRunConfig(env="mountaincar", demos="x.npz", method="gail")
    with pytest.raises(ValueError, match="env"):
        DemoRunConfig(env="cartpole", demos="x.npz")


def test_run_refuses_demonstrations_that_never_reach_the_goal(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from irlkit.cli import app

    path = tmp_path / "short.npz"
    env = make("mountaincar")
    trajs, meta = human_trajectories(env, 3, seed=0, max_steps=20)
    save_demonstrations(path, trajs, env_id=env.gym_id, metadata=meta)
    runner = CliRunner()
    result = runner.invoke(app, ["run", "mountaincar", "--demos", str(path), "--quick",
                                 "--out", str(tmp_path / "run")])  # fmt: skip
    assert result.exit_code != 0
    assert "reaches the goal" in result.output and "--force" in result.output
    assert not (tmp_path / "run").exists()
    bad = runner.invoke(app, ["run", "acrobot", "--method", "lp"])
    assert bad.exit_code != 0 and "--demos" in bad.output


def test_trajectory_lp_selects_the_policy_nearest_the_demonstrations() -> None:
    from irlkit.features import StepGrid
    from irlkit.irl.demo_methods import DemoTrajectoryLPIRL
    from irlkit.planning import GridModel, plan

    env = make("mountaincar")
    trajs, _ = human_trajectories(env, 3, seed=1)
    demos = Demonstrations(tuple(trajs), env_id=env.gym_id)
    feats = StepGrid.from_bounds((-1.2,), (0.6,), 9, dims=(0,))
    model = GridModel.build(env, (30, 30))

    def planner(r):
        return plan(model, r, gamma=0.99).policy

    near = DemoTrajectoryLPIRL(n_iterations=3).fit(demos, env, feats, planner=planner)
    dist = np.linalg.norm(near.values_[2:] - near.values_[0], axis=1)
    assert near.selected_ == int(np.argmin(dist))
    assert np.array_equal(near.alpha_, near.results_[near.selected_].alpha)
    last = DemoTrajectoryLPIRL(n_iterations=3, select="last").fit(
        demos, env, feats, planner=planner
    )
    assert last.selected_ == 2 and np.array_equal(last.alpha_, near.results_[2].alpha)
    with pytest.raises(ValueError, match="select"):
        DemoTrajectoryLPIRL(select="best").fit(demos, env, feats, planner=planner)


def test_mlirl_run_records_its_fit(mountaincar_demos: str, tmp_path: Path) -> None:
    cfg = DemoRunConfig.quick(env="mountaincar", demos=mountaincar_demos, method="mlirl")
    m = run_demos(cfg, tmp_path / "run").metrics["mlirl"]
    assert m["lag"] in range(11) and m["l2"] > 0
    assert m["mlirl_grid"] == cfg.planner_grid  # MountainCar fits on the planner's own grid
    assert 0 < m["n_decisions"] < m["demonstrator_mean_length"] * m["n_fit_episodes"]
    assert 1 <= m["selected_iteration"] <= m["iterations"] == len(m["history"])
    own = [h["own_log_likelihood"] for h in m["history"]]
    assert m["mean_log_likelihood"] == max(own)
    assert not m["converged"] or m["settled"]
    assert m["first_key"] == "bias" and len(m["key_bias"]) == 3  # the default
    assert all(h["goal_share"] > 0.5 for h in m["history"])  # goal="prefer" checked each


def test_mlirl_options_reach_the_fit_and_the_config(mountaincar_demos: str, tmp_path: Path) -> None:
    """``mlirl_first_key`` and ``mlirl_goal`` (``--mlirl-first-key``, ``--mlirl-goal``) are
    the estimator's ``first_key`` and ``goal``, and the run folder's config repeats them."""
    cfg = DemoRunConfig.quick(
        env="mountaincar", demos=mountaincar_demos, method="mlirl",
        mlirl_first_key="choice", mlirl_goal="ignore",
    )  # fmt: skip
    run_demos(cfg, tmp_path / "run")
    m = json.loads((tmp_path / "run" / "mlirl" / "metrics.json").read_text())
    assert m["first_key"] == "choice" and m["key_bias"] is None
    # goal="ignore" never runs the planned policy from the demonstrated starts (NaN: null)
    assert all(h["key_bias"] is None and h["goal_share"] is None for h in m["history"])
    config = json.loads((tmp_path / "run" / "config.json").read_text())
    assert config["mlirl_first_key"] == "choice" and config["mlirl_goal"] == "ignore"
    with pytest.raises(ValueError, match="mlirl_first_key"):
        DemoRunConfig(env="mountaincar", demos=mountaincar_demos, mlirl_first_key="drop")
    with pytest.raises(ValueError, match="mlirl_goal"):
        DemoRunConfig(env="mountaincar", demos=mountaincar_demos, mlirl_goal="require")


def test_mce_on_a_4d_grid_orders_its_lu_and_keeps_the_solution(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """GridMCEIRL factors ``I - gamma T_pi`` with LU_ORDERING's ordering on 4-D grids (fewer
    nonzeros in L + U on Acrobot) and COLAMD on 2-D ones; the fit is the same either way."""
    import scipy.sparse.linalg as spla

    from irlkit.experiments.demos import _features, _model
    from irlkit.irl import demo_methods

    env = make("acrobot")
    trajs, meta = human_trajectories(env, 3, seed=1)
    demos = Demonstrations(trajs, env_id=env.gym_id, metadata=meta)
    model, features = _model(env, 4), _features(env, 4)
    seen: list[str] = []
    real = spla.splu

    def spy(a: Any, **kw: Any) -> Any:
        seen.append(kw.get("permc_spec", "COLAMD"))
        return real(a, **kw)

    monkeypatch.setattr(spla, "splu", spy)
    est = demo_methods.GridMCEIRL(max_iter=15).fit(demos, model, features)
    assert seen and set(seen) == {demo_methods.LU_ORDERING[4]}
    seen.clear()
    monkeypatch.setattr(demo_methods, "LU_ORDERING", {})
    plain = demo_methods.GridMCEIRL(max_iter=15).fit(demos, model, features)
    assert set(seen) == {"COLAMD"}
    a, b = est.reward_.alpha, plain.reward_.alpha
    assert np.allclose(a, b, rtol=1e-6, atol=1e-6 * float(np.abs(b).max()))


def test_demonstrated_starts_are_the_first_states_of_the_episodes() -> None:
    from irlkit.irl.demo_methods import demonstrated_starts

    env = make("acrobot")
    trajs, meta = human_trajectories(env, 3, seed=2)
    demos = Demonstrations(trajs, env_id=env.gym_id, metadata=meta)
    starts = demonstrated_starts(demos, env)
    expected = [env.obs_to_state(np.asarray(t.observations[:1]))[0] for t in trajs]
    assert starts.shape == (3, 4) and np.array_equal(starts, np.stack(expected))
    with pytest.raises(ValueError, match="hold no step"):
        demonstrated_starts([], env)
