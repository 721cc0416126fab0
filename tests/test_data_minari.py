"""Tests for irlkit.data.minari_io and the Minari side of save/load_demonstrations."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

pytestmark = pytest.mark.filterwarnings("ignore:.*is set to None:UserWarning")

minari = pytest.importorskip("minari")
from minari.data_collector import EpisodeBuffer  # noqa: E402

from irlkit.data import (  # noqa: E402
    DatasetError,
    Trajectory,
    load_demonstrations,
    resolve_path,
    save_demonstrations,
)
from irlkit.data.minari_io import import_minari  # noqa: E402


@pytest.fixture
def root(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A fresh Minari dataset root for each test."""
    path = tmp_path / "minari-root"
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(path))
    return path


def _acrobot_trajs(seed: int, lengths: list[int]) -> list[Trajectory]:
    env = gym.make("Acrobot-v1")
    rng = np.random.default_rng(seed)
    out = []
    for ep, n in enumerate(lengths):
        obs, _ = env.reset(seed=seed + ep)
        observations, actions, rewards = [obs], [], []
        for _ in range(n):
            a = int(rng.integers(3))
            obs, r, _, _, _ = env.step(a)
            observations.append(obs)
            actions.append(a)
            rewards.append(r)
        out.append(
            Trajectory(
                np.array(observations),
                np.array(actions, dtype=np.int64),
                np.array(rewards),
                truncated=ep == 0,
                metadata={"episode": ep, "who": "random"},
            )
        )
    return out


def _visible(root: Path) -> list[str]:
    """Everything under ``root`` that is not hidden, as relative paths."""
    return sorted(
        str(p.relative_to(root))
        for p in root.rglob("*")
        if not any(part.startswith(".") for part in p.relative_to(root).parts)
    )


def test_irlkit_writes_minari_reads(root: Path) -> None:
    trajs = _acrobot_trajs(0, [6, 4])
    path = save_demonstrations(
        "irlkit/acrobot-demo-v0", trajs, env_id="Acrobot-v1", metadata={"synthetic": True}
    )
    assert path == root / "irlkit" / "acrobot-demo-v0"
    dataset = minari.load_dataset("irlkit/acrobot-demo-v0")
    assert dataset.total_episodes == 2 and dataset.total_steps == 10
    assert dataset.env_spec.id == "Acrobot-v1"
    assert "irlkit/acrobot-demo-v0" in minari.list_local_datasets()
    for traj, ep in zip(trajs, dataset.iterate_episodes(), strict=True):
        np.testing.assert_array_equal(ep.observations, traj.observations)
        np.testing.assert_array_equal(ep.actions, traj.actions)
        np.testing.assert_array_equal(ep.rewards, traj.rewards)  # type: ignore[arg-type]
        assert list(ep.terminations) == [False] * len(traj)
        assert bool(ep.truncations[-1]) == traj.truncated
    # nothing but the dataset (and Minari's namespace file) is left in the root
    assert _visible(root) == [
        "irlkit",
        "irlkit/acrobot-demo-v0",
        "irlkit/acrobot-demo-v0/data",
        "irlkit/acrobot-demo-v0/data/main_data.hdf5",
        "irlkit/acrobot-demo-v0/data/metadata.json",
        "irlkit/namespace_metadata.json",
    ]
    assert [p.name for p in root.iterdir() if p.name.startswith(".")] == []
    assert "jax" not in sys.modules


def test_round_trip_keeps_irlkit_fields(root: Path) -> None:
    trajs = _acrobot_trajs(1, [3, 5, 2])
    save_demonstrations("acro-v1", trajs, env_id="Acrobot-v1", metadata={"expert": "x"})
    demos = load_demonstrations("acro-v1", env_id="Acrobot-v1")
    assert demos.env_id == "Acrobot-v1" and demos.metadata == {"expert": "x"}
    for a, b in zip(trajs, demos, strict=True):
        np.testing.assert_array_equal(a.observations, b.observations)
        np.testing.assert_array_equal(a.actions, b.actions)
        np.testing.assert_array_equal(a.rewards, b.rewards)  # type: ignore[arg-type]
        assert (a.terminated, a.truncated, a.metadata) == (b.terminated, b.truncated, b.metadata)


def test_minari_writes_irlkit_reads(root: Path) -> None:
    env = gym.make("MountainCar-v0")
    buffers, expected = [], []
    for ep in range(3):
        obs, _ = env.reset(seed=ep)
        observations, actions, rewards, terms, truncs = [obs], [], [], [], []
        for t in range(4 + ep):
            a = (t + ep) % 3
            obs, r, term, trunc, _ = env.step(a)
            observations.append(obs)
            actions.append(a)
            rewards.append(r)
            terms.append(term)
            truncs.append(trunc or t == 3 + ep)
        buffers.append(
            EpisodeBuffer(
                observations=np.array(observations),
                actions=np.array(actions),
                rewards=rewards,
                terminations=terms,
                truncations=truncs,
            )
        )
        expected.append((np.array(observations), np.array(actions), np.array(rewards)))
    minari.create_dataset_from_buffers(
        "farama/mc-test-v0", buffers, env="MountainCar-v0", algorithm_name="scripted"
    )
    for where in ["farama/mc-test-v0", root / "farama" / "mc-test-v0"]:
        demos = load_demonstrations(where)
        assert demos.env_id == "MountainCar-v0" and demos.metadata == {}
        assert len(demos) == 3
        for (obs, acts, rews), traj in zip(expected, demos, strict=True):
            np.testing.assert_array_equal(traj.observations, obs)
            np.testing.assert_array_equal(traj.actions, acts)
            np.testing.assert_array_equal(traj.rewards, rews)  # type: ignore[arg-type]
            assert traj.truncated and not traj.terminated and traj.metadata == {}


def test_explicit_root_and_folder_targets(tmp_path: Path, root: Path) -> None:
    trajs = _acrobot_trajs(2, [3])
    other = tmp_path / "elsewhere"
    save_demonstrations("ns/a-v0", trajs, env_id="Acrobot-v1", root=other)
    assert (other / "ns" / "a-v0" / "data" / "main_data.hdf5").is_file()
    assert not root.exists() or _visible(root) == []
    assert len(load_demonstrations("ns/a-v0", root=other)) == 1
    with pytest.raises(FileNotFoundError, match="no Minari dataset"):
        load_demonstrations("ns/a-v0")  # not in the env-var root
    folder = tmp_path / "my demos"
    save_demonstrations(folder, trajs, env_id="Acrobot-v1")
    assert (folder / "data" / "main_data.hdf5").is_file()
    assert minari.MinariDataset(folder / "data").spec.dataset_id == "my_demos-v0"
    np.testing.assert_array_equal(load_demonstrations(folder)[0].actions, trajs[0].actions)


def test_resolve_path_rule() -> None:
    assert resolve_path("a/b.npz") == ("npz", "a/b.npz")
    assert resolve_path(Path("x/y-v0")) == ("folder", "x/y-v0")
    assert resolve_path("/abs/y-v0") == ("folder", "/abs/y-v0")
    assert resolve_path("./rel/y-v0") == ("folder", "./rel/y-v0")
    assert resolve_path("irlkit/mountaincar-demo-v0") == ("id", "irlkit/mountaincar-demo-v0")
    assert resolve_path("name-v3") == ("id", "name-v3")
    assert resolve_path("~/d")[0] == "folder"
    for bad in ["no-version", "irlkit/", "a b-v0", "x.h5"]:
        with pytest.raises(ValueError, match=r"neither an \.npz file"):
            resolve_path(bad)


def test_no_rewards_and_unregistered_env(root: Path) -> None:
    traj = Trajectory(np.arange(8.0).reshape(4, 2), np.array([0, 4, 2]), terminated=True)
    save_demonstrations("act-v0", [traj], env_id="irlkit/NotAnEnv-v0")
    dataset = minari.load_dataset("act-v0")
    assert dataset.action_space == gym.spaces.Discrete(5)
    back = load_demonstrations("act-v0")
    assert back.env_id == "irlkit/NotAnEnv-v0" and back[0].rewards is None
    assert back[0].terminated
    np.testing.assert_array_equal(back[0].observations, traj.observations)


def test_overwrite_and_exists(root: Path) -> None:
    save_demonstrations("o-v0", _acrobot_trajs(3, [2]), env_id="Acrobot-v1")
    save_demonstrations("o-v0", _acrobot_trajs(4, [2, 3]), env_id="Acrobot-v1")
    assert len(load_demonstrations("o-v0")) == 2
    with pytest.raises(FileExistsError, match="o-v0"):
        save_demonstrations("o-v0", _acrobot_trajs(4, [2]), env_id="Acrobot-v1", overwrite=False)
    assert [p.name for p in root.iterdir() if p.name.startswith(".")] == []


def test_failed_write_leaves_nothing(root: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    real = minari.create_dataset_from_buffers

    def write_then_fail(*args: object, **kwargs: object) -> object:
        real(*args, **kwargs)  # a complete dataset exists under the temporary root
        raise RuntimeError("crash after writing")

    monkeypatch.setattr(minari, "create_dataset_from_buffers", write_then_fail)
    with pytest.raises(RuntimeError, match="crash after writing"):
        save_demonstrations("irlkit/fail-v0", _acrobot_trajs(5, [3]), env_id="Acrobot-v1")
    assert _visible(root) == []
    assert os.listdir(root) == []
    assert minari.list_local_datasets() == {}
    monkeypatch.setattr(minari, "create_dataset_from_buffers", real)
    # replacing an existing dataset that fails keeps the old one whole
    save_demonstrations("keep-v0", _acrobot_trajs(6, [2]), env_id="Acrobot-v1")
    monkeypatch.setattr(minari, "create_dataset_from_buffers", write_then_fail)
    with pytest.raises(RuntimeError):
        save_demonstrations("keep-v0", _acrobot_trajs(7, [5, 5]), env_id="Acrobot-v1")
    assert [len(t) for t in load_demonstrations("keep-v0")] == [2]
    assert sorted(os.listdir(root)) == ["keep-v0"]


def test_corrupted_datasets(root: Path) -> None:
    save_demonstrations("c-v0", _acrobot_trajs(8, [30, 30]), env_id="Acrobot-v1")
    data_file = root / "c-v0" / "data" / "main_data.hdf5"
    raw = data_file.read_bytes()
    data_file.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(DatasetError, match=r"main_data.hdf5: not a readable Minari dataset"):
        load_demonstrations("c-v0")
    data_file.write_bytes(b"this is not HDF5" * 64)
    with pytest.raises(DatasetError, match=r"c-v0/data/main_data.hdf5"):
        load_demonstrations("c-v0")
    (root / "c-v0" / "data" / "metadata.json").write_text("{broken")
    with pytest.raises(DatasetError, match="not a readable Minari dataset"):
        load_demonstrations("c-v0")
    with pytest.raises(FileNotFoundError, match="missing-v0"):
        load_demonstrations("missing-v0")


def test_mismatched_env_and_shapes(root: Path) -> None:
    save_demonstrations("m-v0", _acrobot_trajs(9, [3]), env_id="Acrobot-v1")
    with pytest.raises(DatasetError, match=r"m-v0: holds data from env 'Acrobot-v1'"):
        load_demonstrations("m-v0", env_id="MountainCar-v0")
    wrong = Trajectory(np.zeros((3, 2)), np.array([0, 1]))
    with pytest.raises(DatasetError, match=r"observations rows have shape \(2,\).*\(6,\)"):
        save_demonstrations("w-v0", [wrong], env_id="Acrobot-v1")
    assert not (root / "w-v0").exists()
    # an episode whose termination flag comes before its last step
    minari.create_dataset_from_buffers(
        "early-v0",
        [
            EpisodeBuffer(
                observations=np.zeros((4, 2)),
                actions=np.array([0, 1, 2]),
                rewards=[0.0, 0.0, 0.0],
                terminations=[False, True, False],
                truncations=[False, False, False],
            )
        ],
        env="MountainCar-v0",
    )
    with pytest.raises(DatasetError, match="episode 0 ends before its last step"):
        load_demonstrations("early-v0")


def test_missing_minari_gives_install_hint(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "minari", None)
    with pytest.raises(ImportError, match=r"pip install 'irlkit\[minari\]'"):
        import_minari()


def test_failed_swap_puts_the_old_dataset_back(root: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    save_demonstrations("swap-v0", _acrobot_trajs(9, [2]), env_id="Acrobot-v1")
    real = os.replace
    calls: list[tuple[str, str]] = []

    def fail_on_second_swap_step(src: str | os.PathLike[str], dst: str | os.PathLike[str]) -> None:
        calls.append((str(src), str(dst)))
        if ".irlkit-tmp-" in str(src):  # built -> final, after final was moved aside
            raise OSError("rename failed")
        real(src, dst)

    monkeypatch.setattr(os, "replace", fail_on_second_swap_step)
    with pytest.raises(OSError, match="rename failed"):
        save_demonstrations(
            "swap-v0", _acrobot_trajs(10, [4, 4]), env_id="Acrobot-v1", overwrite=True
        )
    monkeypatch.setattr(os, "replace", real)
    moved_aside = [i for i, (_, dst) in enumerate(calls) if ".swap-v0.old-" in dst]
    failed = [i for i, (src, _) in enumerate(calls) if ".irlkit-tmp-" in src]
    assert moved_aside and failed == [moved_aside[0] + 1]  # the swap's second replace failed
    assert [len(t) for t in load_demonstrations("swap-v0")] == [2]
    assert sorted(os.listdir(root)) == ["swap-v0"]


def test_an_env_id_with_a_module_part_is_refused_and_nothing_is_imported(root: Path) -> None:
    traj = Trajectory(np.arange(8.0).reshape(4, 2), np.array([0, 1, 2]), terminated=True)
    save_demonstrations("evil-v0", [traj], env_id=None)
    storage = minari.load_dataset("evil-v0").storage
    extra = dict(storage.metadata["irlkit"])
    extra["env_id"] = "this:Foo-v0"
    storage.update_metadata({"irlkit": extra})
    sys.modules.pop("this", None)
    with pytest.raises(DatasetError, match=r"metadata\.json: env id 'this:Foo-v0' names a"):
        load_demonstrations("evil-v0")
    assert "this" not in sys.modules


def test_overwrite_replaces_only_a_minari_dataset(tmp_path: Path, root: Path) -> None:
    folder = tmp_path / "notes"
    folder.mkdir()
    (folder / "todo.txt").write_text("mine")
    traj = Trajectory(np.arange(8.0).reshape(4, 2), np.array([0, 1, 2]), terminated=True)
    with pytest.raises(FileExistsError, match="not a Minari dataset"):
        save_demonstrations(folder, [traj], env_id=None, overwrite=True)
    assert (folder / "todo.txt").read_text() == "mine"


def test_metadata_without_spaces_is_refused_before_minari_makes_its_env(root: Path) -> None:
    # Minari builds missing spaces with gym.make(env_spec), importing the entry point's module
    import json

    traj = Trajectory(np.arange(8.0).reshape(4, 2), np.array([0, 1, 2]), terminated=True)
    save_demonstrations("spec-v0", [traj], env_id=None)
    meta_file = root / "spec-v0" / "data" / "metadata.json"
    meta = json.loads(meta_file.read_text())
    del meta["observation_space"]
    meta["env_spec"] = json.dumps({"id": "Foo-v0", "entry_point": "this:Foo"})
    meta_file.write_text(json.dumps(meta))
    sys.modules.pop("this", None)
    with pytest.raises(DatasetError, match=r"metadata\.json: lacks \['observation_space'\]"):
        load_demonstrations("spec-v0")
    assert "this" not in sys.modules


def test_a_non_object_irlkit_field_is_a_dataset_error(root: Path) -> None:
    traj = Trajectory(np.arange(8.0).reshape(4, 2), np.array([0, 1, 2]), terminated=True)
    save_demonstrations("odd-v0", [traj], env_id=None)
    minari.load_dataset("odd-v0").storage.update_metadata({"irlkit": [1, 2]})
    with pytest.raises(DatasetError, match=r"main_data\.hdf5: metadata field 'irlkit' must be"):
        load_demonstrations("odd-v0")


def test_the_minari_reader_raises_only_dataset_errors_on_tampered_metadata(root: Path) -> None:
    import json
    import shutil

    from hypothesis import given, settings
    from hypothesis import strategies as st

    from fuzzing import FUZZ

    traj = Trajectory(np.arange(8.0).reshape(4, 2), np.array([0, 1, 2]), terminated=True)
    good = save_demonstrations("good-v0", [traj, traj], env_id=None)
    meta = json.loads((good / "data" / "metadata.json").read_text())
    values = st.recursive(
        st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=8),
        lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=4), inner),
        max_leaves=6,
    )
    # what a hostile file names to make a reader import it: gym.make("this:Foo-v0") imports the
    # module `this`, Minari calls gym.make on env_spec when the spaces are missing
    evil_ids = st.sampled_from(["this:Foo-v0", "this:Foo", "MountainCar-v0", "nope-v0"])
    hostile = st.one_of(
        evil_ids.map(lambda i: json.dumps({"id": i, "entry_point": "this:Foo", "kwargs": {}})),
        evil_ids.map(lambda i: {**meta["irlkit"], "env_id": i}),
        evil_ids,
    )
    keys = st.sampled_from(sorted({*meta, "env_spec", "eval_env_spec"}))
    target = root / "fuzz-v0"

    @settings(FUZZ, max_examples=80)
    @given(
        changes=st.dictionaries(keys, values | hostile, max_size=3),
        drop=st.lists(st.sampled_from(sorted(meta)), max_size=2),
    )
    def check(changes: dict[str, object], drop: list[str]) -> None:
        # only metadata.json is tampered with: the data file stays the one copied below (a
        # reader that wrote to it would be caught by the byte comparison after the examples)
        tampered = {k: v for k, v in {**meta, **changes}.items() if k not in drop}
        (target / "data" / "metadata.json").write_text(json.dumps(tampered))
        sys.modules.pop("this", None)
        try:
            load_demonstrations(target)
        except DatasetError as exc:
            assert "fuzz-v0" in str(exc)
        assert "this" not in sys.modules, tampered  # nothing named in the data was imported

    if target.exists():
        shutil.rmtree(target)
    shutil.copytree(good, target)
    check()
    data = (good / "data" / "main_data.hdf5").read_bytes()
    assert (target / "data" / "main_data.hdf5").read_bytes() == data
