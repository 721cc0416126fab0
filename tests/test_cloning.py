"""Tests of behaviour cloning: exact numpy export, persistence, cloned experts that work."""

from __future__ import annotations

import json

import numpy as np
import pytest

from irlkit.cloning import ClonedPolicy, expert_trajectories, mlp_forward, trajectory_arrays
from irlkit.envs import run_episodes
from irlkit.envs.mountaincar import MountainCar
from irlkit.experts import planner_expert


@pytest.fixture(scope="module")
def mountaincar_demos():
    env = MountainCar()
    expert = planner_expert("mountaincar", env=env)
    return env, expert, expert_trajectories(env, expert, 20, rng=1)


def _blobs(n_classes: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(300, 3)) * [1.0, 10.0, 0.01] + [0.0, 5.0, -1.0]
    y = (np.digitize(X[:, 0] + 0.1 * X[:, 1], np.linspace(-1, 1.5, n_classes - 1))).astype(int)
    return X, y


@pytest.mark.parametrize("n_classes", [2, 3])
@pytest.mark.parametrize("activation", ["relu", "tanh", "logistic"])
def test_numpy_forward_matches_mlpclassifier_exactly(n_classes, activation):
    X, y = _blobs(n_classes)
    bc = ClonedPolicy((8, 5), activation=activation, max_iter=50, seed=0).fit(X, y)
    ours = bc.predict(X)
    theirs = bc.estimator_.predict(bc.standardise(X))
    np.testing.assert_array_equal(ours, theirs)
    assert ours.dtype == np.int64
    np.testing.assert_array_equal(
        mlp_forward(bc.standardise(X), bc.coefs_, bc.intercepts_, activation).argmax(axis=1)
        if n_classes > 2
        else (mlp_forward(bc.standardise(X), bc.coefs_, bc.intercepts_, activation)[:, 0] > 0),
        np.searchsorted(bc.classes_, theirs),
    )


def test_fit_is_seeded_and_deterministic():
    X, y = _blobs(3)
    a = ClonedPolicy((8,), max_iter=30, seed=4).fit(X, y)
    b = ClonedPolicy((8,), max_iter=30, seed=4).fit(X, y)
    c = ClonedPolicy((8,), max_iter=30, seed=5).fit(X, y)
    for wa, wb in zip(a.coefs_, b.coefs_, strict=True):
        np.testing.assert_array_equal(wa, wb)
    assert not np.array_equal(a.coefs_[0], c.coefs_[0])
    np.testing.assert_array_equal(a.predict(X), a.predict(X))


def test_save_load_roundtrip(tmp_path):
    X, y = _blobs(3)
    bc = ClonedPolicy((6, 4), max_iter=30).fit(X, y)
    out = bc.save(tmp_path / "pol", env="test")
    assert sorted(p.name for p in out.iterdir()) == ["config.json", "weights.npz"]
    loaded = ClonedPolicy.load(out)
    np.testing.assert_array_equal(loaded.predict(X), bc.predict(X))
    assert loaded.test_accuracy_ == pytest.approx(bc.test_accuracy_)
    assert loaded.metadata_ == {"env": "test"}
    with pytest.raises(FileExistsError):
        bc.save(out)
    bc.save(out, overwrite=True)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_load_names_the_file_and_field(tmp_path):
    X, y = _blobs(3)
    out = ClonedPolicy((6,), max_iter=20).fit(X, y).save(tmp_path / "pol")
    weights = dict(np.load(out / "weights.npz"))
    # missing array
    np.savez(out / "weights.npz", **{k: v for k, v in weights.items() if k != "coef_1"})
    with pytest.raises(ValueError, match=r"weights\.npz: missing array 'coef_1'"):
        ClonedPolicy.load(out)
    # shape mismatch
    bad = dict(weights)
    bad["intercept_1"] = np.zeros(7)
    np.savez(out / "weights.npz", **bad)
    with pytest.raises(ValueError, match=r"weights\.npz: array 'intercept_1' has shape"):
        ClonedPolicy.load(out)
    np.savez(out / "weights.npz", **weights)
    ClonedPolicy.load(out)
    cfg = json.loads((out / "config.json").read_text())
    del cfg["n_inputs"]
    (out / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(ValueError, match=r"config\.json: missing field 'n_inputs'"):
        ClonedPolicy.load(out)
    with pytest.raises(ValueError, match="missing"):
        ClonedPolicy.load(tmp_path / "nowhere")


def test_fit_rejects_bad_input():
    with pytest.raises(ValueError, match="single class"):
        ClonedPolicy().fit(np.zeros((5, 2)), np.zeros(5, dtype=int))
    with pytest.raises(ValueError, match="actions must have shape"):
        ClonedPolicy().fit(np.zeros((5, 2)), np.zeros(4, dtype=int))
    with pytest.raises(ValueError, match="not fitted"):
        ClonedPolicy().predict(np.zeros((1, 2)))


def test_expert_trajectories_follow_gymnasium_conventions(mountaincar_demos):
    env, expert, trajs = mountaincar_demos
    assert len(trajs) == 20
    for t in trajs:
        assert t.terminated and not t.truncated
        assert t.observations.dtype == np.float32
        assert t.observations.shape == (len(t) + 1, 2)
        np.testing.assert_array_equal(t.rewards, -1.0)
        # the recorded actions are the expert's on the recorded states (no exploration)
        states = env.obs_to_state(t.obs_t)
        assert np.mean(expert(states) == t.actions) > 0.95
    # a time limit cuts episodes as truncated; epsilon = 1 is a random policy
    short = expert_trajectories(env, expert, 5, rng=0, epsilon=1.0, max_steps=10)
    assert all(t.truncated and not t.terminated and len(t) == 10 for t in short)
    again = expert_trajectories(env, expert, 5, rng=0, epsilon=1.0, max_steps=10)
    for a, b in zip(short, again, strict=True):
        np.testing.assert_array_equal(a.actions, b.actions)


def test_clone_of_mountaincar_planner_succeeds(mountaincar_demos):
    env, _, trajs = mountaincar_demos
    X, y = trajectory_arrays(trajs)
    bc = ClonedPolicy((32, 32), max_iter=300, seed=0).fit(X, y)
    assert bc.test_accuracy_ > 0.9
    stats = run_episodes(env, bc.as_policy(env), env.reset(np.random.default_rng(2), 500))
    assert stats.success_rate >= 0.95


@pytest.mark.slow
def test_clone_of_acrobot_expert_succeeds():
    from irlkit.envs.acrobot import Acrobot
    from irlkit.experts import acrobot_expert

    env = Acrobot()
    trajs = expert_trajectories(env, acrobot_expert(env), 20, rng=1)
    bc = ClonedPolicy((32, 32), max_iter=300, seed=0).fit(*trajectory_arrays(trajs))
    stats = run_episodes(env, bc.as_policy(env), env.reset(np.random.default_rng(2), 500))
    assert stats.success_rate >= 0.9


def test_saved_zero_accuracy_loads_as_zero_and_missing_as_nan(tmp_path):
    X, y = _blobs(2)
    bc = ClonedPolicy((4,), max_iter=20).fit(X, y)
    bc.train_accuracy_, bc.test_accuracy_ = 0.0, 0.0
    loaded = ClonedPolicy.load(bc.save(tmp_path / "zero"))
    assert loaded.train_accuracy_ == 0.0 and loaded.test_accuracy_ == 0.0
    bc.test_accuracy_ = float("nan")  # written as JSON null
    loaded = ClonedPolicy.load(bc.save(tmp_path / "nan"))
    assert loaded.train_accuracy_ == 0.0 and np.isnan(loaded.test_accuracy_)
