"""`irlkit bench`: the cells, the run folder, repeating it byte for byte, worker processes, the
command line, and a real Ray head started here on free local ports."""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

from irlkit.bench.cells import CellJob, list_cells, load_task, run_cell
from irlkit.bench.config import BenchConfig, Cell, derived_seed
from irlkit.bench.runner import command_of, run, run_cells
from irlkit.runs import load_run_config, repeat_run

SRC = Path(__file__).resolve().parents[1] / "src"

#: A small grid: a continuous task and the finite one, two methods each (the finite LP fails on
#: demonstrations that miss states, which the table reports; MCE on the continuous task is the
#: slow one, run by the CLI's test on the finite task only).
SMALL: dict[str, Any] = {
    "tasks": ("mountaincar-pothole", "gridworld"),
    "demonstrators": ("planner",),
    "methods": ("lp", "mlirl", "maxent"),
    "sizes": (4,),
    "seeds": (0, 1),
    "n_starts": 100,
    "n_random": 1,
    "n_boot": 50,
    "planner_grid": 40,
}


def strip(cells: list[dict[str, Any]]) -> str:
    """The cells' metrics without their wall times, as the JSON written (NaN as null)."""
    from irlkit._io import to_json

    return to_json([{k: v for k, v in c.items() if k != "seconds"} for c in cells])


@pytest.fixture(scope="module")
def small() -> BenchConfig:
    return BenchConfig(**{**SMALL, "methods": ("lp", "mlirl")})


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("bench") / "run"
    run(BenchConfig(**SMALL), out)
    return out


def test_config_checks_and_cells() -> None:
    cfg = BenchConfig(**SMALL)
    cells = list_cells(cfg)
    # mountaincar runs lp and mlirl; the grid world lp and maxent; two seeds each
    assert len(cells) == 8
    assert {c.method for c in cells if c.task == "gridworld"} == {"lp", "maxent"}
    assert "maxent" not in {c.method for c in cells if c.task == "mountaincar-pothole"}
    for bad, match in (
        ({"methods": ("nope",)}, "methods: unknown"),
        ({"demonstrators": ("robot",)}, "demonstrators: unknown"),
        ({"seeds": (0, 0)}, "twice"),
        ({"sizes": (0,)}, "sizes must be >= 1"),
        ({"workers": 0}, "workers must be >= 1"),
        ({"fit_grid": 1}, "fit_grid must be >= 2"),
    ):
        with pytest.raises(ValueError, match=match):
            BenchConfig(**{**SMALL, **bad})
    assert BenchConfig().tasks  # every named task by default, written out in config.json
    assert load_task("mountaincar-pothole", 25).planner.grid_shape == (25, 25)
    assert load_task("mountaincar-pothole").planner.grid_shape == (150, 150)


def test_derived_seeds_depend_on_the_coordinates_only() -> None:
    assert derived_seed(0, "a", 1) == derived_seed(0, "a", 1)
    assert derived_seed(0, "a", 1) != derived_seed(0, "a", 2)
    assert derived_seed(0, "a", 1) != derived_seed(1, "a", 1)
    assert 0 <= derived_seed(123, "x") < 2**31


def test_methods_fit_on_the_runs_grids() -> None:
    """The bench fits mce and mlirl on the grids ``irlkit run ENV --demos`` uses (mce: 60 per
    dimension on a 2-D task, 9 beyond; mlirl on Acrobot at most 15), never finer than the
    planner's, and the planner's own model when the shapes agree."""
    from irlkit.bench.methods import method_grid, method_model, planner_of
    from irlkit.experiments.demos import MLIRL_MAX_GRID, DemoRunConfig

    mc, acrobot = load_task("mountaincar-pothole"), load_task("acrobot-swingup")
    run_mc = DemoRunConfig(env="mountaincar", demos="x").resolved()
    run_ac = DemoRunConfig(env="acrobot", demos="x").resolved()
    assert method_grid(mc, "mce") == (run_mc.mce_grid,) * 2
    assert method_grid(acrobot, "mce") == (run_ac.mce_grid,) * 4
    assert method_grid(acrobot, "mlirl") == (MLIRL_MAX_GRID["acrobot"],) * 4
    assert method_grid(mc, "mlirl") == (150, 150)
    assert method_grid(load_task("continuous-grid"), "mce") == (50, 50)  # the planner's: coarser
    assert method_grid(load_task("seals-cartpole"), "mce") == (9, 9, 9, 9)
    small = load_task("mountaincar-pothole", 25)
    plans = planner_of(small)
    assert method_model(small, "mce", plans) is plans.model
    assert method_model(small, "lp", plans) is plans.model
    coarse = method_model(load_task("mountaincar-pothole", 80), "mce", plans)
    assert coarse.grid.shape == (60, 60)


def test_fit_grid_replaces_the_grid_methods_rule(monkeypatch: pytest.MonkeyPatch) -> None:
    """``--fit-grid N``: mce and mlirl fit on N nodes per dimension (never more than the
    planner's), the other methods are untouched, the command line repeats it, and a cell's fit
    is given it."""
    from irlkit.bench import cells as cells_mod
    from irlkit.bench import methods
    from irlkit.bench.methods import method_grid, method_model, planner_of

    acrobot, mc = load_task("acrobot-swingup"), load_task("mountaincar-pothole", 25)
    assert method_grid(acrobot, "mlirl", 9) == (9,) * 4
    assert method_grid(acrobot, "mce", 11) == (11,) * 4
    assert method_grid(acrobot, "mlirl", 40) == acrobot.planner.grid_shape  # the planner's
    assert method_grid(acrobot, "lp", 9) == acrobot.planner.grid_shape
    plans = planner_of(mc)
    assert method_model(mc, "mlirl", plans, fit_grid=12).grid.shape == (12, 12)
    assert method_model(mc, "mlirl", plans, fit_grid=25) is plans.model
    cfg = BenchConfig(**{**SMALL, "fit_grid": 12})
    assert "--fit-grid 12" in command_of(cfg)
    assert "--fit-grid" not in command_of(BenchConfig(**SMALL))
    seen: list[object] = []

    def spy(*args: object, **kwargs: object) -> object:
        seen.append(kwargs.get("fit_grid"))
        raise ValueError("stop after the call")

    monkeypatch.setattr(methods, "fit", spy)
    cell = next(c for c in list_cells(cfg) if c.method == "mlirl")
    out = cells_mod.run_cell(cells_mod.CellJob.of(cfg, cell))
    assert seen == [12] and out["status"] == "failed"


def test_default_method_is_the_runs() -> None:
    from irlkit.bench.methods import FINITE_DEFAULT, default_method, methods_for
    from irlkit.experiments.demos import DEFAULT_METHOD

    for name in ("mountaincar-pothole", "acrobot-swingup", "gridworld", "continuous-grid"):
        task = load_task(name)
        chosen = default_method(task)
        assert chosen in methods_for(task)
        env = getattr(task, "env", None)
        if env is not None and env.name in DEFAULT_METHOD:
            assert chosen == DEFAULT_METHOD[env.name]
    assert default_method(load_task("gridworld")) == FINITE_DEFAULT


def test_unknown_method_and_task_are_named() -> None:
    from irlkit.bench.methods import fit

    task = load_task("gridworld")
    with pytest.raises(ValueError, match="unknown method 'mlirl' for the finite task"):
        fit("mlirl", task, None, 0)
    with pytest.raises(ValueError, match="cannot import"):
        load_task("no_such_module_xyz:task")
    # a task of one's own, named module:attribute (a function returning it, or the task)
    own = load_task("test_bench_judge:gridworld_task")
    assert own.name == "grid-test"
    with pytest.raises(ValueError, match="not a task"):
        load_task("test_bench_judge:pothole_value")


def test_run_folder(folder: Path) -> None:
    summary = json.loads((folder / "metrics.json").read_text())
    assert summary["n_cells"] == 8
    assert (folder / "report.md").read_text().count("| mountaincar-pothole |") >= 3
    assert (folder / "figures" / "gap_closed.png").stat().st_size > 0
    assert (folder / "timings.json").exists()
    cells = sorted(p.name for p in (folder / "cells").iterdir())
    assert len(cells) == 8
    one = json.loads((folder / "cells" / cells[0] / "metrics.json").read_text())
    assert "seconds" not in one and (folder / "cells" / cells[0] / "timings.json").exists()
    for name in cells:  # every cell's CPU seconds beside its wall times, for estimates
        spent = json.loads((folder / "cells" / name / "timings.json").read_text())["seconds"]
        assert spent["cpu"] > 0 and "judge_setup" in spent
    lp = [c for c in summary["cells"].values() if c["task"] == "gridworld" and c["method"] == "lp"]
    # four episodes leave some states out: the finite LP constrains only the demonstrated ones
    assert lp and all(c["status"] == "ok" for c in lp)
    rows = {(r["task"], r["method"]): r for r in summary["rows"]}
    assert rows[("gridworld", "lp")]["verdict"] != "every fit failed"
    lp_cell = next(n for n in cells if n.startswith("gridworld") and n.endswith("--lp"))
    coverage = json.loads((folder / "cells" / lp_cell / "metrics.json").read_text())["lp_coverage"]
    assert (
        coverage["free_states"]
        and coverage["states_constrained"] + len(coverage["free_states"])
        == load_task("gridworld").mdp.n_states
    )
    tasks = summary["tasks"]
    assert (
        tasks["mountaincar-pothole"]["optimum_return"]
        > tasks["mountaincar-pothole"]["constant_return"]
    )
    assert tasks["gridworld"]["kind"] == "finite"
    name, cfg = load_run_config(folder)
    assert name == "bench" and cfg == BenchConfig(**SMALL)


def test_irlkit_run_config_repeats_a_bench_and_prints_its_table(
    folder: Path, tmp_path: Path
) -> None:
    from irlkit.cli import app

    again = tmp_path / "cli-again"
    res = CliRunner().invoke(app, ["run", "--config", str(folder), "--out", str(again)])
    assert res.exit_code == 0, res.output
    assert "internal error" not in res.output and "gap closed" in res.output
    assert str(again / "report.md") in res.output
    assert (again / "metrics.json").read_bytes() == (folder / "metrics.json").read_bytes()


def test_repeating_gives_the_same_metrics_byte_for_byte(folder: Path, tmp_path: Path) -> None:
    again = tmp_path / "again"
    repeat_run(folder / "config.json", again)
    assert (again / "metrics.json").read_bytes() == (folder / "metrics.json").read_bytes()
    for cell in (folder / "cells").iterdir():
        mine = (again / "cells" / cell.name / "metrics.json").read_bytes()
        assert mine == (cell / "metrics.json").read_bytes(), cell.name


def test_a_cell_does_not_depend_on_what_ran_before(small: BenchConfig) -> None:
    from irlkit.bench import cells as mod

    cells = list_cells(small)
    first = run_cell(CellJob.of(small, cells[-1]))
    mod._judge.cache_clear()
    mod._demonstrations.cache_clear()
    alone = run_cell(CellJob.of(small, cells[-1]))
    assert strip([first]) == strip([alone])


def test_workers_give_the_metrics_of_one_process(small: BenchConfig) -> None:
    cells = list_cells(small)[:4]
    here = run_cells(small, cells)
    pooled = run_cells(BenchConfig(**{**SMALL, "methods": small.methods, "workers": 2}), cells)
    assert strip(pooled) == strip(here)
    assert [c["cell"] for c in pooled] == [c.key for c in cells]


def test_cli_quick_small_grid(tmp_path: Path) -> None:
    from irlkit.cli import app

    out = tmp_path / "cli"
    args = ["bench", "--quick", "--task", "gridworld", "--method", "mce", "--method", "maxent"]
    args += ["--seeds", "0,1", "--sizes", "3", "--out", str(out)]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    assert "gap closed" in res.output and "report.md" in res.output
    cfg = json.loads((out / "config.json").read_text())["config"]
    assert cfg["tasks"] == ["gridworld"] and cfg["seeds"] == [0, 1]
    assert "--task gridworld" in command_of(load_run_config(out)[1])
    assert "--peers" not in command_of(load_run_config(out)[1])
    assert "--peers here" in command_of(replace(load_run_config(out)[1], peers="here"))
    bad = CliRunner().invoke(app, ["bench", "--method", "nope", "--out", str(tmp_path / "x")])
    assert bad.exit_code != 0 and "unknown" in bad.output


def test_task_references_read_from_the_cells_are_the_judges_own(folder: Path) -> None:
    """The run's task references come from its judged cells; built afresh from the task's
    judge they are the same (and a task without a judged cell builds its judge)."""
    from irlkit._io import to_json
    from irlkit.bench.cells import task_facts

    written = json.loads((folder / "metrics.json").read_text())["tasks"]
    config = BenchConfig(**SMALL)
    fresh = {name: task_facts(config, name) for name in config.tasks}
    assert json.loads(to_json(fresh)) == written
    failed = [{"task": "gridworld", "status": "failed"}]
    assert task_facts(config, "gridworld", failed) == fresh["gridworld"]


def test_progress_names_the_cells_done(capsys: pytest.CaptureFixture[str]) -> None:
    config = BenchConfig(tasks=("gridworld",), methods=("maxent", "mce"), seeds=(0,), sizes=(3,))
    run_cells(config, list_cells(config), progress=True)
    err = capsys.readouterr().err
    assert "bench: 2 of 2 cells done, 0 left (last: gridworld--planner--n3--seed0--mce, " in err
    assert " CPU s)" in err


def test_cli_list_options_take_comma_separated_lists(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``--method mce,mlirl`` is ``--method mce --method mlirl`` (and so for --task and
    --demonstrator, mixed with repeated flags); a file: demonstrator's path stays whole."""
    from irlkit.bench import runner
    from irlkit.cli import app
    from irlkit.cli._options import split_list

    seen: list[BenchConfig] = []

    class Stop(Exception):
        pass

    def capture(config: BenchConfig, *args: Any, **kwargs: Any) -> None:
        seen.append(config)
        raise Stop

    monkeypatch.setattr(runner, "run", capture)
    args = ["bench", "--task", "gridworld,objectworld", "--task", "mountaincar-pothole"]
    args += ["--demonstrator", "planner, boltzmann", "--method", "mce,mlirl,"]
    args += ["--method", "lp", "--out", str(tmp_path / "x")]
    res = CliRunner().invoke(app, args)
    assert len(seen) == 1 and "Stop" in res.output, res.output  # the config reached the run
    assert seen[0].tasks == ("gridworld", "objectworld", "mountaincar-pothole")
    assert seen[0].demonstrators == ("planner", "boltzmann")
    assert seen[0].methods == ("mce", "mlirl", "lp")
    assert split_list(["file:my,demos.npz", "planner,human"]) == (
        "file:my,demos.npz",
        "planner",
        "human",
    )
    bad = CliRunner().invoke(app, ["bench", "--method", "mce,nope", "--out", str(tmp_path / "y")])
    assert bad.exit_code != 0 and "unknown ['nope']" in bad.output


def test_default_grid_is_the_planners_and_full_is_one_flag_away(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The default grid: the planner's demonstrations, seeds 0-2; ``--full``: every
    demonstrator, seeds 0-4 (five times the cells), other flags still applied."""
    from irlkit.bench import runner
    from irlkit.bench.config import DEMONSTRATORS
    from irlkit.cli import app

    default, full = BenchConfig(), BenchConfig.full()
    assert default.demonstrators == ("planner",) and default.seeds == (0, 1, 2)
    assert full.demonstrators == DEMONSTRATORS and full.seeds == (0, 1, 2, 3, 4)
    assert (full.tasks, full.methods, full.sizes) == (default.tasks, default.methods, (20,))
    assert len(list_cells(full)) == 5 * len(list_cells(default))
    seen: list[BenchConfig] = []
    monkeypatch.setattr(runner, "run", lambda config, *a, **k: seen.append(config) or 1 / 0)
    args = ["bench", "--full", "--task", "gridworld", "--out", str(tmp_path / "f")]
    res = CliRunner().invoke(app, args)
    assert len(seen) == 1, res.output
    assert seen[0] == BenchConfig.full(tasks=("gridworld",))
    CliRunner().invoke(app, ["bench", "--task", "gridworld", "--out", str(tmp_path / "d")])
    assert seen[1] == BenchConfig(tasks=("gridworld",))
    both = CliRunner().invoke(app, ["bench", "--full", "--quick", "--out", str(tmp_path / "y")])
    assert both.exit_code != 0 and "--full and --quick exclude each other" in both.output
    assert len(seen) == 2


def _free_ports(n: int) -> list[int]:
    socks = []
    for _ in range(n):
        s = socket.socket()
        s.bind(("127.0.0.1", 0))
        socks.append(s)
    ports = [s.getsockname()[1] for s in socks]
    for s in socks:
        s.close()
    return ports


@pytest.fixture
def ray_head(monkeypatch: pytest.MonkeyPatch) -> Any:
    """A Ray head on free loopback ports, in a session of its own; stopped (that process group
    only) at the end, even on failure. Its token authentication is off (``RAY_AUTH_MODE``, for
    the head and this driver alike): the cluster lives for one test on 127.0.0.1."""
    monkeypatch.setenv("RAY_AUTH_MODE", "disabled")  # before Ray is imported: it reads it once
    pytest.importorskip("ray")
    ray_bin = Path(sys.executable).with_name("ray")
    temp = Path(tempfile.mkdtemp(prefix="rb", dir="/tmp"))
    gcs, agent = _free_ports(2)  # the other ports are the OS's choice (Ray's default 0)
    cmd = [
        str(ray_bin), "start", "--head", "--block", f"--port={gcs}", "--num-cpus=2",
        "--include-dashboard=false", f"--temp-dir={temp}",
        f"--dashboard-agent-listen-port={agent}", "--disable-usage-stats",
    ]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": f"{SRC}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    env["RAY_USAGE_STATS_ENABLED"] = "0"
    log = open(temp / "head.log", "w")
    proc = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT,
                            start_new_session=True)  # fmt: skip
    try:
        address = f"127.0.0.1:{gcs}"
        deadline = time.monotonic() + 120
        import ray

        while "Ray runtime started" not in (temp / "head.log").read_text():
            if proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError((temp / "head.log").read_text())
            time.sleep(1)
        yield address
    finally:
        import ray

        if ray.is_initialized():
            ray.shutdown()
        try:  # the head's process group; its workers exit when its raylet does
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(timeout=90)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            pass
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        log.close()
        shutil.rmtree(temp, ignore_errors=True)


def test_ray_gives_the_metrics_of_the_local_run(
    small: BenchConfig, ray_head: str, tmp_path: Path
) -> None:
    from irlkit.cli import app

    cells = [c for c in list_cells(small) if c.seed == 0][:3]
    here = run_cells(small, cells)
    remote = run_cells(small, cells, ray_address=ray_head)
    assert strip(remote) == strip(here)
    assert all(isinstance(c["cell"], str) for c in remote)
    assert np.isfinite(remote[0]["judgement"]["scores"]["method"]["mean_return"])
    # the command line's --ray: the same metrics.json as the run in this process
    args = ["bench", "--task", "gridworld", "--method", "maxent", "--seeds", "0,1"]
    args += ["--sizes", "3", "--n-random", "1"]
    for name, extra in (("local", []), ("ray", ["--ray", ray_head])):
        res = CliRunner().invoke(app, [*args, *extra, "--out", str(tmp_path / name)])
        assert res.exit_code == 0, res.output
    local, on_ray = ((tmp_path / n / "metrics.json").read_bytes() for n in ("local", "ray"))
    assert local == on_ray


def test_cell_key() -> None:
    assert Cell("t", "planner", 20, 3, "mce").key == "t--planner--n20--seed3--mce"


def test_a_demonstrator_that_does_not_apply_is_reported() -> None:
    from irlkit.bench.report import cell_summary, summary_rows

    cells = [Cell("gridworld", "human", 3, s, "mce") for s in (0, 1)]
    out = [run_cell(CellJob(c, 100, 1, 50, None, 0)) for c in cells]
    assert all(m["status"] == "no-demonstrations" and "human" in m["error"] for m in out)
    (row,) = summary_rows([cell_summary(m) for m in out])
    assert row["verdict"].startswith("no demonstrations") and row["failed"] == []


def test_a_cell_records_the_demonstrations_true_return() -> None:
    m = run_cell(CellJob(Cell("gridworld", "planner", 3, 0, "maxent"), 100, 1, 50, None, 0))
    assert m["status"] == "ok" and m["demonstrations"]["n_episodes"] == 3
    assert m["demonstrations"]["mean_true_return"] > 0  # the goal pays 1 per step spent there


def test_the_table_says_when_a_task_does_not_separate() -> None:
    from irlkit.bench.report import summary_rows, table_rows

    cell = {
        "task": "t", "demonstrator": "planner", "n_episodes": 5, "seed": 0, "method": "mce",
        "status": "ok", "gap": (0.5, 0.4, 0.6), "epic": 0.3, "clone": (0.2, 0.1, 0.3),
        "transfer": (2.0, 1.0, 3.0), "transfer_clone": (0.1, 0.0, 0.2),
    }  # fmt: skip
    good = {"t": {"separation": 0.2, "transfer_separation": 0.15}}
    bad = {"t": {"separation": 0.05, "transfer_separation": -0.01}}
    (row,) = table_rows(summary_rows([cell], good))
    beats = "the recovered reward beats the constant reward by 0.50 of the gap"
    assert row[-1] == beats + " (95% interval [0.40, 0.60])" and "not a test" not in row[-2]
    (row,) = table_rows(summary_rows([cell], bad))
    assert "separates by 0.05, under 10%" in row[-1]
    assert "changed dynamics separate by -0.01: not a test" in row[-2]
    below = {**cell, "gap": (-0.3, -0.4, -0.2)}
    (row,) = table_rows(summary_rows([below], good))
    assert row[-1].startswith("the recovered reward falls short of the constant reward by 0.30")
    assert row[6] == "1/1"


def test_the_clone_methods_fit_on_a_stochastic_task() -> None:
    m = run_cell(CellJob(Cell("continuous-grid", "planner", 3, 0, "lp"), 100, 1, 50, 20, 0))
    assert m["status"] == "ok", m.get("error")
