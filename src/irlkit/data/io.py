"""`save_demonstrations` / `load_demonstrations`: one entry point for npz files and Minari datasets.

Where a ``path`` points (the rule, applied the same way when saving and loading):

1. ends in ``.npz`` -> an npz file (:mod:`irlkit.data.npz`);
2. a ``pathlib.Path`` (any ``os.PathLike`` that is not a ``str``), or a ``str`` that is absolute or
   starts with ``.`` or ``~`` -> a Minari dataset folder (holding ``data/main_data.hdf5``);
3. any other ``str`` must be a Minari dataset id ``[namespace/]name-vN`` (e.g.
   ``"irlkit/mountaincar-demo-v0"``) -> the folder ``root / id``, where ``root`` is the ``root``
   argument or Minari's ``$MINARI_DATASETS_PATH`` (default ``~/.minari/datasets``).

So ``"demos/car-v0"`` is a dataset id while ``"./demos/car-v0"`` and ``Path("demos/car-v0")`` are
folders. A folder's own Minari id is its name when that is a valid ``name-vN``, else
``<name>-v0`` (unsafe characters replaced by ``_``).
"""

from __future__ import annotations

import functools
import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Literal

import gymnasium as gym

from irlkit.data import minari_io
from irlkit.data.npz import load_npz, save_npz
from irlkit.data.trajectory import DatasetError, Demonstrations, Trajectory

__all__ = [
    "PathKind",
    "check_against_env",
    "load_demonstrations",
    "resolve_path",
    "save_demonstrations",
]

PathKind = Literal["npz", "folder", "id"]


def resolve_path(path: str | os.PathLike[str]) -> tuple[PathKind, str]:
    """Classify ``path``: ``("npz", file)``, ``("folder", dir)`` or ``("id", dataset_id)``."""
    text = os.fspath(path)
    if not isinstance(text, str):
        raise ValueError(f"path must be text, got {type(text).__name__}")
    if text.endswith(".npz"):
        return "npz", os.path.expanduser(text)
    if not isinstance(path, str) or os.path.isabs(text) or text.startswith((".", "~")):
        return "folder", os.path.expanduser(text)
    if minari_io.is_dataset_id(text):
        return "id", text
    raise ValueError(
        f"{text!r} is neither an .npz file, a folder (absolute, or starting with '.' or '~', or a "
        "pathlib.Path) nor a Minari dataset id of the form [namespace/]name-vN"
    )


def _folder_dataset_id(folder: Path) -> str:
    name = folder.name
    if minari_io.is_dataset_id(name):
        return name
    return re.sub(r"[^-\w]", "_", name) + "-v0"


@functools.lru_cache(maxsize=32)
def _env_spaces(env_id: str) -> tuple[gym.Space[Any], gym.Space[Any]] | None:
    """Observation and action spaces of a registered Gymnasium env, or None if it cannot be made."""
    try:
        env = gym.make(env_id)
    except Exception:  # unregistered ids, missing optional dependencies of the env
        return None
    try:
        return env.observation_space, env.action_space
    finally:
        env.close()


def check_against_env(demos: Demonstrations, env_id: str, *, source: str) -> None:
    """Check observation shapes and actions of ``demos`` against the Gymnasium env ``env_id``."""
    spaces = _env_spaces(env_id)
    if spaces is None:
        return
    obs_space, act_space = spaces
    for i, traj in enumerate(demos.trajectories):
        if obs_space.shape is not None and traj.observations.shape[1:] != obs_space.shape:
            raise DatasetError(
                f"{source}: episode {i}: observations rows have shape "
                f"{traj.observations.shape[1:]}; {env_id} observations have {obs_space.shape}"
            )
        if isinstance(act_space, gym.spaces.Discrete | gym.spaces.Box):
            try:
                Trajectory(traj.observations, traj.actions, action_space=act_space)
            except ValueError as exc:
                raise DatasetError(f"{source}: episode {i} ({env_id}): {exc}") from exc


def save_demonstrations(
    path: str | os.PathLike[str],
    trajectories: Sequence[Trajectory] | Demonstrations,
    *,
    env_id: str | None,
    metadata: Mapping[str, Any] | None = None,
    root: str | os.PathLike[str] | None = None,
    overwrite: bool = True,
) -> Path:
    """Save trajectories as an npz file or a Minari dataset (see the module docstring's rule).

    ``env_id`` is the Gymnasium id the data comes from (``None`` for none); when it is a
    registered env, observation shapes and actions are checked against its spaces. ``metadata``
    is a JSON-able dict (e.g. ``{"synthetic": True, "expert": "planner"}``); given a
    `Demonstrations`, its metadata is used when ``metadata`` is None. ``root`` overrides Minari's
    dataset root for dataset ids. Written atomically: a failure leaves no file or dataset that
    looks whole. ``overwrite=False`` refuses to replace an existing file or dataset. Returns the
    file or folder written.
    """
    if isinstance(trajectories, Demonstrations):
        meta = trajectories.metadata if metadata is None else metadata
        trajectories = trajectories.trajectories
    else:
        meta = metadata or {}
    demos = Demonstrations(tuple(trajectories), env_id=env_id, metadata=dict(meta))
    kind, where = resolve_path(path)
    if env_id is not None:
        check_against_env(demos, env_id, source=where)
    if kind == "npz":
        if not overwrite and Path(where).exists():
            raise FileExistsError(f"{where}: exists; pass overwrite=True")
        return save_npz(where, demos)
    if kind == "folder":
        folder = Path(where)
        return minari_io.save_minari(
            demos, dataset_id=_folder_dataset_id(folder), folder=folder, overwrite=overwrite
        )
    return minari_io.save_minari(
        demos,
        dataset_id=where,
        root=Path(root) if root is not None else None,
        overwrite=overwrite,
    )


def load_demonstrations(
    path: str | os.PathLike[str],
    *,
    env_id: str | None = None,
    root: str | os.PathLike[str] | None = None,
) -> Demonstrations:
    """Load an npz file or a Minari dataset (see the module docstring's rule).

    With ``env_id``, the data must come from that environment (else `DatasetError`). When the
    dataset's env is a registered Gymnasium env, observation shapes and actions are checked
    against its spaces. Raises ``FileNotFoundError`` when nothing is there and `DatasetError`
    (a ``ValueError``) naming the file and field when the data is corrupted or inconsistent.
    """
    kind, where = resolve_path(path)
    if kind == "npz":
        demos = load_npz(where)
    elif kind == "folder":
        demos = minari_io.load_minari(folder=Path(where))
    else:
        demos = minari_io.load_minari(
            dataset_id=where, root=Path(root) if root is not None else None
        )
    if env_id is not None and demos.env_id != env_id:
        raise DatasetError(f"{where}: holds data from env {demos.env_id!r}, not {env_id!r}")
    if demos.env_id is not None:
        check_against_env(demos, demos.env_id, source=where)
    return demos
