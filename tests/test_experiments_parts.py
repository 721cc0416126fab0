"""The parts the experiments are built from: the frozen run description, the config base, the
run folder, the report table and the progress bar."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from irlkit._progress import ProgressBar
from irlkit._run_folder import run_folder
from irlkit.envs import MountainCar
from irlkit.experiments._config import QuickConfig, SampledConfig
from irlkit.experiments._sampled import Controls, Problem, Recovery, Starts
from irlkit.experiments.acrobot import AcrobotConfig
from irlkit.experiments.mountaincar import MountainCarConfig, MountainCarNR00Config
from irlkit.experiments.report import markdown_table


def test_starts_are_prefixes_of_one_draw() -> None:
    env = MountainCar()
    config = MountainCarConfig(n_eval=7, n_improved=5, n_control=3)
    held, land = np.zeros((2, 2)), np.ones((4, 2))
    starts = Starts.draw(env, np.random.default_rng(1), config, heldout=held, landscape=land)
    pool = env.reset(np.random.default_rng(1), 7)
    assert np.array_equal(starts.reoptimized, pool)
    assert np.array_equal(starts.improved, pool[:5]) and np.array_equal(starts.control, pool[:3])
    assert starts.heldout is held and starts.landscape is land


def test_the_run_description_is_frozen() -> None:
    env = MountainCar()
    problem = Problem(env, None, None, 0.99, lambda s: s[:, 0])  # type: ignore[arg-type]
    parts = [problem, Controls(2, None, 0.99), Recovery(np.zeros((1, 2)), "rollout", 2.0)]
    for part in parts:
        with pytest.raises(dataclasses.FrozenInstanceError):
            part.gamma = 0.5  # type: ignore[misc, union-attr]


def test_sampled_configs_keep_their_own_fields_first() -> None:
    names = [f.name for f in dataclasses.fields(MountainCarConfig)]
    assert names[:2] == ["step_width", "seed_exact"]
    tail = [f.name for f in dataclasses.fields(SampledConfig)]
    for cls in (MountainCarConfig, MountainCarNR00Config, AcrobotConfig):
        assert [f.name for f in dataclasses.fields(cls)][-len(tail) :] == tail
    assert MountainCarNR00Config().planner_grid == 120 and AcrobotConfig().n_control == 10
    assert AcrobotConfig.quick(seed=3).seed == 3 and AcrobotConfig.quick().n_cells == 6


def test_quick_applies_the_table_then_the_overrides() -> None:
    @dataclasses.dataclass(frozen=True)
    class Small(QuickConfig):
        QUICK = {"n": 2}  # noqa: RUF012 - a class attribute, as the configs' QUICK
        n: int = 10
        m: int = 1

    assert Small.quick() == Small(n=2) and Small.quick(n=3, m=4) == Small(n=3, m=4)


def test_run_folder_writes_config_and_metrics_first(tmp_path: Path) -> None:
    out = tmp_path / "run"
    with run_folder(out, {"a": 1}, experiment="x", metrics={"m": 1.5, "seconds": 2.0}) as tmp:
        assert (tmp / "figures").is_dir() and not out.exists()
        (tmp / "report.md").write_text("r")
    assert json.loads((out / "config.json").read_text())["config"] == {"a": 1}
    assert json.loads((out / "metrics.json").read_text()) == {"m": 1.5}
    assert json.loads((out / "timings.json").read_text()) == {"seconds": 2.0}
    assert (out / "report.md").read_text() == "r"


def test_run_folder_leaves_nothing_when_the_body_fails(tmp_path: Path) -> None:
    out = tmp_path / "run"
    with pytest.raises(RuntimeError), run_folder(out, {}, experiment="x", metrics={}):
        raise RuntimeError("figure failed")
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_markdown_table() -> None:
    assert markdown_table(["a", "b"], [["1", "2"], ("3", "4")]) == [
        "| a | b |",
        "|---|---|",
        "| 1 | 2 |",
        "| 3 | 4 |",
    ]


@pytest.mark.parametrize("show", [False, True])
def test_progress_bar_steps_and_closes(show: bool) -> None:
    bar = ProgressBar(show, "work", total=3)
    bar.step()
    bar.step("work (half)")
    bar.close()
    assert (bar._bar is not None) == show
