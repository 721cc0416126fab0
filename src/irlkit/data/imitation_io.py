"""Reading the `imitation` library's own demonstrations: its HuggingFace ``datasets`` folders.

``imitation.data.serialize.save`` (imitation 1.0) writes a folder holding ``state.json``,
``dataset_info.json`` and ``data-XXXXX-of-NNNNN.arrow`` shards (Arrow IPC streams), one row per
episode with the columns ``obs`` (``T + 1`` observations), ``acts`` (``T`` actions), ``infos``
(``T`` jsonpickle strings), ``terminal`` (bool) and, for ``TrajectoryWithRew``, ``rews``.
irlkit reads the shards with pyarrow (the ``imitation`` extra: ``pip install irlkit[imitation]``)
without the ``datasets`` library or imitation itself. The ``infos`` column is not decoded:
jsonpickle can construct arbitrary Python objects, and irlkit never unpickles data.

imitation's episodes have no ``truncated`` flag: an episode that is not ``terminal`` is read as
truncated (imitation's rollouts end only by termination or a time limit). The env id is not
stored in the folder; pass ``env_id`` to record it (and check the data against it).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from irlkit.data.trajectory import ActionSpec, DatasetError, Demonstrations, Trajectory

__all__ = ["is_imitation_folder", "load_imitation"]

#: The columns imitation writes; ``rews`` is optional.
COLUMNS = ("obs", "acts", "infos", "terminal")


def is_imitation_folder(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` is a HuggingFace ``datasets`` folder (``state.json`` naming shards)."""
    folder = Path(path)
    return (folder / "state.json").is_file() and (folder / "dataset_info.json").is_file()


def _shards(folder: Path) -> list[Path]:
    try:
        state = json.loads((folder / "state.json").read_text())
        names = [entry["filename"] for entry in state["_data_files"]]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise DatasetError(f"{folder}/state.json: not a datasets state file ({exc})") from exc
    paths = [folder / name for name in names]
    missing = [p.name for p in paths if not p.is_file()]
    if missing:
        raise DatasetError(f"{folder}: state.json names missing shard(s) {missing}")
    return paths


def load_imitation(
    path: str | os.PathLike[str],
    *,
    env_id: str | None = None,
    action_space: ActionSpec = None,
) -> Demonstrations:
    """The episodes of an imitation 1.0 ``serialize.save`` folder as :class:`Demonstrations`.

    Raises ``FileNotFoundError`` for a missing folder, ``ImportError`` naming the extra when
    pyarrow is absent, and ``DatasetError`` naming the file, column and episode otherwise.
    """
    folder = Path(path)
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: no such imitation dataset folder")
    if not is_imitation_folder(folder):
        raise DatasetError(f"{folder}: no state.json/dataset_info.json (not a datasets folder)")
    try:
        import pyarrow.ipc as ipc
    except ImportError as exc:
        raise ImportError(
            "reading imitation's datasets folders needs pyarrow: pip install 'irlkit[imitation]'"
        ) from exc
    trajectories: list[Trajectory] = []
    for shard in _shards(folder):
        try:
            with open(shard, "rb") as fh:
                table = ipc.open_stream(fh).read_all()
        except Exception as exc:  # pyarrow raises its own ArrowInvalid / OSError family
            raise DatasetError(f"{shard}: not a readable Arrow stream ({exc})") from exc
        missing = [c for c in COLUMNS if c not in table.column_names]
        if missing:
            raise DatasetError(f"{shard}: missing column(s) {missing}; found {table.column_names}")
        columns: dict[str, list[Any]] = {
            c: table.column(c).to_pylist()
            for c in ("obs", "acts", "terminal", "rews")
            if c in table.column_names
        }
        for k in range(table.num_rows):
            where = f"{shard} episode {len(trajectories)}"
            try:
                obs = np.asarray(columns["obs"][k], dtype=np.float64)
                acts = np.asarray(columns["acts"][k])
                rews = (
                    np.asarray(columns["rews"][k], dtype=np.float64) if "rews" in columns else None
                )
                terminal = bool(columns["terminal"][k])
                trajectories.append(
                    Trajectory(
                        observations=obs,
                        actions=acts,
                        rewards=rews,
                        terminated=terminal,
                        truncated=not terminal,
                        metadata={"source": "imitation"},
                        action_space=action_space,
                    )
                )
            except (TypeError, ValueError) as exc:
                raise DatasetError(f"{where}: {exc}") from exc
    if not trajectories:
        raise DatasetError(f"{folder}: holds no episodes")
    return Demonstrations(
        tuple(trajectories),
        env_id=env_id,
        metadata={"format": "imitation-datasets", "source": str(folder)},
    )
