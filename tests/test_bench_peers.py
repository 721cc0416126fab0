"""Peers in the bench (:mod:`irlkit.bench.peers`): the bench's demonstrations saved for a peer,
and the files imitation 1.0.1 wrote from them (tests/fixtures/peers-imitation-1.0.1, made by
benchmarks/peers/run_peers.py: docs/peers.md) read and judged as irlkit's methods are."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from irlkit.bench.cells import CellJob, _demonstrations, _demos_key, list_cells, load_task
from irlkit.bench.config import BenchConfig, derived_seed
from irlkit.bench.judge import make_judge, true_returns
from irlkit.bench.peer_demos import save_demonstrations
from irlkit.bench.peers import (
    demos_key,
    grid_reward,
    load_peer,
    peer_cells,
    planner_grid,
)
from irlkit.bench.report import cell_summary, summary_rows, table_rows
from irlkit.bench.runner import run_cells
from irlkit.cli import app
from irlkit.data import load_demonstrations
from irlkit.planning import GridModel

FIXTURE = Path(__file__).parent / "fixtures" / "peers-imitation-1.0.1"
#: The config the fixture was written from (its demonstrations) and is judged with.
SETTINGS = {
    "tasks": ("gridworld", "seals-mountaincar"),
    "demonstrators": ("planner",),
    "methods": ("mce",),
    "sizes": (11,),
    "seeds": (0,),
    "n_starts": 60,
    "n_random": 1,
    "n_boot": 50,
    "planner_grid": 20,
}


def test_saved_demonstrations_are_the_bench_s(tmp_path: Path) -> None:
    config = BenchConfig(
        **{
            **SETTINGS,
            "tasks": ("gridworld", "mountaincar-pothole", "seals-mountaincar"),
            "sizes": (2,),
            "seeds": (0, 1),
        }
    )
    written = save_demonstrations(config, tmp_path)
    names = sorted(p.name for p in written)
    assert names == sorted(
        f"{t}--planner--n2--seed{s}" for t in ("gridworld", "seals-mountaincar") for s in (0, 1)
    )  # mountaincar-pothole is no peer's task
    for cell in list_cells(config):
        if cell.task == "mountaincar-pothole":
            continue
        folder = tmp_path / demos_key(cell)
        mine, _ = _demonstrations(_demos_key(CellJob.of(config, cell)))
        saved = load_demonstrations(folder / "demos.npz")
        assert len(saved) == len(mine) == 2
        for a, b in zip(saved, mine, strict=True):
            np.testing.assert_array_equal(a.observations, b.observations)
            np.testing.assert_array_equal(a.actions, b.actions)
        meta = json.loads((folder / "cell.json").read_text())
        assert meta["cell"]["seed"] == cell.seed and meta["cell"]["task"] == cell.task
        arrays = np.load(folder / "task.npz", allow_pickle=False)
        task = load_task(cell.task, config.planner_grid)
        if cell.task == "gridworld":
            np.testing.assert_array_equal(arrays["P"], task.mdp.P)
            assert int(arrays["horizon"]) == len(mine[0])
        else:  # the planner's own nodes, as GridModel builds them
            model = GridModel.from_spec(task.env, task.planner)
            np.testing.assert_array_equal(arrays["nodes"], model.grid.nodes())
            assert meta["gym_id"] == "seals/MountainCar-v0" and meta["fixed_horizon"]
    with pytest.raises(ValueError, match="no task"):
        save_demonstrations(
            BenchConfig(**{**SETTINGS, "tasks": ("mountaincar-pothole",)}), tmp_path
        )


@pytest.fixture(scope="module")
def judged() -> tuple[BenchConfig, list[dict]]:
    config = BenchConfig(**SETTINGS, peers=str(FIXTURE))
    cells = [c for c in list_cells(config) if c.method.startswith("peer-")]
    return config, run_cells(config, cells)


def _peer(results: list[dict], method: str) -> dict:
    return next(r for r in results if r["method"] == method)


def test_the_fixture_is_imitation_s() -> None:
    for path in sorted(FIXTURE.glob("*/imitation-*.npz")):
        meta = load_peer(path).meta
        assert meta["version"]["imitation"] == "1.0.1"
        assert meta["fit_seconds"] > 0 and meta["budget"]


def test_peer_cells_follow_their_coordinates(judged: tuple[BenchConfig, list[dict]]) -> None:
    config, _ = judged
    keys = [c.key for c in list_cells(config)]
    assert keys == [
        "gridworld--planner--n11--seed0--mce",
        "gridworld--planner--n11--seed0--peer-imitation-mce",
        "seals-mountaincar--planner--n11--seed0--mce",
        "seals-mountaincar--planner--n11--seed0--peer-imitation-airl",
        "seals-mountaincar--planner--n11--seed0--peer-imitation-gail",
    ]


def test_a_finite_reward_is_judged_exactly(judged: tuple[BenchConfig, list[dict]]) -> None:
    config, results = judged
    cell = _peer(results, "peer-imitation-mce")
    assert cell["status"] == "ok"
    reward = np.load(FIXTURE / "gridworld--planner--n11--seed0" / "imitation-mce.npz")["reward"]
    task = load_task("gridworld")
    judge = make_judge(task, n_random=1, seed=derived_seed(config.seed, "judge", "gridworld"))
    mine = json.loads(json.dumps(judge.judge(reward).to_dict()))
    j = cell["judgement"]
    assert j["scores"]["method"] == mine["scores"]["method"]
    assert j["transfer"]["method"] == mine["transfer"]["method"]
    assert j["evd"] == mine["evd"] and "clone" in j["scores"]


def test_a_reward_on_the_nodes_is_planned_as_given(judged: tuple[BenchConfig, list[dict]]) -> None:
    config, results = judged
    cell = _peer(results, "peer-imitation-airl")
    assert cell["status"] == "ok"
    task = load_task("seals-mountaincar", config.planner_grid)
    values = np.load(FIXTURE / "seals-mountaincar--planner--n11--seed0" / "imitation-airl.npz")
    grid = planner_grid(task)
    model = GridModel.from_spec(task.env, task.planner)
    np.testing.assert_allclose(
        model.state_reward(grid_reward(grid, values["reward"])), values["reward"], atol=1e-12
    )
    j = cell["judgement"]
    assert 0.0 <= j["epic"] <= 1.0
    assert set(j["transfer"]) >= {"method", "optimum", "constant"}
    assert "clone" in j["scores"]  # the same clone as irlkit's cells
    assert cell["policy_judgement"]["scores"]["method"]["mean_return"] <= 0.0
    assert cell["seconds"]["fit"] == cell["peer"]["fit_seconds"]


def _mlp(path: Path):  # an MLP of the file's layers, written here from the file's arrays
    z = np.load(path, allow_pickle=False)
    n = sum(1 for k in z.files if k.startswith("policy_w"))

    def act(states: np.ndarray) -> np.ndarray:
        h = states.astype(np.float32)
        for i in range(n):
            h = h @ z[f"policy_w{i}"].T + z[f"policy_b{i}"]
            h = np.tanh(h) if i < n - 1 else h
        return np.argmax(h, axis=1)

    return act


def test_a_policy_is_run_from_the_judge_s_starts(judged: tuple[BenchConfig, list[dict]]) -> None:
    config, results = judged
    cell = _peer(results, "peer-imitation-gail")
    task = load_task("seals-mountaincar", config.planner_grid)
    judge = make_judge(
        task,
        n_random=1,
        seed=derived_seed(config.seed, "judge", task.name),
        n_starts=config.n_starts,
        n_boot=config.n_boot,
    )
    policy = _mlp(FIXTURE / "seals-mountaincar--planner--n11--seed0" / "imitation-gail.npz")
    returns, _ = true_returns(task.env, task.true_reward, policy, judge.starts, task.horizon)
    scores = cell["judgement"]["scores"]
    assert scores["method"]["mean_return"] == pytest.approx(float(np.mean(returns)), abs=1e-9)
    there, _ = true_returns(task.changed_env, task.true_reward, policy, judge.starts, task.horizon)
    transfer = cell["judgement"]["transfer"]["method"]["mean_return"]
    assert transfer == pytest.approx(float(np.mean(there)), abs=1e-9)
    assert cell["judgement"]["epic"] is None
    assert scores["optimum"]["mean_return"] > scores["constant"]["mean_return"]


def test_the_table_marks_the_peers(judged: tuple[BenchConfig, list[dict]]) -> None:
    _, results = judged
    rows = summary_rows([cell_summary(c) for c in results])
    text = {r[3] for r in table_rows(rows)}
    assert any(t.startswith("peer-imitation-airl (peer; 16,384 env steps; fit ") for t in text)
    assert any(t.startswith("peer-imitation-mce (peer; at most 1,000 iterations") for t in text)


def _copy(tmp_path: Path) -> Path:
    shutil.copytree(FIXTURE, tmp_path / "peers")
    return tmp_path / "peers"


def _rewrite(path: Path, **changes: object) -> None:
    z = dict(np.load(path, allow_pickle=False))
    meta = json.loads(str(z.pop("meta")))
    meta.update(changes.pop("meta", {}))  # type: ignore[call-overload]
    z.update(changes)
    np.savez(path, meta=np.array(json.dumps(meta)), **z)


def test_bad_peer_files_are_named(tmp_path: Path) -> None:
    root = _copy(tmp_path)
    config = BenchConfig(**SETTINGS, peers=str(root))
    airl = root / "seals-mountaincar--planner--n11--seed0" / "imitation-airl.npz"
    _rewrite(airl, reward=np.zeros(7))
    with pytest.raises(ValueError, match=r"imitation-airl.npz: 'reward' has shape \(7,\)"):
        list_cells(config)
    _rewrite(airl, reward=np.full(400, np.nan))
    with pytest.raises(ValueError, match="'reward' has values that are not finite"):
        list_cells(config)
    _rewrite(airl, reward=np.zeros(400), meta={"cell": [1]})
    with pytest.raises(ValueError, match=r"meta\.cell must be an object; got list"):
        list_cells(config)
    _rewrite(airl, meta={"format": "other"})
    with pytest.raises(ValueError, match=r"imitation-airl\.npz: meta\.format"):
        list_cells(config)
    with pytest.raises(ValueError, match="no such folder"):
        list_cells(BenchConfig(**SETTINGS, peers=str(tmp_path / "none")))
    other = BenchConfig(**{**SETTINGS, "seeds": (5,)}, peers=str(FIXTURE))
    with pytest.raises(ValueError, match="no peer file is of a cell of this bench"):
        peer_cells(other, list_cells(BenchConfig(**{**SETTINGS, "seeds": (5,)})), load_task)


def test_the_command_line_saves_the_demonstrations(tmp_path: Path) -> None:
    runner = CliRunner()
    args = ["bench", "--task", "gridworld", "--sizes", "2", "--seeds", "0"]
    res = runner.invoke(app, [*args, "--save-demos", str(tmp_path / "d")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "d" / "gridworld--planner--n2--seed0" / "demos.npz").is_file()
    bad = ["bench", "--task", "mountaincar-pothole", "--save-demos", str(tmp_path / "e")]
    res = runner.invoke(app, bad)
    assert res.exit_code == 2 and "no task" in res.output


def _side_by_side():  # benchmarks/peers/side_by_side.py, a script beside the package
    import importlib.util

    path = Path(__file__).parents[1] / "benchmarks" / "peers" / "side_by_side.py"
    spec = importlib.util.spec_from_file_location("side_by_side", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _cell(method: str, gap: float, fit: float, budget: str | None = None) -> dict:
    score = {"gap": {"estimate": gap}}
    seconds = {"fit": fit, "judge": 2 * fit}
    cell = {"task": "t", "method": method, "status": "ok", "seconds": seconds}
    cell["judgement"] = {"scores": {"method": score}, "transfer": {"method": score}}
    if budget:
        cell["peer"] = {"budget": budget}
    return cell


def test_the_comparison_checks_the_targets() -> None:
    compare = _side_by_side().compare
    results = [
        _cell("mce", 0.9, 1.0),
        _cell("mce", 0.7, 3.0),
        _cell("peer-imitation-airl", 0.5, 30.0, "10 env steps"),
        _cell("peer-imitation-airl", 0.9, 50.0, "10 env steps"),
    ]
    (row,) = compare(results)
    assert row["irlkit"]["gap"] == pytest.approx(0.8)
    assert row["peer-imitation-airl"]["gap"] == pytest.approx(0.7)
    assert row["peer-imitation-airl"]["fit_ratio"] == pytest.approx(20.0)
    assert row["irlkit"]["judge_seconds"] == pytest.approx(4.0)
    assert row["peer-imitation-airl"]["judge_seconds"] == pytest.approx(80.0)
    assert row["at_or_above_airl"] and row["faster_10x"]
    results[2] = _cell("peer-imitation-airl", 0.9, 30.0, "10 env steps")
    results[3] = _cell("peer-imitation-airl", 1.0, 5.0, "10 env steps")
    (row,) = compare(results)  # AIRL 0.95 against 0.8; 17.5 s against 2 s
    assert not row["at_or_above_airl"] and not row["faster_10x"]


def test_the_comparison_takes_comma_lists_and_the_bench_s_seeds(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    sbs = _side_by_side()
    args = sbs._parser().parse_args(["--task", "gridworld,objectworld", "--task", "seals-cartpole"])
    config = sbs._config(args, None)
    assert config.tasks == ("gridworld", "objectworld", "seals-cartpole")
    assert config.seeds == BenchConfig.__dataclass_fields__["seeds"].default == (0, 1, 2)
    assert config.workers == 1
    assert sbs._config(sbs._parser().parse_args(["--workers", "2"]), None).workers == 2
    assert sbs._config(sbs._parser().parse_args(["--seeds", "2, 0"]), None).seeds == (2, 0)
    assert sbs._config(sbs._parser().parse_args([]), None).tasks == sbs.TASKS
    keep = tmp_path / "demos"
    (keep / "KEY").mkdir(parents=True)
    (keep / "KEY" / "cell.json").write_text("{}")
    for bad, said in (
        (["--seeds", "0,x"], "'x' is not an integer"),
        (["--task", "gridworld,nope"], "unknown task 'nope'"),
        (["--task", "gridworld", "--task", "gridworld"], "names an entry twice"),
        (["--workers", "0"], "workers must be >= 1"),
    ):
        with pytest.raises(SystemExit) as exc:
            sbs.main([*bad, "--folder", str(keep)])
        assert exc.value.code == 2, bad
        assert said in capsys.readouterr().err
        assert (keep / "KEY" / "cell.json").is_file()  # refused before anything was cleared
    with pytest.raises(ValueError, match="'x' is not an integer"):
        sbs._seeds("1,x")


FAKE_PEERS = """
import json, sys
folder, shard = sys.argv[1], sys.argv[sys.argv.index("--shard") + 1]
k, n = (int(x) for x in shard.split("/"))
names = sorted(p for p in __import__("os").listdir(folder))[k::n]
if "fail" in names:
    sys.exit(3)
print("progress", file=sys.stderr)
print(json.dumps({"written": [{"file": x, "shard": shard} for x in names], "versions": {"v": 1}}))
"""


def test_the_peers_script_runs_in_shards(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import sys

    sbs = _side_by_side()
    script = tmp_path / "fake_peers.py"
    script.write_text(FAKE_PEERS)
    monkeypatch.setattr(sbs, "PEER_PYTHON", Path(sys.executable))
    monkeypatch.setattr(sbs, "PEER_SCRIPT", script)
    folder = tmp_path / "demos"
    for name in ("a", "b", "c"):
        (folder / name).mkdir(parents=True)
    out = sbs.run_peers(folder, 10, 2)
    assert sorted(w["file"] for w in out["written"]) == ["a", "b", "c"]  # each folder once
    assert {w["shard"] for w in out["written"]} == {"0/2", "1/2"}
    assert out["versions"] == {"v": 1}
    assert [w["shard"] for w in sbs.run_peers(folder, 10, 1)["written"]] == ["0/1"] * 3
    (folder / "fail").mkdir()
    with pytest.raises(SystemExit, match="shard 1/2, exit 3"):
        sbs.run_peers(folder, 10, 2)  # sorted a, b, c, fail: shard 1 holds b and fail
