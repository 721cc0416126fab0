"""Run folders: ``runs/NAME-YYYYmmdd-HHMMSS`` (or ``--out``), built atomically."""

from __future__ import annotations

import dataclasses
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

import irlkit

__all__ = [
    "config_record",
    "default_run_dir",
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
