"""Demonstrations as npz in the `imitation` library's legacy layout, plus irlkit's own keys.

Layout (``n`` episodes, ``T_i`` steps each; the first five keys are imitation's):

=========================  ==============================  =====================================
key                        shape, dtype                    meaning
=========================  ==============================  =====================================
``obs``                    ``(sum(T_i + 1), ...)``         observations, episodes concatenated
``acts``                   ``(sum(T_i), ...)``             actions, episodes concatenated
``terminal``               ``(n,)`` bool                   Gymnasium's ``terminated``
``indices``                ``(n - 1,)`` int64              split points of ``acts`` (cumsum T_i)
``rews``                   ``(sum(T_i),)`` float64         rewards (absent when not recorded)
``irlkit_format``          ``()`` str                      ``"irlkit-npz-1"``
``irlkit_truncated``       ``(n,)`` bool                   Gymnasium's ``truncated``
``irlkit_env_id``          ``()`` str                      Gymnasium id, ``""`` for none
``irlkit_metadata``        ``()`` str                      dataset metadata as JSON
``irlkit_episode_meta``    ``(n,)`` str                    per-episode metadata as JSON
=========================  ==============================  =====================================

imitation's legacy reader splits ``obs`` at ``indices + arange(n - 1) + 1`` and ``acts``/``rews``
at ``indices``, exactly as here. irlkit never writes imitation's ``infos`` key (an object array
that needs pickle); files from imitation that carry it are read with the key ignored. Everything is
loaded with ``allow_pickle=False``.
"""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from irlkit._io import atomic_path
from irlkit.data.trajectory import (
    ActionSpec,
    DatasetError,
    Demonstrations,
    Trajectory,
    check_trajectories,
)

__all__ = [
    "FORMAT",
    "REQUIRED_KEYS",
    "load_npz",
    "save_npz",
]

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


def _read_key(data: Any, key: str, path: Path) -> NDArray[Any]:
    try:
        return np.asarray(data[key])
    except KeyError:
        raise DatasetError(f"{path}: missing key {key!r}") from None
    except ValueError as exc:
        if "allow_pickle" in str(exc):
            raise DatasetError(
                f"{path}: key {key!r} holds Python objects that need pickle to load; "
                "irlkit never unpickles data files"
            ) from None
        raise DatasetError(f"{path}: key {key!r} cannot be read: {exc}") from exc
    except (OSError, EOFError, zipfile.BadZipFile) as exc:
        raise DatasetError(f"{path}: key {key!r} is corrupted: {exc}") from exc
    except Exception as exc:  # zlib.error and friends from a damaged archive
        raise DatasetError(f"{path}: key {key!r} is corrupted: {exc}") from exc


def _read_json(data: Any, key: str, path: Path, default: Any) -> Any:
    if key not in data.files:
        return default
    raw = _read_key(data, key, path)
    try:
        if raw.ndim == 0:
            return json.loads(str(raw))
        return [json.loads(str(s)) for s in raw]
    except json.JSONDecodeError as exc:
        raise DatasetError(f"{path}: key {key!r} is not valid JSON: {exc}") from exc


def load_npz(
    path: str | os.PathLike[str],
    *,
    action_space: ActionSpec = None,
) -> Demonstrations:
    """Read demonstrations written by :func:`save_npz` (or imitation's legacy ``save``).

    ``action_space`` (an int ``n_actions`` or a space), when given, checks every action.
    Raises ``FileNotFoundError`` for a missing file and `DatasetError` (a ``ValueError``) naming
    the file and key for anything unreadable or inconsistent.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such npz file")
    try:
        npz = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise DatasetError(f"{path}: not a readable npz file ({exc})") from exc
    if not hasattr(npz, "files"):
        raise DatasetError(f"{path}: holds a single array, not an npz archive of named arrays")
    with npz as data:
        missing = [k for k in REQUIRED_KEYS if k not in data.files]
        if missing:
            raise DatasetError(f"{path}: missing key(s) {missing}; found {sorted(data.files)}")
        obs = _read_key(data, "obs", path)
        acts = _read_key(data, "acts", path)
        terminal = _read_key(data, "terminal", path)
        indices = _read_key(data, "indices", path)
        rews = _read_key(data, "rews", path) if "rews" in data.files else None
        n = int(terminal.shape[0]) if terminal.ndim == 1 else -1
        if n < 1 or terminal.dtype != np.bool_:
            raise DatasetError(
                f"{path}: 'terminal' must be a (n,) bool array with n >= 1, got "
                f"shape {terminal.shape} dtype {terminal.dtype}"
            )
        if "irlkit_truncated" in data.files:
            truncated = _read_key(data, "irlkit_truncated", path)
            if truncated.shape != (n,) or truncated.dtype != np.bool_:
                raise DatasetError(
                    f"{path}: 'irlkit_truncated' must be a ({n},) bool array, got shape "
                    f"{truncated.shape} dtype {truncated.dtype}"
                )
        else:
            truncated = np.zeros(n, dtype=np.bool_)
        env_id = (
            str(_read_key(data, "irlkit_env_id", path)) if "irlkit_env_id" in data.files else ""
        )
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
    bounds = np.concatenate([[0], indices.astype(np.int64), [acts.shape[0]]])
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
