"""Tests for irlkit.data.npz and the npz side of save/load_demonstrations."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from irlkit.data import (
    DatasetError,
    Demonstrations,
    Trajectory,
    load_demonstrations,
    load_npz,
    save_demonstrations,
    save_npz,
)


def _mountaincar_trajs(seed: int, lengths: list[int]) -> list[Trajectory]:
    """Real MountainCar-v0 episodes driven by random actions (the last one truncated)."""
    env = gym.make("MountainCar-v0")
    rng = np.random.default_rng(seed)
    trajs = []
    for ep, n in enumerate(lengths):
        obs, _ = env.reset(seed=seed + ep)
        observations, actions, rewards = [obs], [], []
        for _ in range(n):
            a = int(rng.integers(3))
            obs, r, _, _, _ = env.step(a)
            observations.append(obs)
            actions.append(a)
            rewards.append(r)
        trajs.append(
            Trajectory(
                np.array(observations),
                np.array(actions, dtype=np.int64),
                np.array(rewards),
                truncated=ep == len(lengths) - 1,
                metadata={"episode": ep},
            )
        )
    return trajs


def _assert_same(a: Trajectory, b: Trajectory) -> None:
    np.testing.assert_array_equal(a.observations, b.observations)
    assert a.observations.dtype == b.observations.dtype
    np.testing.assert_array_equal(a.actions, b.actions)
    if a.rewards is None:
        assert b.rewards is None
    else:
        assert b.rewards is not None
        np.testing.assert_array_equal(a.rewards, b.rewards)
    assert (a.terminated, a.truncated, a.metadata) == (b.terminated, b.truncated, b.metadata)


def test_round_trip_through_save_demonstrations(tmp_path: Path) -> None:
    trajs = _mountaincar_trajs(0, [5, 1, 7])
    path = save_demonstrations(
        tmp_path / "demo.npz", trajs, env_id="MountainCar-v0", metadata={"synthetic": True}
    )
    demos = load_demonstrations(path)
    assert demos.env_id == "MountainCar-v0"
    assert demos.metadata == {"synthetic": True}
    assert len(demos) == 3
    for a, b in zip(trajs, demos, strict=True):
        _assert_same(a, b)
    assert load_demonstrations(str(path), env_id="MountainCar-v0").n_steps == 13


def test_file_carries_the_infos_key_imitation_splits_without_pickle(tmp_path: Path) -> None:
    """imitation 1.0.1's loader splits ``infos`` unconditionally (checked against imitation
    itself by ``scripts/imitation_interop.py load``); irlkit writes it as JSON text per step."""
    trajs = _mountaincar_trajs(1, [3, 4, 2])
    path = save_demonstrations(tmp_path / "d.npz", trajs, env_id="MountainCar-v0")
    with np.load(path, allow_pickle=False) as data:
        np.testing.assert_array_equal(data["indices"], [3, 7])
        assert data["obs"].shape == (3 + 4 + 2 + 3, 2)
        assert data["terminal"].dtype == np.bool_
        infos = data["infos"]
        assert infos.dtype.kind == "U" and infos.shape == (9,)
        assert [json.loads(str(x)) for x in infos] == [{}] * 9
    assert [len(t) for t in load_demonstrations(path)] == [3, 4, 2]


def test_reads_plain_imitation_file(tmp_path: Path) -> None:
    """A file with only imitation's keys (and an object ``infos`` we must not unpickle)."""
    path = tmp_path / "imitation.npz"
    infos = np.empty(5, dtype=object)
    infos[:] = [{} for _ in range(5)]
    np.savez(
        path,
        obs=np.arange(14.0).reshape(7, 2),
        acts=np.array([0, 1, 2, 1, 0]),
        terminal=np.array([True, False]),
        indices=np.array([2]),
        rews=np.array([1.0, 2.0, 3.0, 4.0, 5.0]),
        infos=infos,
    )
    demos = load_demonstrations(path)
    assert demos.env_id is None and demos.metadata == {}
    assert [len(t) for t in demos] == [2, 3]
    np.testing.assert_array_equal(demos[1].observations, np.arange(6.0, 14.0).reshape(4, 2))
    np.testing.assert_array_equal(demos[1].rewards, [3.0, 4.0, 5.0])  # type: ignore[arg-type]
    assert demos[0].terminated and not demos[1].terminated and not demos[1].truncated


@settings(max_examples=25, deadline=None)
@given(
    lengths=st.lists(st.integers(1, 6), min_size=1, max_size=4),
    obs_dim=st.integers(1, 3),
    with_rewards=st.booleans(),
    seed=st.integers(0, 2**16),
)
def test_round_trip_property(
    tmp_path_factory: pytest.TempPathFactory,
    lengths: list[int],
    obs_dim: int,
    with_rewards: bool,
    seed: int,
) -> None:
    rng = np.random.default_rng(seed)
    trajs = []
    for i, n in enumerate(lengths):
        end = int(rng.integers(3))
        trajs.append(
            Trajectory(
                rng.normal(size=(n + 1, obs_dim)),
                rng.integers(0, 4, size=n),
                rng.normal(size=n) if with_rewards else None,
                terminated=end == 1,
                truncated=end == 2,
                metadata={"i": i, "name": f"ep{i}"},
            )
        )
    path = tmp_path_factory.mktemp("rt") / "x.npz"
    save_npz(path, Demonstrations(tuple(trajs), env_id=None, metadata={"seed": seed}))
    back = load_npz(path, action_space=4)
    assert back.metadata == {"seed": seed}
    assert len(back) == len(trajs)
    for a, b in zip(trajs, back, strict=True):
        _assert_same(a, b)


def _write(path: Path, **arrays: np.ndarray) -> Path:
    np.savez(path, **arrays)  # type: ignore[arg-type]
    return path


_GOOD = {
    "obs": np.zeros((5, 2)),
    "acts": np.array([0, 1, 2]),
    "terminal": np.array([False, True]),
    "indices": np.array([1]),
}


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"acts": None}, r"missing key\(s\) \['acts'\]"),
        ({"obs": np.zeros((6, 2))}, r"'obs' has 6 rows; 3 actions in 2 episodes need 5"),
        ({"indices": np.array([1, 2])}, r"'indices' must be \(1,\) integers"),
        ({"indices": np.array([0])}, "must strictly increase"),
        ({"terminal": np.array([0, 1])}, "'terminal' must be a"),
        ({"rews": np.zeros(2)}, r"'rews' has shape \(2,\)"),
        ({"irlkit_metadata": np.array("{not json")}, "'irlkit_metadata' is not valid JSON"),
        ({"irlkit_truncated": np.array([True])}, "'irlkit_truncated' must be a"),
        ({"obs": np.array([[np.nan, 0.0]] * 5)}, r"episode 0: observations has a non-finite"),
        ({"irlkit_truncated": np.array([False, True])}, "episode 1: terminated and truncated"),
    ],
)
def test_inconsistent_file_names_file_and_field(
    tmp_path: Path, change: dict[str, np.ndarray | None], message: str
) -> None:
    arrays = {**_GOOD, **change}
    path = _write(tmp_path / "bad.npz", **{k: v for k, v in arrays.items() if v is not None})
    with pytest.raises(DatasetError, match=message) as info:
        load_demonstrations(path)
    assert str(path) in str(info.value)


def test_object_arrays_are_refused_not_unpickled(tmp_path: Path) -> None:
    obs = np.empty((5, 2), dtype=object)
    obs[:] = 0.0
    path = _write(tmp_path / "pickled.npz", **{**_GOOD, "obs": obs})
    with pytest.raises(DatasetError, match=r"'obs' holds Python objects that need pickle"):
        load_demonstrations(path)


def test_single_pickled_array_file_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "objects.npz"
    with path.open("wb") as fh:
        np.save(fh, np.array([{"a": 1}], dtype=object), allow_pickle=True)
    with pytest.raises(DatasetError, match=r"objects\.npz: holds a single array"):
        load_demonstrations(path)
    plain = tmp_path / "plain.npz"
    with plain.open("wb") as fh:
        np.save(fh, np.zeros(3))
    with pytest.raises(DatasetError, match="single array"):
        load_demonstrations(plain)


def test_truncated_and_garbage_files(tmp_path: Path) -> None:
    trajs = _mountaincar_trajs(2, [40, 40])
    path = save_demonstrations(tmp_path / "full.npz", trajs, env_id="MountainCar-v0")
    raw = path.read_bytes()
    cut = tmp_path / "cut.npz"
    cut.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(DatasetError, match=r"cut\.npz"):
        load_demonstrations(cut)
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"\x00garbage" * 100)
    with pytest.raises(DatasetError, match=r"junk\.npz"):
        load_demonstrations(junk)
    # a damaged member inside an intact archive (CRC mismatch on read)
    damaged = tmp_path / "damaged.npz"
    with zipfile.ZipFile(path) as zf:
        info = zf.getinfo("obs.npy")
    body = bytearray(raw)
    start = info.header_offset + 30 + len(info.filename.encode()) + len(info.extra)
    body[start + 20 : start + 60] = b"\xff" * 40
    damaged.write_bytes(bytes(body))
    with pytest.raises(DatasetError, match=r"damaged\.npz: key 'obs'"):
        load_demonstrations(damaged)
    with pytest.raises(FileNotFoundError, match=r"missing\.npz"):
        load_demonstrations(tmp_path / "missing.npz")


def test_mismatched_env(tmp_path: Path) -> None:
    trajs = _mountaincar_trajs(3, [4])
    path = save_demonstrations(tmp_path / "mc.npz", trajs, env_id="MountainCar-v0")
    with pytest.raises(DatasetError, match=r"mc.npz: holds data from env 'MountainCar-v0'"):
        load_demonstrations(path, env_id="Acrobot-v1")
    # actions outside MountainCar's Discrete(3)
    bad = Trajectory(np.zeros((3, 2)), np.array([0, 5]))
    with pytest.raises(DatasetError, match=r"actions\[1\] = 5"):
        save_demonstrations(tmp_path / "bad.npz", [bad], env_id="MountainCar-v0")
    assert not (tmp_path / "bad.npz").exists()
    # observations of the wrong width for the env, in a file claiming MountainCar
    _write(
        tmp_path / "wide.npz",
        **{**_GOOD, "obs": np.zeros((5, 3)), "irlkit_env_id": np.array("MountainCar-v0")},
    )
    with pytest.raises(DatasetError, match=r"wide.npz: episode 0: observations rows have shape"):
        load_demonstrations(tmp_path / "wide.npz")


def test_failed_write_leaves_no_file_and_keeps_the_old_one(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "d.npz"
    first = _mountaincar_trajs(4, [3])
    save_demonstrations(path, first, env_id="MountainCar-v0")
    real = np.savez_compressed

    def half_then_fail(file: Path, **arrays: np.ndarray) -> None:
        real(file, obs=arrays["obs"])  # something lands in the temporary file
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez_compressed", half_then_fail)
    with pytest.raises(OSError, match="disk full"):
        save_demonstrations(path, _mountaincar_trajs(5, [6, 6]), env_id="MountainCar-v0")
    with pytest.raises(OSError, match="disk full"):
        save_demonstrations(tmp_path / "new.npz", first, env_id="MountainCar-v0")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.npz"]
    _assert_same(first[0], load_demonstrations(path)[0])


def test_save_refuses_bad_input(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="empty"):
        save_demonstrations(tmp_path / "e.npz", [], env_id=None)
    trajs = _mountaincar_trajs(6, [2])
    save_demonstrations(tmp_path / "x.npz", trajs, env_id=None)
    with pytest.raises(FileExistsError):
        save_demonstrations(tmp_path / "x.npz", trajs, env_id=None, overwrite=False)
    with pytest.raises(ValueError, match="metadata must be JSON"):
        save_demonstrations(tmp_path / "m.npz", trajs, env_id=None, metadata={"f": {1, 2}})


@pytest.mark.parametrize("name", ["demo.dat", "demo", "demo.npz.part"])
def test_save_npz_to_any_suffix_round_trips_and_leaves_no_stray_files(
    tmp_path: Path, name: str
) -> None:
    trajs = _mountaincar_trajs(7, [4, 2])
    path = save_npz(tmp_path / name, Demonstrations(tuple(trajs), env_id="MountainCar-v0"))
    assert path == tmp_path / name
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]
    demos = load_npz(path, action_space=3)
    assert demos.env_id == "MountainCar-v0" and len(demos) == 2
    for a, b in zip(trajs, demos, strict=True):
        _assert_same(a, b)
