"""A bounded first read of an HDF5 file, in a child process.

A damaged HDF5 file can make libhdf5 loop forever inside C code (for example in
``H5HG__cache_heap_deserialize`` when a variable-length attribute points into a corrupt global
heap), where no Python signal can interrupt it. :func:`probe_hdf5` therefore first reads the file
in a child process (``python -m irlkit.data._hdf5_probe FILE``) that opens it with h5py and reads
every attribute value, every dataset header (shape, dtype, layout), every variable-length or
string dataset whole, and the first element of every other dataset. The child is killed after
:data:`PROBE_SECONDS`; a timeout or a crash of the child becomes a `DatasetError` naming the file.
Python exceptions in the child are ignored (the caller's own read reports them with its usual
message): the probe only guards against what the caller could not survive.

Starting the child costs about half a second (mostly importing h5py), so a file that passed is
remembered for the life of the process by its identity and state (device, inode, size, and
modification and change times in nanoseconds): loading the same unchanged file again is not
probed again, and any write to it (which moves its times) makes the next load probe it anew.
"""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

from irlkit.data.trajectory import DatasetError

__all__ = ["PROBE_SECONDS", "probe_hdf5"]

#: Time limit of the child that reads an HDF5 file first, in seconds.
PROBE_SECONDS = 5.0
#: How many passed files are remembered (the oldest is forgotten first).
_MAX_PASSED = 256
_passed: dict[tuple[Any, ...], None] = {}


def _identity(path: Path) -> tuple[Any, ...] | None:
    try:
        st = path.stat()
    except OSError:
        return None
    return (str(path.resolve()), st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns)


def probe_hdf5(path: Path, *, seconds: float = PROBE_SECONDS) -> None:
    """Read ``path`` in a child process killed after ``seconds``; `DatasetError` if it hangs or
    crashes (libhdf5 aborting or segfaulting on a damaged file). An unchanged file that passed
    before in this process is not read again (module docstring)."""
    key = _identity(path)
    if key is not None and key in _passed:
        return
    cmd = [sys.executable, "-m", "irlkit.data._hdf5_probe", str(path)]
    try:
        proc = subprocess.run(cmd, capture_output=True, timeout=seconds, check=False)
    except subprocess.TimeoutExpired:
        raise DatasetError(
            f"reading {path} did not finish within {seconds:g} s: the HDF5 file is damaged"
        ) from None
    if proc.returncode != 0:
        code = proc.returncode
        how = f"signal {signal.Signals(-code).name}" if code < 0 else f"exit code {code}"
        tail = proc.stderr.decode(errors="replace").strip().splitlines()[-1:]
        raise DatasetError(
            f"reading {path} crashed the reader ({how}"
            + (f": {tail[0]}" if tail else "")
            + "): the HDF5 file is damaged"
        )
    if key is not None:
        _passed[key] = None
        while len(_passed) > _MAX_PASSED:
            del _passed[next(iter(_passed))]


def _read(obj: Any) -> None:
    import h5py

    try:
        keys = list(obj.attrs)
    except Exception:
        keys = []
    for key in keys:
        try:
            obj.attrs[key]
        except Exception:
            pass
    if not isinstance(obj, h5py.Dataset):
        return
    try:
        dtype, shape = obj.dtype, obj.shape
        obj.chunks, obj.compression  # noqa: B018 - the header is the point
        if shape is None or 0 in shape:
            return
        if dtype.kind == "O" or h5py.check_vlen_dtype(dtype) is not None:
            obj[()]
        else:
            obj[(0,) * len(shape)]
    except Exception:
        pass


def _walk(path: str) -> None:
    import h5py

    try:
        f = h5py.File(path, "r")
    except Exception:
        return
    with f:
        objects: list[Any] = [f]
        try:
            f.visititems(lambda _name, obj: objects.append(obj))
        except Exception:
            pass
        for obj in objects:
            _read(obj)


if __name__ == "__main__":
    _walk(sys.argv[1])
