"""The row-order experiment (``benchmarks/kernel_row_order.py``) runs, and the steps it times
in another row order give the kernel's bits."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from irlkit.envs import Acrobot, MountainCar

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "kernel_row_order.py"


def _load() -> ModuleType:
    # the script imports bench_envs from its own folder, as ``python benchmarks/...`` finds it
    if str(SCRIPT.parent) not in sys.path:
        sys.path.insert(0, str(SCRIPT.parent))
    spec = importlib.util.spec_from_file_location("kernel_row_order", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def script() -> ModuleType:
    return _load()


@pytest.mark.parametrize("env_cls", [MountainCar, Acrobot])
def test_the_ordered_step_gives_the_kernel_bits_on_a_batch_with_repeats(
    script: ModuleType, env_cls: type
) -> None:
    env = env_cls()
    rng = np.random.default_rng(3)
    n = 700
    states = rng.uniform(env.state_low, env.state_high, size=(n, env.state_dim))
    states[::7] = states[0]  # many rows in one cell
    actions = rng.integers(0, 3, n)
    low, high = np.asarray(env.state_low, float), np.asarray(env.state_high, float)
    keys = script.state_keys(states, low, high, 4)
    assert keys.min() >= 0 and keys.max() < 4**env.state_dim
    # the key reorders the rows: the ordered step steps them in another order
    assert not np.array_equal(np.argsort(keys, kind="stable"), np.arange(n))
    reference = env.step(states, actions)
    out, terminated, reward = np.empty_like(states), np.empty(n, np.bool_), np.empty(n)
    assert script.ordered_step(states, actions, out, terminated, reward, low, high, 4) == -1
    assert np.array_equal(out.view(np.uint64), reference.next_states.view(np.uint64))
    assert np.array_equal(terminated, reference.terminated)
    assert np.array_equal(reward, reference.reward)


def test_the_ordered_step_names_the_first_refused_row_in_caller_order(script: ModuleType) -> None:
    env = Acrobot()
    states = np.zeros((50, 4))
    states[:, 0] = np.linspace(3, -3, 50)  # rows in many cells, the sort reverses them
    actions = np.ones(50, np.int64)
    actions[[5, 31]] = 5  # two refused rows
    low, high = np.asarray(env.state_low, float), np.asarray(env.state_high, float)
    out, terminated, reward = np.empty_like(states), np.empty(50, np.bool_), np.empty(50)
    keys = script.state_keys(states, low, high, 8)
    assert keys[31] < keys[5]  # row 31 is stepped first in the sorted order
    assert script.ordered_step(states, actions, out, terminated, reward, low, high, 8) == 5


@pytest.mark.parametrize("env_name", ["mountaincar", "acrobot"])
def test_the_script_prints_its_measures(
    script: ModuleType, env_name: str, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["--env", env_name, "--batch", "400", "--warm", "3", "--probes", "2", "--rounds", "1"]
    args += ["--seconds", "0.01", "--gym-seconds", "0.01", "--json"]
    assert script.main(args) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["env"] == env_name and result["batch"] == 400
    for key in ("as_given", "identical_rows", "presorted", "ordered"):
        assert result[f"{key}_ns"] > 0 and result[f"{key}_ratio"] > 0
    with pytest.raises(SystemExit):
        script.main(["--bins", "17"])
