"""Run folders: ``runs/NAME-YYYYmmdd-HHMMSS`` (or ``--out``), and the files every run writes.

The experiments write their ``config.json`` and ``metrics.json`` with these; :mod:`irlkit.runs`,
which loads the experiments by name to repeat a run, re-exports them.

Replacing a run folder (``--overwrite``) replaces only what irlkit wrote: the command line's
runs (:func:`replacing_run`) list the files they wrote in :data:`MANIFEST`, and a folder holding
any other file (a ``my_notes.txt`` the user put there) is refused with its names
(:func:`foreign_files`). A run folder without a manifest (written before it, or by the library)
is irlkit's only when every file has a name irlkit's runs write (:data:`OWN_NAMES`).
"""

from __future__ import annotations

import dataclasses
import fnmatch
import json
import os
import platform
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

import irlkit
from irlkit._io import atomic_dir, check_free, is_irlkit_folder, replacing_dir, write_json

#: Wall-clock keys of a run's metrics: written to ``timings.json``, not ``metrics.json``, so that
#: repeating a run (``irlkit run --config``) gives a byte-identical ``metrics.json``.
TIMING_KEYS = ("seconds", "stage_seconds")

#: The list of the files a command-line run wrote, inside its run folder.
MANIFEST = ".irlkit-files.json"
#: The names (relative paths, glob patterns) of the files irlkit's run folders hold: what a run
#: folder without a manifest may hold and still be replaced.
OWN_NAMES = (
    "config.json",
    "metrics.json",
    "timings.json",
    "report.md",
    "figures/*.png",
    "*/metrics.json",
    "*/figures/*.png",
    "weights.npz",  # a cloned policy's (irlkit clone)
    MANIFEST,
)
#: How many foreign names a refusal lists.
_SHOWN = 5

__all__ = [
    "MANIFEST",
    "OWN_NAMES",
    "TIMING_KEYS",
    "check_replaceable",
    "config_record",
    "default_run_dir",
    "foreign_files",
    "replacing_run",
    "run_folder",
    "write_manifest",
    "write_metrics",
]


def default_run_dir(name: str, root: str | Path = "runs") -> Path:
    """``runs/NAME-YYYYmmdd-HHMMSS`` in the current folder."""
    return Path(root) / f"{name}-{time.strftime('%Y%m%d-%H%M%S')}"


def config_record(config: Any, *, experiment: str) -> dict[str, Any]:
    """What ``config.json`` holds: the experiment's config fields, its name and the versions."""
    if dataclasses.is_dataclass(config) and not isinstance(config, type):
        fields = dataclasses.asdict(config)
    else:
        fields = dict(config)
    return {
        "experiment": experiment,
        "config": fields,
        "irlkit_version": irlkit.__version__,
        "numpy_version": np.__version__,
        "python_version": platform.python_version(),
    }


def write_metrics(folder: str | Path, metrics: dict[str, Any]) -> Path:
    """``folder/metrics.json`` (everything but the wall-clock times) and ``folder/timings.json``
    (the :data:`TIMING_KEYS` present). Returns the metrics file."""
    folder = Path(folder)
    timings = {k: metrics[k] for k in TIMING_KEYS if k in metrics}
    if timings:
        write_json(folder / "timings.json", timings)
    return write_json(
        folder / "metrics.json", {k: v for k, v in metrics.items() if k not in TIMING_KEYS}
    )


@contextmanager
def run_folder(
    out: str | Path, config: Any, *, experiment: str, metrics: dict[str, Any]
) -> Iterator[Path]:
    """Build the run folder ``out`` atomically: ``config.json``, ``metrics.json`` (and
    ``timings.json``) and an empty ``figures/`` are written into a temporary folder, which is
    yielded for the figures and the report and renamed to ``out`` when the block ends."""
    with atomic_dir(out) as tmp:
        write_json(tmp / "config.json", config_record(config, experiment=experiment))
        write_metrics(tmp, metrics)
        (tmp / "figures").mkdir()
        yield tmp


def _files(folder: Path) -> list[str]:
    """Every file (and symlink) under ``folder``, as sorted POSIX paths relative to it."""
    found: list[str] = []
    for root, dirs, names in os.walk(folder):
        base = Path(root)
        for name in names + [d for d in dirs if (base / d).is_symlink()]:
            found.append((base / name).relative_to(folder).as_posix())
    return sorted(found)


def write_manifest(folder: str | Path) -> Path:
    """``folder/MANIFEST``: the files irlkit wrote in the run folder ``folder``."""
    folder = Path(folder)
    return write_json(folder / MANIFEST, {"files": [f for f in _files(folder) if f != MANIFEST]})


def _manifest(folder: Path) -> set[str] | None:
    try:
        data = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    files = data.get("files") if isinstance(data, dict) else None
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        return None
    return {*files, MANIFEST}


def foreign_files(folder: str | Path) -> list[str]:
    """The files in the run folder ``folder`` that irlkit did not write (see the module doc)."""
    folder = Path(folder)
    listed = _manifest(folder)
    files = _files(folder)
    if listed is not None:
        return [f for f in files if f not in listed or (folder / f).is_symlink()]
    return [
        f
        for f in files
        if (folder / f).is_symlink() or not any(fnmatch.fnmatchcase(f, p) for p in OWN_NAMES)
    ]


def replaceable_run(folder: Path) -> bool:
    """Whether ``--overwrite`` may replace ``folder``: a run folder irlkit wrote, holding
    nothing else."""
    return _is_run(folder) and not foreign_files(folder)


def _is_run(folder: Path) -> bool:
    return is_irlkit_folder(folder) or (
        folder.is_dir() and not folder.is_symlink() and _manifest(folder) is not None
    )


def check_replaceable(out: str | Path, *, overwrite: bool, flag: str = "--out") -> None:
    """Before any work: refuse ``out`` as :func:`irlkit._io.check_free` does, and, with
    ``overwrite``, a run folder holding files irlkit did not write, naming them."""
    out = Path(out)
    if overwrite and _is_run(out):
        theirs = foreign_files(out)
        if theirs:
            shown = ", ".join(theirs[:_SHOWN]) + (
                f" and {len(theirs) - _SHOWN} more" if len(theirs) > _SHOWN else ""
            )
            raise FileExistsError(
                f"{flag} {out} holds files irlkit did not write ({shown}); --overwrite replaces "
                f"only a run folder irlkit wrote: move them out or choose another {flag}"
            )
    check_free(out, overwrite=overwrite, replaceable=replaceable_run, flag=flag)


@contextmanager
def replacing_run(out: str | Path, *, overwrite: bool, flag: str = "--out") -> Iterator[Path]:
    """:func:`irlkit._io.replacing_dir` for a command-line run: ``out`` checked first
    (:func:`check_replaceable`), and the manifest written into the finished folder before it
    replaces ``out``."""
    check_replaceable(out, overwrite=overwrite, flag=flag)
    made = []  # the folders above out that the run creates: removed again if it fails
    parent = Path(os.path.abspath(out)).parent
    while not parent.exists() and parent != parent.parent:
        made.append(parent)
        parent = parent.parent
    try:
        with replacing_dir(
            out, overwrite=overwrite, replaceable=replaceable_run, flag=flag
        ) as stage:
            yield stage
            if stage.is_dir() and not stage.is_symlink():
                write_manifest(stage)
    except BaseException:
        for folder in made:  # the deepest first; one holding anything stays
            try:
                folder.rmdir()
            except OSError:
                break
        raise
