"""scripts/objectworld_evd.py: the EVD it reports is the bench judge's, its summary the mean of
its rows, and the bench's finite lp is the estimator the script measures."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from irlkit.bench.judge import FiniteJudge
from irlkit.bench.methods import fit
from irlkit.irl.lp_finite import FiniteLPIRL
from irlkit.tasks import demonstrate
from irlkit.tasks.objectworld import objectworld

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "objectworld_evd.py"


def _script() -> ModuleType:
    spec = importlib.util.spec_from_file_location("objectworld_evd", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_evd_is_the_judges() -> None:
    ow = _script()
    task = objectworld(seed=1)
    judge = FiniteJudge(task)
    optimum = judge.refs["here"][0]
    assert ow.evd(task, task.true_reward, optimum) == 0.0
    for reward in (np.zeros(100), -task.true_reward, np.arange(100.0)):
        expected = judge.judge(reward).evd
        assert ow.evd(task, reward, optimum) == pytest.approx(expected, abs=1e-12)
        assert expected is not None
    assert ow.evd(task, -task.true_reward, optimum) > 1.0


def test_the_script_prints_its_rows_and_their_means(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "evd.json"
    argv = ["--seeds", "0,1", "--counts", "8", "--demonstrators", "planner"]
    assert _script().main([*argv, "--methods", "lp,mce", "--out", str(out)]) == 0
    printed = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert printed == json.loads(out.read_text())
    rows = printed["rows"]
    assert {(r["method"], r["seed"]) for r in rows} == {
        (m, s) for m in ("lp-policy", "lp-vertex", "lp", "mce") for s in (0, 1)
    }
    for method in ("lp", "mce"):
        mine = [r["evd"] for r in rows if r["method"] == method]
        assert printed["mean_evd"]["planner"][method]["8"] == pytest.approx(np.mean(mine))
    lp_policy = [r["evd"] for r in rows if r["method"] == "lp-policy"]
    assert printed["lp_policy_max_evd"] == max(lp_policy)
    assert printed["lp_policy_meets_target"] == (max(lp_policy) <= 0.03)
    below = printed["mean_evd"]["planner"]["lp"]["8"] <= printed["mean_evd"]["planner"]["mce"]["8"]
    assert printed["at_or_below_mce_at_every_count"]["planner"]["lp"] == below
    # the vertex leaves ties that cost value, the most-margin point does not
    assert min(r["evd"] for r in rows if r["method"] == "lp-vertex") > 0.1


def test_the_bench_lp_is_the_estimator_the_script_measures() -> None:
    task = objectworld(seed=0)
    demos = demonstrate(task, "planner", 8, 0)
    est = FiniteLPIRL().fit(task.mdp, demos)
    assert est.free_states_.size > 0  # 8 episodes miss states: the partial LP
    np.testing.assert_array_equal(fit("lp", task, demos, 0), est.reward_table_)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--counts", "0"], "--counts: every count must be >= 1"),
        (["--seeds", "a"], "--seeds: expected integers"),
        (["--methods", "gail"], "--methods: unknown method 'gail'"),
        (["--demonstrators", "human"], "--demonstrators: unknown demonstrator 'human'"),
    ],
)
def test_bad_flags_are_named(argv: list[str], message: str, capsys) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(SystemExit):
        _script().main(argv)
    assert message in capsys.readouterr().err
