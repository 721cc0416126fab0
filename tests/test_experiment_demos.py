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


def test_every_method_has_intervals_on_alpha_and_a_verdict(run_all: tuple[Any, Path]) -> None:
    """The likelihood's profile intervals; every other method's from refits on halves of the
    episodes; each judged against the constant reward, in metrics.json and report.md."""
    res, out = run_all
    report = (out / "report.md").read_text().split("## Verdict")[1]
    for method, m in res.metrics.items():
        kind = "profile" if method == "likelihood" else "half-sampling"
        assert m["alpha_interval_kind"] == kind, method
        assert len(m["alpha_interval_lower"]) == len(m["alpha"]), method
        assert isinstance(m["alpha_varying_zero_within_interval"], bool), method
        if kind == "half-sampling":
            assert (
                m["alpha_resamples"]
                == DemoRunConfig.quick(env="mountaincar", demos="x").alpha_resamples
            )
        assert m["constant_return_difference_interval"][0] <= m["constant_return_difference"]
        assert f"- {method}: {m['verdict']}." in report, method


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
    # 2 random, the constant, 5 methods x (reward, negation), 4 trajectory-LP iterations and as
    # many in each of its refits for the intervals on alpha: each planned or reused
    n = 2 + 1 + 2 * len(METHODS) + 4 * (1 + res.metrics["trajectory-lp"]["alpha_resamples"])
    assert res.shared["plans_run"] + res.shared["plans_reused"] == n
    assert res.shared["plans_reused"] >= 1


def test_the_run_says_when_a_reward_does_not_explain_the_demonstrations(
    mountaincar_demos: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A method forced to return the negation of its reward (whose planned policy does not
    reach the goal: the negated control of the test above) is flagged in metrics.json, in
    report.md and by consistency_warnings (the console's summary), from the demonstrations and
    the env's termination alone."""
    from irlkit.experiments.demos import Fitted

    real = METHODS["trajectory-lp"]

    def negated(inputs: Any) -> Fitted:
        fitted = real(inputs)
        return Fitted(-fitted.reward, fitted.info)

    monkeypatch.setitem(METHODS, "trajectory-lp", negated)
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

    near = DemoTrajectoryLPIRL(n_iterations=3).fit(env, demos, feats, planner=planner)
    dist = np.linalg.norm(near.values_[2:] - near.values_[0], axis=1)
    assert near.selected_ == int(np.argmin(dist))
    assert np.array_equal(near.alpha_, near.results_[near.selected_].alpha)
    assert [h.iteration for h in near.history_] == [1, 2, 3]
    assert np.array_equal(near.history_[near.selected_].alpha, near.alpha_)
    # each margin is alpha @ (V_demo - V(planned)), row 2 + i of values_ iteration i's plan
    for i, h in enumerate(near.history_):
        expected = (near.values_[0] - near.values_[2 + i]) @ h.alpha
        assert np.isclose(h.new_policy_margin, expected)
    last = DemoTrajectoryLPIRL(n_iterations=3, select="last").fit(
        env, demos, feats, planner=planner
    )
    assert last.selected_ == 2 and np.array_equal(last.alpha_, near.results_[2].alpha)
    with pytest.raises(ValueError, match="select"):
        DemoTrajectoryLPIRL(select="best").fit(env, demos, feats, planner=planner)


def test_mlirl_run_records_its_fit(mountaincar_demos: str, tmp_path: Path) -> None:
    cfg = DemoRunConfig.quick(env="mountaincar", demos=mountaincar_demos, method="mlirl")
    m = run_demos(cfg, tmp_path / "run").metrics["mlirl"]
    assert m["lag"] in range(11) and m["l2"] > 0
    assert m["mlirl_grid"] == cfg.planner_grid  # MountainCar fits on the planner's own grid
    assert 0 < m["n_decisions"] < m["demonstrator_mean_length"] * m["n_fit_episodes"]
    assert 1 <= m["selected_iteration"] <= m["iterations"] == len(m["history"])
    # the selected iterate: Akaike's criterion (mlirl's default l2="aic") over its own Q*,
    # among the iterates that reach the goal (goal="prefer": every iterate's share recorded)
    aic = [h["own_log_likelihood"] - h["effective_df"] / m["n_decisions"] for h in m["history"]]
    assert all(0.0 <= h["goal_share"] <= 1.0 for h in m["history"])
    reach = [h["goal_share"] > 0.5 for h in m["history"]]
    assert any(reach)
    index = max((a, i) for i, a in enumerate(aic) if reach[i])[1]
    assert m["selected_iteration"] - 1 == index
    assert m["mean_log_likelihood"] == m["history"][index]["own_log_likelihood"]
    assert not m["converged"] or m["settled"]
    assert m["first_key"] == "bias" and len(m["key_bias"]) == 3  # the default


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
    config = json.loads((tmp_path / "run" / "config.json").read_text())["config"]
    assert config["mlirl_first_key"] == "choice" and config["mlirl_goal"] == "ignore"
    with pytest.raises(ValueError, match="mlirl_first_key"):
        DemoRunConfig(env="mountaincar", demos=mountaincar_demos, mlirl_first_key="drop")
    with pytest.raises(ValueError, match="mlirl_goal"):
        DemoRunConfig(env="mountaincar", demos=mountaincar_demos, mlirl_goal="require")


def test_mce_on_a_4d_grid_orders_its_lu_and_keeps_the_solution(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """GridMCEIRL solves through the one policy evaluation (irlkit.planning.evaluation): on a
    small 4-D grid a sparse LU with the minimum degree ordering of ``A^T + A``; the fit is the
    same with COLAMD."""
    import irlkit.planning.evaluation as evaluation
    from irlkit.experiments.demos import task_features, task_model
    from irlkit.irl import demo_methods

    env = make("acrobot")
    trajs, meta = human_trajectories(env, 3, seed=1)
    demos = Demonstrations(trajs, env_id=env.gym_id, metadata=meta)
    model, features = task_model(env, 4), task_features(env, 4)
    seen: list[str] = []
    real = evaluation.splu

    def spy(a: Any, **kw: Any) -> Any:
        seen.append(kw.get("permc_spec", "COLAMD"))
        return real(a, **kw)

    monkeypatch.setattr(evaluation, "splu", spy)
    est = demo_methods.GridMCEIRL(max_iter=15).fit(model, demos, features)
    assert seen and set(seen) == {"MMD_AT_PLUS_A"}
    seen.clear()
    monkeypatch.setattr(evaluation, "lu_ordering", lambda grid: "COLAMD")
    plain = demo_methods.GridMCEIRL(max_iter=15).fit(model, demos, features)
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


def metrics_of(run: Path) -> dict[str, Any]:
    """The one method's metrics of a run folder."""
    (m,) = json.loads((run / "metrics.json").read_text())["methods"].values()
    return dict(m)


def test_a_demos_run_repeats_from_its_config(tmp_path: Path) -> None:
    """``irlkit run --config RUN/config.json`` on a ``--demos`` run gives the same
    ``metrics.json``, byte for byte (wall-clock times in ``timings.json``), and the run folder
    holds its figures."""
    from typer.testing import CliRunner

    from irlkit.cli import app

    env = make("mountaincar")
    trajs, meta = human_trajectories(env, 5, seed=3)
    demos = tmp_path / "mc.npz"
    save_demonstrations(demos, trajs, env_id=env.gym_id, metadata=meta)
    runner = CliRunner()
    one, two = tmp_path / "one", tmp_path / "two"
    first = runner.invoke(app, ["run", "mountaincar", "--demos", str(demos), "--quick",
                                "--method", "trajectory-lp", "--out", str(one)])  # fmt: skip
    assert first.exit_code == 0, first.output + repr(first.exception)
    config = json.loads((one / "config.json").read_text())
    assert config["experiment"] == "mountaincar-demos"
    assert config["config"]["method"] == "trajectory-lp" and config["config"]["n_eval"] == 100
    again = runner.invoke(app, ["run", "--config", str(one / "config.json"), "--out", str(two)])
    assert again.exit_code == 0, again.output + repr(again.exception)
    verdicts = [line for line in again.output.splitlines() if line.startswith("verdict")]
    assert verdicts == [f"verdict, trajectory-lp: {metrics_of(one)['verdict']}"]  # as the run's
    assert (one / "metrics.json").read_bytes() == (two / "metrics.json").read_bytes()
    metrics = json.loads((one / "metrics.json").read_text())
    (m,) = metrics["methods"].values()
    assert not [k for k in m if "seconds" in k] and "seconds" not in metrics
    timings = json.loads((one / "timings.json").read_text())
    assert timings["seconds"] > 0 and timings["stage_seconds"]["trajectory-lp"]["fit_seconds"] > 0
    saved = json.loads((one / "trajectory-lp" / "metrics.json").read_text())
    assert {k: v for k, v in saved.items() if "seconds" not in k} == m
    for name in ("rewards.png", "behaviour.png"):
        assert (one / "figures" / name).stat().st_size > 0
        assert f"(figures/{name})" in (one / "report.md").read_text()


def test_the_reward_figure_sets_each_reward_beside_the_task_s() -> None:
    from irlkit.experiments._sampled import true_state_reward
    from irlkit.experiments.demos import task_features
    from irlkit.experiments.demos.report import reward_figure
    from irlkit.rewards import LinearReward

    for name, n_axes in (("mountaincar", 3), ("acrobot", 6)):
        env = make(name)
        feats = task_features(env, 4)
        alpha = np.arange(feats.n_features, dtype=float) - 1.5
        rewards = {"a": LinearReward(feats, alpha), "b": LinearReward(feats, -alpha)}
        fig = reward_figure(env, feats, rewards, true_state_reward(env))
        titles = [ax.get_title() for ax in fig.axes if ax.get_title()]
        assert titles == ["the task's", "a", "b"], name
        assert len(fig.axes) == n_axes, name  # heatmaps have a colour bar each
        if name == "mountaincar":  # each line divided by its largest magnitude
            ys = [ax.lines[0].get_ydata() for ax in fig.axes]
            assert all(np.isclose(np.max(np.abs(y)), 1.0) for y in ys)
            assert np.allclose(ys[1], -ys[2])


def test_an_unknown_method_is_named_and_a_fit_function_takes_the_task_s_basis_and_model(
    mountaincar_demos: str,
) -> None:
    """The table's fit functions fit on the basis and grid model they are given (a benchmark's
    own), and never run another method for a name they do not know."""
    from irlkit.data import load_demonstrations
    from irlkit.experiments.demos import FitInputs, MethodSettings, fit_method
    from irlkit.features import StepGrid
    from irlkit.planning import GridModel, PlanCache

    env = make("mountaincar")
    demos = load_demonstrations(mountaincar_demos)
    feats = StepGrid.from_bounds((-1.2, -0.07), (0.6, 0.07), 3, dims=(0, 1))  # not the run's
    plans = PlanCache(GridModel.build(env, (24, 24)), gamma=0.99)
    small = GridModel.build(env, (18, 18))
    inputs = FitInputs(env, demos, feats, plans, settings=MethodSettings(trajectory_iterations=2))
    with pytest.raises(ValueError, match="unknown method 'gail'; known: lp, trajectory-lp"):
        fit_method("gail", inputs)
    with pytest.raises(ValueError, match="'lp' needs the clone's value basis"):
        fit_method("lp", inputs)
    mce = fit_method("mce", FitInputs(env, demos, feats, plans, model=small))
    assert mce.reward.features is feats and mce.info["mce_grid"] == 18
    planned_before = plans.planned
    tl = fit_method("trajectory-lp", inputs)
    assert tl.reward.features is feats and tl.info["iterations"] == 2
    assert plans.planned > planned_before  # its inner step is the given planner's
