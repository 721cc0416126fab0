"""One cell of the bench, run anywhere: :func:`run_cell` (a worker process, a Ray task or this
process) fits one method and judges its reward.

The task, its judge (starts, planner, nulls) and the demonstrations are built once per process
and reused by the cells that share them (:func:`functools.lru_cache`); each is a function of the
config and the cell's coordinates alone, so a cell's metrics do not depend on where it ran or
what ran there before.
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import lru_cache
from typing import Any

import numpy as np

from irlkit.bench.config import BenchConfig, Cell, derived_seed, is_file
from irlkit.tasks import ContinuousTask, FiniteTask

__all__ = ["CellJob", "list_cells", "load_task", "run_cell", "task_facts"]

Task = ContinuousTask | FiniteTask


@dataclass(frozen=True)
class CellJob:
    """What a worker needs to run a cell: the cell and the config's judging settings."""

    cell: Cell
    n_starts: int
    n_random: int
    n_boot: int
    planner_grid: int | None
    seed: int
    peers: str | None = None
    fit_grid: int | None = None

    @classmethod
    def of(cls, config: BenchConfig, cell: Cell) -> CellJob:
        c = config
        return cls(
            cell, c.n_starts, c.n_random, c.n_boot, c.planner_grid, c.seed, c.peers, c.fit_grid
        )


def _resolve(name: str) -> Task:
    if ":" in name:  # a task of the user's own: module:attribute (a task or a function)
        module, _, attr = name.partition(":")
        try:
            obj = getattr(importlib.import_module(module), attr)
        except (ImportError, AttributeError) as exc:
            raise ValueError(
                f"task {name!r}: cannot import {attr!r} from {module!r} ({exc})"
            ) from None
        task = obj if isinstance(obj, ContinuousTask | FiniteTask) else obj()
        if not isinstance(task, ContinuousTask | FiniteTask):
            raise ValueError(f"task {name!r} is a {type(task).__name__}, not a task")
        return task
    from irlkit.tasks import get_task

    return get_task(name)


@lru_cache(maxsize=16)
def load_task(name: str, planner_grid: int | None = None) -> Task:
    """The task ``name`` (its planner's grid replaced by ``planner_grid`` nodes per dimension)."""
    task = _resolve(name)
    if planner_grid is not None and isinstance(task, ContinuousTask):
        shape = (int(planner_grid),) * len(task.planner.grid_shape)
        task = replace(task, planner=replace(task.planner, grid_shape=shape))
    return task


def list_cells(config: BenchConfig) -> list[Cell]:
    """Every cell of ``config`` in the table's order; a method runs on the tasks of its kind."""
    from irlkit.bench.methods import methods_for

    out = []
    for name in config.tasks:
        allowed = methods_for(load_task(name, config.planner_grid))
        for dem in config.demonstrators:
            for size in config.sizes:
                for seed in config.seeds:
                    out += [Cell(name, dem, size, seed, m) for m in config.methods if m in allowed]
    return _with_peers(config, out)


def _with_peers(config: BenchConfig, cells: list[Cell]) -> list[Cell]:
    """``cells`` and, with ``config.peers``, the peers' cells of the same coordinates, each
    after the last irlkit cell of its coordinates (:func:`irlkit.bench.peers.peer_cells`)."""
    if config.peers is None:
        return cells
    from irlkit.bench.peers import demos_key, peer_cells

    peers = peer_cells(config, cells, lambda name: load_task(name, config.planner_grid))
    out: list[Cell] = []
    for i, c in enumerate(cells):
        out.append(c)
        if i + 1 == len(cells) or demos_key(cells[i + 1]) != demos_key(c):
            out += [p for p in peers if demos_key(p) == demos_key(c)]
    return out


@lru_cache(maxsize=8)
def _judge(job: CellJob) -> Any:
    from irlkit.bench.judge import make_judge

    task = load_task(job.cell.task, job.planner_grid)
    seed = derived_seed(job.seed, "judge", job.cell.task)
    if isinstance(task, FiniteTask):
        return make_judge(task, n_random=job.n_random, seed=seed)
    return make_judge(
        task, n_random=job.n_random, seed=seed, n_starts=job.n_starts, n_boot=job.n_boot
    )


def _judge_key(job: CellJob) -> CellJob:
    """The judge depends on the task and the judging settings, not on the rest of the cell."""
    return replace(job, cell=Cell(job.cell.task, "", 0, 0, ""))


@lru_cache(maxsize=8)
def _demonstrations(job: CellJob) -> tuple[Any, Any]:
    """``(demonstrations, clone)`` of the cell's demonstrator, size and seed."""
    from irlkit.bench.methods import clone
    from irlkit.tasks import demonstrate

    c = job.cell
    task = load_task(c.task, job.planner_grid)
    seed = derived_seed(job.seed, "demonstrations", c.task, c.demonstrator, c.n_episodes, c.seed)
    if is_file(c.demonstrator):
        demos = _file_demonstrations(task, c.demonstrator[len("file:") :], c.n_episodes)
    else:
        demos = demonstrate(task, c.demonstrator, c.n_episodes, seed)
    return demos, clone(task, demos, derived_seed(seed, "clone"))


def _file_demonstrations(task: Task, path: str, n_episodes: int) -> Any:
    """The first ``n_episodes`` episodes of the demonstrations file ``path`` (all of them if it
    has fewer), refused (``ValueError``) when they are of another env than the task's; their
    rewards become the task's true reward on the states they visited (a file records its env's
    own)."""
    from irlkit.data import Demonstrations, load_demonstrations

    if not isinstance(task, ContinuousTask):
        raise ValueError(f"task {task.name!r} is finite: a demonstrations file is of a batched env")
    demos = load_demonstrations(path)
    gym_id = task.env.gym_id
    if demos.env_id is not None and gym_id is not None and demos.env_id != gym_id:
        raise ValueError(
            f"{path} holds {demos.env_id} demonstrations; task {task.name!r} is on {gym_id}"
        )
    trajs = []
    for t in list(demos.trajectories)[:n_episodes]:
        states = task.env.obs_to_state(np.asarray(t.observations[:-1], dtype=np.float64))
        trajs.append(replace(t, rewards=np.asarray(task.true_reward(states), dtype=np.float64)))
    return Demonstrations(tuple(trajs), env_id=demos.env_id, metadata=demos.metadata)


def _demos_key(job: CellJob) -> CellJob:
    c = job.cell
    return replace(job, cell=Cell(c.task, c.demonstrator, c.n_episodes, c.seed, ""))


def task_facts(
    config: BenchConfig, name: str, cells: Sequence[dict[str, Any]] = ()
) -> dict[str, Any]:
    """A task's kind, description, whether its truth is in the basis, and its references (the
    optimum's and the constant null's true return, and how far apart they are).

    The references are read from a judged cell of the task among ``cells`` where there is one
    (its worker's judge: the same numbers, as a cell's metrics do not depend on where it ran);
    else the task's judge is built here (on Acrobot, minutes of planning)."""
    task = load_task(name, config.planner_grid)
    judged = next(
        (c["judgement"] for c in cells if c.get("task") == name and c.get("status") == "ok"),
        None,
    )
    if judged is None:
        job = CellJob.of(config, Cell(name, "", 0, 0, ""))
        with _blas().limit(limits=1, user_api="blas"):
            judged = _judge(job).judge(task.true_reward, epic=False).to_dict()
    scores, moved = judged["scores"], judged["transfer"]
    opt, const = scores["optimum"]["mean_return"], scores["constant"]["mean_return"]
    t_opt = moved["optimum"]["mean_return"] if moved else None
    t_const = moved["constant"]["mean_return"] if moved else None
    return {
        "kind": judged["kind"],
        "description": task.description,
        "truth_in_basis": task.truth_in_basis,
        "optimum_return": opt,
        "constant_return": const,
        "separation": (opt - const) / abs(opt) if opt != 0 else None,
        "transfer_optimum_return": t_opt,
        "transfer_constant_return": t_const,
        "transfer_separation": (t_opt - t_const) / abs(t_opt) if t_opt else None,
    }


def _demo_facts(demos: Any) -> dict[str, Any]:
    """The demonstrations' own undiscounted true return (they record the task's true reward as
    their rewards; from their own starts, not the judge's) and length."""
    returns = [float(np.sum(t.rewards)) for t in demos if t.rewards is not None]
    return {
        "n_episodes": len(demos),
        "mean_true_return": float(np.mean(returns)) if returns else None,
        "mean_length": float(np.mean([len(t) for t in demos])),
    }


@lru_cache(maxsize=1)
def _blas() -> Any:
    """One threadpoolctl controller for the process (creating one inspects every library)."""
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


def run_cell(job: CellJob) -> dict[str, Any]:
    """Fit the cell's method and judge its reward: the cell's metrics (``status`` ``ok``;
    ``failed`` and the error where the method could not fit; ``no-demonstrations`` where the
    demonstrator does not apply to the task; ``seconds`` holds the wall times of its stages and
    ``cpu``, the CPU seconds of the whole cell, which a busy machine does not inflate).

    BLAS runs one thread inside a cell: its sums' order, and so their last bits (EPIC's), would
    otherwise depend on the threads of the process the cell runs in (Ray gives its tasks one).
    """
    cpu = time.process_time()
    with _blas().limit(limits=1, user_api="blas"):
        out = _run_cell(job)
    out["seconds"]["cpu"] = time.process_time() - cpu  # this process's threads, for estimates
    return out


def _run_cell(job: CellJob) -> dict[str, Any]:
    from irlkit.bench.methods import fit

    c = job.cell
    out: dict[str, Any] = {"cell": c.key, **c.__dict__}
    t0 = time.perf_counter()
    judge = _judge(_judge_key(job))
    t1 = time.perf_counter()
    try:
        demos, cloned = _demonstrations(_demos_key(job))
    except ValueError as exc:  # a demonstrator that does not apply to the task (human, finite)
        out.update(status="no-demonstrations", error=f"{type(exc).__name__}: {exc}")
        out["seconds"] = {"judge_setup": t1 - t0}
        return out
    t2 = time.perf_counter()
    task = load_task(c.task, job.planner_grid)
    plans = getattr(judge, "plans", None)
    out["demonstrations"] = _demo_facts(demos)
    if c.method.startswith("peer-"):  # a peer's file: judged, not fitted
        from irlkit.bench.peers import run_peer_cell

        out.update(run_peer_cell(job, task, judge, cloned))
        peer_fit = float(out["peer"]["fit_seconds"])
        times = {"demonstrations": t2 - t1, "fit": peer_fit, "judge": time.perf_counter() - t2}
        out["seconds"] = {"judge_setup": t1 - t0, **times}
        return out
    try:
        seed = derived_seed(job.seed, "fit", c.key)
        reward = fit(c.method, task, demos, seed, plans=plans, fit_grid=job.fit_grid)
    except Exception as exc:  # a method that cannot fit is a result: say so
        out.update(status="failed", error=f"{type(exc).__name__}: {exc}")
        out["seconds"] = {"judge_setup": t1 - t0, "demonstrations": t2 - t1}
        return out
    t3 = time.perf_counter()
    out.update(status="ok", error=None, judgement=judge.judge(reward, cloned).to_dict())
    if c.method == "lp" and isinstance(task, FiniteTask):  # what its constraints covered
        from irlkit.irl.inputs import finite_coverage

        out["lp_coverage"] = finite_coverage(demos, task.mdp.n_states, task.mdp.n_actions)
    out["seconds"] = {
        "judge_setup": t1 - t0,
        "demonstrations": t2 - t1,
        "fit": t3 - t2,
        "judge": time.perf_counter() - t3,
    }
    return out
