"""End-to-end runs of the sampled-state LP experiments in their quick variants (CI)."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from irlkit.cli import app
from irlkit.experiments.acrobot import AcrobotConfig
from irlkit.experiments.acrobot import run as run_acrobot
from irlkit.experiments.mountaincar import (
    MountainCarConfig,
    MountainCarNR00Config,
    step_bases,
)
from irlkit.experiments.mountaincar import run as run_mountaincar

REQUIRED = {
    "reoptimized_success_rate",
    "reoptimized_mean_length",
    "improved_success_rate",
    "improved_mean_length",
    "improved_ties",
    "control_negated_improved_success_rate",
    "control_random_improved_success_rate",
    "policy_agreement",
    "heldout_constraint_satisfaction",
    "heldout_strict_satisfaction",
    "expert_true_reward_satisfaction",
    "lp_trivial",
    "degenerate",
    "epic_true",
    "pearson_true",
    "spearman_true",
    "lp_objective",
    "n_states",
    "seconds",
}


def test_step_bases_cover_the_range_or_the_seed_exact_eight() -> None:
    full = step_bases(0.2, False)
    assert full.n_features == 9 and full.edges[0][-1] == 0.6
    seed = step_bases(0.2, True)
    assert seed.n_features == 8 and seed.edges[0][-1] == pytest.approx(0.4)


@pytest.mark.slow
def test_mountaincar_quick_run_recovers_a_working_reward(tmp_path) -> None:
    res = run_mountaincar(MountainCarConfig.quick(), tmp_path / "mc")
    m = res.metrics
    assert REQUIRED <= set(m)
    assert m["lp_max_violation"] <= 1e-7
    for name in ("", "control_negated_"):
        for kind in ("improved", "reoptimized"):
            lo, hi = m[f"{name}{kind}_success_interval"]
            assert lo <= m[f"{name}{kind}_success_rate"] <= hi and hi - lo > 0
    assert m["control_negated_improved_episodes"] == MountainCarConfig.quick().n_control
    # The recovered reward works and the controls do not.
    assert m["reoptimized_success_rate"] >= 0.95
    assert m["control_negated_reoptimized_success_rate"] <= 0.1
    assert not m["lp_trivial"]
    assert m["degenerate"] is False and m["degenerate"] == res.pipeline.fitted.degenerate_
    assert 0.0 <= m["heldout_strict_satisfaction"] <= m["heldout_constraint_satisfaction"]
    for name in (
        "config.json",
        "metrics.json",
        "report.md",
        "figures/reward.png",
        "figures/value_function.png",
    ):
        assert (tmp_path / "mc" / name).is_file(), name
    on_disk = json.loads((tmp_path / "mc/metrics.json").read_text())
    assert on_disk["n_states"] == m["n_states"]


@pytest.mark.slow
def test_mountaincar_nr00_quick_and_cli(tmp_path) -> None:
    runner = CliRunner()
    out = tmp_path / "nr00"
    result = runner.invoke(app, ["run", "mountaincar-nr00", "--quick", "--out", str(out)])
    assert result.exit_code == 0, result.output
    m = json.loads((out / "metrics.json").read_text())
    assert m["experiment"] == "mountaincar-nr00" and m["n_features"] == 26
    assert m["expert"] == "planner"
    config = json.loads((out / "config.json").read_text())
    assert config["config"]["task"] == "steps"


#: Smaller than ``AcrobotConfig.quick()`` where the test does not need the counts: the checks
#: below are of the pipeline's outputs, which every size produces.
SMALL_ACROBOT = {
    "n_demo_episodes": 5,
    "n_states": 250,
    "n_heldout": 100,
    "n_eval": 10,
    "n_improved": 10,
    "n_control": 4,
    "horizon": 40,
}


@pytest.mark.slow
def test_acrobot_quick_run(tmp_path) -> None:
    res = run_acrobot(AcrobotConfig.quick(**SMALL_ACROBOT), tmp_path / "ac")
    m = res.metrics
    assert REQUIRED <= set(m)
    assert m["reoptimized_success_rate"] is None  # no 4-D planner in the quick variant
    assert m["lp_max_violation"] <= 1e-7
    assert 0.0 <= m["expert_true_reward_satisfaction"] <= 1.0
    assert (tmp_path / "ac/figures/landscapes.png").is_file()
    assert (
        "the expert cloned from 5 synthetic controller episodes"
        in (tmp_path / "ac/report.md").read_text()
    )


def test_acrobot_report_names_the_rollout_expert_as_such() -> None:
    from irlkit.experiments.acrobot import expert_phrase

    rollout = {"expert": "rollout", "expert_source": "the 21^4 planner improved by lookahead"}
    assert expert_phrase(rollout) == "is the 21^4 planner improved by lookahead"
    assert expert_phrase({"expert": "cloned", "expert_source": "x.npz"}) == "cloned from x.npz"


def test_bad_configs_are_named() -> None:
    with pytest.raises(ValueError, match="values must be one of"):
        MountainCarConfig(values="magic")
    with pytest.raises(ValueError, match="sampler"):
        MountainCarConfig(sampler="everywhere")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="task"):
        MountainCarNR00Config(task="hills")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="n_cells"):
        AcrobotConfig(n_cells=0)
    # every experiment checks its counts, Acrobot's included
    with pytest.raises(ValueError, match="n_control must be >= 0"):
        AcrobotConfig(n_control=-1)
    with pytest.raises(ValueError, match="n_states must be >= 1"):
        MountainCarNR00Config(n_states=0)
    with pytest.raises(ValueError, match="teacher must be one of planner, controller"):
        AcrobotConfig(teacher="human")
    with pytest.raises(ValueError, match="horizon"):
        AcrobotConfig(horizon=0)
    with pytest.raises(ValueError, match="expert must be one of rollout, cloned"):
        AcrobotConfig(expert="oracle")
    with pytest.raises(ValueError, match="expert='cloned'"):
        AcrobotConfig(demos="play.npz")  # demonstrations are cloned, not rolled out
    with pytest.raises(ValueError, match="sampler='demos'"):
        AcrobotConfig(sampler="demos")
    assert AcrobotConfig(demos="play.npz", expert="cloned").expert == "cloned"


@pytest.mark.parametrize("name", ["mountaincar", "acrobot", "continuous-grid", "gridworld"])
def test_an_existing_run_folder_is_refused_before_any_work(tmp_path, monkeypatch, name) -> None:
    """The folder check comes first: a long run must not end in an error it could have given at
    once. The env (or MDP) constructors are replaced by a trap that fails if the work starts."""
    import irlkit.experiments.acrobot as acrobot
    import irlkit.experiments.continuous_grid as grid
    import irlkit.experiments.gridworld as gridworld
    import irlkit.experiments.mountaincar as mountaincar

    def trap(*args, **kwargs):
        raise AssertionError("the experiment started before checking its run folder")

    module, ctor, config = {
        "mountaincar": (mountaincar, "MountainCar", mountaincar.MountainCarConfig.quick()),
        "acrobot": (acrobot, "Acrobot", AcrobotConfig.quick()),
        "continuous-grid": (grid, "ContinuousGrid", grid.ContinuousGridConfig()),
        "gridworld": (gridworld, "nr00_gridworld", gridworld.GridworldConfig()),
    }[name]
    monkeypatch.setattr(module, ctor, trap)
    out = tmp_path / "run"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    with pytest.raises(FileExistsError, match="exists"):
        module.run(config, out)  # type: ignore[attr-defined]
    assert [p.name for p in out.iterdir()] == ["keep.txt"]


def test_landscapes_compare_rewards_as_the_mdp_pays_them() -> None:
    """The task's reward in the step basis (alpha = 1 in every cell) is -1 everywhere as a
    function, also inside the goal region, where the truth is 0 because nothing is paid there.
    Compared as functions the recovered landscape is constant (no correlation is defined);
    compared as paid, it is the truth scaled, correlation 1."""
    import numpy as np

    from irlkit.envs.acrobot import Acrobot
    from irlkit.experiments.acrobot import angle_grid
    from irlkit.features import StepGrid
    from irlkit.metrics import pearson, spearman
    from irlkit.rewards import LinearReward, paid_reward, task_state_reward

    env = Acrobot()
    states, _ = angle_grid()
    terminal = env.is_terminal(states)
    assert 0 < terminal.sum() < terminal.size
    basis = StepGrid.from_bounds((-np.pi, -np.pi), (np.pi, np.pi), 12, dims=(0, 1))
    recovered = LinearReward(basis, 143.0 * np.ones(basis.n_features))
    truth = task_state_reward(env)
    assert pearson(recovered(states), truth(states)) is None
    mine, true = paid_reward(env, recovered, states), paid_reward(env, truth, states)
    np.testing.assert_array_equal(mine[terminal], 0.0)
    np.testing.assert_array_equal(mine[~terminal], recovered(states)[~terminal])
    assert pearson(mine, true) == pytest.approx(1.0)
    assert spearman(mine, true) == pytest.approx(1.0)


def test_summary_shows_intervals_and_undefined_values() -> None:
    from irlkit.experiments.report import metrics_table

    rows = dict(
        metrics_table(
            {
                "control_negated_improved_success_interval": [0.0, 0.27753],
                "control_negated_improved_episodes": 10,
                "pearson_true": float("nan"),
                "reoptimized_success_rate": None,
            }
        )
    )
    assert rows["control, negated, improved: 95% interval"] == "0 to 0.2775"
    assert rows["control, negated, improved: episodes"] == "10"
    assert rows["Pearson with the true landscape"] == "undefined"
    assert rows["re-optimised: success rate"] == "undefined"
