"""Run folders: ``runs/NAME-YYYYmmdd-HHMMSS`` (or ``--out``), and the files every run writes.

The experiments write their ``config.json`` and ``metrics.json`` with these; :mod:`irlkit.runs`,
which loads the experiments by name to repeat a run, re-exports them.
"""

from __future__ import annotations

import dataclasses
import platform
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

import irlkit
from irlkit._io import atomic_dir, write_json

#: Wall-clock keys of a run's metrics: written to ``timings.json``, not ``metrics.json``, so that
#: repeating a run (``irlkit run --config``) gives a byte-identical ``metrics.json``.
TIMING_KEYS = ("seconds", "stage_seconds")

__all__ = ["TIMING_KEYS", "config_record", "default_run_dir", "run_folder", "write_metrics"]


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
