"""Fuzz irlkit's file readers for a fixed time each and count what they raise.

Readers: ``npz`` (:func:`irlkit.data.load_demonstrations` on an npz file), ``policy``
(:meth:`irlkit.cloning.ClonedPolicy.load`), ``minari`` (a Minari dataset whose ``metadata.json``
and ``main_data.hdf5`` are damaged). Each input is a valid file mutated at random (bytes flipped,
truncated, random bytes, arrays of random dtypes and shapes, JSON fields replaced), drawn from a
seeded ``numpy.random.Generator``. An outcome is "ok", a documented error (``ValueError``,
including ``DatasetError``, and ``FileNotFoundError``), or anything else, counted by type and the
line that raised it. The address space is capped at the starting size plus 1 GiB, so an
allocation over 1 GiB shows up as ``MemoryError``; inputs over 10 s are counted as slow.

    python scripts/fuzz_readers.py 170            # 170 s per reader, all readers
    python scripts/fuzz_readers.py 30 --readers npz policy --seed 1

Prints one JSON object with the counts per reader.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import resource
import sys
import tempfile
import time
import traceback
import warnings
import zipfile
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

DOCUMENTED = (ValueError, FileNotFoundError)
SLOW_SECONDS = 10.0
DTYPES = ["f4", "f8", "i8", "u8", "i1", "?", "U5", "S3", "c16", "V4", "M8[s]", "f2", "O"]


def _cap_memory(extra: int = 1 << 30) -> None:
    with open("/proc/self/statm") as fh:
        size = int(fh.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    resource.setrlimit(resource.RLIMIT_AS, (size + extra, resource.RLIM_INFINITY))


def _mutate(raw: bytes, rng: np.random.Generator) -> bytes:
    kind = rng.integers(4)
    if kind == 0:  # flip bytes
        body = bytearray(raw)
        for _ in range(int(rng.integers(1, 9))):
            body[int(rng.integers(len(body)))] = int(rng.integers(256))
        return bytes(body)
    if kind == 1:  # truncate
        return raw[: int(rng.integers(len(raw) + 1))]
    if kind == 2:  # random bytes
        return rng.bytes(int(rng.integers(0, 2000)))
    body = bytearray(raw)  # splice a random block in
    at = int(rng.integers(len(body) + 1))
    return bytes(body[:at] + rng.bytes(int(rng.integers(1, 64))) + body[at:])


def _random_array(rng: np.random.Generator) -> np.ndarray:
    dtype = np.dtype(DTYPES[int(rng.integers(len(DTYPES)))])
    shape = tuple(int(n) for n in rng.integers(0, 5, size=int(rng.integers(0, 4))))
    if dtype.kind == "O":
        arr = np.empty(shape, dtype=object)
        arr[...] = None
        return arr
    n = int(np.prod(shape)) if shape else 1
    return np.frombuffer(rng.bytes(n * dtype.itemsize), dtype=dtype).reshape(shape)


def _zip_arrays(arrays: dict[str, np.ndarray]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for k, v in arrays.items():
            member = io.BytesIO()
            np.save(member, v, allow_pickle=True)
            zf.writestr(f"{k}.npy", member.getvalue())
    return buf.getvalue()


def _random_json(rng: np.random.Generator, depth: int = 0) -> Any:
    kind = int(rng.integers(8 if depth < 3 else 6))
    if kind == 0:
        return None
    if kind == 1:
        return bool(rng.integers(2))
    if kind == 2:
        return int(rng.integers(-3, 10)) * int(10 ** int(rng.integers(0, 12)))
    if kind == 3:
        return float(rng.normal() * 10 ** int(rng.integers(-3, 20)))
    if kind == 4:
        return "".join(chr(int(c)) for c in rng.integers(32, 0x2FF, size=int(rng.integers(6))))
    if kind == 5:
        return [int(x) for x in rng.integers(-2, 8, size=int(rng.integers(5)))]
    if kind == 6:
        return [_random_json(rng, depth + 1) for _ in range(int(rng.integers(4)))]
    return {f"k{i}": _random_json(rng, depth + 1) for i in range(int(rng.integers(3)))}


# ----------------------------------------------------------------------------- readers


def npz_reader(work: Path) -> tuple[Callable[[np.random.Generator], None], str]:
    from irlkit.data import Trajectory, load_demonstrations, save_demonstrations

    obs = np.array([[-0.5, 0.0], [-0.49, 0.001], [-0.48, 0.002]], dtype=np.float32)
    traj = Trajectory(obs, np.array([2, 2]), np.array([-1.0, -1.0]), truncated=True)
    good_path = save_demonstrations(work / "good.npz", [traj, traj], env_id="MountainCar-v0")
    good = good_path.read_bytes()
    keys = ["obs", "acts", "terminal", "indices", "rews", "irlkit_truncated", "irlkit_env_id"]
    keys += ["irlkit_metadata", "irlkit_episode_meta", "infos"]
    base = dict(np.load(good_path, allow_pickle=False))
    path = work / "fuzz.npz"

    def one(rng: np.random.Generator) -> None:
        kind = int(rng.integers(3))
        if kind == 0:
            data = _mutate(good, rng)
        elif kind == 1:  # replace some arrays of a valid file
            arrays = dict(base)
            for k in rng.choice(keys, size=int(rng.integers(1, 4)), replace=False):
                arrays[str(k)] = _random_array(rng)
            data = _zip_arrays(arrays)
        else:  # random keys
            chosen = rng.choice(keys, size=int(rng.integers(0, len(keys))), replace=False)
            data = _zip_arrays({str(k): _random_array(rng) for k in chosen})
        path.write_bytes(data)
        load_demonstrations(path)

    return one, "load_demonstrations(FILE.npz)"


def policy_reader(work: Path) -> tuple[Callable[[np.random.Generator], None], str]:
    from irlkit.cloning import ClonedPolicy

    rng0 = np.random.default_rng(0)
    X = rng0.normal(size=(120, 2))
    y = (X[:, 0] > 0).astype(int) + (X[:, 1] > 0.5).astype(int)
    saved = ClonedPolicy((5, 4), max_iter=20).fit(X, y).save(work / "good")
    cfg = json.loads((saved / "config.json").read_text())
    weights = (saved / "weights.npz").read_bytes()
    base = dict(np.load(saved / "weights.npz"))
    names = [*base, "coef_3", "intercept_3", "extra"]
    folder = work / "fuzz-policy"
    folder.mkdir()

    def one(rng: np.random.Generator) -> None:
        tampered = dict(cfg)
        for key in rng.choice(sorted(cfg), size=int(rng.integers(0, 4)), replace=False):
            if rng.random() < 0.2:
                tampered.pop(str(key))
            else:
                tampered[str(key)] = _random_json(rng)
        text = json.dumps(tampered).encode()
        if rng.random() < 0.1:
            text = _mutate(text, rng)
        kind = int(rng.integers(3))
        if kind == 0:
            w = weights
        elif kind == 1:
            w = _mutate(weights, rng)
        else:
            arrays = dict(base)
            for k in rng.choice(names, size=int(rng.integers(1, 4)), replace=False):
                if rng.random() < 0.3:
                    arrays.pop(str(k), None)
                else:
                    arrays[str(k)] = _random_array(rng)
            w = _zip_arrays(arrays)
        (folder / "config.json").write_bytes(text)
        (folder / "weights.npz").write_bytes(w)
        policy = ClonedPolicy.load(folder)
        policy.predict(np.zeros((2, policy.mean_.shape[0])))

    return one, "ClonedPolicy.load(FOLDER) then predict"


def minari_reader(work: Path) -> tuple[Callable[[np.random.Generator], None], str]:
    from irlkit.data import Trajectory, load_demonstrations, save_demonstrations

    traj = Trajectory(np.arange(8.0).reshape(4, 2), np.array([0, 1, 2]), terminated=True)
    good = save_demonstrations(work / "good-v0", [traj, traj], env_id=None)
    meta_text = (good / "data" / "metadata.json").read_text()
    meta = json.loads(meta_text)
    hdf5 = (good / "data" / "main_data.hdf5").read_bytes()
    target = work / "fuzz-v0"

    def one(rng: np.random.Generator) -> None:
        import shutil

        if target.exists():
            shutil.rmtree(target)
        shutil.copytree(good, target)
        kind = int(rng.integers(3))
        if kind == 0:  # metadata fields replaced or dropped
            tampered = dict(meta)
            for key in rng.choice(sorted(meta), size=int(rng.integers(1, 4)), replace=False):
                if rng.random() < 0.3:
                    tampered.pop(str(key))
                else:
                    tampered[str(key)] = _random_json(rng)
            (target / "data" / "metadata.json").write_text(json.dumps(tampered))
        elif kind == 1:
            (target / "data" / "metadata.json").write_bytes(_mutate(meta_text.encode(), rng))
        else:
            (target / "data" / "main_data.hdf5").write_bytes(_mutate(hdf5, rng))
        load_demonstrations(target)

    return one, "load_demonstrations(Path(DATASET))"


READERS = {"npz": npz_reader, "policy": policy_reader, "minari": minari_reader}


def _site(exc: BaseException) -> str:
    frames = traceback.extract_tb(exc.__traceback__)
    last = frames[-1] if frames else None
    return f"{type(exc).__name__} at {Path(last.filename).name}:{last.lineno}" if last else "?"


def fuzz(name: str, seconds: float, seed: int) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    with tempfile.TemporaryDirectory(prefix=f"irlkit-fuzz-{name}-") as tmp:
        one, what = READERS[name](Path(tmp))
        outcomes: Counter[str] = Counter()
        undocumented: Counter[str] = Counter()
        slow = 0
        longest = 0.0
        n = 0
        end = time.perf_counter() + seconds
        while time.perf_counter() < end:
            n += 1
            start = time.perf_counter()
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    one(rng)
                outcomes["ok"] += 1
            except DOCUMENTED as exc:
                outcomes[type(exc).__name__] += 1
            except Exception as exc:
                outcomes["undocumented"] += 1
                undocumented[_site(exc)] += 1
            took = time.perf_counter() - start
            longest = max(longest, took)
            slow += took > SLOW_SECONDS
    return {
        "reader": what,
        "seconds": seconds,
        "inputs": n,
        "outcomes": dict(outcomes),
        "undocumented": dict(undocumented.most_common()),
        "slow_inputs": int(slow),
        "longest_input_seconds": round(longest, 3),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("seconds", type=float, help="Seconds of fuzzing per reader.")
    parser.add_argument("--readers", nargs="+", choices=sorted(READERS), default=list(READERS))
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    _cap_memory()
    result = {name: fuzz(name, args.seconds, args.seed) for name in args.readers}
    result["seed"] = args.seed
    result["peak_rss_mib"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)
    json.dump(result, sys.stdout, indent=2, sort_keys=True)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
