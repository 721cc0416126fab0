"""irlkit reads the real imitation 1.0.1's demonstrations (a fixture imitation itself wrote).

``tests/fixtures/imitation-1.0.1-cartpole`` was written by ``imitation.data.serialize.save`` in
imitation 1.0.1 (``scripts/imitation_interop.py write-fixture``); the ``.json`` beside it
describes the episodes as imitation was handed them.
"""

from __future__ import annotations

import builtins
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from irlkit.data import DatasetError, load_demonstrations, load_imitation

FIXTURE = Path(__file__).parent / "fixtures" / "imitation-1.0.1-cartpole"
SUMMARY = json.loads((FIXTURE.parent / f"{FIXTURE.name}.json").read_text())


def test_fixture_was_written_by_imitation_1_0_1() -> None:
    assert SUMMARY["written_by"] == "imitation 1.0.1"
    assert (FIXTURE / "state.json").is_file() and (FIXTURE / "dataset_info.json").is_file()


def test_imitation_fixture_loads_with_every_episode_intact() -> None:
    demos = load_demonstrations(FIXTURE, env_id="CartPole-v1")
    assert demos.env_id == "CartPole-v1"
    assert len(demos) == SUMMARY["episodes"]
    assert [len(t) for t in demos] == SUMMARY["lengths"]
    for k, traj in enumerate(demos):
        assert traj.actions.tolist() == SUMMARY["actions"][k]
        assert traj.observations.shape == (SUMMARY["lengths"][k] + 1, 4)
        np.testing.assert_array_equal(traj.observations[0], SUMMARY["first_obs"][k])
        assert float(traj.observations.sum()) == pytest.approx(SUMMARY["obs_sum"][k], rel=1e-12)
        assert traj.rewards is not None
        assert float(traj.rewards.sum()) == SUMMARY["rews_sum"][k]
        assert traj.terminated == SUMMARY["terminal"][k]
        assert traj.truncated == (not SUMMARY["terminal"][k])


def test_imitation_fixture_clones_like_any_demonstrations() -> None:
    from irlkit.cloning import trajectory_arrays

    X, y = trajectory_arrays(load_imitation(FIXTURE).trajectories)
    assert X.shape == (sum(SUMMARY["lengths"]), 4) and set(y.tolist()) <= {0, 1}


def test_a_damaged_shard_is_named(tmp_path: Path) -> None:
    bad = tmp_path / "bad"
    shutil.copytree(FIXTURE, bad)
    shard = next(bad.glob("*.arrow"))
    shard.write_bytes(shard.read_bytes()[:100])
    with pytest.raises(DatasetError, match=r"data-00000-of-00001\.arrow"):
        load_imitation(bad)
    (bad / "state.json").write_text("{}")
    with pytest.raises(DatasetError, match=r"state\.json"):
        load_imitation(bad)


def test_without_pyarrow_the_error_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    real = builtins.__import__

    def no_pyarrow(name: str, *args: object, **kwargs: object) -> object:
        if name.startswith("pyarrow"):
            raise ImportError("No module named 'pyarrow'")
        return real(name, *args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(builtins, "__import__", no_pyarrow)
    with pytest.raises(ImportError, match=r"irlkit\[imitation\]"):
        load_imitation(FIXTURE)
