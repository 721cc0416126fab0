"""Demonstrations as npz in the `imitation` library's legacy layout, plus irlkit's own keys.

Layout (``n`` episodes, ``T_i`` steps each; the first six keys are imitation's):

=========================  ==============================  =====================================
key                        shape, dtype                    meaning
=========================  ==============================  =====================================
``obs``                    ``(sum(T_i + 1), ...)``         observations, episodes concatenated
``acts``                   ``(sum(T_i), ...)``             actions, episodes concatenated
``terminal``               ``(n,)`` bool                   Gymnasium's ``terminated``
``indices``                ``(n - 1,)`` int64              split points of ``acts`` (cumsum T_i)
``rews``                   ``(sum(T_i),)`` float64         rewards (absent when not recorded)
``infos``                  ``(sum(T_i),)`` str             per-step info, JSON text (``"{}"``)
``irlkit_format``          ``()`` str                      ``"irlkit-npz-1"``
``irlkit_truncated``       ``(n,)`` bool                   Gymnasium's ``truncated``
``irlkit_env_id``          ``()`` str                      Gymnasium id, ``""`` for none
``irlkit_metadata``        ``()`` str                      dataset metadata as JSON
``irlkit_episode_meta``    ``(n,)`` str                    per-episode metadata as JSON
=========================  ==============================  =====================================

imitation's legacy reader (``imitation.data.serialize.load`` in imitation 1.0.1) splits ``obs``
at ``indices + arange(n - 1) + 1`` and ``acts``/``infos``/``rews`` at ``indices``, exactly as
here; ``scripts/imitation_interop.py load`` checks a file with imitation itself. imitation wrote
``infos`` as an object array of dicts (which needs pickle); irlkit writes it as text, one JSON
object per step, which imitation loads as that text (``"{}"``, not ``{}``) and which reads with
``allow_pickle=False``. An object ``infos`` in a file from elsewhere is ignored, never unpickled.
Everything is loaded with ``allow_pickle=False``.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from irlkit._io import NPZ_MAX_BYTES, atomic_path, read_npz
from irlkit.data.trajectory import (
    ActionSpec,
    DatasetError,
    Demonstrations,
    Trajectory,
    check_trajectories,
)

__all__ = [
    "FORMAT",
    "RECORDING_SOURCE",
    "REQUIRED_KEYS",
    "is_recording",
    "load_npz",
    "save_npz",
]

#: The ``source`` that ``irlkit record`` writes into a recording's metadata.
RECORDING_SOURCE = "keyboard"
#: The largest metadata member :func:`is_recording` reads.
_META_MAX_BYTES = 16 << 20

FORMAT = "irlkit-npz-1"
REQUIRED_KEYS = ("obs", "acts", "terminal", "indices")


def save_npz(path: str | os.PathLike[str], demos: Demonstrations) -> Path:
    """Write ``demos`` to ``path`` atomically in npz format (any suffix); returns the path."""
    path = Path(path)
    trajs = check_trajectories(demos.trajectories)
    lengths = np.array([len(t) for t in trajs], dtype=np.int64)
    arrays: dict[str, NDArray[Any]] = {
        "obs": np.concatenate([t.observations for t in trajs]),
        "acts": np.concatenate([t.actions for t in trajs]),
        "terminal": np.array([t.terminated for t in trajs], dtype=np.bool_),
        "indices": np.cumsum(lengths)[:-1].astype(np.int64),
        # imitation's loader splits this key unconditionally; one JSON object per step, as text,
        # so that it loads without pickle.
        "infos": np.full(int(lengths.sum()), "{}"),
        "irlkit_format": np.array(FORMAT),
        "irlkit_truncated": np.array([t.truncated for t in trajs], dtype=np.bool_),
        "irlkit_env_id": np.array(demos.env_id or ""),
        "irlkit_metadata": np.array(json.dumps(demos.metadata, sort_keys=True)),
        "irlkit_episode_meta": np.array([json.dumps(t.metadata, sort_keys=True) for t in trajs]),
    }
    if trajs[0].rewards is not None:
        arrays["rews"] = np.concatenate([t.rewards for t in trajs if t.rewards is not None])
    # Through an open handle: given a name, numpy would append ".npz" to one without that suffix
    # and the (empty) temporary would be renamed onto ``path``.
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(fh, **arrays)  # type: ignore[arg-type]
    return path


def _read_json(arrays: dict[str, NDArray[Any]], key: str, path: Path, default: Any) -> Any:
    if key not in arrays:
        return default
    raw = arrays[key]
    if raw.dtype.kind != "U":
        raise DatasetError(f"{path}: key {key!r} must hold text, got dtype {raw.dtype}")
    try:
        if raw.ndim == 0:
            return json.loads(str(raw))
        return [json.loads(str(s)) for s in raw.ravel()]
    except (json.JSONDecodeError, RecursionError) as exc:
        raise DatasetError(f"{path}: key {key!r} is not valid JSON: {exc}") from None


def load_npz(
    path: str | os.PathLike[str],
    *,
    action_space: ActionSpec = None,
    max_bytes: int = NPZ_MAX_BYTES,
) -> Demonstrations:
    """Read demonstrations written by :func:`save_npz` (or imitation's legacy ``save``).

    ``action_space`` (an int ``n_actions`` or a space), when given, checks every action.
    Raises ``FileNotFoundError`` for a missing file and `DatasetError` (a ``ValueError``) naming
    the file and key for anything unreadable or inconsistent: random bytes, a truncated file,
    a missing or misshapen key, pickled objects (never unpickled), or arrays over ``max_bytes``
    uncompressed (1 GiB by default; see :func:`irlkit._io.read_npz`).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such npz file")
    data = read_npz(path, max_bytes=max_bytes, error=DatasetError, skip=("infos",))
    missing = [k for k in REQUIRED_KEYS if k not in data]
    if missing:
        raise DatasetError(f"{path}: missing key(s) {missing}; found {sorted(data)}")
    obs, acts, terminal, indices = (data[k] for k in REQUIRED_KEYS)
    rews = data.get("rews")
    n = int(terminal.shape[0]) if terminal.ndim == 1 else -1
    if n < 1 or terminal.dtype != np.bool_:
        raise DatasetError(
            f"{path}: 'terminal' must be a (n,) bool array with n >= 1, got "
            f"shape {terminal.shape} dtype {terminal.dtype}"
        )
    if "irlkit_truncated" in data:
        truncated = data["irlkit_truncated"]
        if truncated.shape != (n,) or truncated.dtype != np.bool_:
            raise DatasetError(
                f"{path}: 'irlkit_truncated' must be a ({n},) bool array, got shape "
                f"{truncated.shape} dtype {truncated.dtype}"
            )
    else:
        truncated = np.zeros(n, dtype=np.bool_)
    env_id = ""
    if "irlkit_env_id" in data:
        raw_id = data["irlkit_env_id"]
        if raw_id.shape != () or raw_id.dtype.kind != "U":
            raise DatasetError(f"{path}: 'irlkit_env_id' must be one string, got {raw_id.dtype}")
        env_id = str(raw_id)
    metadata = _read_json(data, "irlkit_metadata", path, {})
    episode_meta = _read_json(data, "irlkit_episode_meta", path, [{}] * n)
    if indices.shape != (n - 1,) or indices.dtype.kind not in "iu":
        raise DatasetError(
            f"{path}: 'indices' must be ({n - 1},) integers for {n} episodes, got shape "
            f"{indices.shape} dtype {indices.dtype}"
        )
    if not isinstance(metadata, dict):
        raise DatasetError(f"{path}: 'irlkit_metadata' must be a JSON object")
    if not isinstance(episode_meta, list) or len(episode_meta) != n:
        raise DatasetError(f"{path}: 'irlkit_episode_meta' must hold {n} JSON objects")
    if acts.ndim < 1 or obs.ndim < 1:
        raise DatasetError(f"{path}: 'obs' and 'acts' must have a leading time axis")
    indices = indices.astype(np.int64)
    bounds = np.concatenate([[0], indices, [acts.shape[0]]])
    if np.any(np.diff(bounds) < 1):
        raise DatasetError(
            f"{path}: 'indices' {indices.tolist()} must strictly increase within "
            f"(0, {acts.shape[0]}) (every episode needs at least one step)"
        )
    if obs.shape[0] != acts.shape[0] + n:
        raise DatasetError(
            f"{path}: 'obs' has {obs.shape[0]} rows; {acts.shape[0]} actions in {n} episodes "
            f"need {acts.shape[0] + n}"
        )
    if rews is not None and rews.shape != (acts.shape[0],):
        raise DatasetError(
            f"{path}: 'rews' has shape {rews.shape}; expected ({acts.shape[0]},) like 'acts'"
        )
    obs_split = np.split(obs, indices + np.arange(n - 1) + 1)
    acts_split = np.split(acts, indices)
    rews_split = np.split(rews, indices) if rews is not None else [None] * n
    trajs = []
    for i in range(n):
        try:
            trajs.append(
                Trajectory(
                    observations=obs_split[i],
                    actions=acts_split[i],
                    rewards=rews_split[i],
                    terminated=bool(terminal[i]),
                    truncated=bool(truncated[i]),
                    metadata=episode_meta[i],
                    action_space=action_space,
                )
            )
        except ValueError as exc:
            raise DatasetError(f"{path}: episode {i}: {exc}") from exc
    return Demonstrations(tuple(trajs), env_id=env_id or None, metadata=metadata)


def is_recording(path: str | os.PathLike[str]) -> bool:
    """Whether the npz file ``path`` is a person's recording: ``irlkit record`` writes
    ``source: "keyboard"`` and ``synthetic: false`` into its ``irlkit_metadata``.

    Only that member is read (``allow_pickle=False``); a file that cannot be read as such is
    not a recording.
    """
    import zipfile

    path = Path(path)
    if path.is_symlink() or not path.is_file():
        return False
    try:
        with zipfile.ZipFile(path) as zf:
            info = zf.getinfo("irlkit_metadata.npy")
            if info.file_size > _META_MAX_BYTES:
                return False
            with zf.open(info) as member:
                text = str(np.lib.format.read_array(member, allow_pickle=False))
        meta = json.loads(text)
    except Exception:  # anything unreadable is not a recording irlkit can recognise
        return False
    return (
        isinstance(meta, dict)
        and meta.get("source") == RECORDING_SOURCE
        and meta.get("synthetic") is False
    )
