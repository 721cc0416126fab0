"""Demonstrations as Minari datasets, written and read offline (the optional ``irlkit[minari]``).

Writing goes through ``minari.create_dataset_from_buffers`` with ``minari.data_collector.
EpisodeBuffer`` (no jax); reading through ``minari.load_dataset`` / ``minari.MinariDataset`` and
``iterate_episodes()``. irlkit's extras ride along in Minari's own metadata: the dataset-level
``metadata.json`` gets an ``"irlkit"`` object (``format``, ``env_id``, ``metadata``,
``has_rewards``) and each episode group an ``irlkit_metadata`` JSON attribute.

Atomic in spirit: the dataset is built under a hidden temporary root beside the final one
(``.irlkit-tmp-*``, which Minari's listing skips) and renamed into place, so a failure leaves
nothing that looks like a dataset. Replacing an existing dataset renames the old folder away first
and deletes it after the new one is in place. Minari chooses its root from the environment variable
``MINARI_DATASETS_PATH``; while a dataset is written that variable points at the temporary root
(so writing is not thread-safe).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from irlkit.data._hdf5_probe import probe_hdf5
from irlkit.data.trajectory import (
    DatasetError,
    Demonstrations,
    Trajectory,
    check_trajectories,
)

__all__ = [
    "DATASET_ID_RE",
    "FORMAT",
    "INSTALL_HINT",
    "default_root",
    "import_minari",
    "is_dataset_folder",
    "is_dataset_id",
    "load_minari",
    "save_minari",
]

FORMAT = "irlkit-minari-1"
INSTALL_HINT = "Minari support needs the optional extra: pip install 'irlkit[minari]'"
# Minari's id grammar, with the version required (Minari itself fails on ids without one).
DATASET_ID_RE = re.compile(r"^(?:[-_\w][-_\w/]*[-_\w]+/)?[-_\w]+?-v\d+$")


def import_minari() -> Any:
    """Import ``minari`` lazily, with an install hint when it (or h5py / pillow) is missing."""
    try:
        import h5py  # noqa: F401
        import minari
        import PIL  # noqa: F401
    except ImportError as exc:
        raise ImportError(f"{INSTALL_HINT} ({exc})") from exc
    return minari


def is_dataset_id(text: str) -> bool:
    """Whether ``text`` is a Minari dataset id ``[namespace/]name-vN``."""
    return DATASET_ID_RE.fullmatch(text) is not None


def default_root() -> Path:
    """Minari's dataset root: ``$MINARI_DATASETS_PATH`` or ``~/.minari/datasets``."""
    env = os.environ.get("MINARI_DATASETS_PATH")
    return Path(env) if env else Path.home() / ".minari" / "datasets"


@contextmanager
def _datasets_path(root: Path) -> Iterator[None]:
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(root)
    try:
        yield
    finally:
        if old is None:
            del os.environ["MINARI_DATASETS_PATH"]
        else:
            os.environ["MINARI_DATASETS_PATH"] = old


def _infer_spaces(trajs: tuple[Trajectory, ...]) -> tuple[gym.Space[Any], gym.Space[Any]]:
    obs = trajs[0].observations
    obs_space = gym.spaces.Box(-np.inf, np.inf, shape=obs.shape[1:], dtype=obs.dtype)
    acts = trajs[0].actions
    act_space: gym.Space[Any]
    if acts.ndim == 1 and acts.dtype.kind in "iu":
        n = int(max(int(t.actions.max()) for t in trajs)) + 1
        act_space = gym.spaces.Discrete(n)
    else:
        act_space = gym.spaces.Box(-np.inf, np.inf, shape=acts.shape[1:], dtype=acts.dtype)
    return obs_space, act_space


def _registered(env_id: str | None) -> bool:
    """Whether ``env_id`` is in Gymnasium's registry (a dict lookup: nothing is imported)."""
    return env_id is not None and ":" not in env_id and env_id in gym.envs.registry


def _buffers(trajs: tuple[Trajectory, ...]) -> list[Any]:
    from minari.data_collector import EpisodeBuffer

    return [
        EpisodeBuffer(
            id=i,
            observations=np.asarray(t.observations),
            actions=np.asarray(t.actions),
            rewards=list(t.rewards if t.rewards is not None else np.zeros(len(t))),
            terminations=[False] * (len(t) - 1) + [t.terminated],
            truncations=[False] * (len(t) - 1) + [t.truncated],
        )
        for i, t in enumerate(trajs)
    ]


def is_dataset_folder(path: Path) -> bool:
    """Whether ``path`` is a Minari dataset folder (holds ``data/main_data.hdf5``), no symlink."""
    return not path.is_symlink() and path.is_dir() and (path / "data" / "main_data.hdf5").is_file()


def _check_replaceable(final: Path, *, overwrite: bool) -> None:
    if final.exists() or final.is_symlink():
        if not overwrite:
            raise FileExistsError(f"{final}: a dataset already exists; pass overwrite=True")
        if not is_dataset_folder(final):
            raise FileExistsError(
                f"{final}: exists and is not a Minari dataset; overwrite replaces only datasets, "
                "so remove it yourself or choose another name"
            )


def _swap_into_place(built: Path, final: Path, *, overwrite: bool) -> None:
    if final.exists():
        _check_replaceable(final, overwrite=overwrite)
        old = Path(tempfile.mkdtemp(prefix=f".{final.name}.old-", dir=final.parent))
        os.replace(final, old / final.name)
        try:
            os.replace(built, final)
        except BaseException:
            os.replace(old / final.name, final)  # put the old dataset back before re-raising
            shutil.rmtree(old, ignore_errors=True)
            raise
        shutil.rmtree(old, ignore_errors=True)
    else:
        final.parent.mkdir(parents=True, exist_ok=True)
        os.replace(built, final)


def save_minari(
    demos: Demonstrations,
    *,
    dataset_id: str,
    folder: Path | None = None,
    root: Path | None = None,
    overwrite: bool = False,
) -> Path:
    """Write ``demos`` as the Minari dataset ``dataset_id``; returns the dataset folder.

    The folder is ``folder`` if given, else ``root / dataset_id`` (``root`` defaults to
    :func:`default_root`). The Gymnasium env ``demos.env_id`` gives the spaces when it is
    registered; otherwise unbounded spaces are inferred from the data.
    """
    minari = import_minari()
    if not is_dataset_id(dataset_id):
        raise ValueError(f"dataset id {dataset_id!r} is not of the form [namespace/]name-vN")
    trajs = check_trajectories(demos.trajectories)
    # absolute paths: Minari walks relative ones wrongly when measuring the dataset size
    base = Path(os.path.abspath(root or default_root()))
    final = Path(os.path.abspath(folder)) if folder is not None else base / dataset_id
    if folder is not None:
        base = final.parent
    _check_replaceable(final, overwrite=overwrite)
    base.mkdir(parents=True, exist_ok=True)
    tmp_root = Path(tempfile.mkdtemp(prefix=".irlkit-tmp-", dir=base))
    try:
        if _registered(demos.env_id):
            space_kwargs: dict[str, Any] = {"env": demos.env_id}
        else:
            obs_space, act_space = _infer_spaces(trajs)
            space_kwargs = {"observation_space": obs_space, "action_space": act_space}
        with _datasets_path(tmp_root), warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # author/permalink/eval_env not given
            dataset = minari.create_dataset_from_buffers(
                dataset_id,
                _buffers(trajs),
                algorithm_name=str(demos.metadata.get("source", "irlkit")),
                description=str(demos.metadata.get("description", "Demonstrations from irlkit")),
                **space_kwargs,
            )
            storage = dataset.storage
            storage.update_metadata(
                {
                    "irlkit": {
                        "format": FORMAT,
                        "env_id": demos.env_id,
                        "metadata": demos.metadata,
                        "has_rewards": trajs[0].rewards is not None,
                    }
                }
            )
            storage.update_episode_metadata(
                [{"irlkit_metadata": json.dumps(t.metadata, sort_keys=True)} for t in trajs],
                range(len(trajs)),
            )
        if folder is None:
            _copy_namespace_files(tmp_root, base)
        _swap_into_place(tmp_root / dataset_id, final, overwrite=overwrite)
    finally:
        shutil.rmtree(tmp_root, ignore_errors=True)
    return final


def _copy_namespace_files(tmp_root: Path, root: Path) -> None:
    """Carry Minari's ``namespace_metadata.json`` files over where the final root lacks them."""
    for src in tmp_root.rglob("namespace_metadata.json"):
        dst = root / src.relative_to(tmp_root)
        if not dst.exists():
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, dst)


#: Bound on the size of a dataset's ``metadata.json``.
METADATA_MAX_BYTES = 16 << 20


def _check_metadata(path: Path) -> None:
    """Read ``metadata.json`` before Minari does: Minari makes the env its ``env_spec`` names
    (importing the module of its ``entry_point``) when the spaces are missing, so that case, and
    an env id with a module part, are refused."""
    try:
        if path.stat().st_size > METADATA_MAX_BYTES:
            raise DatasetError(f"{path}: over {METADATA_MAX_BYTES} bytes; not a dataset's metadata")
        meta = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DatasetError(f"{path}: missing (a Minari dataset's metadata)") from None
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise DatasetError(
            f"{path}: not a readable Minari dataset (its metadata is not JSON: {exc})"
        ) from None
    if not isinstance(meta, dict):
        raise DatasetError(f"{path}: must hold a JSON object")
    missing = [k for k in ("observation_space", "action_space") if k not in meta]
    if missing:
        raise DatasetError(
            f"{path}: lacks {missing}; Minari would build them by making the env of "
            "'env_spec', and irlkit never makes envs named in data files"
        )
    spec = meta.get("env_spec")
    env_id = None
    if isinstance(spec, str):
        try:
            parsed = json.loads(spec)
        except (ValueError, RecursionError) as exc:
            raise DatasetError(f"{path}: field 'env_spec' is not valid JSON ({exc})") from None
        env_id = parsed.get("id") if isinstance(parsed, dict) else None
    irlkit_extra = meta.get("irlkit")
    ids = [env_id, irlkit_extra.get("env_id") if isinstance(irlkit_extra, dict) else None]
    for value in ids:
        if value is not None and (not isinstance(value, str) or ":" in value):
            raise DatasetError(
                f"{path}: env id {value!r} names a Python module (or is not text); irlkit "
                "never imports modules named in data files"
            )


def load_minari(
    *, dataset_id: str | None = None, folder: Path | None = None, root: Path | None = None
) -> Demonstrations:
    """Read a Minari dataset: by ``dataset_id`` (under ``root``, default Minari's) or ``folder``.

    Raises ``FileNotFoundError`` when there is no dataset there and `DatasetError` naming the file
    when it cannot be read or holds something irlkit cannot represent. The HDF5 file is first read
    in a child process (`irlkit.data._hdf5_probe.probe_hdf5`, killed after ``PROBE_SECONDS``), so
    a damaged file that would hang or crash libhdf5 gives a `DatasetError` instead.
    """
    minari = import_minari()
    if folder is None:
        if dataset_id is None:
            raise ValueError("give a dataset_id or a folder")
        folder = Path(root or default_root()) / dataset_id
    folder = Path(os.path.abspath(folder))
    data_file = Path(folder) / "data" / "main_data.hdf5"
    if not data_file.is_file():
        raise FileNotFoundError(f"{folder}: no Minari dataset (missing {data_file})")
    _check_metadata(folder / "data" / "metadata.json")
    # A damaged HDF5 file can hang libhdf5 in C code: read it first in a child with a time limit.
    probe_hdf5(data_file)
    try:
        if dataset_id is not None and root is None:
            dataset = minari.load_dataset(dataset_id)
        else:
            dataset = minari.MinariDataset(Path(folder) / "data")
        storage = dataset.storage
        extra = storage.metadata.get("irlkit") or {}
        episodes = list(dataset.iterate_episodes())
        episode_meta = list(storage.get_episode_metadata(range(len(episodes))))
    except DatasetError:
        raise
    except Exception as exc:  # h5py OSError, KeyError, JSON errors, Minari's own assertions
        raise DatasetError(f"{data_file}: not a readable Minari dataset ({exc})") from exc
    if not episodes:
        raise DatasetError(f"{data_file}: the dataset holds no episodes")
    if not isinstance(extra, dict):
        raise DatasetError(f"{data_file}: metadata field 'irlkit' must be a JSON object")
    has_rewards = bool(extra.get("has_rewards", True))
    space = dataset.action_space
    action_space = space if isinstance(space, gym.spaces.Discrete | gym.spaces.Box) else None
    trajs = []
    for i, (ep, meta) in enumerate(zip(episodes, episode_meta, strict=True)):
        if not isinstance(ep.observations, np.ndarray) or not isinstance(ep.actions, np.ndarray):
            raise DatasetError(
                f"{data_file}: episode {i}: observations and actions must be arrays "
                "(Dict/Tuple spaces are not supported)"
            )
        ends = np.asarray(ep.terminations, dtype=bool) | np.asarray(ep.truncations, dtype=bool)
        if len(ends) and ends[:-1].any():
            raise DatasetError(f"{data_file}: episode {i} ends before its last step")
        try:
            traj_meta = json.loads(meta.get("irlkit_metadata", "{}"))
            terminated = bool(ep.terminations[-1]) if len(ep.terminations) else False
            # Gymnasium may report both on the same step; the terminal state is what counts.
            truncated = bool(ep.truncations[-1]) and not terminated if len(ep) else False
            trajs.append(
                Trajectory(
                    observations=ep.observations,
                    actions=ep.actions,
                    rewards=np.asarray(ep.rewards, dtype=np.float64) if has_rewards else None,
                    terminated=terminated,
                    truncated=truncated,
                    metadata=traj_meta,
                    action_space=action_space,
                )
            )
        except (ValueError, TypeError) as exc:
            raise DatasetError(f"{data_file}: episode {i}: {exc}") from exc
    env_id = extra.get("env_id")
    if env_id is None and dataset.env_spec is not None:
        env_id = dataset.env_spec.id
    if env_id is not None and (not isinstance(env_id, str) or ":" in env_id):
        raise DatasetError(
            f"{data_file}: env id {env_id!r} names a Python module (or is not text); irlkit "
            "never imports modules named in data files"
        )
    metadata = extra.get("metadata") or {}
    try:
        return Demonstrations(tuple(trajs), env_id=env_id, metadata=metadata)
    except ValueError as exc:
        raise DatasetError(f"{data_file}: {exc}") from None
