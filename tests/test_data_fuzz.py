"""Hardening of the demonstration readers: no import from data, bounded reads, one error type."""

from __future__ import annotations

import functools
import io
import sys
import tracemalloc
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from fuzzing import FUZZ
from irlkit.data import DatasetError, Trajectory, load_demonstrations, save_demonstrations
from irlkit.data.npz import load_npz


def _traj() -> Trajectory:
    obs = np.array([[-0.5, 0.0], [-0.49, 0.001], [-0.48, 0.002]], dtype=np.float32)
    return Trajectory(obs, np.array([2, 2]), np.array([-1.0, -1.0]), truncated=True)


def _good_npz(tmp_path: Path) -> bytes:
    path = save_demonstrations(tmp_path / "good.npz", [_traj(), _traj()], env_id="MountainCar-v0")
    return path.read_bytes()


def _zip(arrays: dict[str, np.ndarray], *, pickle: bool = False) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for k, v in arrays.items():
            member = io.BytesIO()
            np.save(member, v, allow_pickle=pickle)
            zf.writestr(f"{k}.npy", member.getvalue())
    return buf.getvalue()


def test_an_env_id_with_a_module_part_is_refused_and_nothing_is_imported(tmp_path: Path) -> None:
    # gym.make("this:Foo-v0") imports the module `this` (printing the Zen of Python)
    path = save_demonstrations(tmp_path / "d.npz", [_traj()], env_id=None)
    raw = dict(np.load(path, allow_pickle=False))
    raw["irlkit_env_id"] = np.array("this:Foo-v0")
    evil = tmp_path / "evil.npz"
    evil.write_bytes(_zip(raw))
    sys.modules.pop("this", None)
    with pytest.raises(DatasetError, match=r"evil\.npz: env id 'this:Foo-v0' names a Python"):
        load_demonstrations(evil)
    assert "this" not in sys.modules
    with pytest.raises(DatasetError, match="names a Python module"):
        save_demonstrations(tmp_path / "out.npz", [_traj()], env_id="this:Foo-v0")
    assert "this" not in sys.modules


def test_random_bytes_get_irlkits_message_not_numpys_pickle_advice(tmp_path: Path) -> None:
    junk = tmp_path / "random.npz"
    junk.write_bytes(np.random.default_rng(0).bytes(4096))
    with pytest.raises(DatasetError, match=r"random\.npz: not a readable npz file") as info:
        load_demonstrations(junk)
    assert "pickle" not in str(info.value)


def test_a_header_claiming_a_huge_array_is_refused_before_allocating(tmp_path: Path) -> None:
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        header, {"descr": "<f8", "fortran_order": False, "shape": (10**6, 10**6)}
    )
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        zf.writestr("obs.npy", header.getvalue() + b"\0" * 64)
    path = tmp_path / "huge.npz"
    path.write_bytes(buf.getvalue())
    with pytest.raises(DatasetError, match=r"huge\.npz: key 'obs' claims shape .*truncated"):
        load_npz(path)


def test_arrays_over_the_size_limit_are_refused(tmp_path: Path) -> None:
    path = tmp_path / "d.npz"
    path.write_bytes(_good_npz(tmp_path))
    with pytest.raises(DatasetError, match=r"over the limit of 100 bytes"):
        load_npz(path, max_bytes=100)


def test_save_with_overwrite_replaces_only_irlkits_own_files(tmp_path: Path) -> None:
    mine = save_demonstrations(tmp_path / "mine.npz", [_traj()], env_id="MountainCar-v0")
    save_demonstrations(mine, [_traj(), _traj()], env_id="MountainCar-v0", overwrite=True)
    assert len(load_demonstrations(mine)) == 2
    with pytest.raises(FileExistsError, match="pass overwrite"):
        save_demonstrations(mine, [_traj()], env_id="MountainCar-v0", overwrite=False)
    theirs = tmp_path / "theirs.npz"
    np.savez(theirs, x=np.arange(3))
    with pytest.raises(FileExistsError, match="not a demonstrations file irlkit wrote"):
        save_demonstrations(theirs, [_traj()], env_id="MountainCar-v0", overwrite=True)
    with np.load(theirs) as z:
        assert list(z.files) == ["x"]


_KEYS = ["obs", "acts", "terminal", "indices", "rews", "irlkit_truncated", "irlkit_env_id"]
_KEYS += ["irlkit_metadata", "irlkit_episode_meta", "infos", "other"]
_DTYPES = ["f4", "f8", "i8", "u8", "i1", "?", "U5", "S3", "c16", "V4", "M8[s]", "m8[s]", "f2"]


@st.composite
def _arrays(draw: st.DrawFn) -> np.ndarray:
    dtype = np.dtype(draw(st.sampled_from(_DTYPES)))
    shape = tuple(draw(st.lists(st.integers(0, 4), max_size=3)))
    n = int(np.prod(shape)) if shape else 1
    raw = draw(st.binary(min_size=n * dtype.itemsize, max_size=n * dtype.itemsize))
    return np.frombuffer(raw, dtype=dtype).reshape(shape) if n else np.zeros(shape, dtype)


@st.composite
def _npz_bytes(draw: st.DrawFn, good: bytes) -> bytes:
    kind = draw(st.sampled_from(["mutate", "truncate", "arrays", "random", "pickle"]))
    if kind == "random":
        return draw(st.binary(max_size=600))
    if kind == "truncate":
        return good[: draw(st.integers(0, len(good)))]
    if kind == "mutate":
        body = bytearray(good)
        for _ in range(draw(st.integers(1, 8))):
            body[draw(st.integers(0, len(body) - 1))] = draw(st.integers(0, 255))
        return bytes(body)
    keys = draw(st.lists(st.sampled_from(_KEYS), max_size=8, unique=True))
    if kind == "pickle":
        objs = np.empty(2, dtype=object)
        objs[:] = [{"a": 1}, None]
        return _zip({k: objs for k in keys} or {"obs": objs}, pickle=True)
    return _zip({k: draw(_arrays()) for k in keys})


#: The target: no input makes a reader allocate 1 GiB (irlkit's npz limit, NPZ_MAX_BYTES).
_GIB = 1 << 30
#: numpy's own advice in a message: irlkit's errors never tell a user to enable pickle.
_NUMPY_ADVICE = ("allow_pickle", "pickle.load")


@functools.cache
def _bomb(good: bytes) -> bytes:
    """The good file with ``obs`` replaced by a deflated array just over the 1 GiB limit: a
    ~1 MB file that a reader without bounds inflates to more than 1 GiB."""
    n = _GIB + (1 << 20)
    arrays = dict(np.load(io.BytesIO(good), allow_pickle=False))
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as zf:
        for k, v in arrays.items():
            if k != "obs":
                member = io.BytesIO()
                np.save(member, v, allow_pickle=False)
                zf.writestr(f"{k}.npy", member.getvalue())
        with zf.open("obs.npy", "w", force_zip64=True) as fh:
            np.lib.format.write_array_header_1_0(
                fh, {"descr": "|u1", "fortran_order": False, "shape": (n,)}
            )
            zeros = bytes(1 << 22)
            for _ in range(n // len(zeros)):
                fh.write(zeros)
            fh.write(bytes(n % len(zeros)))
    return buf.getvalue()


def _central_headers(raw: bytes) -> list[int]:
    out, at = [], raw.find(b"PK\x01\x02")
    while at >= 0:
        out.append(at)
        at = raw.find(b"PK\x01\x02", at + 4)
    return out


@st.composite
def _hostile_npz(draw: st.DrawFn, good: bytes) -> bytes:
    """The inputs the reader's bounds are for, each built on the good file: an object array
    (pickled payload), a header claiming a huge shape over a few bytes, a zip entry needing a
    newer zip version or an unknown compression method, a member cut short, a zip bomb."""
    arrays = dict(np.load(io.BytesIO(good), allow_pickle=False))
    kind = draw(st.sampled_from(["object", "huge", "version", "method", "short", "bomb", "npy"]))
    key = draw(st.sampled_from(sorted(arrays)))
    if kind == "object":
        objs = np.empty(draw(st.integers(1, 3)), dtype=object)
        objs[:] = [draw(st.sampled_from([{"a": 1}, None, "x", (1, 2)])) for _ in objs]
        return _zip({**arrays, key: objs}, pickle=True)
    if kind == "huge":
        header = io.BytesIO()
        shape = tuple(draw(st.lists(st.integers(1 << 10, 1 << 24), min_size=2, max_size=3)))
        descr = draw(st.sampled_from(["<f8", "<i8", "|u1", "<c16"]))
        np.lib.format.write_array_header_1_0(
            header, {"descr": descr, "fortran_order": False, "shape": shape}
        )
        body = header.getvalue() + bytes(draw(st.integers(0, 256)))
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w") as zf:
            for k, v in arrays.items():
                member = io.BytesIO()
                np.save(member, v, allow_pickle=False)
                zf.writestr(f"{k}.npy", body if k == key else member.getvalue())
        return buf.getvalue()
    if kind in ("version", "method"):
        raw = bytearray(good)
        heads = _central_headers(good)
        at = heads[draw(st.integers(0, len(heads) - 1))]
        if kind == "version":  # "version needed to extract": zipfile knows up to 6.3
            raw[at + 6 : at + 8] = draw(st.integers(64, 0xFFFF)).to_bytes(2, "little")
        else:  # compression method: 0 (stored) and 8 (deflate) are what npz files use
            method = draw(st.sampled_from([1, 2, 6, 9, 10, 19, 95, 97, 98, 99, 0xFFFF]))
            raw[at + 10 : at + 12] = method.to_bytes(2, "little")
        return bytes(raw)
    if kind == "short":  # a member whose declared size is larger than its data
        member = io.BytesIO()
        np.save(member, arrays[key], allow_pickle=False)
        cut = member.getvalue()[: draw(st.integers(0, len(member.getvalue()) - 1))]
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w") as zf:
            for k, v in arrays.items():
                m = io.BytesIO()
                np.save(m, v, allow_pickle=False)
                zf.writestr(f"{k}.npy", cut if k == key else m.getvalue())
        return buf.getvalue()
    if kind == "npy":  # a single .npy file named .npz
        member = io.BytesIO()
        np.save(member, arrays[key], allow_pickle=False)
        return member.getvalue()
    return _bomb(good)


def test_the_npz_reader_raises_only_its_documented_errors(tmp_path: Path) -> None:
    """Random, truncated, mutated and hand-made archives, and the hostile inputs the bounds are
    for: only DatasetError, naming the file, never numpy's pickle advice, never 1 GiB."""
    good = _good_npz(tmp_path)
    path = tmp_path / "fuzz.npz"

    @FUZZ
    @given(data=st.one_of(_npz_bytes(good), _hostile_npz(good)))
    def check(data: bytes) -> None:
        path.write_bytes(data)
        tracemalloc.reset_peak()
        try:
            load_demonstrations(path)
        except DatasetError as exc:
            assert "fuzz.npz" in str(exc)
            assert not any(advice in str(exc) for advice in _NUMPY_ADVICE), str(exc)
        assert tracemalloc.get_traced_memory()[1] < _GIB  # allocated, even if never filled

    tracemalloc.start()
    try:
        check()
    finally:
        tracemalloc.stop()


def test_an_unsupported_zip_version_is_a_dataset_error(tmp_path: Path) -> None:
    # zipfile raises NotImplementedError for a central directory entry needing version > 6.3
    raw = bytearray(_good_npz(tmp_path))
    at = raw.find(b"PK\x01\x02")  # the first central directory header
    raw[at + 6 : at + 8] = (99).to_bytes(2, "little")  # "version needed to extract"
    path = tmp_path / "future.npz"
    path.write_bytes(bytes(raw))
    with pytest.raises(DatasetError, match=r"future\.npz: not a readable npz file"):
        load_demonstrations(path)
