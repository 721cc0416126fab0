"""``irlkit bench``: every cell of a :class:`~irlkit.bench.config.BenchConfig` run (in this
process, in worker processes or as Ray tasks) and the run folder written.

The run folder (:func:`irlkit._run_folder.run_folder`, written atomically): ``config.json``
(``irlkit run --config`` repeats the whole bench), ``metrics.json`` (the tasks' references, the
table's rows and every cell's summary), ``cells/KEY/metrics.json`` (a cell's whole judgement),
``report.md`` (the table) and ``figures/gap_closed.png``. Wall times go to the ``timings.json``
files, so a repeated bench writes byte-identical ``metrics.json`` files. Worker processes start
by ``spawn`` (numba's threads and ``fork`` do not mix); Ray tasks run on an existing cluster
(``ray_address``). The cells' metrics are the same whichever runs them, and in whatever order
(:mod:`irlkit.bench.cells`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from irlkit._progress import ProgressBar
from irlkit.bench.cells import CellJob, list_cells, run_cell, task_facts
from irlkit.bench.config import BenchConfig, Cell

__all__ = ["BenchConfig", "BenchResult", "run", "run_cells"]


@dataclass
class BenchResult:
    """The cells' metrics (in the table's order), the summary and the run folder."""

    cells: list[dict[str, Any]]
    summary: dict[str, Any]
    out: Path | None = None


def _local(jobs: list[CellJob]) -> Iterator[tuple[int, dict[str, Any]]]:
    for i, job in enumerate(jobs):
        yield i, run_cell(job)


def _pool(jobs: list[CellJob], workers: int) -> Iterator[tuple[int, dict[str, Any]]]:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        futures = {pool.submit(run_cell, job): i for i, job in enumerate(jobs)}
        for fut in as_completed(futures):
            yield futures[fut], fut.result()


def _ray(jobs: list[CellJob], address: str) -> Iterator[tuple[int, dict[str, Any]]]:
    try:
        import ray
    except ImportError:
        raise ValueError("--ray needs Ray: pip install 'irlkit[ray]'") from None
    started = not ray.is_initialized()
    if started:
        ray.init(address=address, log_to_driver=False, include_dashboard=False)
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(run_cell)
        refs = {remote.remote(job): i for i, job in enumerate(jobs)}
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                yield refs[ref], ray.get(ref)
    finally:
        if started:
            ray.shutdown()


def run_cells(
    config: BenchConfig,
    cells: list[Cell],
    *,
    ray_address: str | None = None,
    progress: bool = False,
) -> list[dict[str, Any]]:
    """Every cell's metrics, in the order of ``cells``: run in this process
    (``config.workers == 1``), in ``config.workers`` spawned processes, or as Ray tasks on the
    cluster at ``ray_address``. The progress bar counts the cells done and left, and names the
    last cell done, its wall time and its CPU seconds (a bench stopped early still says what it
    got to, and what its cells cost)."""
    jobs = [CellJob.of(config, c) for c in cells]
    source: Callable[[], Iterator[tuple[int, dict[str, Any]]]]
    if ray_address is not None:
        source = lambda: _ray(jobs, ray_address)  # noqa: E731
    elif config.workers > 1 and len(jobs) > 1:
        source = lambda: _pool(jobs, min(config.workers, len(jobs)))  # noqa: E731
    else:
        source = lambda: _local(jobs)  # noqa: E731
    results: list[dict[str, Any] | None] = [None] * len(jobs)
    bar = ProgressBar(progress, f"bench: 0 of {len(jobs)} cells done", total=len(jobs))
    try:
        for n, (i, metrics) in enumerate(source(), start=1):
            results[i] = metrics
            spent = metrics.get("seconds", {})
            bar.step(
                f"bench: {n} of {len(jobs)} cells done, {len(jobs) - n} left (last: "
                f"{metrics['cell']}, {sum(v for k, v in spent.items() if k != 'cpu'):.0f} s, "
                f"{spent.get('cpu', 0.0):.0f} CPU s)"
            )
    finally:
        bar.close()
    assert all(r is not None for r in results)
    return [r for r in results if r is not None]


def _summary(config: BenchConfig, cells: list[dict[str, Any]]) -> dict[str, Any]:
    from irlkit.bench.report import cell_summary, summary_rows

    summaries = [cell_summary(c) for c in cells]
    tasks = {name: task_facts(config, name, cells) for name in config.tasks}
    return {
        "tasks": tasks,
        "rows": summary_rows(summaries, tasks),
        "cells": {c["cell"]: s for c, s in zip(cells, summaries, strict=True)},
        "n_cells": len(cells),
        "n_failed": sum(1 for c in cells if c["status"] != "ok"),
    }


def command_of(config: BenchConfig) -> str:
    """The ``irlkit bench`` command line of ``config``."""
    parts = ["irlkit bench"]
    for name in ("tasks", "demonstrators", "methods"):
        flag = {"tasks": "--task", "demonstrators": "--demonstrator", "methods": "--method"}[name]
        parts += [f"{flag} {v}" for v in getattr(config, name)]
    parts += [f"--sizes {','.join(map(str, config.sizes))}"]
    parts += [f"--seeds {','.join(map(str, config.seeds))}"]
    names = ("n_starts", "n_random", "n_boot", "planner_grid", "fit_grid", "workers", "seed")
    for name in (*names, "peers"):
        value = getattr(config, name)
        if value is not None:
            parts.append(f"--{name.replace('_', '-')} {value}")
    return " ".join(parts)


def run(
    config: BenchConfig,
    out: Path | None = None,
    *,
    progress: bool = False,
    ray_address: str | None = None,
) -> BenchResult:
    """Run every cell of ``config`` and write the run folder ``out`` (module docstring)."""
    from irlkit._io import atomic_write_text, check_free
    from irlkit._run_folder import run_folder, write_metrics
    from irlkit.bench.report import gap_figure, report_lines
    from irlkit.plots import save_figure

    check_free(out)
    t0 = time.perf_counter()
    cells = run_cells(config, list_cells(config), ray_address=ray_address, progress=progress)
    summary = _summary(config, cells)
    res = BenchResult(cells=cells, summary=summary)
    if out is None:
        return res
    metrics = {**summary, "seconds": time.perf_counter() - t0}
    with run_folder(out, config, experiment="bench", metrics=metrics) as tmp:
        for c in cells:
            (tmp / "cells" / c["cell"]).mkdir(parents=True)
            write_metrics(tmp / "cells" / c["cell"], c)
        lines = report_lines(
            "irlkit bench: rewards judged against the truth",
            summary["tasks"],
            summary["rows"],
            command_of(config),
        )
        lines += [f"Wall time: {metrics['seconds']:.0f} s ({len(cells)} cells).", ""]
        atomic_write_text(tmp / "report.md", "\n".join(lines))
        save_figure(gap_figure(summary["rows"]), tmp / "figures" / "gap_closed.png")
    res.out = Path(out)
    return res
