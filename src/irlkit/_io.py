"""Atomic file output: everything irlkit writes goes to a temporary name and is renamed.

Files and folders get the permissions the process's umask gives a new file (``0666 & ~umask``,
folders ``0777 & ~umask``), as ``open`` and ``mkdir`` would, not the ``0600``/``0700`` of the
temporaries. File contents are fsynced before the rename and the folder after it, so a crash
leaves the old file or the new one, whole.

Replacing: ``overwrite`` replaces only what irlkit wrote. A folder is replaced only when it is
empty or is a run folder irlkit recognises (:func:`is_irlkit_folder`); never a plain file, a
symlink or a folder of someone else's. :func:`atomic_dir` builds a folder and swaps it in;
:func:`replacing_dir` does the same for a writer that creates the folder itself (an experiment's
``run(config, out)``), so that every command's ``--overwrite`` follows one rule.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import threading
import zipfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "NPZ_MAX_BYTES",
    "atomic_dir",
    "atomic_path",
    "atomic_write_bytes",
    "atomic_write_text",
    "check_free",
    "check_writable",
    "current_umask",
    "dir_mode",
    "file_mode",
    "is_irlkit_folder",
    "read_npz",
    "replacing_dir",
    "to_json",
    "write_json",
]


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"cannot write {type(obj).__name__} as JSON")


def to_json(obj: Any) -> str:
    """Deterministic JSON text (sorted keys, two-space indent, NaN written as ``null``)."""
    return json.dumps(_nan_to_none(obj), indent=2, sort_keys=True, default=_json_default) + "\n"


def _nan_to_none(obj: Any) -> Any:
    if isinstance(obj, float | np.floating) and not np.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _nan_to_none(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_nan_to_none(v) for v in obj]
    return obj


_UMASK_LOCK = threading.Lock()


def current_umask() -> int:
    """The process's umask (read by setting it and putting it back, under a lock)."""
    with _UMASK_LOCK:
        mask = os.umask(0o022)
        os.umask(mask)
    return mask


def file_mode() -> int:
    """The mode ``open`` gives a new file: ``0o666 & ~umask``."""
    return 0o666 & ~current_umask()


def dir_mode() -> int:
    """The mode ``mkdir`` gives a new folder: ``0o777 & ~umask``."""
    return 0o777 & ~current_umask()


def _fsync_dir(folder: Path) -> None:
    """Make a rename in ``folder`` durable (a no-op where folders cannot be opened)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _finish_file(path: Path) -> None:
    """Give a written temporary file the umask's mode and fsync its contents."""
    os.chmod(path, file_mode())
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fchmod(fh.fileno(), file_mode())
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    _fsync_dir(path.parent)
    return path


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write UTF-8 ``text`` atomically (see :func:`atomic_write_bytes`)."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def write_json(path: str | os.PathLike[str], obj: Any) -> Path:
    """Write ``obj`` as deterministic JSON, atomically."""
    return atomic_write_text(path, to_json(obj))


@contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is renamed to ``path``.

    For writers that want a file name (``np.savez``, ``savefig``, HDF5). The temporary keeps the
    final suffix so that libraries choosing a format by suffix pick the right one.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        _finish_file(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _fsync_dir(path.parent)


#: What irlkit writes in a run folder's ``config.json``: one of these keys (or values) marks it.
_RUN_MARKERS = ("irlkit_version",)


def is_irlkit_folder(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` is a folder irlkit may replace: empty, or a run folder it wrote.

    A run folder irlkit wrote holds a ``config.json`` object with ``irlkit_version`` (the
    experiments), ``"command": "activity"`` (activity runs) or a ``format`` starting with
    ``irlkit`` (cloned policies). Symlinks and plain files never count.
    """
    path = Path(path)
    if path.is_symlink() or not path.is_dir():
        return False
    try:
        if not any(path.iterdir()):
            return True
        cfg_file = path / "config.json"
        if not cfg_file.is_file() or cfg_file.stat().st_size > 1_000_000:
            return False
        cfg = json.loads(cfg_file.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return False
    if not isinstance(cfg, dict):
        return False
    fmt = cfg.get("format")
    return (
        any(k in cfg for k in _RUN_MARKERS)
        or cfg.get("command") == "activity"
        or (isinstance(fmt, str) and fmt.startswith("irlkit"))
    )


def check_free(
    path: str | os.PathLike[str] | None,
    *,
    overwrite: bool = False,
    replaceable: Callable[[Path], bool] = is_irlkit_folder,
    what: str = "a run folder irlkit wrote",
    flag: str = "--out",
) -> None:
    """Refuse an existing output *before* the work that would fill it (``None`` passes).

    Without ``overwrite`` anything at ``path`` is refused; with it, only what ``replaceable``
    recognises (default: :func:`is_irlkit_folder`). Also refuses a ``path`` whose nearest
    existing parent cannot be written, naming that folder. :func:`atomic_dir` checks again
    when it writes; this check saves a long run whose results could not be written.
    """
    if path is None:
        return
    path = Path(path)
    if _exists(path):
        if not overwrite:
            raise FileExistsError(
                f"{flag} {path} exists; choose another {flag}, remove it or pass --overwrite"
            )
        if not replaceable(path):
            raise FileExistsError(
                f"{flag} {path} exists and is not {what}; --overwrite replaces only that, "
                "so remove it yourself or choose another " + flag
            )
    check_writable(path, flag=flag)


def check_writable(path: str | os.PathLike[str], *, flag: str = "--out") -> None:
    """Refuse ``path`` when the folder it would be created in cannot be written to."""
    parent = Path(os.path.abspath(path)).parent
    while not _exists(parent) and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise NotADirectoryError(f"{flag} {path}: {parent} is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise PermissionError(f"{flag} {path}: cannot write in {parent} (permission denied)")


@contextmanager
def atomic_dir(
    path: str | os.PathLike[str],
    *,
    overwrite: bool = False,
    replaceable: Callable[[Path], bool] = is_irlkit_folder,
) -> Iterator[Path]:
    """Build a folder under a temporary name and rename it to ``path`` when the block succeeds.

    A crash leaves only a hidden ``.NAME.*.tmp`` folder, never a half-written ``path``. With
    ``overwrite``, an existing ``path`` is first renamed aside (``.NAME.*.old``), the new folder
    renamed into place, and only then the old one deleted, so a crash in between keeps the old
    folder. Without ``overwrite`` an existing ``path`` is an error, checked before the block and
    again before the rename, and nothing already there is ever deleted. With it, only a folder
    ``replaceable`` accepts (default :func:`is_irlkit_folder`) is replaced.
    """
    path = Path(path)
    check_free(path, overwrite=overwrite, replaceable=replaceable)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
    try:
        os.chmod(tmp, dir_mode())
        yield tmp
        _fsync_dir(tmp)
        _swap_into_place(tmp, path, overwrite=overwrite, replaceable=replaceable)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _swap_into_place(
    built: Path, path: Path, *, overwrite: bool, replaceable: Callable[[Path], bool]
) -> None:
    """Rename the finished folder ``built`` to ``path``, replacing an old one atomically.

    The old ``path`` (only when ``overwrite`` and ``replaceable`` accepts it) is renamed aside
    first, ``built`` renamed into place, and only then the old one deleted: a crash in between
    leaves the old folder (or its hidden ``.NAME.*.old`` copy), never neither.
    """
    aside: Path | None = None
    if _exists(path):
        if not overwrite:
            raise FileExistsError(f"{path} appeared while it was being written; left as is")
        if not replaceable(path):
            raise FileExistsError(f"{path} appeared and is not irlkit's; left as is")
        aside = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".old", dir=path.parent))
        os.rmdir(aside)  # only the unique name is wanted
        os.rename(path, aside)
    try:
        os.replace(built, path)
    except BaseException:
        if aside is not None:
            os.rename(aside, path)  # put the old folder back
        raise
    _fsync_dir(path.parent)
    if aside is not None:
        if aside.is_dir() and not aside.is_symlink():
            shutil.rmtree(aside)
        else:
            aside.unlink()


@contextmanager
def replacing_dir(
    path: str | os.PathLike[str],
    *,
    overwrite: bool = False,
    replaceable: Callable[[Path], bool] = is_irlkit_folder,
    flag: str = "--out",
) -> Iterator[Path]:
    """Yield a fresh path, named like ``path``, for a writer that creates its run folder there.

    For a writer that builds the folder itself (an experiment's ``run(config, out)``, which
    refuses an existing ``out``): the yielded path is ``.NAME.*.tmp/NAME`` beside ``path`` and
    does not exist yet. When the block succeeds the folder written there replaces ``path`` as
    :func:`atomic_dir` does (the old folder kept until the new one is in place); when it fails
    nothing at ``path`` is touched. ``path`` is checked first (:func:`check_free`): without
    ``overwrite`` anything there is refused, with it only what ``replaceable`` recognises.
    """
    path = Path(path)
    check_free(path, overwrite=overwrite, replaceable=replaceable, flag=flag)
    path.parent.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
    try:
        built = stage / path.name
        yield built
        if not built.is_dir() or built.is_symlink():
            raise FileNotFoundError(f"{path}: the run wrote no folder; nothing was replaced")
        _swap_into_place(built, path, overwrite=overwrite, replaceable=replaceable)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


#: Default bound on the arrays of one npz file read by :func:`read_npz` (1 GiB).
NPZ_MAX_BYTES = 1 << 30
#: Bound on the number of arrays in one npz file.
NPZ_MAX_ARRAYS = 10_000


def read_npz(
    path: str | os.PathLike[str],
    *,
    max_bytes: int = NPZ_MAX_BYTES,
    error: type[Exception] = ValueError,
    skip: tuple[str, ...] = (),
) -> dict[str, NDArray[Any]]:
    """Every array of the npz file ``path``, read without pickle and within ``max_bytes``.

    Each array's header is read first and its size checked against the bytes the archive
    declares for it and against ``max_bytes`` (summed over the arrays), so a small file cannot
    make irlkit allocate more. Anything that is not an archive of plain ``.npy`` arrays (random
    bytes, a truncated download, a pickled object array, an array of objects) raises ``error``
    naming the file and the array; ``FileNotFoundError`` when there is no file. Arrays named in
    ``skip`` are left unread (e.g. imitation's pickled ``infos``).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    with open(path, "rb") as fh:
        magic = fh.read(6)
    if magic == b"\x93NUMPY":
        raise error(f"{path}: holds a single array (.npy), not an npz archive of named arrays")
    try:
        zf = zipfile.ZipFile(path)
    except Exception as exc:  # BadZipFile, EOFError, NotImplementedError (zip version), ...
        raise error(
            f"{path}: not a readable npz file (a zip archive of .npy arrays): {exc}"
        ) from None
    with zf:
        try:
            infos = zf.infolist()
        except Exception as exc:  # a damaged central directory
            raise error(f"{path}: damaged npz archive ({type(exc).__name__}: {exc})") from None
        if len(infos) > NPZ_MAX_ARRAYS:
            raise error(f"{path}: holds {len(infos)} members; at most {NPZ_MAX_ARRAYS} are read")
        declared = sum(
            int(i.file_size) for i in infos if i.filename.removesuffix(".npy") not in skip
        )
        if declared > max_bytes:
            raise error(
                f"{path}: its arrays take {declared} bytes uncompressed, over the limit of "
                f"{max_bytes} bytes"
            )
        arrays: dict[str, NDArray[Any]] = {}
        for info in infos:
            name = info.filename
            key = name[:-4] if name.endswith(".npy") else name
            if key in skip:
                continue
            if key in arrays:
                raise error(f"{path}: key {key!r} appears twice")
            arrays[key] = _read_member(zf, info, key, path, error)
    return arrays


def _read_member(
    zf: zipfile.ZipFile, info: zipfile.ZipInfo, key: str, path: Path, error: type[Exception]
) -> NDArray[Any]:
    fmt = np.lib.format
    try:
        with zf.open(info) as fh:
            version = fmt.read_magic(fh)
            if version == (1, 0):
                shape, _fortran, dtype = fmt.read_array_header_1_0(fh)
            elif version == (2, 0):
                shape, _fortran, dtype = fmt.read_array_header_2_0(fh)
            else:
                raise ValueError(f"unsupported .npy format version {version}")
            header_len = fh.tell()
    except Exception as exc:  # not an .npy member, a damaged header, a bad CRC
        raise error(
            f"{path}: key {key!r} is not a readable .npy array ({type(exc).__name__}: {exc})"
        ) from None
    if dtype.hasobject:
        raise error(
            f"{path}: key {key!r} holds Python objects that need pickle to load; irlkit never "
            "unpickles data files"
        )
    count = 1
    for n in shape:
        count *= int(n)
    nbytes = count * dtype.itemsize
    if nbytes > int(info.file_size) - header_len:
        raise error(
            f"{path}: key {key!r} claims shape {shape} ({nbytes} bytes) but the archive holds "
            f"{int(info.file_size) - header_len} bytes for it (truncated or damaged)"
        )
    try:
        with zf.open(info) as fh:
            array = fmt.read_array(fh, allow_pickle=False)
    except Exception as exc:  # zlib.error, BadZipFile (CRC), EOFError from a damaged member
        raise error(f"{path}: key {key!r} is damaged ({type(exc).__name__}: {exc})") from None
    return np.asarray(array)


def _exists(path: Path) -> bool:
    return path.exists() or path.is_symlink()
