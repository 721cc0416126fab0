"""Run folders: ``runs/NAME-YYYYmmdd-HHMMSS`` (or ``--out``), built atomically, and repeating a
run from its ``config.json``.

:data:`EXPERIMENTS` names each experiment's module and config class; they are imported when a run
is repeated, so this module sits above the experiments (it is not one of the utilities they use:
those are in :mod:`irlkit._run_folder`, re-exported here).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from irlkit._run_folder import TIMING_KEYS, config_record, default_run_dir, write_metrics

__all__ = [
    "EXPERIMENTS",
    "TIMING_KEYS",
    "config_record",
    "default_run_dir",
    "load_run_config",
    "repeat_run",
    "write_metrics",
]


#: The experiments a ``config.json`` can name: module and config class (``irlkit run --config``).
EXPERIMENTS: dict[str, tuple[str, str]] = {
    "mountaincar": ("irlkit.experiments.mountaincar", "MountainCarConfig"),
    "mountaincar-nr00": ("irlkit.experiments.mountaincar", "MountainCarNR00Config"),
    "acrobot": ("irlkit.experiments.acrobot", "AcrobotConfig"),
    "continuous-grid": ("irlkit.experiments.continuous_grid", "ContinuousGridConfig"),
    "gridworld": ("irlkit.experiments.gridworld", "GridworldConfig"),
    "gym": ("irlkit.experiments.gym", "GymConfig"),
    "mountaincar-demos": ("irlkit.experiments.demos", "DemoRunConfig"),
    "acrobot-demos": ("irlkit.experiments.demos", "DemoRunConfig"),
    "bench": ("irlkit.bench.runner", "BenchConfig"),
}


def load_run_config(path: str | Path) -> tuple[str, Any]:
    """``(experiment, config)`` from a run folder's ``config.json`` (or the folder itself).

    JSON lists become tuples where the config field is a tuple. ``ValueError`` naming the file
    and the field for an unknown experiment, an unknown or invalid field.
    """
    import importlib
    import json

    path = Path(path)
    if path.is_dir():
        path = path / "config.json"
    try:
        record = json.loads(path.read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: no such config file") from None
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(record, dict) or "experiment" not in record or "config" not in record:
        raise ValueError(f"{path}: needs the keys 'experiment' and 'config' (a run's config.json)")
    name = record["experiment"]
    if name not in EXPERIMENTS:
        raise ValueError(f"{path}: unknown experiment {name!r}; known: {sorted(EXPERIMENTS)}")
    module, cls_name = EXPERIMENTS[name]
    cls = getattr(importlib.import_module(module), cls_name)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    given = record["config"]
    if not isinstance(given, dict):
        raise ValueError(f"{path}: 'config' must be an object of fields")
    unknown = sorted(set(given) - set(fields))
    if unknown:
        raise ValueError(f"{path}: {name} has no field(s) {unknown}")
    kwargs = {
        k: tuple(v) if isinstance(v, list) and "tuple" in str(fields[k].type) else v
        for k, v in given.items()
    }
    try:
        return name, cls(**kwargs)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{path}: {exc}") from None


def repeat_run(path: str | Path, out: str | Path | None = None, *, progress: bool = False) -> Any:
    """Run again the experiment a ``config.json`` describes, into ``out`` (default a new
    ``runs/NAME-TIME``). Same config, same seed: the same ``metrics.json``, byte for byte."""
    import importlib
    import inspect

    name, config = load_run_config(path)
    module = importlib.import_module(EXPERIMENTS[name][0])
    target = Path(out) if out is not None else default_run_dir(name)
    if "progress" in inspect.signature(module.run).parameters:
        return module.run(config, target, progress=progress)
    return module.run(config, target)
