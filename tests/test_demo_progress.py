"""The grid methods' progress bars: shown when asked (piped: plain lines on standard error),
silent otherwise, and the fit the same either way."""

from __future__ import annotations

import numpy as np
import pytest

from irlkit.data import Demonstrations
from irlkit.envs import make
from irlkit.experts import human_trajectories


def _acrobot_demos(n: int, seed: int) -> tuple[object, Demonstrations]:
    env = make("acrobot")
    trajs, meta = human_trajectories(env, n, seed=seed)
    return env, Demonstrations(trajs, env_id=env.gym_id, metadata=meta)


def test_mce_progress_bar_reports_its_iterations_and_leaves_the_fit_alone(
    capsys: pytest.CaptureFixture[str],
) -> None:
    from irlkit.experiments.demos import task_features, task_model
    from irlkit.irl.demo_methods import GridMCEIRL

    env, demos = _acrobot_demos(3, seed=1)
    model, features = task_model(env, 4), task_features(env, 4)
    quiet = GridMCEIRL(max_iter=6).fit(model, demos, features)
    assert capsys.readouterr().err == ""
    shown = GridMCEIRL(max_iter=6).fit(model, demos, features, progress=True)
    err = capsys.readouterr().err
    assert "maximum causal entropy IRL" in err
    last = err.strip().splitlines()[-1]
    assert f"{shown.n_iter_}/6" in last  # one step per L-BFGS iteration, out of max_iter
    assert np.array_equal(quiet.alpha_, shown.alpha_)


def test_fit_inputs_progress_reaches_the_grid_methods(
    capsys: pytest.CaptureFixture[str],
) -> None:
    from irlkit.experiments.demos import FitInputs, fit_method, task_features, task_model

    env, demos = _acrobot_demos(3, seed=2)
    model, features = task_model(env, 4), task_features(env, 4)
    inputs = FitInputs(env, demos, features, plans=None, model=model, progress=True)
    fit_method("mce", inputs)
    assert "maximum causal entropy IRL" in capsys.readouterr().err
    fit_method("mce", FitInputs(env, demos, features, plans=None, model=model))
    assert capsys.readouterr().err == ""
