"""The bench's demonstrations saved for a peer (``irlkit bench --save-demos DIR``): the
folders :mod:`irlkit.bench.peers` describes, one per task, demonstrator, size and seed."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from irlkit._io import atomic_path, write_json
from irlkit.bench.cells import CellJob, _demonstrations, _demos_key, list_cells, load_task
from irlkit.bench.config import BenchConfig
from irlkit.bench.peers import (
    FORMAT,
    PEER_ENVS,
    coordinates,
    demos_key,
    peer_supported,
    task_arrays,
)
from irlkit.data.npz import save_npz
from irlkit.tasks import ContinuousTask, FiniteTask

__all__ = ["save_demonstrations"]


def save_demonstrations(config: BenchConfig, out: str | Path) -> list[Path]:
    """Write the demonstrations of every cell of ``config`` that a peer supports into
    ``out/KEY/`` (module docstring; a demonstrator that does not apply to a task, as in the
    bench, writes none); returns the folders written. ``ValueError`` when none is written."""

    out = Path(out)
    done: list[Path] = []
    for cell in list_cells(config):
        task = load_task(cell.task, config.planner_grid)
        folder = out / demos_key(cell)
        if not peer_supported(task) or folder in done:
            continue
        try:
            demos, _ = _demonstrations(_demos_key(CellJob.of(config, cell)))
        except ValueError:  # a demonstrator that does not apply to the task (human, finite)
            continue
        folder.mkdir(parents=True, exist_ok=True)
        save_npz(folder / "demos.npz", demos)
        with atomic_path(folder / "task.npz") as tmp, open(tmp, "wb") as fh:
            np.savez_compressed(fh, **task_arrays(task, demos))
        fixed = isinstance(task, ContinuousTask) and task.fixed_horizon
        write_json(
            folder / "cell.json",
            {
                "format": FORMAT,
                "cell": coordinates(cell),
                "kind": "finite" if isinstance(task, FiniteTask) else "continuous",
                "gym_id": PEER_ENVS.get(task.name),
                "gamma": task.mdp.gamma if isinstance(task, FiniteTask) else task.planner.gamma,
                "horizon": len(demos[0]) if isinstance(task, FiniteTask) else task.horizon,
                "fixed_horizon": fixed,
                "seed": config.seed,
            },
        )
        done.append(folder)
    if not done:
        raise ValueError(
            f"--save-demos: no task of {list(config.tasks)} is one a peer runs on (finite "
            f"tasks, {', '.join(PEER_ENVS)}) with demonstrations of {list(config.demonstrators)}"
        )
    return done
